"""Replay files: vendor exports and CAN logs, read in chunks as typed data.

One module per format. Each opens a file, says what it holds (data channels,
CAN frames) and its absolute start time when the format records one, and
reads a channel as a stream of (start time, sample rate, samples) pieces or
frames as structured arrays, so files larger than memory are never loaded
whole. :func:`open_replay` picks the format by the file name's extension.

=============== ================================== ==============================
extension        format                             holds
=============== ================================== ==============================
.asc .blf .trc   Vector ASC/BLF, PCAN TRC (python-can) CAN frames
.log             candump log (python-can)           CAN frames
.csv             python-can CSV log (by its header) CAN frames
.mf4 .mdf        ASAM MDF 4 (asammdf)               channels; CAN bus logging frames
.tdms            NI TDMS (npTDMS)                   channels (``group/channel``)
.uff .unv        Universal File Format 58 (pyuff)   records (by name or index)
.csv .tsv .txt   delimited text (pandas)            columns beside a time column
=============== ================================== ==============================
"""

from __future__ import annotations

import os
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torsionlab.errors import ConfigError, SourceError

__all__ = ["CHUNK_SAMPLES", "ReplayFile", "SampledPiece", "open_replay", "uniform_rate"]

#: Samples (or frames) per piece read from a replay file.
CHUNK_SAMPLES = 1 << 20


@dataclass(frozen=True)
class SampledPiece:
    """A contiguous piece of a channel: start time (s, the file's own clock), rate (Hz), samples."""

    t0: float
    fs: float
    samples: np.ndarray


class ReplayFile(ABC):
    """An open replay file.

    Attributes
    ----------
    path : Path
    start_epoch : float or None
        POSIX time of the file's time 0, when the format records an absolute clock.
    """

    has_frames = False
    has_channels = False

    def __init__(self, path: Path) -> None:
        self.path = path
        self.start_epoch: float | None = None

    def channels(self) -> list[str]:
        """Names of the data channels (empty for CAN logs)."""
        return []

    def read_channel(self, name: str, *, sensor: str) -> Iterator[SampledPiece]:
        """Pieces of a data channel, in time order.

        Raises
        ------
        SourceError
            If the channel is absent, or its time axis is not uniform and increasing.
        """
        raise SourceError(f"holds no data channels (sensor {sensor!r})", where=self.path)

    def read_values(self, name: str, *, sensor: str) -> Iterator[np.ndarray]:
        """The values of a channel, in pieces, whatever its time base (encoder edge times)."""
        for piece in self.read_channel(name, sensor=sensor):
            yield piece.samples

    def frames(self, bus_channel: str = "") -> Iterator[np.ndarray]:
        """Raw CAN frames (times relative to ``start_epoch``), in pieces; only those of the
        logger's bus ``bus_channel`` (as the log names it: ``"1"``, ``"can0"``) when given."""
        raise SourceError("holds no CAN frames", where=self.path)

    def missing(self, name: str, sensor: str) -> SourceError:
        """The error for a channel the configuration names but the file lacks."""
        names = self.channels()
        listed = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        return SourceError(
            f"channel {name!r} of sensor {sensor!r} is not in the file "
            f"(channels: {listed or 'none'})",
            where=self.path,
        )

    def close(self) -> None:  # noqa: B027 - most formats hold nothing open
        """Release the file."""

    @abstractmethod
    def describe(self) -> str:
        """One line saying what the file holds."""


def uniform_rate(t: np.ndarray, *, where: str | os.PathLike[str], sensor: str) -> float:
    """Sample rate of a time vector, which must increase at a constant step (1 % jitter).

    Raises
    ------
    SourceError
        If times repeat or go back, or the step is not constant.
    """
    if t.size < 2:
        raise SourceError(f"sensor {sensor!r} has fewer than 2 samples", where=where)
    dt = np.diff(t)
    if np.any(dt <= 0):
        first = int(np.flatnonzero(dt <= 0)[0])
        raise SourceError(
            f"time of sensor {sensor!r} does not increase at sample {first + 1} "
            f"(t={t[first + 1]:.9g} s)",
            where=where,
        )
    step = float(np.median(dt))
    if np.max(np.abs(dt - step)) > 0.01 * step:
        raise SourceError(
            f"sensor {sensor!r} is not sampled at a constant rate "
            f"(steps {dt.min():.3g} ... {dt.max():.3g} s)",
            where=where,
        )
    return snap_rate(1.0 / step)


def snap_rate(fs: float) -> float:
    """A sample rate computed from a rounded time step, snapped to a whole Hz when it is
    within the step's precision (1e-5 relative; 1/1.52588e-05 s -> 65536 Hz)."""
    whole = round(fs)
    return float(whole) if whole and abs(fs - whole) <= 1e-5 * fs else fs


_CAN_LOGS = {".asc", ".blf", ".trc", ".log"}
_PYTHON_CAN_CSV_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"


def _is_python_can_csv(file: Path) -> bool:
    """True for python-can's CSV log format (recognised by its header line)."""
    with file.open("r", encoding="utf-8", errors="replace") as f:
        return f.readline().strip().replace(" ", "") == _PYTHON_CAN_CSV_HEADER


def open_replay(path: str | os.PathLike[str]) -> ReplayFile:
    """Open a replay file by its extension (see the module documentation).

    Raises
    ------
    SourceError
        If the file is missing or cannot be read as its format.
    ConfigError
        If the extension is not a known format.
    """
    file = Path(path)
    if not file.is_file():
        raise SourceError("replay file not found", where=file)
    try:
        return _open_by_suffix(file)
    except ImportError as exc:
        raise ConfigError(
            f"reading {file.suffix} files needs the package {exc.name!r}: "
            "pip install 'torsionlab[formats]'",
            where=file,
        ) from None


def _open_by_suffix(file: Path) -> ReplayFile:
    suffix = file.suffix.lower()
    if suffix in _CAN_LOGS:
        from torsionlab.acquisition.replay.canlog import CanLogFile

        return CanLogFile(file)
    if suffix in (".mf4", ".mdf"):
        from torsionlab.acquisition.replay.mdf import MdfFile

        return MdfFile(file)
    if suffix == ".tdms":
        from torsionlab.acquisition.replay.tdms import TdmsReplay

        return TdmsReplay(file)
    if suffix in (".uff", ".unv"):
        from torsionlab.acquisition.replay.uff import UffFile

        return UffFile(file)
    if suffix == ".csv" and _is_python_can_csv(file):
        from torsionlab.acquisition.replay.canlog import CanLogFile

        return CanLogFile(file)
    if suffix in (".csv", ".tsv", ".txt"):
        from torsionlab.acquisition.replay.delimited import DelimitedFile

        return DelimitedFile(file)
    raise ConfigError(
        f"unknown replay format {suffix!r} "
        "(known: .asc .blf .trc .log .mf4 .mdf .tdms .uff .unv .csv .tsv .txt)",
        where=file,
    )
