"""Reading run files: metadata, numpy arrays, lazy slices by time, chunk iteration.

:func:`open_run` opens a run file and checks that it is one: it tells apart a
missing file, a file that is not HDF5, a truncated or corrupt HDF5 file, an HDF5
file of another program, a torsionlab results file and a run file of a newer
format version, each with its own message. A file whose writer was killed
(its SWMR status flag still set) is opened in SWMR read mode, so nothing written
before the writer's last flush is lost and no external tool is needed.

Examples
--------
>>> import tempfile, pathlib
>>> from torsionlab.acquisition.synthetic import write_synthetic_run
>>> path = write_synthetic_run(pathlib.Path(tempfile.mkdtemp()) / "run.h5", duration=2.0)
>>> with open_run(path) as run:
...     enc = run.encoders["enc_input"]
...     edges = enc.read(t_start=0.5, t_stop=1.0)
...     bool((edges >= 0.5).all() and (edges < 1.0).all())
True
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Generic, TypeVar

import h5py
import numpy as np

from torsionlab._attrs import attr_text
from torsionlab._validate import identifier
from torsionlab.acquisition.blocks import FRAME_DTYPE, SampledBlock
from torsionlab.acquisition.channels import (
    CanBus,
    CanSignal,
    ChannelSpec,
    EncoderChannel,
    RunInfo,
    SampledChannel,
    checked_tag,
)
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.appendtable import committed_rows
from torsionlab.acquisition.runfile.chunkread import read_rows
from torsionlab.errors import RunFileError

if TYPE_CHECKING:  # xarray is imported when a labelled view is asked for
    import xarray as xr

__all__ = [
    "CanBusReader",
    "EncoderReader",
    "RunMetadata",
    "RunReader",
    "SampledReader",
    "StructureProblem",
    "open_hdf5",
    "open_run",
    "structure_problems",
]

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_DEFAULT_CHUNK_ROWS = 1 << 20


@dataclass(frozen=True, kw_only=True)
class RunMetadata:
    """Root metadata of a run file.

    ``finished_utc`` is empty and ``finalized`` false when the writer never closed
    the file (it crashed, was killed, or is still recording).
    """

    format_version: int
    run_id: str
    created_utc: str
    software_version: str
    flush_interval_s: float
    finished_utc: str
    info: RunInfo

    @property
    def finalized(self) -> bool:
        """True when the writer closed the file cleanly."""
        return bool(self.finished_utc)


def _bisect(
    dataset: h5py.Dataset, n: int, value: float, scale: float = 1.0, offset: float = 0.0
) -> int:
    """First index ``i < n`` with ``(dataset[i] - offset) / scale >= value`` in a sorted
    1-D dataset, reading only O(log n) elements."""
    lo, hi = 0, n
    while hi - lo > 4096:
        mid = (lo + hi) // 2
        if (float(dataset[mid]) - offset) / scale < value:
            lo = mid + 1
        else:
            hi = mid
    window = (dataset[lo:hi].astype(np.float64) - offset) / scale
    return lo + int(np.searchsorted(window, value, side="left"))


def _iter_ranges(n: int, chunk_rows: int) -> Iterator[tuple[int, int]]:
    if chunk_rows <= 0:
        raise ValueError(f"{chunk_rows=} must be a positive integer")
    for start in range(0, n, chunk_rows):
        yield start, min(n, start + chunk_rows)


_Spec = TypeVar("_Spec", SampledChannel, EncoderChannel, CanBus)


class _ChannelReader(Generic[_Spec]):
    """A channel or bus of a run file: its group and its declaration (``spec``)."""

    def __init__(self, group: h5py.Group, spec: _Spec) -> None:
        self.group = group
        self.spec: _Spec = spec

    def counters(self) -> dict[str, int]:
        """Drop and rejection counters of this channel at the last flush."""
        dataset = self.group[fmt.COUNTERS]
        names = [attr_text(n) for n in dataset.attrs["names"]]
        return dict(zip(names, (int(v) for v in dataset[()]), strict=True))

    def _refresh(self) -> None:
        _refresh_datasets(self.group)

    def time_span(self) -> tuple[float, float] | None:
        """First and last time of the channel's data, s (None without data); reads only
        the ends (and a sampled channel's segment table)."""
        raise NotImplementedError

    def _describe(self) -> str:
        """What the repr says after the name: the declaration and the amount of data."""
        raise NotImplementedError

    def __repr__(self) -> str:
        kind = type(self).__name__
        if not self.group:  # the file was closed
            return f"<{kind} {self.spec.name!r}: file closed>"
        span = self.time_span()
        held = "no data" if span is None else f"{span[0]:.3f}-{span[1]:.3f} s"
        return f"<{kind} {self.spec.name!r}{self._describe()}, {held}>"


def _refresh_datasets(group: h5py.Group) -> None:
    """Refresh every dataset below ``group`` (SWMR readers see newly flushed data)."""

    def refresh(_: str, item: h5py.Dataset | h5py.Group) -> None:
        if isinstance(item, h5py.Dataset):
            item.refresh()

    group.visititems(refresh)


def _first_index_at(t: float, t0: float, fs: float) -> int:
    """Smallest k with ``t0 + k / fs >= t``, tolerant to rounding of sample times.

    A time computed as ``t0 + k / fs`` may land a few ulps below or above the
    exact value; the tolerance scales with the magnitude of the operands.
    """
    x = (t - t0) * fs
    tolerance = 4 * np.finfo(np.float64).eps * (abs(t) + abs(t0)) * fs + 1e-9
    return int(np.ceil(x - tolerance))


class SampledReader(_ChannelReader[SampledChannel]):
    """A sampled channel of a run file.

    Samples are read lazily: only the requested range is read from disk.
    """

    @property
    def samples(self) -> h5py.Dataset:
        """The raw samples dataset (lazy; slice it to read)."""
        return self.group["samples"]

    @property
    def n_samples(self) -> int:
        """Samples stored (committed at the last flush)."""
        return committed_rows(self.group)

    def time_span(self) -> tuple[float, float] | None:
        bounds = [(t0, end - start) for start, t0, end in self.segment_bounds() if end > start]
        if not bounds:
            return None
        last_t0, last_n = bounds[-1]
        return bounds[0][0], last_t0 + (last_n - 1) / self.spec.fs

    def _describe(self) -> str:
        spec = self.spec
        where = f" at {spec.station!r}" if spec.station else ""
        segments = _counted(len(self.segment_bounds()), "segment")
        return (
            f" ({spec.quantity} in {spec.unit}{where}): {spec.fs:g} Hz, {self.n_samples} samples "
            f"in {segments}"
        )

    def to_xarray(self, t_start: float | None = None, t_stop: float | None = None) -> xr.DataArray:
        """The samples within ``[t_start, t_stop)`` s as a DataArray over ``time`` (s, run
        time), read into memory; a gap in the recording is a jump in ``time``.

        Attributes ``units`` (the channel's unit), ``long_name``, ``channel``, ``quantity``,
        ``station`` and ``fs_hz`` (the sample rate, Hz).
        """
        import xarray as xr

        blocks = self.segments(t_start, t_stop)
        spec = self.spec
        samples = np.concatenate([b.samples for b in blocks]) if blocks else np.empty(0, spec.dtype)
        t = np.concatenate([b.times() for b in blocks]) if blocks else np.empty(0)
        where = f" at {spec.station}" if spec.station else ""
        attrs = {
            "units": spec.unit,
            "long_name": f"{spec.quantity}{where} ({spec.name})",
            "channel": spec.name,
            "quantity": spec.quantity,
            "station": spec.station,
            "fs_hz": spec.fs,
        }
        time = ("time", t, {"units": "s", "long_name": "run time"})
        return xr.DataArray(
            samples, dims=("time",), coords={"time": time}, name=spec.name, attrs=attrs
        )

    def segment_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Start index and start time (s) of every contiguous segment, as stored.

        May end with segments that start past :attr:`n_samples` in a file whose
        writer was killed; :meth:`segments` and :meth:`iter_chunks` skip those.
        """
        group = self.group[fmt.SEGMENTS]
        n = committed_rows(group)
        return group["start"][:n], group["t0"][:n]

    def segments(
        self, t_start: float | None = None, t_stop: float | None = None
    ) -> list[SampledBlock]:
        """Contiguous stretches of samples within ``[t_start, t_stop)`` s, one block each."""
        fs = self.spec.fs
        blocks = []
        for start, t0, end in self.segment_bounds():
            lo, hi = start, end
            if t_start is not None:
                lo = max(lo, start + _first_index_at(t_start, t0, fs))
            if t_stop is not None:
                hi = min(hi, start + _first_index_at(t_stop, t0, fs))
            if hi > lo:
                t_first = t0 + (lo - start) / fs
                blocks.append(
                    SampledBlock(self.spec.name, t_first, fs, read_rows(self.samples, lo, hi))
                )
        return blocks

    def read(self, t_start: float | None = None, t_stop: float | None = None) -> SampledBlock:
        """Samples within ``[t_start, t_stop)`` s as one block.

        Raises
        ------
        RunFileError
            If the range spans a gap in the recording (use :meth:`segments`).
        """
        blocks = self.segments(t_start, t_stop)
        if len(blocks) > 1:
            raise RunFileError(
                f"the range spans {len(blocks) - 1} gap(s) in the recording; read it by segments",
                where=self.spec.name,
            )
        if not blocks:
            t0 = 0.0 if t_start is None else float(t_start)
            return SampledBlock(self.spec.name, t0, self.spec.fs, np.empty(0, self.spec.dtype))
        return blocks[0]

    def iter_chunks(self, chunk_samples: int = _DEFAULT_CHUNK_ROWS) -> Iterator[SampledBlock]:
        """Blocks of at most ``chunk_samples`` samples, in time order, never spanning a gap."""
        for segment_start, segment_t0, segment_end in self.segment_bounds():
            for lo, hi in _iter_ranges(segment_end - segment_start, chunk_samples):
                t0 = segment_t0 + lo / self.spec.fs
                samples = read_rows(self.samples, segment_start + lo, segment_start + hi)
                yield SampledBlock(self.spec.name, t0, self.spec.fs, samples)

    def iter_chunks_with_margins(
        self, chunk_samples: int, margin: int
    ) -> Iterator[tuple[SampledBlock, slice]]:
        """Chunks of at most ``chunk_samples`` samples with up to ``margin`` samples of
        their neighbours on each side (within a segment), for filters that need them.

        Yields ``(block, own)``: the samples with their margins, and the slice of
        them that is the chunk; the chunks' own samples tile each segment.
        """
        if margin < 0:
            raise ValueError(f"{margin=} must not be negative")
        fs = self.spec.fs
        for segment_start, segment_t0, segment_end in self.segment_bounds():
            n = segment_end - segment_start
            for lo, hi in _iter_ranges(n, chunk_samples):
                first, last = max(0, lo - margin), min(n, hi + margin)
                samples = read_rows(self.samples, segment_start + first, segment_start + last)
                block = SampledBlock(self.spec.name, segment_t0 + first / fs, fs, samples)
                yield block, slice(lo - first, hi - first)

    def segment_bounds(self) -> list[tuple[int, float, int]]:
        """(start index, start time, end index) of every segment holding committed samples.

        Segments starting at or past the committed samples (a writer killed
        between writing a segment and its samples) are left out.
        """
        starts, t0s = self.segment_table()
        n = self.n_samples
        keep = starts < n
        starts, t0s = starts[keep], t0s[keep]
        ends = np.append(starts[1:], n)[: starts.size]
        return [
            (int(s), float(t), min(int(e), n)) for s, t, e in zip(starts, t0s, ends, strict=True)
        ]


class EncoderReader(_ChannelReader[EncoderChannel]):
    """An encoder channel of a run file: edge times, lazily read."""

    @property
    def edges(self) -> h5py.Dataset:
        """The raw edges dataset (float64 s, or int64 ticks; lazy)."""
        return self.group["edges"]

    @property
    def n_edges(self) -> int:
        """Edges stored (committed at the last flush)."""
        return committed_rows(self.group)

    def time_span(self) -> tuple[float, float] | None:
        n = self.n_edges
        if n == 0:
            return None
        ends = np.concatenate([read_rows(self.edges, 0, 1), read_rows(self.edges, n - 1, n)])
        first, last = self.to_seconds(ends)
        return float(first), float(last)

    def _describe(self) -> str:
        spec = self.spec
        where = f" at {spec.station!r}" if spec.station else ""
        ratio = f", speed ratio {spec.speed_ratio:g}" if spec.speed_ratio != 1.0 else ""
        clock = f", {spec.timebase_hz / 1e6:g} MHz ticks" if spec.timebase_hz else ""
        return f"{where}: {spec.ppr} ppr{ratio}{clock}, {self.n_edges} edges"

    def raw(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Stored edges ``[start, stop)`` as written: ticks (int64) or seconds (float64)."""
        n = self.n_edges
        stop = n if stop is None else min(stop, n)
        return read_rows(self.edges, start, stop)

    def to_seconds(self, raw: np.ndarray) -> np.ndarray:
        """Convert stored edge values to run time in s."""
        if self.spec.timebase_hz is None:
            return np.asarray(raw, dtype=np.float64)
        return (raw.astype(np.int64) - self.spec.tick_offset) / self.spec.timebase_hz

    def read(self, t_start: float | None = None, t_stop: float | None = None) -> np.ndarray:
        """Edge times in s within ``[t_start, t_stop)`` (assumes time order, as recorded)."""
        n = self.n_edges
        scale = self.spec.timebase_hz or 1.0
        offset = float(self.spec.tick_offset) if self.spec.timebase_hz else 0.0
        lo = 0 if t_start is None else _bisect(self.edges, n, t_start, scale, offset)
        hi = n if t_stop is None else _bisect(self.edges, n, t_stop, scale, offset)
        return self.to_seconds(self.raw(lo, max(lo, hi)))

    def iter_chunks(self, chunk_edges: int = _DEFAULT_CHUNK_ROWS) -> Iterator[np.ndarray]:
        """Edge times in s, in pieces of at most ``chunk_edges``."""
        for lo, hi in _iter_ranges(self.n_edges, chunk_edges):
            yield self.to_seconds(read_rows(self.edges, lo, hi))


class CanBusReader(_ChannelReader[CanBus]):
    """A CAN bus of a run file: raw frames and decoded signals."""

    @property
    def n_frames(self) -> int:
        """Frames stored (committed at the last flush)."""
        return committed_rows(self.group[fmt.FRAMES])

    def time_span(self) -> tuple[float, float] | None:
        n = self.n_frames
        if n == 0:
            return None
        timestamps = self.group[fmt.FRAMES]["timestamp"]
        return float(timestamps[0]), float(timestamps[n - 1])

    def _describe(self) -> str:
        spec = self.spec
        rate = f", {spec.bitrate / 1000:g} kbit/s" if spec.bitrate else ""
        names = _names([s.name for s in spec.signals])
        return (
            f" ({'CAN FD' if spec.fd else 'CAN'}{rate}): {self.n_frames} frames, "
            f"{_counted(len(spec.signals), 'signal')}{f' ({names})' if names else ''}"
        )

    def frames(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Frames ``[start, stop)`` as an array of :data:`~.blocks.FRAME_DTYPE`."""
        group = self.group[fmt.FRAMES]
        n = self.n_frames
        stop = n if stop is None else min(stop, n)
        start = min(start, stop)
        out = np.zeros(stop - start, FRAME_DTYPE)
        out["timestamp"] = group["timestamp"][start:stop]
        out["arbitration_id"] = group["arbitration_id"][start:stop]
        out["dlc"] = group["dlc"][start:stop]
        out["data"][:, : self.spec.data_width] = group["data"][start:stop]
        flags = group["flags"][start:stop]
        for bit, name in enumerate(fmt.FRAME_FLAG_BITS):
            out[name] = (flags >> bit) & 1
        return out

    def read_frames(self, t_start: float | None = None, t_stop: float | None = None) -> np.ndarray:
        """Frames with timestamps within ``[t_start, t_stop)`` s (assumes time order)."""
        timestamps = self.group[fmt.FRAMES]["timestamp"]
        n = self.n_frames
        lo = 0 if t_start is None else _bisect(timestamps, n, t_start)
        hi = n if t_stop is None else _bisect(timestamps, n, t_stop)
        return self.frames(lo, max(lo, hi))

    def iter_chunks(self, chunk_frames: int = _DEFAULT_CHUNK_ROWS // 16) -> Iterator[np.ndarray]:
        """Frames in pieces of at most ``chunk_frames``."""
        for lo, hi in _iter_ranges(self.n_frames, chunk_frames):
            yield self.frames(lo, hi)

    def signal(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Times (s) and values of a decoded signal."""
        signals = self.group[fmt.SIGNALS]
        if name not in signals:
            known = ", ".join(s.name for s in self.spec.signals) or "none"
            raise RunFileError(
                f"no signal {name!r} on this bus (signals: {known})", where=self.spec.name
            )
        group = signals[name]
        n = committed_rows(group)
        return group["t"][:n], group["value"][:n]

    def signal_extent(self, name: str) -> tuple[int, tuple[float, float] | None]:
        """How many values a decoded signal holds, and its first and last time (s; None
        without values), reading only its ends."""
        signals = self.group[fmt.SIGNALS]
        if name not in signals:
            self.signal(name)  # raises, naming the signals there are
        group = signals[name]
        n = committed_rows(group)
        return n, None if n == 0 else (float(group["t"][0]), float(group["t"][n - 1]))


class RunReader:
    """An open run file. Use :func:`open_run` to create one.

    Attributes
    ----------
    path : Path
        The file.
    metadata : RunMetadata
        Root metadata.
    sampled, encoders, can : dict
        Readers of the sampled channels, encoders and CAN buses by name (without those
        a structural problem leaves unreadable).
    problems : list of StructureProblem
        What the file lacks or breaks of the format (see :func:`structure_problems`);
        empty unless it was opened with ``allow_damage``.
    recovered : bool
        True when the file still had its SWMR writer flag set (the writer was
        killed or is still running) and was opened in SWMR read mode.
    """

    def __init__(
        self, file: h5py.File, path: Path, *, recovered: bool, allow_damage: bool = False
    ) -> None:
        self._file = file
        self.path = path
        self.recovered = recovered
        self.metadata = _read_metadata(file, path)
        checked: dict[str, ChannelSpec] = {}  # the declarations the checks read
        self.problems = structure_problems(file, specs=checked)
        if self.problems and not allow_damage:
            first, more = self.problems[0], len(self.problems) - 1
            others = f"; {more} more problem{'s' * (more > 1)}: torsionlab inspect lists them"
            raise RunFileError(
                f"corrupt run file: {first.what}{others if more else ''}",
                where=f"{path}: {first.member}",
            )
        damaged = {p.group for p in self.problems}
        self.sampled: dict[str, SampledReader] = {}
        self.encoders: dict[str, EncoderReader] = {}
        self.can: dict[str, CanBusReader] = {}
        try:
            for name, group in _groups(file, fmt.CHANNELS):
                if group.name in damaged:
                    continue
                spec = checked.get(group.name) or fmt.spec_from_attributes(group.attrs)
                if isinstance(spec, SampledChannel):
                    self.sampled[name] = SampledReader(group, spec)
                elif isinstance(spec, EncoderChannel):
                    self.encoders[name] = EncoderReader(group, spec)
            for name, group in _groups(file, fmt.CAN):
                if group.name in damaged:
                    continue
                signals = tuple(
                    CanSignal(name=s, unit=attr_text(g["value"].attrs["unit"]))
                    for s, g in group[fmt.SIGNALS].items()
                    if g.name not in damaged
                )
                bus = checked.get(group.name)
                spec = (
                    replace(bus, signals=signals)
                    if isinstance(bus, CanBus)
                    else fmt.spec_from_attributes(group.attrs, signals)
                )
                assert isinstance(spec, CanBus)
                self.can[name] = CanBusReader(group, spec)
        except (KeyError, ValueError, TypeError) as exc:  # what the checks do not foresee
            raise RunFileError(f"corrupt run file: {exc}", where=path) from exc

    @property
    def channels(self) -> dict[str, SampledReader | EncoderReader]:
        """Sampled channels and encoders by name, in file order."""
        return {**self.sampled, **self.encoders}

    @property
    def specs(self) -> list[SampledChannel | EncoderChannel | CanBus]:
        """The channel declarations the run was created with."""
        specs: list[SampledChannel | EncoderChannel | CanBus] = []
        specs += [r.spec for r in self.sampled.values()]
        specs += [r.spec for r in self.encoders.values()]
        specs += [r.spec for r in self.can.values()]
        return specs

    @property
    def n_events(self) -> int:
        """How many events were recorded (0 when the events are damaged), read without them."""
        if any(p.group == f"/{fmt.EVENTS}" for p in self.problems):
            return 0
        return committed_rows(self._file[fmt.EVENTS])

    def events(self) -> tuple[np.ndarray, list[str]]:
        """Times (s) and labels of the recorded events (none when the events are damaged)."""
        if any(p.group == f"/{fmt.EVENTS}" for p in self.problems):
            return np.empty(0), []
        group = self._file[fmt.EVENTS]
        n = committed_rows(group)
        labels = [label.decode(errors="replace") for label in group["label"][:n]]
        return group["t"][:n], labels

    def counters(self) -> dict[str, dict[str, int]]:
        """Drop and rejection counters of every channel and bus."""
        readers = {**self.channels, **self.can}
        return {name: reader.counters() for name, reader in readers.items()}

    def refresh(self) -> None:
        """See data a running writer flushed since the file was opened (SWMR readers)."""
        if not self._file.swmr_mode:
            return
        _refresh_datasets(self._file)
        self.metadata = _read_metadata(self._file, self.path)

    def close(self) -> None:
        """Close the file."""
        self._file.close()

    def __enter__(self) -> RunReader:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def __repr__(self) -> str:
        path = str(self.path)
        if not self._file:
            return f"<RunReader {path!r}: closed>"
        spans = [s for r in (*self.channels.values(), *self.can.values()) if (s := r.time_span())]
        duration = (
            f"{max(s[1] for s in spans) - min(s[0] for s in spans):.1f} s" if spans else "no data"
        )
        groups = [
            _counted(len(readers), one, more) + (f" ({_names(list(readers))})" if readers else "")
            for one, more, readers in (
                ("sampled", "sampled", self.sampled),
                ("encoder", "encoders", self.encoders),
                ("CAN bus", "CAN buses", self.can),
            )
        ]
        flags = [] if self.metadata.finalized else ["unfinished"]
        flags += ["recovered (SWMR)"] if self.recovered else []
        if self.problems:
            flags.append(f"damaged ({_counted(len(self.problems), 'problem')})")
        return (
            f"<RunReader {path!r}: run {self.metadata.run_id!r}, {duration}, {', '.join(groups)}"
            f"{'; ' + ', '.join(flags) if flags else ''}>"
        )


@dataclass(frozen=True)
class StructureProblem:
    """Something of the run format a file lacks or breaks.

    Attributes
    ----------
    member : str
        The HDF5 path of the group, dataset or attribute's owner concerned
        (``/channels/acc/samples``; ``/`` for the root).
    what : str
        What is wrong, in a few words.
    group : str
        The channel, bus, signal or events group left unreadable, or ``""`` when none is
        (a root attribute).
    """

    member: str
    what: str
    group: str = ""

    def __str__(self) -> str:
        return f"{self.member}: {self.what}"


def _counted(n: int, one: str, more: str | None = None) -> str:
    """``"1 segment"``, ``"3 segments"``: a count and its noun (a repr's)."""
    return f"{n} {one if n == 1 else more or one + 's'}"


def _names(names: list[str], shown: int = 4) -> str:
    """The first ``shown`` names, then ``...`` (a repr's list)."""
    return ", ".join(names[:shown]) + (", ..." if len(names) > shown else "")


def _groups(file: h5py.File, parent: str) -> Iterator[tuple[str, h5py.Group]]:
    """The groups below ``/channels`` or ``/can`` (anything else there is a problem)."""
    holder = file.get(parent)
    if isinstance(holder, h5py.Group):
        for name, item in holder.items():
            if isinstance(item, h5py.Group):
                yield name, item


def structure_problems(
    file: h5py.File, *, specs: dict[str, ChannelSpec] | None = None
) -> list[StructureProblem]:
    """What an open run file lacks or breaks of the format (docs/run-format.md): root
    attributes, declared channel groups, each group's attributes and members, append
    tables whose columns are shorter than their committed ``rows``, counters, segments.

    Only metadata and the small tables (segments) are read, never the samples. The
    declarations read on the way (a bus's without its signals) are put in ``specs`` by
    group path, when given.
    """
    found: list[StructureProblem] = []
    for name in fmt.ROOT_ATTRIBUTES:
        if name not in file.attrs:
            found.append(StructureProblem("/", f"root attribute {name!r} is missing"))
    found += _stored_tags(file)[1]
    if not isinstance(file.get(fmt.FINISHED_UTC), h5py.Dataset):
        found.append(StructureProblem(f"/{fmt.FINISHED_UTC}", "dataset is missing"))
    events = f"/{fmt.EVENTS}"
    found += _members(file.get(fmt.EVENTS), events, fmt.EVENT_MEMBERS, group=events)
    if not any(p.group == events for p in found):
        found += _table(file[fmt.EVENTS], group=events)
    found += _declared(file)
    for parent in (fmt.CHANNELS, fmt.CAN):
        holder = file.get(parent)
        if holder is not None and not isinstance(holder, h5py.Group):
            found.append(StructureProblem(f"/{parent}", "is a dataset, not a group"))
            continue
        for name, item in (holder or {}).items():
            if not isinstance(item, h5py.Group):
                found.append(StructureProblem(f"/{parent}/{name}", "is a dataset, not a group"))
                continue
            found += _group_problems(parent, name, item, {} if specs is None else specs)
    return found


def _stored_tags(file: h5py.File) -> tuple[tuple[str, ...], list[StructureProblem]]:
    """The run's tags (root attribute ``tags``; none in files written before it existed)
    and a problem for each stored value that is no tag (left out of the tags)."""
    if fmt.TAGS not in file.attrs:
        return (), []
    values = np.atleast_1d(file.attrs[fmt.TAGS]).ravel()
    if values.dtype.kind not in "OSU":
        return (), [StructureProblem("/", f"root attribute 'tags' holds {values.dtype}, not text")]
    tags, problems = [], []
    for value in values:
        try:
            tags.append(checked_tag("tag", attr_text(value)))
        except ValueError as exc:
            problems.append(StructureProblem("/", f"root attribute 'tags': {exc}"))
    return tuple(tags), problems


def _declared(file: h5py.File) -> list[StructureProblem]:
    """Declared groups that are missing, and groups that were never declared."""
    if fmt.DECLARED not in file.attrs:
        return []  # written before the list existed
    declared = [attr_text(p) for p in np.atleast_1d(file.attrs[fmt.DECLARED])]
    found = []
    for parent in (fmt.CHANNELS, fmt.CAN):
        wanted = [p for p in declared if p.startswith(f"{parent}/")]
        if wanted and not isinstance(file.get(parent), h5py.Group):
            names = ", ".join(p.split("/", 1)[1] for p in wanted)
            what = f"group is missing ({len(wanted)} declared: {names})"
            found.append(StructureProblem(f"/{parent}", what))
            continue
        for path in wanted:
            if path not in file:
                found.append(StructureProblem(f"/{path}", "declared but missing"))
        for name, _ in _groups(file, parent):
            if f"{parent}/{name}" not in declared:
                found.append(StructureProblem(f"/{parent}/{name}", "was never declared"))
    return found


def _members(
    holder: object, path: str, members: tuple[str, ...], *, group: str
) -> list[StructureProblem]:
    """The problems of a group at ``path`` that must hold ``members``: one if it is missing
    (or no group), else one per missing member."""
    if not isinstance(holder, h5py.Group):
        return [StructureProblem(path, "group is missing", group=group)]
    return [
        StructureProblem(f"{path}/{m}", "is missing", group=group)
        for m in members
        if m not in holder
    ]


def _table(table: h5py.Group, *, group: str) -> list[StructureProblem]:
    """An append table's ``rows`` and columns: every column it lists is there and holds
    at least the committed rows (a writer resizes the columns before it commits)."""
    rows = table["rows"]
    if not isinstance(rows, h5py.Dataset) or rows.shape != ():
        return [StructureProblem(f"{table.name}/rows", "is not a scalar count", group=group)]
    if "columns" not in rows.attrs:
        return [StructureProblem(f"{table.name}/rows", "lacks its columns attribute", group=group)]
    committed = int(rows[()])
    found = []
    for column in (attr_text(c) for c in np.atleast_1d(rows.attrs["columns"])):
        dataset = table.get(column)
        if not isinstance(dataset, h5py.Dataset):
            what = "is missing (listed in the table's columns)"
            found.append(StructureProblem(f"{table.name}/{column}", what, group=group))
        elif dataset.ndim == 0 or dataset.shape[0] < committed:
            held = 0 if dataset.ndim == 0 else dataset.shape[0]
            what = f"holds {held} rows, the table declares {committed} (rows)"
            found.append(StructureProblem(dataset.name, what, group=group))
    return found


def _group_problems(
    parent: str, name: str, group: h5py.Group, specs: dict[str, ChannelSpec]
) -> list[StructureProblem]:
    """A channel or bus group: its attributes (kind, name, the declaration's fields), its
    members, append tables, counters, and what each kind adds; its declaration, once read,
    goes into ``specs``."""
    path = group.name
    kind = attr_text(group.attrs.get("kind", ""))
    if kind not in fmt.MEMBERS or (parent == fmt.CAN) != (kind == "can"):
        what = "attribute 'kind' is missing" if not kind else f"has kind {kind!r}"
        return [StructureProblem(path, what, group=path)]
    found = [
        StructureProblem(path, f"attribute {a!r} is missing", group=path)
        for a in fmt.required_attributes(kind)
        if a not in group.attrs
    ]
    found += _members(group, path, fmt.MEMBERS[kind], group=path)
    if found:
        return found
    if attr_text(group.attrs["name"]) != name:
        what = f"attribute 'name' is {attr_text(group.attrs['name'])!r}, not the group's name"
        return [StructureProblem(path, what, group=path)]
    try:
        spec = fmt.spec_from_attributes(group.attrs)
    except (ValueError, TypeError) as exc:
        return [StructureProblem(path, f"invalid declaration: {exc}", group=path)]
    specs[path] = spec
    found += _counters(group, path)
    if kind == "can":
        found += _table(group[fmt.FRAMES], group=path)
        assert isinstance(spec, CanBus)
        data = group[fmt.FRAMES]["data"]
        if data.ndim != 2 or data.shape[1] != spec.data_width:
            bus = "CAN FD" if spec.fd else "CAN"
            what = f"rows of shape {data.shape[1:]}, a {bus} bus stores ({spec.data_width},)"
            found.append(StructureProblem(data.name, what, group=path))
        signals = group[fmt.SIGNALS]
        if not isinstance(signals, h5py.Group):
            return [*found, StructureProblem(signals.name, "is a dataset, not a group", group=path)]
        for signal, table in signals.items():
            found += _signal_problems(signal, table)
        return found
    found += _table(group, group=path)
    if kind == "sampled":
        found += _table(group[fmt.SEGMENTS], group=path)
        found += [] if found else _segments(group, path)
    elif kind == "encoder":
        assert isinstance(spec, EncoderChannel)
        edges = group["edges"]
        ticks = np.issubdtype(edges.dtype, np.integer)
        if ticks != spec.uses_ticks:
            stored = "integer ticks" if ticks else f"{edges.dtype} seconds"
            clock = "a timebase_hz" if spec.uses_ticks else "no timebase_hz"
            found.append(
                StructureProblem(
                    edges.name, f"holds {stored} but the channel has {clock}", group=path
                )
            )
    return found


def _signal_problems(signal: str, table: h5py.Group | h5py.Dataset) -> list[StructureProblem]:
    path = table.name
    if not isinstance(table, h5py.Group):
        return [StructureProblem(path, "is a dataset, not a signal's group", group=path)]
    try:
        identifier("signal", signal)
    except ValueError as exc:
        return [StructureProblem(path, str(exc), group=path)]
    found = _members(table, path, fmt.SIGNAL_MEMBERS, group=path)
    if found:
        return found
    if "unit" not in table["value"].attrs:
        return [StructureProblem(f"{path}/value", "attribute 'unit' is missing", group=path)]
    return _table(table, group=path)


def _counters(group: h5py.Group, path: str) -> list[StructureProblem]:
    counters = group[fmt.COUNTERS]
    if not isinstance(counters, h5py.Dataset):
        return [StructureProblem(counters.name, "is a group, not a dataset", group=path)]
    if "names" not in counters.attrs:
        return [StructureProblem(counters.name, "attribute 'names' is missing", group=path)]
    names = np.atleast_1d(counters.attrs["names"])
    if counters.shape != (names.size,):
        what = f"holds shape {counters.shape}, its names {names.size} counters"
        return [StructureProblem(counters.name, what, group=path)]
    return []


def _segments(group: h5py.Group, path: str) -> list[StructureProblem]:
    """A sampled channel's segment table: starts rise from 0, and samples have a segment."""
    segments = group[fmt.SEGMENTS]
    n = committed_rows(segments)
    starts = segments["start"][:n]
    samples = committed_rows(group)
    name = segments["start"].name
    if samples and (n == 0 or starts[0] != 0):
        what = f"the {samples} samples have no segment starting at 0 (first {starts[:1].tolist()})"
        return [StructureProblem(name, what, group=path)]
    if n > 1 and np.any(np.diff(starts) <= 0):
        k = int(np.flatnonzero(np.diff(starts) <= 0)[0]) + 1
        what = f"segment starts do not rise (row {k}: {starts[k]} after {starts[k - 1]})"
        return [StructureProblem(name, what, group=path)]
    return []


def _read_metadata(file: h5py.File, path: Path) -> RunMetadata:
    attrs = file.attrs
    if "format" not in attrs:
        raise RunFileError(
            "HDF5 file of another program, not a torsionlab run file (no 'format' attribute)",
            where=path,
        )
    name = attr_text(attrs["format"])
    if name != fmt.FORMAT_NAME and name.startswith("torsionlab-"):
        kind = name.removeprefix("torsionlab-")
        raise RunFileError(f"this is a torsionlab {kind} file, not a run file", where=path)
    if name != fmt.FORMAT_NAME:
        raise RunFileError(f"HDF5 file of format {name!r}, not a torsionlab run file", where=path)
    version = attrs.get("format_version")
    if not isinstance(version, int | np.integer) or version < 1:
        raise RunFileError(f"invalid run format version {version!r}", where=path)
    if version > fmt.FORMAT_VERSION:
        raise RunFileError(
            f"run format version {int(version)} is newer than this torsionlab reads "
            f"(up to {fmt.FORMAT_VERSION}); upgrade torsionlab",
            where=path,
        )

    def get(key: str) -> str:
        return attr_text(attrs.get(key, ""))

    return RunMetadata(
        format_version=int(version),
        run_id=get("run_id"),
        created_utc=get("created_utc"),
        software_version=get("software_version"),
        flush_interval_s=float(attrs.get("flush_interval_s", np.nan)),
        finished_utc=_finished_utc(file),
        info=RunInfo(
            operator=get("operator"),
            notes=get("notes"),
            bench_config=get("bench_config"),
            time_origin_utc=get("time_origin_utc"),
            tags=_stored_tags(file)[0],
        ),
    )


def _finished_utc(file: h5py.File) -> str:
    """When the writer closed the file, or "" (still open, crashed or killed)."""
    dataset = file.get(fmt.FINISHED_UTC)
    if not isinstance(dataset, h5py.Dataset):
        return ""
    return attr_text(dataset[()]).strip()


def _has_hdf5_signature(path: Path) -> bool:
    """HDF5's signature at offset 0, 512, 1024, 2048, ... (user blocks shift it)."""
    size = path.stat().st_size
    with path.open("rb") as f:
        offset = 0
        while offset + len(_HDF5_SIGNATURE) <= size:
            f.seek(offset)
            if f.read(len(_HDF5_SIGNATURE)) == _HDF5_SIGNATURE:
                return True
            offset = 512 if offset == 0 else offset * 2
    return False


def _open_hdf5(path: Path) -> tuple[h5py.File, bool]:
    """Open for reading; fall back to SWMR read mode for files a writer left open."""
    try:
        return h5py.File(path, "r"), False
    except OSError as plain_error:
        message = str(plain_error)
        if any(s in message for s in ("already open for write", "unable to lock file")):
            try:
                return h5py.File(path, "r", swmr=True), True
            except OSError as swmr_error:
                message = str(swmr_error)
        truncated = re.search(r"eof = (\d+).*stored_eof = (\d+)", message)
        if truncated:
            found, expected = truncated.groups()
            raise RunFileError(
                f"truncated HDF5 file: {found} of {expected} bytes present", where=path
            ) from None
        detail = message.split("(", 1)[-1].rstrip(")") if "(" in message else message
        raise RunFileError(f"corrupt HDF5 file: {detail}", where=path) from None


def open_hdf5(path: str | os.PathLike[str]) -> tuple[h5py.File, bool]:
    """An HDF5 file opened for reading, and whether only SWMR could open it.

    Raises
    ------
    RunFileError
        If the file is missing, a directory, not HDF5, truncated or corrupt.
    """
    path = Path(path)
    if not path.exists():
        raise RunFileError("file not found", where=path)
    if path.is_dir():
        raise RunFileError("is a directory, not a run file", where=path)
    if not _has_hdf5_signature(path):
        raise RunFileError("not an HDF5 file", where=path)
    return _open_hdf5(path)


def open_run(path: str | os.PathLike[str], *, allow_damage: bool = False) -> RunReader:
    """Open a run file for reading.

    Parameters
    ----------
    path : str or os.PathLike
        The run file (``.h5``), finished or not (``.partial.h5``).
    allow_damage : bool
        Open a file with structural problems (:func:`structure_problems`) too: the
        channels they leave unreadable are left out and the problems listed in
        :attr:`RunReader.problems` (as ``torsionlab inspect`` shows them). By default
        such a file is refused.

    Returns
    -------
    RunReader

    Raises
    ------
    RunFileError
        If the file is missing, not HDF5, truncated or corrupt, written by
        another program, a results file, or of a newer format version; or (unless
        ``allow_damage``) it lacks or breaks part of the format, naming the file and the
        first group or dataset concerned.
    """
    path = Path(path)
    file, recovered = open_hdf5(path)
    try:
        return RunReader(file, path, recovered=recovered, allow_damage=allow_damage)
    except BaseException:
        file.close()
        raise
