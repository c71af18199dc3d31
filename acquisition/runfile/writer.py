"""Writing run files: a crash-safe sink for blocks.

:class:`RunWriter` creates a run file from channel declarations, switches it to
SWMR (single writer, many readers) mode and appends blocks. Data wait in memory
and are written at every flush interval (default 1 s), by a background thread
as well as on append, so a killed recorder loses at most its last interval and
the file opens with everything written before.

The file is written as ``<name>.partial.h5`` next to the output and renamed to
the output only by a clean :meth:`RunWriter.close`, so a good run file is never
replaced by a half-written one and an unfinished recording is recognisable by
its name. An existing output is refused unless ``force=True``. While a writer has
the file, it holds the output's lock (:func:`torsionlab._files.output_lock`, the lock
every command takes on its output), so a second writer of the same output is refused
however the first one will end. The root attribute ``origin`` says what made the
file: a ``.partial.h5`` left by an import (``origin = "import"``), which no process
can be writing once the lock is had, is removed by the next writer of that output,
since the import can simply be repeated; any other leftover (a recording's) is kept
and named in the refusal.

Disk full
---------
Before every flush the writer compares the room left (the smaller of the free disk
space and the process's file size limit, ``ulimit -f``, less the file's size) with
what the flush may add (every chunk at its uncompressed size, plus
:data:`METADATA_BYTES` for HDF5's own structures) and what closing needs afterwards
(the open chunks rewritten compressed, plus :data:`METADATA_BYTES` again). If the
room left after the flush would be less than ``margin_s`` seconds of data, the flush
is still made and the writer stops there; if the flush itself would not leave room
to close, it is not made. Either way every later append raises
:class:`DiskFullError`, and :meth:`RunWriter.close` closes the file cleanly (and
publishes it) with everything up to the last flush. If a write fails anyway
(``EFBIG``, ``ENOSPC``, ``EDQUOT``), the writer lets go of the file without letting
HDF5 write anything more, so the file is what the last good flush left, as after a
kill: it keeps its ``.partial.h5`` name and opens with everything flushed before.
At creation a writer is refused when the room cannot hold the file's structure and its
close (every table's first chunk and twice :data:`METADATA_BYTES`), and, with
``min_record_s``, that many seconds of data more (:attr:`RunWriter.data_rate`).

Examples
--------
>>> import numpy as np, tempfile, pathlib
>>> from torsionlab.acquisition.channels import SampledChannel
>>> from torsionlab.acquisition.runfile.writer import RunWriter
>>> from torsionlab.acquisition.runfile.reader import open_run
>>> path = pathlib.Path(tempfile.mkdtemp()) / "run.h5"
>>> acc = SampledChannel(name="acc", fs=1000.0, unit="m/s^2", quantity="acceleration")
>>> with RunWriter(path, [acc]) as writer:
...     writer.append_samples("acc", 0.0, np.ones(500))
...     writer.append_samples("acc", 0.5, np.zeros(500))
>>> with open_run(path) as run:
...     run.sampled["acc"].read().samples.shape
(1000,)
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import re
import shutil
import threading
import time
import uuid
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import TypeVar

import h5py
import numpy as np

import torsionlab
from torsionlab._attrs import attr_text, utc_now
from torsionlab._files import check_output, output_lock
from torsionlab._validate import finite, positive_finite
from torsionlab.acquisition.blocks import (
    FRAME_DTYPE,
    Block,
    CountBlock,
    EdgeBlock,
    EventBlock,
    FrameBlock,
    SampledBlock,
    SignalBlock,
)
from torsionlab.acquisition.channels import (
    CanBus,
    ChannelSpec,
    EncoderChannel,
    RunInfo,
    SampledChannel,
)
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.appendtable import AppendTable, Column
from torsionlab.errors import RunFileError

try:  # POSIX only: the file size limit
    import resource
except ImportError:  # pragma: no cover - Windows: no ulimit
    resource = None  # type: ignore[assignment]

__all__ = ["METADATA_BYTES", "ORIGINS", "DiskFullError", "RunWriter", "partial_path"]

_Spec = TypeVar("_Spec", SampledChannel, EncoderChannel, CanBus)
_SEGMENT_TOLERANCE = 0.5  # a block starting within half a sample of the expected time continues

#: Room kept for HDF5's own structures (chunk indexes, object headers, the superblock) at a
#: flush, and again for closing, bytes.
METADATA_BYTES = 256 * 1024

#: What makes a run file (its root attribute ``origin``), and whether a ``.partial.h5`` it
#: leaves can be removed: an import can simply be repeated, a recording cannot.
ORIGINS: dict[str, bool] = {"recording": False, "import": True}

#: Errors of a write that found no room: file too large (the file size limit), no space
#: left on the device, disk quota exceeded.
_NO_ROOM = {errno.EFBIG, errno.ENOSPC, errno.EDQUOT}

# Partial files this process is writing (the output lock is re-entrant within a process).
_WRITING: set[Path] = set()


class DiskFullError(RunFileError):
    """No room for the run file: the disk is full, or the file reached the file size limit.

    Attributes
    ----------
    room : int
        Bytes the file could still grow by when the writer stopped.
    limit : str
        What ran out: ``"disk"`` or ``"file size limit"``.
    kept : tuple of float or None
        Run time span (s) of what the file keeps, None when nothing was flushed.
    stopped_at : float or None
        Run time (s) of the latest data the writer was given, None when none.
    intact : bool
        False when a write failed: the file was let go as a killed writer leaves it.
    """

    def __init__(
        self,
        message: str,
        *,
        where: str | os.PathLike[str] | None = None,
        room: int = 0,
        limit: str = "disk",
        kept: tuple[float, float] | None = None,
        stopped_at: float | None = None,
        intact: bool = True,
    ) -> None:
        super().__init__(message, where=where)
        self.room, self.limit = room, limit
        self.kept, self.stopped_at, self.intact = kept, stopped_at, intact

    @property
    def left(self) -> str:
        """The room left as text: ``"1.95 MB left (file size limit)"``."""
        return f"{_megabytes(self.room)} left ({self.limit})"

    def restated(self, message: str, *, where: str | os.PathLike[str]) -> DiskFullError:
        """The same error with another message and place (for a command's own words)."""
        return DiskFullError(
            message,
            where=where,
            room=self.room,
            limit=self.limit,
            kept=self.kept,
            stopped_at=self.stopped_at,
            intact=self.intact,
        )


@dataclass(frozen=True)
class _Stop:
    """Why a writer stopped for lack of room, and the room left then."""

    reason: str
    room: int
    limit: str
    intact: bool = True


def _megabytes(n: float) -> str:
    return f"{n / 1e6:.3g} MB"


def _room_left(folder: Path, *, size: int, unwritten: int) -> tuple[int, str]:
    """Bytes a file of ``size`` bytes (``unwritten`` of them allocated by HDF5 but not yet on
    disk) in ``folder`` can still grow by, and what limits it: the disk's free space or the
    process's file size limit (``RLIMIT_FSIZE``, ``ulimit -f``)."""
    free = shutil.disk_usage(folder).free - unwritten
    if resource is not None:
        soft, _ = resource.getrlimit(resource.RLIMIT_FSIZE)
        if soft != resource.RLIM_INFINITY and soft - size < free:
            return max(0, soft - size), "file size limit"
    return max(0, free), "disk"


def _no_room(exc: BaseException) -> bool:
    """Whether an error (h5py's OSError or RuntimeError) is a write that found no room."""
    if isinstance(exc, OSError) and exc.errno in _NO_ROOM:
        return True
    found = re.search(r"errno = (\d+)", str(exc))
    return found is not None and int(found.group(1)) in _NO_ROOM


def _held(path: Path) -> RunFileError:
    return RunFileError(
        "another writer is writing this output; wait for it or choose another name", where=path
    )


def _origin(path: Path) -> str:
    """The ``origin`` root attribute of a leftover file, "" when it has none or does not open."""
    from torsionlab.acquisition.runfile.reader import open_hdf5

    try:
        file, _ = open_hdf5(path)
    except RunFileError:
        return ""
    with file:
        return attr_text(file.attrs.get("origin", ""))


def partial_path(path: str | os.PathLike[str]) -> Path:
    """Where an unfinished recording of ``path`` lives: ``run.h5`` -> ``run.partial.h5``."""
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix or '.h5'}")


class _SampledState:
    """Where the next sample of a channel is expected, to detect gaps."""

    def __init__(self, spec: SampledChannel, samples: AppendTable, segments: AppendTable) -> None:
        self.spec = spec
        self.samples = samples
        self.segments = segments
        self.segment_t0 = 0.0
        self.segment_start = 0

    def expected_t(self) -> float:
        return self.segment_t0 + (self.samples.total_rows - self.segment_start) / self.spec.fs


class RunWriter:
    """Create a run file and append blocks to it.

    Parameters
    ----------
    path : str or os.PathLike
        The run file to produce.
    channels : sequence of SampledChannel, EncoderChannel or CanBus
        Everything the run will record (SWMR files cannot grow new datasets, so
        all are declared up front). Names must be unique.
    info : RunInfo
        Operator, notes, bench configuration text, time origin.
    flush_interval : float
        Seconds between flushes to disk (default 1 s).
    force : bool
        Overwrite an existing output (and a leftover unfinished recording of it).
    compression_level : int or None
        Deflate level 1-9 for all growing datasets (default 1), ``None`` for none.
    background_flush : bool
        Flush from a background thread as well, so data reach the disk even
        while no new block arrives (default True).
    origin : str
        What makes the file (root attribute ``origin``, one of :data:`ORIGINS`):
        ``"recording"`` (the default) or ``"import"``, whose leftovers are removed.
    margin_s : float
        Seconds of data (at :attr:`data_rate` or the rate observed since the last
        flush, over at least one flush interval, whichever is higher) that must stay
        free after a flush, else the writer stops there (see the module's "Disk
        full"); 0 (the default): only the flush and the close must fit.
    min_record_s : float
        Seconds of data at :attr:`data_rate` (at least ``margin_s`` and one flush
        interval more) the room must hold at creation; 0 (the default) for no check.

    Raises
    ------
    RunFileError
        If the output or an unfinished recording of it exists and ``force`` is false,
        or another process is writing the same output (also with ``force``).
    DiskFullError
        If the room left cannot hold ``min_record_s`` of data, or the file cannot even
        be created for lack of room.
    ValueError
        On duplicate channel names or invalid options.

    Attributes
    ----------
    removed_leftover : Path or None
        The ``.partial.h5`` of an import that did not finish, removed to make way.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        channels: Sequence[ChannelSpec],
        *,
        info: RunInfo | None = None,
        flush_interval: float = 1.0,
        force: bool = False,
        compression_level: int | None = 1,
        background_flush: bool = True,
        origin: str = "recording",
        margin_s: float = 0.0,
        min_record_s: float = 0.0,
    ) -> None:
        self.path = Path(path)
        self.partial_path = partial_path(self.path)
        self.flush_interval = positive_finite("flush_interval", flush_interval)
        if compression_level is not None and compression_level not in range(1, 10):
            raise ValueError(f"{compression_level=} must be 1 ... 9 or None")
        if origin not in ORIGINS:
            raise ValueError(f"{origin=} must be one of {', '.join(ORIGINS)}")
        for name, value in (("margin_s", margin_s), ("min_record_s", min_record_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}={value} must be zero or a positive number of seconds")
        names = [c.name for c in channels]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"channel names {duplicates!r} are used more than once")
        self.removed_leftover: Path | None = None
        self._locks = contextlib.ExitStack()
        self._locks.enter_context(output_lock(self.path))  # refuses another process's writer
        try:
            self._check_outputs(force)
        except BaseException:
            self._locks.close()
            raise
        self.origin = origin
        self.margin_s = margin_s
        self.specs = {c.name: c for c in channels}
        self.run_id = str(uuid.uuid4())
        self._level = compression_level
        self._lock = threading.RLock()
        self._closed = False
        self._published = False
        self._flush_error: Exception | None = None
        self._counters: dict[str, np.ndarray] = {}
        self._counter_datasets: dict[str, h5py.Dataset] = {}
        self._counters_dirty = False
        self._tables: list[AppendTable] = []
        self._sampled: dict[str, _SampledState] = {}
        self._edges: dict[str, AppendTable] = {}
        self._frames: dict[str, AppendTable] = {}
        self._signals: dict[tuple[str, str], AppendTable] = {}
        # Run time span of everything appended, and of what the last flush put on disk.
        self._span: tuple[float, float] | None = None
        self._kept: tuple[float, float] | None = None
        self._stopped: _Stop | None = None  # set when the writer stopped for lack of room
        self._stopping: _Stop | None = None  # set by _fits: stop once this flush is made
        self._pool = (
            ThreadPoolExecutor(os.cpu_count() or 1, "run-writer-deflate")
            if compression_level
            else None
        )
        self._create()
        try:
            self._write_root(info or RunInfo())
            self._file.attrs[fmt.DECLARED] = fmt.declared_paths(channels)
            for spec in channels:
                self._declare(spec)
            self._events = self._table(
                self._file.create_group(fmt.EVENTS),
                {
                    "t": Column(np.dtype("f8"), "s"),
                    "label": Column(np.dtype(f"S{fmt.EVENT_LABEL_BYTES}"), ""),
                },
                rate_hint=1.0,
            )
            # Written at close; a dataset, since attributes cannot change in SWMR mode
            # and reopening the file to set one fails while readers hold it open.
            self._finished = self._file.create_dataset(
                fmt.FINISHED_UTC, data=np.bytes_(b" " * fmt.TIMESTAMP_BYTES)
            )
            self._finished.attrs["unit"] = ""
            # The switch to SWMR writes the file's structure: it must not fail half-way
            # (HDF5 cannot close the file after that), so the room is checked first.
            seconds = max(min_record_s, margin_s + self.flush_interval) if min_record_s else 0.0
            self._check_room_to_start(seconds)
            self._file.swmr_mode = True
        except BaseException as exc:
            self._let_go()  # the file is removed: nothing more of it needs to be written
            if self._pool is not None:
                self._pool.shutdown()
            self.partial_path.unlink(missing_ok=True)
            self._unlock()
            if _no_room(exc):
                raise self._no_room_to_create(exc) from None
            raise
        self._last_flush = time.monotonic()
        self._stop = threading.Event()
        self._flusher: threading.Thread | None = None
        if background_flush:
            self._flusher = threading.Thread(
                target=self._flush_loop, name="run-writer-flush", daemon=True
            )
            self._flusher.start()

    # -- creation ---------------------------------------------------------------------------

    def _check_outputs(self, force: bool) -> None:
        """Refuse an output in the way; remove an import's leftover (or, with ``force``,
        any leftover) that no process is writing."""
        check_output(self.path, force=force)
        leftover = self.partial_path
        if not (leftover.exists() or leftover.is_symlink()):
            return
        check_output(leftover, force=True)  # a folder or device is never replaced
        if leftover.resolve() in _WRITING:  # no other process can be: we have the lock
            raise _held(self.path)
        if ORIGINS.get(_origin(leftover), False):
            leftover.unlink()
            self.removed_leftover = leftover
        elif force:
            leftover.unlink()
        else:
            raise RunFileError(
                "an unfinished recording is in the way; inspect or move it, or use --force",
                where=leftover,
            )

    def _create(self) -> None:
        """Create the partial file (never over another writer's)."""
        try:
            self.partial_path.parent.mkdir(parents=True, exist_ok=True)
            self._file = h5py.File(self.partial_path, "x", libver="latest")
        except BaseException as exc:
            if self._pool is not None:
                self._pool.shutdown()
            self._locks.close()
            if _no_room(exc):
                self.partial_path.unlink(missing_ok=True)
                raise self._no_room_to_create(exc) from None
            if isinstance(exc, FileExistsError) and self.partial_path.exists():
                raise _held(self.path) from None
            if isinstance(exc, OSError):
                reason = os.strerror(exc.errno) if exc.errno else str(exc)
                raise RunFileError(f"cannot write the output: {reason}", where=self.path) from None
            raise
        _WRITING.add(self.partial_path.resolve())

    def _unlock(self) -> None:
        _WRITING.discard(self.partial_path.resolve())
        self._locks.close()

    def _no_room_to_create(self, exc: BaseException) -> DiskFullError:
        room, limit = _room_left(self.partial_path.parent, size=0, unwritten=0)
        return DiskFullError(
            f"disk full: {_megabytes(room)} left ({limit}), the run file cannot be created "
            f"({exc.__class__.__name__})",
            where=self.path,
            room=room,
            limit=limit,
        )

    @property
    def data_rate(self) -> float:
        """Bytes per second the run's declarations imply, uncompressed: sampled channels
        at their ``fs``, encoders at 6000 rpm of their shaft (``ppr`` * 100 edges/s), CAN
        buses at 2000 frames/s with each signal at 1000 values/s (the rates the tables'
        chunks are sized for)."""
        return sum(t.rate_hint * t.row_bytes for t in self._tables)

    def _closing_bytes(self) -> int:
        """What closing may add to the file once everything is flushed, bytes."""
        return sum(t.close_bytes for t in self._tables) + METADATA_BYTES

    def _room(self) -> tuple[int, str]:
        """Bytes the file can still grow by, and what limits it."""
        size = int(self._file.id.get_filesize())
        on_disk = os.stat(self.partial_path).st_size
        return _room_left(
            self.partial_path.parent, size=max(size, on_disk), unwritten=max(0, size - on_disk)
        )

    def _check_room_to_start(self, seconds: float) -> None:
        """Refuse a run the room left cannot hold ``seconds`` of (and its structure, with
        the room to close it: every table's first chunk and twice METADATA_BYTES)."""
        need = int(seconds * self.data_rate) + sum(t.chunk_bytes for t in self._tables)
        need += 2 * METADATA_BYTES
        room, limit = self._room()
        if room >= need:
            return
        if seconds:
            message = (
                f"not enough room to record: {_megabytes(room)} left ({limit}), "
                f"{seconds:g} s of this run's data ({_megabytes(self.data_rate)}/s) need "
                f"{_megabytes(need)}"
            )
        else:
            message = (
                f"disk full: {_megabytes(room)} left ({limit}), the run file needs at least "
                f"{_megabytes(need)}"
            )
        raise DiskFullError(message, where=self.path, room=room, limit=limit)

    def _write_root(self, info: RunInfo) -> None:
        attrs = self._file.attrs
        attrs["format"] = fmt.FORMAT_NAME
        attrs["format_version"] = fmt.FORMAT_VERSION
        attrs["run_id"] = self.run_id
        attrs["created_utc"] = utc_now()
        attrs["software"] = "torsionlab"
        attrs["software_version"] = torsionlab.__version__
        attrs["origin"] = self.origin
        attrs["flush_interval_s"] = self.flush_interval
        attrs["operator"] = info.operator
        attrs["notes"] = info.notes
        attrs["bench_config"] = info.bench_config
        attrs["time_origin_utc"] = info.time_origin_utc
        attrs[fmt.TAGS] = np.array(info.tags, dtype=h5py.string_dtype())

    def _table(
        self, group: h5py.Group, columns: dict[str, Column], *, rate_hint: float
    ) -> AppendTable:
        table = AppendTable(
            group, columns, rate_hint=rate_hint, compression_level=self._level, pool=self._pool
        )
        self._tables.append(table)
        return table

    def _declare(self, spec: ChannelSpec) -> None:
        parent = fmt.CAN if isinstance(spec, CanBus) else fmt.CHANNELS
        if parent not in self._file:
            self._file.create_group(parent, track_order=True)  # readers list in declaration order
        group = self._file[parent].create_group(spec.name)
        group.attrs.update(fmt.spec_attributes(spec))
        names = fmt.COUNTER_NAMES[spec.kind]
        counters = group.create_dataset(fmt.COUNTERS, data=np.zeros(len(names), np.int64))
        counters.attrs["names"] = list(names)
        counters.attrs["unit"] = "1"
        self._counters[spec.name] = np.zeros(len(names), np.int64)
        self._counter_datasets[spec.name] = counters
        if isinstance(spec, SampledChannel):
            # Segments first: tables flush in creation order, so a segment is on disk
            # before its samples (a reader ignores segments that start past the samples).
            segments = self._table(
                group.create_group(fmt.SEGMENTS),
                {"start": Column(np.dtype("i8"), "1"), "t0": Column(np.dtype("f8"), "s")},
                rate_hint=1.0,
            )
            samples = self._table(
                group, {"samples": Column(np.dtype(spec.dtype), spec.unit)}, rate_hint=spec.fs
            )
            self._sampled[spec.name] = _SampledState(spec, samples, segments)
        elif isinstance(spec, EncoderChannel):
            column = (
                Column(np.dtype("i8"), "tick") if spec.uses_ticks else Column(np.dtype("f8"), "s")
            )
            self._edges[spec.name] = self._table(
                group, {"edges": column}, rate_hint=spec.ppr * 100.0
            )
            if spec.uses_ticks:
                group["edges"].attrs["timebase_hz"] = spec.timebase_hz
                group["edges"].attrs["tick_offset"] = spec.tick_offset
        else:
            frames = {
                "timestamp": Column(np.dtype("f8"), "s"),
                "arbitration_id": Column(np.dtype("u4"), "1"),
                "flags": Column(np.dtype("u1"), "1"),
                "dlc": Column(np.dtype("u1"), "byte"),
                "data": Column(np.dtype("u1"), "byte", (spec.data_width,)),
            }
            self._frames[spec.name] = self._table(
                group.create_group(fmt.FRAMES), frames, rate_hint=2000.0
            )
            group[fmt.FRAMES]["flags"].attrs["bits"] = list(fmt.FRAME_FLAG_BITS)
            signals = group.create_group(fmt.SIGNALS, track_order=True)
            for signal in spec.signals:
                columns = {
                    "t": Column(np.dtype("f8"), "s"),
                    "value": Column(np.dtype("f8"), signal.unit),
                }
                self._signals[spec.name, signal.name] = self._table(
                    signals.create_group(signal.name), columns, rate_hint=1000.0
                )

    # -- appending --------------------------------------------------------------------------

    def write(self, block: Block) -> None:
        """Append any block (the sink interface sources fan out to); an event's label is
        cut to :data:`~.format.EVENT_LABEL_BYTES` with an ellipsis, after its channel."""
        if isinstance(block, SampledBlock):
            spec = self._spec(block.channel, SampledChannel)
            if not np.isclose(block.fs, spec.fs, rtol=1e-9, atol=0.0):
                raise ValueError(
                    f"block fs={block.fs} differs from channel {block.channel} fs={spec.fs}"
                )
            self.append_samples(block.channel, block.t0, block.samples)
        elif isinstance(block, EdgeBlock):
            encoder = self._spec(block.channel, EncoderChannel)
            clock = (block.timebase_hz, block.tick_offset)
            if clock != (encoder.timebase_hz, encoder.tick_offset):
                raise ValueError(
                    f"block (timebase_hz, tick_offset)={clock} differs from encoder "
                    f"{block.channel} ({encoder.timebase_hz}, {encoder.tick_offset})"
                )
            self.append_edges(block.channel, block.edges)
        elif isinstance(block, FrameBlock):
            self.append_frames(block.bus, block.frames)
        elif isinstance(block, SignalBlock):
            self.append_signal(block.bus, block.signal, block.t, block.values)
        elif isinstance(block, CountBlock):
            self.count(block.channel, block.counter, block.n)
        elif isinstance(block, EventBlock):  # a label too long is cut, not refused
            self.add_event(block.t, block.text(fmt.EVENT_LABEL_BYTES))
        else:
            raise TypeError(f"cannot write a block of type {type(block).__name__}")

    def append_samples(self, channel: str, t0: float, samples: np.ndarray) -> None:
        """Append samples of a sampled channel whose first sample is at ``t0`` s.

        A block that does not start where the previous one ended (within half a
        sample) opens a new segment, so gaps and overlaps are kept, not hidden.
        """
        self._spec(channel, SampledChannel)
        t0 = finite("t0", t0)
        samples = np.asarray(samples)
        if samples.ndim != 1:
            raise ValueError(f"samples of {channel} must be 1-D, got shape {samples.shape}")
        if samples.size == 0:
            return
        with self._lock:
            self._check_open()
            state = self._sampled[channel]
            n = state.samples.total_rows
            new_segment = (
                n == 0 or abs(t0 - state.expected_t()) > _SEGMENT_TOLERANCE / state.spec.fs
            )
            state.samples.append({"samples": samples})  # validates before the segment is noted
            if new_segment:
                state.segments.append({"start": np.array([n]), "t0": np.array([t0])})
                state.segment_t0, state.segment_start = t0, n
            self._note_span(np.array([t0, t0 + samples.size / state.spec.fs]))
            self._maybe_flush()

    def append_edges(self, channel: str, edges: np.ndarray) -> None:
        """Append edge times of an encoder: float seconds, or integer ticks if it has a timebase."""
        spec = self._spec(channel, EncoderChannel)
        edges = np.asarray(edges)
        if edges.ndim != 1:
            raise ValueError(f"edges of {channel} must be 1-D, got shape {edges.shape}")
        if spec.uses_ticks and not np.issubdtype(edges.dtype, np.integer):
            raise ValueError(f"edges of {channel} must be integer counter ticks, got {edges.dtype}")
        if not spec.uses_ticks and not np.issubdtype(edges.dtype, np.floating):
            raise ValueError(f"edges of {channel} must be float seconds, got {edges.dtype}")
        with self._lock:
            self._check_open()
            self._edges[channel].append({"edges": edges})
            if edges.size:
                ends = edges[[0, -1]]
                if spec.timebase_hz is not None:  # counter ticks
                    ends = (ends.astype(np.int64) - spec.tick_offset) / spec.timebase_hz
                self._note_span(ends)
            self._maybe_flush()

    def append_frames(self, bus: str, frames: np.ndarray) -> None:
        """Append raw CAN frames, a structured array of :data:`~.blocks.FRAME_DTYPE`."""
        spec = self._spec(bus, CanBus)
        frames = np.asarray(frames)
        if frames.dtype != FRAME_DTYPE or frames.ndim != 1:
            raise ValueError(f"frames of bus {bus} must be a 1-D array of FRAME_DTYPE")
        if frames.size and int(frames["dlc"].max()) > spec.data_width:
            kind = "CAN FD" if spec.fd else "classic CAN"
            dlc = int(frames["dlc"].max())
            raise ValueError(f"a frame of bus {bus} has {dlc=}; {kind} allows {spec.data_width}")
        flags = np.zeros(frames.shape, np.uint8)
        for bit, name in enumerate(fmt.FRAME_FLAG_BITS):
            flags |= frames[name].astype(np.uint8) << bit
        columns = {
            "timestamp": frames["timestamp"],
            "arbitration_id": frames["arbitration_id"],
            "flags": flags,
            "dlc": frames["dlc"],
            "data": frames["data"][:, : int(spec.data_width)],
        }
        with self._lock:
            self._check_open()
            self._frames[bus].append(columns)
            self._note_span(frames["timestamp"])
            self._maybe_flush()

    def append_signal(self, bus: str, signal: str, t: np.ndarray, values: np.ndarray) -> None:
        """Append decoded values of a declared CAN signal (times in s)."""
        self._spec(bus, CanBus)
        if (bus, signal) not in self._signals:
            raise ValueError(f"{signal=} is not declared on bus {bus}")
        with self._lock:
            self._check_open()
            self._signals[bus, signal].append({"t": np.asarray(t), "value": np.asarray(values)})
            self._note_span(np.asarray(t, dtype=np.float64))
            self._maybe_flush()

    def add_event(self, t: float, label: str) -> None:
        """Record a marker at time ``t`` s (``label`` at most 256 UTF-8 bytes)."""
        encoded = label.encode()
        if len(encoded) > fmt.EVENT_LABEL_BYTES:
            raise ValueError(f"event label of {len(encoded)} bytes exceeds {fmt.EVENT_LABEL_BYTES}")
        with self._lock:
            self._check_open()
            self._events.append({"t": np.array([finite("t", t)]), "label": np.array([encoded])})
            self._note_span(np.array([t]))
            self._maybe_flush()

    def count(self, channel: str, counter: str, n: int = 1) -> None:
        """Add ``n`` to a drop or rejection counter of a channel (``runformat.COUNTER_NAMES``)."""
        if channel not in self.specs:
            raise ValueError(f"{channel=} is not declared in this run")
        names = fmt.COUNTER_NAMES[self.specs[channel].kind]
        if counter not in names:
            raise ValueError(
                f"{counter=} is not a counter of {channel}; use one of {', '.join(names)}"
            )
        with self._lock:
            self._check_open()
            self._counters[channel][names.index(counter)] += n
            self._counters_dirty = True

    def _spec(self, name: str, kind: type[_Spec]) -> _Spec:
        spec = self.specs.get(name)
        if spec is None:
            raise ValueError(f"channel {name!r} is not declared in this run")
        if not isinstance(spec, kind):
            raise ValueError(f"channel {name!r} is a {spec.kind} channel, not {kind.__name__}")
        return spec

    def _check_open(self) -> None:
        if self._closed:
            raise RunFileError("the run writer is closed", where=self.path)
        if self._flush_error is not None:
            raise RunFileError(
                f"writing to disk failed: {self._flush_error}", where=self.partial_path
            ) from self._flush_error
        if self._stopped is not None:
            raise self._out_of_room(self._stopped)

    def _note_span(self, times: np.ndarray) -> None:
        """Widen the run time span of what was appended by ``times`` (s)."""
        times = times[np.isfinite(times)]
        if times.size:
            low, high = float(times.min()), float(times.max())
            if self._span is not None:
                low, high = min(low, self._span[0]), max(high, self._span[1])
            self._span = (low, high)

    @property
    def kept(self) -> tuple[float, float] | None:
        """Run time span (s) of the data on disk at the last flush; None before any."""
        return self._kept

    @property
    def out_of_room(self) -> DiskFullError | None:
        """Why the writer stopped for lack of room (what the file keeps), None if it did not."""
        return None if self._stopped is None else self._out_of_room(self._stopped)

    def _out_of_room(self, stop: _Stop) -> DiskFullError:
        return DiskFullError(
            f"disk full: {_megabytes(stop.room)} left ({stop.limit}), {stop.reason}",
            where=self.partial_path,
            room=stop.room,
            limit=stop.limit,
            kept=self._kept,
            stopped_at=None if self._span is None else self._span[1],
            intact=stop.intact,
        )

    # -- flushing ---------------------------------------------------------------------------

    def _maybe_flush(self) -> None:
        if time.monotonic() - self._last_flush >= self.flush_interval:
            self._flush(final=False)

    def _flush_loop(self) -> None:
        # Wake when the next flush is due, so flushes are one interval apart, not more.
        while not self._stop.wait(
            max(0.0, self._last_flush + self.flush_interval - time.monotonic())
        ):
            with self._lock:
                if self._closed or self._flush_error is not None or self._stopped is not None:
                    return
                try:
                    self._maybe_flush()
                except Exception as exc:  # reported to the writer's user at the next call
                    self._flush_error = exc
                    return

    def flush(self) -> None:
        """Write everything appended so far and make it visible to readers.

        Raises
        ------
        DiskFullError
            If the writer stopped for lack of room (at this flush or before); what the
            file keeps is in the error.
        """
        with self._lock:
            self._check_open()
            self._flush(final=False)
            self._check_open()

    def _flush(self, *, final: bool) -> None:
        now = time.monotonic()
        if self._stopped is not None or not self._fits(final=final, now=now):
            return
        try:
            for table in self._tables:
                table.flush(final=final)
            if self._counters_dirty:
                for name, values in self._counters.items():
                    self._counter_datasets[name][...] = values
                    self._counter_datasets[name].flush()
                self._counters_dirty = False
        except Exception as exc:
            if not _no_room(exc):
                raise
            # HDF5 may have written part of this flush; readers trust only the last one.
            room, limit = self._room()
            self._stopped = _Stop(f"a write failed ({exc})", room, limit, intact=False)
            return
        self._kept = self._span
        self._last_flush = now
        if self._stopping is not None:
            self._stopped, self._stopping = self._stopping, None

    def _fits(self, *, final: bool, now: float) -> bool:
        """Whether the flush fits, with the room to close after it; stops the writer when
        it does not (data since the last flush are then not written) or when less than the
        margin would be left after it (the flush is made, then the writer stops)."""
        self._stopping = None
        pending = sum(t.pending_rows * t.row_bytes for t in self._tables)
        writes = sum(t.flush_bytes(final=final) for t in self._tables)
        if writes == 0 and not self._counters_dirty:
            return True
        need = writes + METADATA_BYTES + (0 if final else self._closing_bytes())
        room, limit = self._room()
        if room < need:
            if pending == 0:  # only the open chunks' compression is left: nothing is lost
                return False
            if room < METADATA_BYTES:  # not even a clean close fits: let go of the file
                self._stopped = _Stop("no room to close the file", room, limit, intact=False)
            else:
                self._stopped = _Stop(
                    f"the data since the last flush need {_megabytes(need)}", room, limit
                )
            return False
        # What arrived since the last flush, per second of at least one flush interval
        # (an explicit flush can come any time sooner).
        elapsed = max(now - self._last_flush, self.flush_interval)
        rate = max(self.data_rate, pending / elapsed)
        margin = 0.0 if final else self.margin_s * rate
        if room - need < margin:
            self._stopping = _Stop(
                f"less than {_megabytes(need + margin)} ({self.margin_s:g} s of data and "
                f"the room to close)",
                room,
                limit,
            )
            if self._span is not None:
                self._events.append(
                    {
                        "t": np.array([self._span[1]]),
                        "label": np.array([f"disk full ({limit}): recording stopped".encode()]),
                    }
                )
        return True

    # -- closing ----------------------------------------------------------------------------

    def close(self, *, publish: bool = True) -> Path:
        """Flush, close and, with ``publish``, finalize the run file under its name.

        Returns where the file now is: the output, or the ``.partial.h5`` file when
        not published (a recording that ended in an error keeps that name, and so does
        a file let go after a failed write: :attr:`out_of_room` says so). A writer that
        stopped for lack of room closes cleanly with everything up to its last flush.
        """
        self._shutdown(publish=publish)
        return self.path if self._published else self.partial_path

    def discard(self) -> None:
        """Close and delete the unfinished file (for outputs that can be made again, such as
        imports; a recording is never discarded)."""
        try:
            self._shutdown(publish=False)
        finally:
            self.partial_path.unlink(missing_ok=True)

    def _shutdown(self, *, publish: bool) -> None:
        try:
            with self._lock:
                if self._closed:
                    return
                self._closed = True
                try:
                    if self._flush_error is None:
                        self._finish(publish=publish)
                finally:
                    if self._stopped is not None and not self._stopped.intact:
                        self._let_go()
                    else:
                        self._file.close()
                    self._stop.set()
                    if self._pool is not None:
                        self._pool.shutdown()
            if self._flusher is not None:
                self._flusher.join()
            if self._flush_error is not None:
                raise RunFileError(
                    f"writing to disk failed: {self._flush_error}", where=self.partial_path
                ) from self._flush_error
            if publish and (self._stopped is None or self._stopped.intact):
                os.replace(self.partial_path, self.path)
                self._published = True
        finally:
            self._unlock()

    def _finish(self, *, publish: bool) -> None:
        """The final flush (unless the writer stopped with data it could not write) and,
        with ``publish``, the closing timestamp."""
        stopped = self._stopped
        if stopped is None or (stopped.intact and not any(t.pending_rows for t in self._tables)):
            self._stopped = None  # the open chunks' compression is within the reserve
            self._flush(final=True)
            self._stopped = self._stopped or stopped
        if publish and (self._stopped is None or self._stopped.intact):
            try:
                self._finished[()] = np.bytes_(utc_now().encode())
                self._finished.flush()
            except Exception as exc:
                if not _no_room(exc):
                    raise
                room, limit = self._room()
                self._stopped = _Stop(f"a write failed ({exc})", room, limit, intact=False)

    def _let_go(self) -> None:
        """Close the file without letting HDF5 write anything more to it: its descriptor is
        pointed at the null device first, so the file stays as the last good flush left it
        (as after a kill: SWMR readers open it with everything flushed before)."""
        try:
            fd = self._file.id.get_vfd_handle()
            null = os.open(os.devnull, os.O_RDWR)
            try:
                os.dup2(null, fd)
            finally:
                os.close(null)
        finally:
            with contextlib.suppress(Exception):  # what HDF5 cannot write goes nowhere
                self._file.close()

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        # After an error everything appended is still flushed and the file closed
        # cleanly, but it keeps its .partial name: only a clean close publishes.
        self._shutdown(publish=exc_type is None)
