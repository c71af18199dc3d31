"""Live processing while recording in real time: lag, drops, CPU, memory, run file unchanged.

The virtual bench runs up from 1000 to 3500 rpm over ``--seconds`` (default 60) in real
time: two encoders of 60 pulses per revolution (the input shaft, and the output shaft
behind a 1.35 gear) and four accelerometers at 51.2 kHz. The recording goes through
``acquire`` with the live view of ``acquire --rrd`` (``live_view``: the raw view and live
processing, saved to an ``.rrd`` file) and reports

* the processing lag (``LiveView.lags``: seconds from the arrival of a result's newest
  data to the result), overall and per speed range, the speed being that of the data at
  their arrival;
* the data age the operator sees: for every RMS bin and order cut shown during the run,
  the run time recorded when the view sent it less the run time of its data (an RMS bin's
  last value, a cut point's order block middle), in s and in input revolutions, per speed
  range (the view's updates are watched by wrapping ``view.processor.take``); and the
  same for the cuts read back from the ``.rrd`` stream, against the raw channels sent
  before them;
* blocks dropped by the live processing (its notes), by the view's stream (what
  ``LiveView.close`` names) and by the recorder (``stats.dropped``);
* the recording process's CPU share (process time / wall time, 2.0 = two cores) and peak
  resident memory (RSS), with and without live processing.

Then it records the same configuration again in a fresh process, in real time, without a
view, and compares the two run files dataset by dataset, value by value: the virtual
bench computes each block from its index and a seeded random generator (the wall clock
only paces the blocks), so both runs hold the same samples and edges, and any difference
would be the live view's doing. Target: lag well under the revolutions of an order block,
zero drops, identical run files.

Usage: python benchmarks/bench_live_processing.py [--seconds 60]
"""

from __future__ import annotations

import argparse
import inspect
import json
import re
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from _report import report

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.blocks import Block, SampledBlock
from torsionlab.acquisition.kinematics import SpeedRamp
from torsionlab.processing.live import LiveUpdate
from torsionlab.reports.live import LiveView, live_view
from torsionlab.reports.rerun_layout import TIME

FS = 51200.0
RPM_START, RPM_STOP = 1000.0, 3500.0
#: Speed ranges the lag and the data age are given for, rpm (input shaft).
SPEED_RANGES = ((1000.0, 1500.0), (1500.0, 2500.0), (2500.0, 3500.0))
#: Root attributes and datasets that differ between any two recordings (ids, clocks).
PER_RUN = frozenset({"run_id", "created_utc", "time_origin_utc", "finished_utc"})

CONFIG = """
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
rpm_start = {rpm_start}
rpm_stop = {rpm_stop}
duration = {seconds}
realtime = true
seed = 0
[[sensor]]
name = "enc_input"
kind = "encoder"
station = "input"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
[[sensor]]
name = "enc_output"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
"""
ACCELEROMETERS = "".join(
    f'[[sensor]]\nname = "acc{i}"\nkind = "accelerometer"\nstation = "{station}"\n'
    f'fs = {FS}\nlive = {{ source = "bench" }}\n'
    for i, station in enumerate(("input", "input", "out", "out"))
)

#: The recording without a live view, run in a fresh process after :func:`memory_mb`'s code.
BASELINE = """
import json, sys, time
from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
config = parse_bench_config(Path(sys.argv[1]).read_text(), path=Path(sys.argv[1]))
wall, cpu = time.monotonic(), time.process_time()
_, stats = acquire(config, sys.argv[2])
print(json.dumps({"cpu_share": (time.process_time() - cpu) / (time.monotonic() - wall),
                  "rss_mb": memory_mb(),
                  "dropped": stats.dropped}))
"""


def config_text(seconds: float) -> str:
    """The bench configuration (TOML) of a run-up of ``seconds`` s."""
    return CONFIG.format(rpm_start=RPM_START, rpm_stop=RPM_STOP, seconds=seconds) + ACCELEROMETERS


def memory_mb(key: str = "VmHWM") -> float:
    """Resident memory of this process, MB: its peak so far (``VmHWM``) or now (``VmRSS``),
    from Linux's /proc (``ru_maxrss`` would keep the peak of the parent a child forked from)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(f"{key}:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def baseline_code() -> str:
    """The Python code of the recording without a live view (:data:`BASELINE`)."""
    return f"from pathlib import Path\n{inspect.getsource(memory_mb)}{BASELINE}"


class RunClock:
    """A recorder sink that notes, per block handed out, the wall time (monotonic, s)
    and the newest run time recorded so far (s): the run time "now" of the recording."""

    def __init__(self) -> None:
        self.wall: list[float] = []
        self.run: list[float] = []

    def write(self, block: Block) -> None:
        if isinstance(block, SampledBlock):
            end = block.t0 + len(block.samples) / block.fs
            if not self.run or end > self.run[-1]:
                self.wall.append(time.monotonic())
                self.run.append(end)

    def run_time(self, wall: np.ndarray) -> np.ndarray:
        """Newest run time recorded at monotonic times ``wall`` (s), interpolated."""
        n = min(len(self.wall), len(self.run))  # appended by the recording thread meanwhile
        if n == 0:
            return np.full(np.shape(wall), np.nan)
        return np.asarray(np.interp(wall, self.wall[:n], self.run[:n]))


@dataclass
class Shown:
    """What one update of the live view carried, taken as the view sent it."""

    wall: float  # monotonic time of the update, s
    during: bool  # taken while recording (not the final update after the run)
    lags: list[float]
    rms_t: dict[str, np.ndarray] = field(default_factory=dict)  # run times of RMS bins
    cut_t: dict[str, float] = field(default_factory=dict)  # run time of the newest cut point


def watch_updates(view: LiveView, recording: threading.Event) -> list[Shown]:
    """Note every update the view takes from its processor, as it takes it.

    The view's thread calls ``view.processor.take()`` before sending each update; the
    benchmark wraps that call of this one processor (nothing else is changed)."""
    shown: list[Shown] = []
    take: Callable[[], LiveUpdate] = view.processor.take

    def noted_take() -> LiveUpdate:
        update = take()
        entry = Shown(time.monotonic(), recording.is_set(), list(update.lag_s))
        for name, (_, _, t) in update.rms.items():
            entry.rms_t[name] = np.asarray(t, dtype=np.float64)
        for name, cuts in update.cuts.items():
            newest = [float(np.max(t)) for t, _, _ in cuts.values() if np.size(t)]
            if newest:
                entry.cut_t[name] = max(newest)
        shown.append(entry)
        return update

    view.processor.take = noted_take  # type: ignore[method-assign]
    return shown


def spread(values: list[float] | np.ndarray, digits: int = 3) -> dict[str, float | int]:
    """Count, median, 95th percentile and largest of ``values``."""
    array = np.asarray(values, dtype=np.float64)
    if array.size == 0:
        return {"n": 0}
    return {
        "n": int(array.size),
        "median": round(float(np.median(array)), digits),
        "p95": round(float(np.percentile(array, 95)), digits),
        "max": round(float(array.max()), digits),
    }


def by_speed(rpm: np.ndarray, values: np.ndarray, digits: int = 3) -> dict[str, Any]:
    """:func:`spread` of ``values`` per range of :data:`SPEED_RANGES` of their ``rpm``."""
    out: dict[str, Any] = {}
    for low, high in SPEED_RANGES:
        inside = (rpm >= low) & (rpm <= high if high == SPEED_RANGES[-1][1] else rpm < high)
        out[f"{low:.0f}-{high:.0f}_rpm"] = spread(values[inside], digits)
    return out


def lag_figures(shown: list[Shown], clock: RunClock, ramp: SpeedRamp) -> dict[str, Any]:
    """The processing lag overall and per speed range (the speed of the data at their
    arrival, from the wall time of the update less the lag)."""
    pairs = [(entry.wall - lag, lag) for entry in shown for lag in entry.lags]
    if not pairs:
        return {"lag_s": spread([])}
    arrived, lags = (np.array(column) for column in zip(*pairs, strict=True))
    rpm = ramp.rpm(clock.run_time(arrived))
    return {"lag_s": spread(lags), "lag_s_by_speed": by_speed(rpm, lags)}


def age_figures(shown: list[Shown], clock: RunClock, ramp: SpeedRamp) -> dict[str, Any]:
    """The data age of what the view showed while recording: the run time recorded at
    the update less the run time of an RMS bin's last value, or of the newest cut point
    (the middle of its order block: its newest data are half a block later); also in
    input revolutions, and the age of the last RMS update of each channel."""
    rms_rows: list[tuple[str, float, float]] = []  # (channel, run time now, bin end)
    cut_rows: list[tuple[float, float]] = []
    for entry in (e for e in shown if e.during):
        now = float(clock.run_time(np.array(entry.wall)))
        rms_rows += [(name, now, float(t)) for name, ts in entry.rms_t.items() for t in ts]
        cut_rows += [(now, t) for t in entry.cut_t.values()]
    figures: dict[str, Any] = {}
    for what, rows in (("rms", [(now, t) for _, now, t in rms_rows]), ("cut", cut_rows)):
        if not rows:
            figures[f"{what}_age_s"] = spread([])
            continue
        shown_at, newest = (np.array(column) for column in zip(*rows, strict=True))
        age = shown_at - newest
        revolutions = (ramp.angle(shown_at) - ramp.angle(newest)) / (2 * np.pi)
        figures[f"{what}_age_s"] = spread(age)
        figures[f"{what}_age_revolutions"] = spread(revolutions, 1)
        figures[f"{what}_age_s_by_speed"] = by_speed(ramp.rpm(newest), age)
    last = {name: round(now - t, 3) for name, now, t in rms_rows}  # the last of each wins
    figures["last_rms_update_age_s"] = last
    return figures


def rrd_cut_ages(path: Path) -> np.ndarray:
    """The order cuts' data age as the ``.rrd`` stream carries it, s: for each chunk of
    cut points, the newest run time of the raw channels sent before it in the stream less
    the newest run time of its points (chunks are in the order they were sent, a few ms
    batched together)."""
    try:
        from rerun.chunk import RrdReader
    except ImportError:  # older rerun-sdk
        from rerun.experimental import RrdReader  # type: ignore[no-redef]
    newest_raw = -np.inf
    ages = []
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        if TIME not in batch.schema.names:
            continue
        column = batch.column(TIME).to_numpy(zero_copy_only=False)
        times = column[~np.isnat(column)].astype("timedelta64[ns]").astype(np.int64) / 1e9
        if times.size == 0:
            continue
        entity = str(chunk.entity_path).lstrip("/")
        if entity.startswith("sensors/"):
            newest_raw = max(newest_raw, float(times.max()))
        elif entity.startswith("order_cuts/") and np.isfinite(newest_raw):
            ages.append(newest_raw - float(times.max()))
    return np.array(ages)


def live_drops(notes: list[str]) -> tuple[dict[str, int], list[str]]:
    """Blocks dropped per station, from the live processing's notes, and the other notes."""
    dropped: dict[str, int] = {}
    other = []
    for note in notes:
        found = re.fullmatch(r"(.+): (\d+) blocks dropped by the live view", note)
        if found:
            dropped[found[1]] = dropped.get(found[1], 0) + int(found[2])
        else:
            other.append(note)
    return dropped, other


def members(group: h5py.Group, prefix: str = "") -> Iterator[tuple[str, h5py.HLObject]]:
    """Every group and dataset below ``group``, with its path, in a fixed order."""
    for name in sorted(group):
        item = group[name]
        path = f"{prefix}/{name}"
        yield path, item
        if isinstance(item, h5py.Group):
            yield from members(item, path)


def attributes(item: h5py.HLObject) -> dict[str, str]:
    """An object's attributes as text, without those of :data:`PER_RUN`."""
    return {k: repr(np.asarray(v).tolist()) for k, v in item.attrs.items() if k not in PER_RUN}


def compare_runs(live: Path, plain: Path) -> dict[str, Any]:
    """Compare two run files: every dataset's shape, type and values, every attribute
    but the per-run ones (:data:`PER_RUN`); the differences found, named."""
    differences: list[str] = []
    compared = 0
    with h5py.File(live, "r") as a, h5py.File(plain, "r") as b:
        if attributes(a) != attributes(b):
            differences.append("root attributes differ")
        left, right = dict(members(a)), dict(members(b))
        differences += [f"only in one file: {p}" for p in sorted(set(left) ^ set(right))]
        for path in sorted(set(left) & set(right)):
            x, y = left[path], right[path]
            if attributes(x) != attributes(y):
                differences.append(f"{path}: attributes differ")
            if not isinstance(x, h5py.Dataset) or path.rsplit("/", 1)[-1] in PER_RUN:
                continue
            compared += 1
            if not isinstance(y, h5py.Dataset) or (x.shape, x.dtype) != (y.shape, y.dtype):
                differences.append(f"{path}: {x.shape} {x.dtype} vs {getattr(y, 'shape', y)}")
            elif not np.array_equal(x[()], y[()]):
                differences.append(f"{path}: values differ")
    return {"datasets_compared": compared, "differences": differences}


def record_live(
    config_path: Path, out: Path, rrd: Path
) -> tuple[dict[str, Any], list[Shown], RunClock, list[str]]:
    """Record with the live view in this process; figures of the recording itself."""
    config = parse_bench_config(config_path.read_text(), path=config_path)
    view = live_view(config, rrd=rrd, rpm_range=(0.0, 4000.0))
    assert isinstance(view, LiveView), "the bench has encoders: live processing runs"
    recording = threading.Event()
    recording.set()
    shown = watch_updates(view, recording)
    clock = RunClock()
    rss_before = memory_mb("VmRSS")
    wall, cpu = time.monotonic(), time.process_time()
    try:
        _, stats = acquire(config, out, extra_sinks=[view, clock])
    finally:
        recording.clear()
        problems = view.close()
    wall_s = time.monotonic() - wall
    figures = {
        "wall_time_s": round(wall_s, 1),
        "cpu_share": round((time.process_time() - cpu) / wall_s, 3),
        "rss_peak_mb": round(memory_mb(), 1),
        "rss_before_recording_mb": round(rss_before, 1),
        "recorder_dropped": stats.dropped,
        "lags": view.lags,
        "notes": view.notes,
    }
    return figures, shown, clock, problems


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="length of the run-up, s")
    args = parser.parse_args()
    ramp = SpeedRamp(rpm_start=RPM_START, rpm_stop=RPM_STOP, duration=args.seconds)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config_path = folder / "bench.toml"
        config_path.write_text(config_text(args.seconds))
        live, plain, rrd = folder / "live.h5", folder / "plain.h5", folder / "live.rrd"
        recorded, shown, clock, problems = record_live(config_path, live, rrd)
        rrd_mb = rrd.stat().st_size / 1e6
        rrd_ages = rrd_cut_ages(rrd)
        baseline = json.loads(
            subprocess.run(
                [sys.executable, "-c", baseline_code(), str(config_path), str(plain)],
                check=True, capture_output=True, text=True,
            ).stdout.strip().splitlines()[-1]
        )  # fmt: skip
        same = compare_runs(live, plain)
    lags = recorded.pop("lags")
    dropped, other_notes = live_drops(recorded.pop("notes"))
    lag = lag_figures(shown, clock, ramp)
    figures = {
        "seconds": args.seconds,
        **recorded,
        "cpu_share_without_live": round(baseline["cpu_share"], 3),
        "rss_peak_without_live_mb": round(baseline["rss_mb"], 1),
        "recorder_dropped_without_live": baseline["dropped"],
        "live_blocks_dropped": sum(dropped.values()),
        "live_blocks_dropped_by_station": dropped,
        "live_notes": other_notes,
        "view_problems": problems,
        "updates": len(shown),
        "lags_in_view": len(lags),
        **lag,
        **age_figures(shown, clock, ramp),
        "cut_age_s_in_rrd": spread(rrd_ages),
        "rrd_mb": round(rrd_mb, 1),
        "run_files_identical": not same["differences"],
        **same,
    }
    report(
        "live_processing",
        figures,
        headline=f"live processing: lag median {lag['lag_s'].get('median')} s, p95 "
        f"{lag['lag_s'].get('p95')} s, max {lag['lag_s'].get('max')} s; drops "
        f"{figures['live_blocks_dropped']} live, {recorded['recorder_dropped']} recorder; CPU "
        f"{recorded['cpu_share']:.2f} (without {baseline['cpu_share']:.2f}); peak RSS "
        f"{recorded['rss_peak_mb']} MB (without {baseline['rss_mb']:.0f} MB); run files "
        + ("identical" if not same["differences"] else f"differ: {same['differences'][:3]}"),
    )


if __name__ == "__main__":
    main()
