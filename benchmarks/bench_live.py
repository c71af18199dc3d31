"""Sustained live recording: 8,000 CAN frames/s on a python-can virtual bus plus four
accelerometers at 51.2 kHz and an encoder, recorded in real time for 10 minutes.

Reports frames and samples received against those sent, drops, and the resident
memory (RSS) of the recording process after 1 minute and at the end, with its peak,
so a growing memory shows. Target: zero drops, flat memory.

Usage: python benchmarks/bench_live.py [--seconds 600]
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

from _report import report

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.runfile.reader import open_run

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
FRAMES_PER_S = 8000
FS = 51200.0


def rss_mb() -> float:
    """Resident memory of this process in MB (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def config_text(seconds: float) -> str:
    accelerometers = "".join(
        f'[[sensor]]\nname = "acc{i}"\nkind = "accelerometer"\nstation = "out"\nfs = {FS}\n'
        'live = { source = "bench" }\n'
        for i in range(4)
    )
    return f"""
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
duration = {seconds}
realtime = true
filler_frames_per_s = {FRAMES_PER_S - 100}
send_to = {{ interface = "virtual", channel = "tl-bench-live" }}
[[source]]
name = "bus"
type = "can"
interface = "virtual"
channel = "tl-bench-live"
[[sensor]]
name = "enc"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
{accelerometers}
[[sensor]]
name = "can0"
kind = "can"
database = "{EXAMPLES / "virtual-bench.dbc"}"
live = {{ source = "bus" }}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=600.0, help="recording length, s")
    args = parser.parse_args()
    config = parse_bench_config(config_text(args.seconds), path=Path("bench-live.toml"))
    samples: dict[str, float] = {}
    peak = [0.0]
    stop = threading.Event()

    def watch() -> None:
        start = time.monotonic()
        while not stop.wait(1.0):
            now = rss_mb()
            peak[0] = max(peak[0], now)
            if "rss_at_60s_mb" not in samples and time.monotonic() - start >= 60:
                samples["rss_at_60s_mb"] = round(now, 1)

    watcher = threading.Thread(target=watch, daemon=True)
    with tempfile.TemporaryDirectory() as tmp:
        watcher.start()
        start = time.monotonic()
        path, stats = acquire(config, Path(tmp) / "live.h5")
        wall = time.monotonic() - start
        samples["rss_at_end_mb"] = round(rss_mb(), 1)
        stop.set()
        with open_run(path) as run:
            frames = run.can["can0"].n_frames
            sampled = sum(r.n_samples for r in run.sampled.values())
            counters = sum(
                v for c in run.counters().values() for k, v in c.items() if k.startswith("dropped")
            )
        size = path.stat().st_size
    sent_frames = round(args.seconds / 0.01) + round(args.seconds * (FRAMES_PER_S - 100))
    figures = {
        "seconds": args.seconds,
        "wall_time_s": round(wall, 1),
        "frames_sent": sent_frames,
        "frames_recorded": frames,
        "samples_expected": round(4 * FS * args.seconds),
        "samples_recorded": sampled,
        "drops": stats.dropped + counters,
        **samples,
        "rss_peak_mb": round(peak[0], 1),
        "file_mb": round(size / 1e6, 1),
    }
    lost = sent_frames - frames
    report(
        "live_recording",
        figures,
        headline=f"live: {frames} of {sent_frames} frames ({lost} lost), {sampled} samples, "
        f"drops {figures['drops']}, RSS {samples.get('rss_at_60s_mb')} MB at 1 min -> "
        f"{samples['rss_at_end_mb']} MB at the end (peak {figures['rss_peak_mb']} MB)",
    )


if __name__ == "__main__":
    main()
