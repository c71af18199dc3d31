"""Summary and integrity check of a run file, read in chunks (memory does not grow with the file).

For every channel: kind, station, unit, rate or count, time span, rpm range
where derivable (encoders, and CAN signals in rpm), drop counters, and problems:
gaps and overlaps of sampled channels, NaN samples, non-increasing or
duplicated timestamps, gaps in edge streams. For the run: whether the writer
finished it, and what it lacks or breaks of the format (missing groups, datasets
shorter than their committed rows, missing attributes: see
:func:`~torsionlab.acquisition.runfile.reader.structure_problems`); a channel such a
problem leaves unreadable is listed as a problem instead of summarized.

A *quick* summary (``quick=True``, for listing folders of runs) reads only the
attributes, the small tables (segments, counters), the ends of each channel and the
edges or values of one speed channel (:func:`speed_reference`, whose range is the run's
input speed): it has no NaN count, and the timestamps of the other encoders, CAN
frames and signals are not checked.

Examples
--------
>>> import tempfile, pathlib
>>> from torsionlab.acquisition.synthetic import write_synthetic_run
>>> path = write_synthetic_run(pathlib.Path(tempfile.mkdtemp()) / "run.h5", duration=2.0)
>>> summary = inspect_run(path)
>>> enc = summary.channel("enc_input")
>>> round(enc.rpm_min), round(enc.rpm_max), summary.problems
(1036, 3489, [])
>>> quick = inspect_run(path, quick=True)
>>> quick.speed_channel, [round(rpm) for rpm in quick.input_rpm_range]
('enc_input', [1036, 3489])
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.acquisition.channels import CanSignal, EncoderChannel
from torsionlab.acquisition.runfile.reader import (
    CanBusReader,
    EncoderReader,
    RunMetadata,
    RunReader,
    SampledReader,
    open_run,
)

__all__ = [
    "NOT_FINALIZED",
    "ChannelSummary",
    "RunSummary",
    "inspect_run",
    "speed_reference",
    "summarize_run",
]

#: An edge interval this many times the median interval of its neighbourhood is a gap.
EDGE_GAP_FACTOR = 10.0
_CHUNK = 1 << 20
_RPM_UNITS = ("rpm", "1/min", "min^-1", "r/min")

#: The problem a summary lists for a run whose writer never closed the file.
NOT_FINALIZED = (
    "recording not finalized: the writer stopped without closing the file "
    "(data up to its last flush are intact)"
)


@dataclass
class ChannelSummary:
    """What :func:`inspect_run` found about one channel, bus or decoded signal.

    ``detail`` says what identifies the data (sensor serial, pulses per
    revolution and timebase, frame ids); ``count`` is samples, edges, frames or
    values; ``rate_hz`` the sample rate of sampled channels or the mean event
    rate otherwise; ``rpm_min``/``rpm_max`` the range of the channel's own shaft,
    ``input_rpm_*`` referred to the input shaft.
    """

    name: str
    kind: str
    station: str
    unit: str
    detail: str
    count: int
    rate_hz: float | None
    t_start: float | None
    t_end: float | None
    rpm_min: float | None = None
    rpm_max: float | None = None
    input_rpm_min: float | None = None
    input_rpm_max: float | None = None
    counters: dict[str, int] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)

    @property
    def duration(self) -> float | None:
        """``t_end - t_start`` in s."""
        if self.t_start is None or self.t_end is None:
            return None
        return self.t_end - self.t_start


@dataclass
class RunSummary:
    """What :func:`inspect_run` found about a run file.

    ``speed_channel`` names the channel whose speeds are the input's
    (:func:`speed_reference`; None when the run has none), ``quick`` says the summary is
    a quick one (see the module's notes).
    """

    path: str
    size_bytes: int
    metadata: RunMetadata
    recovered: bool
    channels: list[ChannelSummary]
    n_events: int
    problems: list[str]
    speed_channel: str | None = None
    quick: bool = False

    def channel(self, name: str) -> ChannelSummary:
        """Summary of the channel called ``name``."""
        for summary in self.channels:
            if summary.name == name:
                return summary
        raise KeyError(name)

    @property
    def input_rpm_range(self) -> tuple[float, float] | None:
        """The input shaft's lowest and highest speed, rpm, from :attr:`speed_channel`
        (an encoder's per-revolution speeds referred to the input shaft, or a CAN signal in
        rpm); None without a speed channel or speeds."""
        if self.speed_channel is None:
            return None
        speed = self.channel(self.speed_channel)
        if speed.kind == "encoder":
            low, high = speed.input_rpm_min, speed.input_rpm_max
        else:
            low, high = speed.rpm_min, speed.rpm_max
        return None if low is None or high is None else (low, high)

    @property
    def all_problems(self) -> list[str]:
        """Run problems and every channel's, prefixed with the channel name."""
        return self.problems + [f"{c.name}: {p}" for c in self.channels for p in c.problems]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary."""
        meta = asdict(self.metadata)
        meta["finalized"] = self.metadata.finalized
        channels = []
        for c in self.channels:
            entry = asdict(c)
            entry["duration_s"] = c.duration
            entry["t_start_s"] = entry.pop("t_start")
            entry["t_end_s"] = entry.pop("t_end")
            channels.append(entry)
        return {
            "path": self.path,
            "size_bytes": self.size_bytes,
            "metadata": meta,
            "recovered": self.recovered,
            "channels": channels,
            "n_events": self.n_events,
            "problems": self.problems,
        }


def _at(t: float) -> str:
    return f"t={t:.6g} s"


def _overlapping(chunks: Iterable[np.ndarray], overlap: int) -> Iterator[tuple[np.ndarray, int]]:
    """Chunks with up to ``overlap`` values of the previous ones prepended, and how many."""
    tail = np.empty(0)
    for chunk in chunks:
        joined = np.concatenate([tail, chunk])
        yield joined, tail.size
        tail = joined[-overlap:]


class _TimeChecks:
    """Accumulates non-increasing timestamps over chunks of one time series."""

    def __init__(self) -> None:
        self.t_first: float | None = None
        self.t_last: float | None = None
        self.backwards = 0
        self.duplicates = 0
        self.first_backwards: float | None = None
        self.first_duplicate: float | None = None

    def feed(self, t: np.ndarray) -> None:
        if t.size == 0:
            return
        series = t if self.t_last is None else np.concatenate([[self.t_last], t])
        dt = np.diff(series)
        backwards, duplicates = np.flatnonzero(dt < 0), np.flatnonzero(dt == 0)
        self.backwards += backwards.size
        self.duplicates += duplicates.size
        if backwards.size and self.first_backwards is None:
            self.first_backwards = float(series[backwards[0] + 1])
        if duplicates.size and self.first_duplicate is None:
            self.first_duplicate = float(series[duplicates[0] + 1])
        self.t_first = float(t[0]) if self.t_first is None else self.t_first
        self.t_last = float(t[-1])

    def problems(self, what: str) -> list[str]:
        found = []
        if self.backwards and self.first_backwards is not None:
            first = _at(self.first_backwards)
            found.append(f"{self.backwards} {what} go back in time (first at {first})")
        if self.duplicates and self.first_duplicate is not None:
            first = _at(self.first_duplicate)
            found.append(f"{self.duplicates} duplicated {what} (first at {first})")
        return found


def _summarize_sampled(reader: SampledReader, *, count_non_finite: bool = True) -> ChannelSummary:
    """A sampled channel from its segment table and counters, and (``count_non_finite``)
    its samples, read in chunks for the NaN count."""
    spec = reader.spec
    segments = reader.segment_bounds()
    problems = []
    for (start, t0, end), (_, t0_next, _) in itertools.pairwise(segments):
        expected = t0 + (end - start) / spec.fs
        jump = t0_next - expected
        if jump > 0:
            problems.append(f"gap of {jump:.6g} s at {_at(expected)}")
        else:
            problems.append(
                f"time goes back by {-jump:.6g} s at {_at(t0_next)} (overlapping blocks)"
            )
    non_finite = 0
    if count_non_finite and np.issubdtype(np.dtype(spec.dtype), np.floating):
        for block in reader.iter_chunks(_CHUNK):
            non_finite += int(np.count_nonzero(~np.isfinite(block.samples)))
    if non_finite:
        problems.append(f"{non_finite} NaN or infinite samples")
    first, last = (segments[0], segments[-1]) if segments else (None, None)
    return ChannelSummary(
        name=spec.name,
        kind="sampled",
        station=spec.station,
        unit=spec.unit,
        detail=f"{spec.quantity}, {spec.dtype}"
        + (f", serial {spec.serial}" if spec.serial else ""),
        count=reader.n_samples,
        rate_hz=spec.fs,
        t_start=first[1] if first else None,
        t_end=last[1] + (last[2] - last[0]) / spec.fs if last else None,
        counters=reader.counters(),
        problems=problems,
    )


def _summarize_encoder(reader: EncoderReader) -> ChannelSummary:
    spec = reader.spec
    per_rev = spec.pulses_per_rev
    checks = _TimeChecks()
    rpm_min, rpm_max = np.inf, -np.inf
    gaps, longest, longest_at = 0, 0.0, 0.0
    for chunk, n_old in _overlapping(reader.iter_chunks(_CHUNK), per_rev):
        checks.feed(chunk[n_old:])
        dt = np.diff(chunk)
        positive = dt[dt > 0]
        if positive.size:
            big = np.flatnonzero(dt > EDGE_GAP_FACTOR * np.median(positive))
            big = big[big >= n_old - 1]  # intervals within the repeated tail were counted before
            gaps += big.size
            if big.size and dt[big].max() > longest:
                longest = float(dt[big].max())
                longest_at = float(chunk[big[np.argmax(dt[big])]])
        _, rpm = spec.revolution_rpm(chunk)
        if rpm.size:
            rpm_min, rpm_max = min(rpm_min, float(rpm.min())), max(rpm_max, float(rpm.max()))
    problems = checks.problems("edge timestamps")
    if gaps:
        problems.append(
            f"{gaps} gaps in the edge stream (longest {longest:.6g} s at {_at(longest_at)})"
        )
    summary = _series_summary(
        checks,
        name=spec.name,
        kind="encoder",
        station=spec.station,
        unit=_encoder_unit(spec),
        detail=_encoder_detail(spec),
        count=reader.n_edges,
        counters=reader.counters(),
        problems=problems,
    )
    if np.isfinite(rpm_min):
        summary.rpm_min, summary.rpm_max = rpm_min, rpm_max
        summary.input_rpm_min, summary.input_rpm_max = (
            rpm_min / spec.speed_ratio,
            rpm_max / spec.speed_ratio,
        )
    return summary


def _encoder_outline(reader: EncoderReader) -> ChannelSummary:
    """An encoder from its ends and counters (a quick summary): no speeds, no checks."""
    spec = reader.spec
    return _outline(
        reader.time_span(),
        name=spec.name,
        kind="encoder",
        station=spec.station,
        unit=_encoder_unit(spec),
        detail=_encoder_detail(spec),
        count=reader.n_edges,
        counters=reader.counters(),
    )


def _encoder_unit(spec: EncoderChannel) -> str:
    return "tick" if spec.uses_ticks else "s"


def _encoder_detail(spec: EncoderChannel) -> str:
    wheel = f"{spec.ppr}-{len(spec.missing_teeth)}" if spec.missing_teeth else f"{spec.ppr}"
    clock = f"ticks of {spec.timebase_hz / 1e6:.6g} MHz" if spec.timebase_hz else "seconds"
    return f"{wheel} ppr, {spec.edge} edges, ratio {spec.speed_ratio:.6g}, {clock}"


def _mean_rate(n: int, t_first: float | None, t_last: float | None) -> float | None:
    """The mean rate, Hz, of ``n`` values from ``t_first`` to ``t_last`` (s)."""
    if n < 2 or t_first is None or t_last is None or t_last <= t_first:
        return None
    return (n - 1) / (t_last - t_first)


def _outline(
    span: tuple[float, float] | None,
    *,
    name: str,
    kind: str,
    unit: str,
    detail: str,
    count: int,
    station: str = "",
    counters: dict[str, int] | None = None,
) -> ChannelSummary:
    """The summary of ``count`` time-stamped values known by their first and last time
    only (``span``, s): their mean rate, no checks of their timestamps."""
    t_first, t_last = span if span is not None else (None, None)
    return ChannelSummary(
        name=name,
        kind=kind,
        station=station,
        unit=unit,
        detail=detail,
        count=count,
        rate_hz=_mean_rate(count, t_first, t_last),
        t_start=t_first,
        t_end=t_last,
        counters={} if counters is None else counters,
    )


def _series_summary(
    checks: _TimeChecks,
    *,
    name: str,
    kind: str,
    unit: str,
    detail: str,
    count: int,
    problems: list[str],
    station: str = "",
    counters: dict[str, int] | None = None,
) -> ChannelSummary:
    """The summary of ``count`` time-stamped values (edges, frames, signal values) whose
    times ``checks`` was fed: their mean rate and time span from it."""
    first, last = checks.t_first, checks.t_last
    summary = _outline(
        None if first is None or last is None else (first, last),
        name=name,
        kind=kind,
        station=station,
        unit=unit,
        detail=detail,
        count=count,
        counters=counters,
    )
    summary.problems = problems
    return summary


def _summarize_can(reader: CanBusReader) -> list[ChannelSummary]:
    spec = reader.spec
    checks = _TimeChecks()
    ids: set[int] = set()
    error_frames = 0
    for frames in reader.iter_chunks():
        checks.feed(frames["timestamp"])
        ids.update(np.unique(frames["arbitration_id"]).tolist())
        error_frames += int(np.count_nonzero(frames["is_error"]))
    problems = checks.problems("frame timestamps")
    if error_frames:
        problems.append(f"{error_frames} error frames")
    bus = _series_summary(
        checks,
        name=spec.name,
        kind="can",
        unit="",
        detail=f"{'CAN FD' if spec.fd else 'CAN'}, {len(ids)} frame ids",
        count=reader.n_frames,
        counters=reader.counters(),
        problems=problems,
    )
    return [bus, *(_summarize_signal(reader, signal) for signal in spec.signals)]


def _summarize_signal(reader: CanBusReader, signal: CanSignal) -> ChannelSummary:
    """A decoded signal from its times and values: their checks, and the rpm range of a
    signal in rpm."""
    t, values = reader.signal(signal.name)
    checks = _TimeChecks()
    checks.feed(t)
    summary = _series_summary(
        checks,
        name=f"{reader.spec.name}/{signal.name}",
        kind="can-signal",
        unit=signal.unit,
        detail="decoded signal",
        count=t.size,
        problems=checks.problems("timestamps"),
    )
    finite = values[np.isfinite(values)]
    if _in_rpm(signal) and finite.size:
        summary.rpm_min, summary.rpm_max = float(finite.min()), float(finite.max())
    return summary


def _can_outline(reader: CanBusReader, speed_channel: str | None) -> list[ChannelSummary]:
    """A CAN bus and its signals from their ends and counters (a quick summary), but the
    speed channel summarized in full."""
    spec = reader.spec
    bus = _outline(
        reader.time_span(),
        name=spec.name,
        kind="can",
        unit="",
        detail="CAN FD" if spec.fd else "CAN",
        count=reader.n_frames,
        counters=reader.counters(),
    )
    summaries = [bus]
    for signal in spec.signals:
        name = f"{spec.name}/{signal.name}"
        if name == speed_channel:
            summaries.append(_summarize_signal(reader, signal))
            continue
        count, span = reader.signal_extent(signal.name)
        summaries.append(
            _outline(
                span,
                name=name,
                kind="can-signal",
                unit=signal.unit,
                detail="decoded signal",
                count=count,
            )
        )
    return summaries


def _in_rpm(signal: CanSignal) -> bool:
    return signal.unit.strip().lower() in _RPM_UNITS


def speed_reference(run: RunReader) -> str | None:
    """The channel whose speeds a summary gives as the run's input speed: the first encoder
    on the input shaft (speed ratio 1), else the first encoder (its speeds referred to the
    input shaft through its speed ratio), else the first decoded CAN signal in rpm
    (``bus/signal``); None when the run has none of them."""
    encoders = [reader.spec for reader in run.encoders.values()]
    on_input = [spec for spec in encoders if spec.speed_ratio == 1.0]
    if on_input or encoders:
        return (on_input or encoders)[0].name
    for bus in run.can.values():
        for signal in bus.spec.signals:
            if _in_rpm(signal):
                return f"{bus.spec.name}/{signal.name}"
    return None


def summarize_run(run: RunReader, *, quick: bool = False) -> RunSummary:
    """Summarize an open run file (opened with ``allow_damage``) and check its integrity.

    Parameters
    ----------
    run : RunReader
        The run file.
    quick : bool
        Read only what a quick summary reads (see the module's notes), not every sample,
        edge and frame.

    Returns
    -------
    RunSummary
    """
    speed_channel = speed_reference(run)
    channels: list[ChannelSummary] = []
    for sampled in run.sampled.values():
        channels.append(_summarize_sampled(sampled, count_non_finite=not quick))
    for encoder in run.encoders.values():
        in_full = not quick or encoder.spec.name == speed_channel
        channels.append(_summarize_encoder(encoder) if in_full else _encoder_outline(encoder))
    for bus in run.can.values():
        channels.extend(_can_outline(bus, speed_channel) if quick else _summarize_can(bus))
    problems = [str(p) for p in run.problems]
    if not channels and not run.problems:
        problems.append("the run holds no channels and no CAN buses")
    if not run.metadata.finalized:
        problems.append(NOT_FINALIZED)
    for summary in channels:
        dropped = {k: v for k, v in summary.counters.items() if v}
        if dropped:
            listed = ", ".join(f"{k}={v}" for k, v in dropped.items())
            summary.problems.append(f"counters: {listed}")
    return RunSummary(
        path=str(run.path),
        size_bytes=run.path.stat().st_size,
        metadata=run.metadata,
        recovered=run.recovered,
        channels=channels,
        n_events=run.n_events,
        problems=problems,
        speed_channel=speed_channel,
        quick=quick,
    )


def inspect_run(path: str | os.PathLike[str], *, quick: bool = False) -> RunSummary:
    """Summarize a run file and check its integrity.

    Parameters
    ----------
    path : str or os.PathLike
        A run file, finished or not.
    quick : bool
        A quick summary (see the module's notes; :func:`summarize_run`).

    Returns
    -------
    RunSummary

    Raises
    ------
    RunFileError
        If the file cannot be opened as a run file (see :func:`open_run`): its
        structural problems are listed in the summary, not raised.
    """
    with open_run(Path(path), allow_damage=True) as run:
        return summarize_run(run, quick=quick)
