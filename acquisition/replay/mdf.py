"""ASAM MDF 4 (and MDF 3) files through asammdf: channels with their own time bases, and CAN
bus logging (``CAN_DataFrame`` groups, as CANedge and Vector loggers write them).

:func:`export_mdf` writes a run's sampled channels (each segment with its time base) and
encoder edges (a channel whose values are the edge times, s) to an MDF 4.10 file whose
start time is the run's time origin.

An MDF 4 file cut short is refused before asammdf reads it: every block reachable from
the header must lie within the file (its header says how long it is). asammdf's own log
lines, warnings and printed block dumps become a counted note, never printed.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import gc
import os
import struct
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from torsionlab._files import atomic_output
from torsionlab.acquisition.blocks import FRAME_DTYPE
from torsionlab.acquisition.replay import (
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    TimeAxis,
    chosen_channels,
    library_reports,
    time_origin_epoch,
    uniform_rate,
)
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import SourceError

__all__ = ["MdfFile", "export_mdf"]

_T = TypeVar("_T")
_FRAME_CHANNELS = (
    "BusChannel", "ID", "IDE", "DLC", "DataLength", "DataBytes", "Dir", "EDL", "BRS", "ESI",
)  # fmt: skip


#: Blocks :func:`_cut` visits at most (a huge file's check stops there, unfinished).
_MAX_BLOCKS = 1_000_000


def _cut(path: Path) -> str | None:
    """Where an MDF 4 file is cut short: the first block reachable from its header (by the
    links of each block) that lies past the end of the file; None when all lie within it,
    or the file is not a finalized MDF 4 file (asammdf judges those; an unfinalized one, as
    loggers write, has a last data block whose length is not known: read to the end)."""
    size = path.stat().st_size
    with path.open("rb") as f:
        ident = f.read(64)
        if len(ident) < 64 or ident[:8] != b"MDF     " or ident[8:9] != b"4":
            return None
        pending, seen = [64], set[int]()
        while pending and len(seen) < _MAX_BLOCKS:
            at = pending.pop()
            if at in seen:
                continue
            seen.add(at)
            f.seek(at)
            head = f.read(24)
            if len(head) < 24:
                return f"a block at byte {at} lies past its end at byte {size}"
            tag, _, length, links = struct.unpack("<4s4sQQ", head)
            if tag[:2] != b"##":
                return None  # not a block: asammdf says what is wrong
            if at + length > size:
                name = tag[2:].decode("ascii", "replace")
                present = size - at
                return (
                    f"its {name} block at byte {at} declares {length} bytes, {present} are present"
                )
            links = min(links, max(0, (length - 24) // 8))
            pending += [x for x in struct.unpack(f"<{links}Q", f.read(8 * links)) if x]
    return None


def _quietly(call: Callable[[], _T], what: str, file: MdfFile) -> _T:
    """Run an asammdf call with its own reports kept off the terminal (on damaged files it
    logs and prints whole block structures, and a half-built reader complains when
    collected) and counted in a note of ``file``; a failure becomes one SourceError."""
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None
    failure = ""
    try:
        try:
            with library_reports("asammdf") as reports:
                result = call()
            file.note_reports("asammdf", reports)
            return result
        except SourceError as exc:  # already says what is wrong
            failure = exc.message
        except Exception as exc:  # asammdf raises many kinds on damaged files
            failure = f"{what}: {type(exc).__name__}: {exc}"
    finally:
        gc.collect()  # collect half-built objects while their complaints are muted
        sys.unraisablehook = hook
    raise SourceError(failure, where=file.path)


class MdfFile(ReplayFile):
    """An MDF file."""

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        from asammdf import MDF

        cut = _cut(path)
        if cut is not None:
            raise SourceError(f"truncated MDF file: {cut}", where=path)
        self._mdf = _quietly(lambda: MDF(path), "corrupt or truncated MDF file", self)
        start = getattr(self._mdf, "start_time", None)
        self.start_epoch = start.timestamp() if start is not None else None
        names = [n for n in self._mdf.channels_db if n not in ("t", "time", "Timestamp")]
        groups: list[Any] = list(self._mdf.groups)
        self._frame_groups = [
            i for i, g in enumerate(groups) if any(c.name == "CAN_DataFrame" for c in g.channels)
        ]
        self.has_frames = bool(self._frame_groups)
        self._channels = [n for n in names if not n.startswith(("CAN_", "LIN_"))]
        self.has_channels = bool(self._channels)

    def channels(self) -> list[str]:
        return list(self._channels)

    def list_channels(self) -> list[ChannelInfo]:
        """Names, units, lengths and rates (from the first steps of each group's master)."""
        infos = []
        for name in self._channels:
            group, index = self._mdf.channels_db[name][0]
            fs = None
            reports: list[str] = []
            with contextlib.suppress(Exception):  # a master that does not say: no rate shown
                with library_reports("asammdf") as reports:
                    t = np.asarray(self._mdf.get_master(group, record_offset=0, record_count=16))
                label = f"time of channel {name!r}"
                fs = uniform_rate(t, where=self.path, label=label) if t.size > 1 else None
            self.note_reports("asammdf", reports)
            infos.append(
                ChannelInfo(
                    name,
                    fs=fs,
                    unit=str(self._mdf.groups[group].channels[index].unit or ""),
                    length=int(self._mdf.groups[group].channel_group.cycles_nr),
                )
            )
        return infos

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        if name not in self._mdf.channels_db or column is not None:
            raise self.missing(name, sensor, column)
        axis = TimeAxis(where=self.path, label=f"time of channel {name!r}", sensor=sensor)
        try:
            pieces = _quietly(
                lambda: list(self._mdf.iter_get(name)), f"cannot read channel {name!r}", self
            )
            for signal in pieces:
                t = np.asarray(signal.timestamps, dtype=np.float64)
                samples = np.asarray(signal.samples)
                if t.size == 0:
                    continue
                values = samples.astype(np.float64)
                for span in axis.split(t):
                    assert axis.fs is not None
                    yield SampledPiece(span.t0, axis.fs, values[span.start : span.stop])
            self.note_gaps(axis)
        except SourceError:
            raise
        except Exception as exc:
            raise SourceError(
                f"cannot read channel {name!r}: {type(exc).__name__}: {exc}", where=self.path
            ) from None

    def read_values(
        self, name: str, *, sensor: str, column: int | None = None
    ) -> Iterator[np.ndarray]:
        if name not in self._mdf.channels_db or column is not None:
            raise self.missing(name, sensor, column)
        try:
            signals = _quietly(
                lambda: list(self._mdf.iter_get(name)), f"cannot read channel {name!r}", self
            )
            for signal in signals:
                yield np.asarray(signal.samples, dtype=np.float64)
        except Exception as exc:
            message = f"cannot read channel {name!r}: {type(exc).__name__}: {exc}"
            raise SourceError(message, where=self.path) from None

    def frames(self, bus_channel: str = "") -> Iterator[np.ndarray]:
        if not self._frame_groups:
            raise SourceError("holds no CAN bus logging frames", where=self.path)
        for group in self._frame_groups:
            frames, channels = self._group_frames(group)
            yield frames if not bus_channel else frames[channels == bus_channel]

    def _group_frames(self, group: int) -> tuple[np.ndarray, np.ndarray]:
        return _quietly(lambda: self._read_group_frames(group), "cannot read CAN bus logging", self)

    def _read_group_frames(self, group: int) -> tuple[np.ndarray, np.ndarray]:
        """Frames of a CAN_DataFrame group, time-sorted, and the bus channel of each."""
        columns: dict[str, Any] = {}
        signal = None
        for name in _FRAME_CHANNELS:
            full = f"CAN_DataFrame.{name}"
            if full in self._mdf.channels_db:
                signal = self._mdf.get(full, group=group)
                columns[name] = np.asarray(signal.samples)
        if signal is None or "ID" not in columns or "DataBytes" not in columns:
            raise SourceError("CAN_DataFrame lacks its ID or DataBytes channel", where=self.path)
        t = np.asarray(signal.timestamps, dtype=np.float64)
        frames = np.zeros(t.size, FRAME_DTYPE)
        frames["timestamp"] = t
        raw_id = columns["ID"].astype(np.uint64)
        extended = columns.get("IDE", (raw_id >> 31) & 1).astype(bool)
        frames["arbitration_id"] = (raw_id & 0x1FFFFFFF).astype(np.uint32)
        frames["is_extended"] = extended
        length = columns.get("DataLength", columns.get("DLC"))
        frames["dlc"] = np.minimum(np.asarray(length), 64)
        data = np.asarray(columns["DataBytes"])
        if data.dtype.kind in "SV" or data.dtype == object:
            data = np.array([np.frombuffer(bytes(d), np.uint8)[:64] for d in data], dtype=object)
            for i, d in enumerate(data):
                frames["data"][i, : d.size] = d
        else:
            width = min(64, data.shape[1])
            frames["data"][:, :width] = data[:, :width]
        frames["is_fd"] = columns.get("EDL", np.zeros(t.size)).astype(bool)
        frames["bitrate_switch"] = columns.get("BRS", np.zeros(t.size)).astype(bool)
        frames["error_state_indicator"] = columns.get("ESI", np.zeros(t.size)).astype(bool)
        frames["is_rx"] = ~columns.get("Dir", np.zeros(t.size)).astype(bool)
        order = np.argsort(frames["timestamp"], kind="stable")
        channels = np.asarray(columns.get("BusChannel", np.zeros(t.size, int))).astype(str)
        return frames[order], channels[order]

    def close(self) -> None:
        self._mdf.close()

    def describe(self) -> str:
        frames = "with" if self.has_frames else "without"
        return f"MDF {self._mdf.version} ({len(self._channels)} channels, {frames} CAN frames)"


def export_mdf(
    run: RunReader,
    path: str | os.PathLike[str],
    *,
    channels: Sequence[str] | None = None,
    force: bool = False,
) -> Path:
    """Write sampled channels and encoder edges (``channels`` by name, all when None) to an
    MDF 4 file, its start time the run's time origin.

    Raises
    ------
    RunFileError
        If a channel is not in the run, ``path`` exists and ``force`` is false, or the
        place cannot be written (see :func:`torsionlab._files.atomic_output`).
    """
    from asammdf import MDF, Signal

    names = chosen_channels(run.channels, channels, what="channel", run=run)
    mdf = MDF(version="4.10")
    try:
        mdf.start_time = dt.datetime.fromtimestamp(time_origin_epoch(run), dt.UTC)
        for name in names:
            if name in run.sampled:
                unit = run.sampled[name].spec.unit
                for block in run.sampled[name].segments():
                    mdf.append([Signal(block.samples, block.times(), name=name, unit=unit)])
            elif (edges := run.encoders[name].read()).size:
                mdf.append([Signal(edges, edges, name=name, unit="s")])
        # written through an open file: given a name, asammdf would write "<stem>.mf4"
        with atomic_output(path, force=force) as file, open(file, "wb+") as f:
            mdf.save(f, overwrite=True)
    finally:
        mdf.close()
    return Path(path)
