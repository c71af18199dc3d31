"""Writing run files: a crash-safe sink for blocks.

:class:`RunWriter` creates a run file from channel declarations, switches it to
SWMR (single writer, many readers) mode and appends blocks. Data wait in memory
and are written at every flush interval (default 1 s), by a background thread
as well as on append, so a killed recorder loses at most its last interval and
the file opens with everything written before.

The file is written as ``<name>.partial.h5`` next to the output and renamed to
the output only by a clean :meth:`RunWriter.close`, so a good run file is never
replaced by a half-written one and an unfinished recording is recognisable by
its name. An existing output is refused unless ``force=True``.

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

import os
import threading
import time
import uuid
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from types import TracebackType
from typing import TypeVar

import h5py
import numpy as np

import torsionlab
from torsionlab._attrs import utc_now
from torsionlab._files import check_output
from torsionlab._validate import finite, positive_finite
from torsionlab.acquisition.blocks import (
    FRAME_DTYPE,
    Block,
    CountBlock,
    EdgeBlock,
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

__all__ = ["RunWriter", "partial_path"]

_Spec = TypeVar("_Spec", SampledChannel, EncoderChannel, CanBus)
_SEGMENT_TOLERANCE = 0.5  # a block starting within half a sample of the expected time continues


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

    Raises
    ------
    RunFileError
        If the output or an unfinished recording of it exists and ``force`` is false.
    ValueError
        On duplicate channel names or invalid options.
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
    ) -> None:
        self.path = Path(path)
        self.partial_path = partial_path(self.path)
        self.flush_interval = positive_finite("flush_interval", flush_interval)
        if compression_level is not None and compression_level not in range(1, 10):
            raise ValueError(f"{compression_level=} must be 1 ... 9 or None")
        names = [c.name for c in channels]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"channel names {duplicates!r} are used more than once")
        self._check_outputs(force)
        self.specs = {c.name: c for c in channels}
        self.run_id = str(uuid.uuid4())
        self._level = compression_level
        self._lock = threading.RLock()
        self._closed = False
        self._flush_error: Exception | None = None
        self._counters: dict[str, np.ndarray] = {}
        self._counter_datasets: dict[str, h5py.Dataset] = {}
        self._counters_dirty = False
        self._tables: list[AppendTable] = []
        self._sampled: dict[str, _SampledState] = {}
        self._edges: dict[str, AppendTable] = {}
        self._frames: dict[str, AppendTable] = {}
        self._signals: dict[tuple[str, str], AppendTable] = {}
        self._pool = (
            ThreadPoolExecutor(os.cpu_count() or 1, "run-writer-deflate")
            if compression_level
            else None
        )
        self.partial_path.parent.mkdir(parents=True, exist_ok=True)
        self._file = h5py.File(self.partial_path, "w", libver="latest")
        try:
            self._write_root(info or RunInfo())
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
            self._file.swmr_mode = True
        except BaseException:
            self._file.close()
            if self._pool is not None:
                self._pool.shutdown()
            self.partial_path.unlink(missing_ok=True)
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
        if force:
            return
        check_output(self.path, force=force)
        if self.partial_path.exists():
            raise RunFileError(
                "an unfinished recording is in the way; inspect or move it, or use --force",
                where=self.partial_path,
            )

    def _write_root(self, info: RunInfo) -> None:
        attrs = self._file.attrs
        attrs["format"] = fmt.FORMAT_NAME
        attrs["format_version"] = fmt.FORMAT_VERSION
        attrs["run_id"] = self.run_id
        attrs["created_utc"] = utc_now()
        attrs["software"] = "torsionlab"
        attrs["software_version"] = torsionlab.__version__
        attrs["flush_interval_s"] = self.flush_interval
        attrs["operator"] = info.operator
        attrs["notes"] = info.notes
        attrs["bench_config"] = info.bench_config
        attrs["time_origin_utc"] = info.time_origin_utc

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
        """Append any block (the sink interface sources fan out to)."""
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
            self._maybe_flush()

    def append_signal(self, bus: str, signal: str, t: np.ndarray, values: np.ndarray) -> None:
        """Append decoded values of a declared CAN signal (times in s)."""
        self._spec(bus, CanBus)
        if (bus, signal) not in self._signals:
            raise ValueError(f"{signal=} is not declared on bus {bus}")
        with self._lock:
            self._check_open()
            self._signals[bus, signal].append({"t": np.asarray(t), "value": np.asarray(values)})
            self._maybe_flush()

    def add_event(self, t: float, label: str) -> None:
        """Record a marker at time ``t`` s (``label`` at most 256 UTF-8 bytes)."""
        encoded = label.encode()
        if len(encoded) > fmt.EVENT_LABEL_BYTES:
            raise ValueError(f"event label of {len(encoded)} bytes exceeds {fmt.EVENT_LABEL_BYTES}")
        with self._lock:
            self._check_open()
            self._events.append({"t": np.array([finite("t", t)]), "label": np.array([encoded])})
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
                if self._closed or self._flush_error is not None:
                    return
                try:
                    self._maybe_flush()
                except Exception as exc:  # reported to the writer's user at the next call
                    self._flush_error = exc
                    return

    def flush(self) -> None:
        """Write everything appended so far and make it visible to readers."""
        with self._lock:
            self._check_open()
            self._flush(final=False)

    def _flush(self, *, final: bool) -> None:
        for table in self._tables:
            table.flush(final=final)
        if self._counters_dirty:
            for name, values in self._counters.items():
                self._counter_datasets[name][...] = values
                self._counter_datasets[name].flush()
            self._counters_dirty = False
        self._last_flush = time.monotonic()

    # -- closing ----------------------------------------------------------------------------

    def close(self, *, publish: bool = True) -> Path:
        """Flush, close and, with ``publish``, finalize the run file under its name.

        Returns where the file now is: the output, or the ``.partial.h5`` file when
        not published (a recording that ended in an error keeps that name).
        """
        self._shutdown(publish=publish)
        return self.path if publish else self.partial_path

    def discard(self) -> None:
        """Close and delete the unfinished file (for outputs that can be made again, such as
        imports; a recording is never discarded)."""
        try:
            self._shutdown(publish=False)
        finally:
            self.partial_path.unlink(missing_ok=True)

    def _shutdown(self, *, publish: bool) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                if self._flush_error is None:
                    self._flush(final=True)
                    if publish:
                        self._finished[()] = np.bytes_(utc_now().encode())
                        self._finished.flush()
            finally:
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
        if publish:
            os.replace(self.partial_path, self.path)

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
