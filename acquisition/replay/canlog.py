"""CAN logs through python-can: Vector ASC and BLF, PCAN TRC, candump logs, python-can CSV.

Frames are read in pieces as structured arrays; times become relative to the
first frame's absolute time (python-can gives POSIX times for formats that
record them). :func:`export_can_log` writes a run's bus with python-can's writer
of the extension, at absolute times (run time 0 = the run's time origin).
What python-can logs while it reads (lines it cannot parse, a DLC that does not
match the data) becomes a counted note, never printed.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Generator, Iterator
from pathlib import Path

import can
import numpy as np

from torsionlab._files import atomic_output
from torsionlab.acquisition.replay import (
    CHUNK_SAMPLES,
    ReplayFile,
    chosen_channels,
    library_reports,
    time_origin_epoch,
)
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.acquisition.sources.can import frames_from_messages
from torsionlab.errors import SourceError

__all__ = ["CanLogFile", "export_can_log", "is_python_can_csv"]

_PIECE = CHUNK_SAMPLES // 16
_EPOCH_1973 = 1e8  # s; smaller timestamps are relative
_PYTHON_CAN_CSV_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"


def is_python_can_csv(path: Path) -> bool:
    """True for python-can's CSV log format (recognised by its header line)."""
    with path.open("r", encoding="utf-8", errors="replace") as f:
        return f.readline().strip().replace(" ", "") == _PYTHON_CAN_CSV_HEADER


class CanLogFile(ReplayFile):
    """A CAN log file."""

    has_frames = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self._check_complete()
        messages = self._messages()
        try:  # what python-can reports here is read again, and counted, by frames()
            with library_reports("can"):
                first = next(messages, None)
        finally:
            messages.close()  # closes the reader's file
        if first is None:
            raise SourceError("CAN log holds no frames", where=path)
        # Formats without a date (ASC without one, relative logs) start near 0: no absolute clock.
        self._first = float(first.timestamp)
        self.start_epoch = self._first if self._first > _EPOCH_1973 else None

    def _check_complete(self) -> None:
        """Refuse logs cut short, where the format lets that be seen (python-can's
        readers stop quietly at the cut)."""
        suffix = self.path.suffix.lower()
        size = self.path.stat().st_size
        if suffix == ".blf":
            try:
                reader = can.BLFReader(self.path)
                expected = int(reader.file_size)
                reader.stop()
            except Exception as exc:
                raise SourceError(
                    f"corrupt BLF header: {type(exc).__name__}: {exc}", where=self.path
                ) from None
            if size < expected:
                raise SourceError(
                    f"truncated BLF: {size} of {expected} bytes present", where=self.path
                )
        elif suffix == ".asc":
            with self.path.open("rb") as f:
                f.seek(max(0, size - 4096))
                tail = f.read()
            if b"End TriggerBlock" not in tail:
                raise SourceError(
                    "truncated ASC: no 'End TriggerBlock' at its end", where=self.path
                )

    def _messages(self) -> Generator[can.Message, None, None]:
        try:
            reader: can.io.generic.MessageReader
            if self.path.suffix.lower() == ".asc":  # its date line gives absolute times
                reader = can.ASCReader(self.path, relative_timestamp=False)
            else:
                reader = can.LogReader(self.path)
            with reader:
                yield from reader
        except (ValueError, IndexError, KeyError, EOFError, OSError, can.CanError) as exc:
            raise SourceError(
                f"corrupt or truncated CAN log: {type(exc).__name__}: {exc}", where=self.path
            ) from None
        except Exception as exc:  # readers raise struct.error, zlib.error, ...
            raise SourceError(
                f"corrupt or truncated CAN log: {type(exc).__name__}: {exc}", where=self.path
            ) from None

    def frames(self, bus_channel: str = "") -> Iterator[np.ndarray]:
        messages: Iterator[can.Message] = self._messages()
        if bus_channel:
            messages = (m for m in messages if str(m.channel) == bus_channel)
        reports: list[str] = []
        while True:
            with library_reports("can") as found:  # python-can reads within next() only
                batch = list(itertools.islice(messages, _PIECE))
            reports += found
            if not batch:
                break
            yield frames_from_messages(batch, self._first)
        self.note_reports("python-can", reports)

    def describe(self) -> str:
        return f"CAN log ({self.path.suffix.lower()[1:]})"


def export_can_log(
    run: RunReader, bus: str, path: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """Write every frame of the CAN bus ``bus`` to a log in the format its extension names
    (python-can's writer of it: ``.asc`` ``.blf`` ``.csv`` ``.log`` ``.trc``).

    Frame times are absolute: run time 0 is the run's time origin (the POSIX epoch when
    it records none).

    Raises
    ------
    RunFileError
        If the run has no bus ``bus``, ``path`` exists and ``force`` is false, or the
        place cannot be written (see :func:`torsionlab._files.atomic_output`).
    """
    (name,) = chosen_channels(run.can, [bus], what="CAN bus", run=run)
    origin = time_origin_epoch(run)
    with atomic_output(path, force=force) as file, can.Logger(file) as logger:
        for frames in run.can[name].iter_chunks():
            for frame in frames:
                logger.on_message_received(
                    can.Message(
                        timestamp=origin + float(frame["timestamp"]),
                        arbitration_id=int(frame["arbitration_id"]),
                        is_extended_id=bool(frame["is_extended"]),
                        is_remote_frame=bool(frame["is_remote"]),
                        is_error_frame=bool(frame["is_error"]),
                        is_fd=bool(frame["is_fd"]),
                        bitrate_switch=bool(frame["bitrate_switch"]),
                        error_state_indicator=bool(frame["error_state_indicator"]),
                        is_rx=bool(frame["is_rx"]),
                        dlc=int(frame["dlc"]),
                        data=frame["data"][: frame["dlc"]].tobytes(),
                        channel=0,
                    )
                )
    return Path(path)
