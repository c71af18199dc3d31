"""Replay files: vendor exports, recorder files and CAN logs, read in chunks as typed data.

One module per format, registered by file name extension (:data:`FORMATS`; other
packages add formats in the ``torsionlab.replay`` entry-point group, named by the
extension without its dot, e.g. ``xyz = "mypkg.xyz:XyzFile"``). Each reader opens a
file, says what it holds (data channels, CAN frames) and its absolute start time
when the format records one, and reads a channel as a stream of (start time,
sample rate, samples) pieces or frames as structured arrays, so files larger
than memory are never loaded whole. :func:`open_replay` picks the reader.

A channel is addressed by its name, by its column (1-based: the first column,
WAV channel or matrix column is 1), or both (a column of a named MATLAB matrix).
Files without a time base (a headerless text file without a time column) take
the sample rate the bench configuration gives.

================== ===================================== ==================================
extension           format                                holds
================== ===================================== ==================================
.asc .blf .trc      Vector ASC/BLF, PCAN TRC (python-can) CAN frames
.log                candump log (python-can)              CAN frames
.csv                python-can CSV log (by its header)    CAN frames
.mf4 .mdf           ASAM MDF 4 (asammdf)                  channels; CAN bus logging frames
.tdms               NI TDMS (npTDMS)                      channels (``group/channel``)
.uff .unv           Universal File Format 58 (pyuff)      records (by name or index)
.csv .tsv .txt .dat delimited text                        columns (by name or column)
.mat                MATLAB v4/v5/v7 (scipy), v7.3 (h5py)  variables, matrix columns
.wav                WAV PCM or float                      channels (by column)
================== ===================================== ==================================
"""

from __future__ import annotations

import importlib
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np

from torsionlab.acquisition.replay.textlayout import TIME_UNITS
from torsionlab.acquisition.replay.timegrid import TimeAxis, snap_rate, uniform_rate
from torsionlab.errors import ConfigError, SourceError

__all__ = [
    "CHUNK_SAMPLES",
    "FORMATS",
    "ChannelInfo",
    "ReplayFile",
    "SampledPiece",
    "TimeAxis",
    "edge_problem",
    "looks_like_edges",
    "memory_pieces",
    "open_replay",
    "register_format",
    "snap_rate",
    "uniform_rate",
]

#: Samples (or frames) per piece read from a replay file.
CHUNK_SAMPLES = 1 << 20


@dataclass(frozen=True)
class SampledPiece:
    """A contiguous piece of a channel: start time (s, the file's own clock), rate (Hz), samples."""

    t0: float
    fs: float
    samples: np.ndarray


@dataclass(frozen=True)
class ChannelInfo:
    """What a file says about one of its channels (``torsionlab import --list``).

    Attributes
    ----------
    name : str
        The name a ``replay.channel`` binding gives (empty when the file names none).
    column : int or None
        The 1-based column a ``replay.column`` binding gives, where the format
        addresses channels by position (text columns, WAV channels, matrix columns).
    fs : float or None
        Sample rate (Hz), None when the file has no time base.
    unit : str
        Unit the file gives (empty when none).
    length : int or None
        Samples (or values), None when not known without reading the channel.
    edges : bool
        True when the values are event times (an encoder's edge list), not samples; they
        are read in s (converted when ``unit`` is ``ms`` or ``us``).
    in_matrix : bool
        True for a column of a named matrix (MATLAB): bound by name and column.
    problem : str
        Why the channel cannot be imported as it stands (empty when nothing is known
        against it): a time vector that does not match it, edge times that go back.
    """

    name: str
    column: int | None = None
    fs: float | None = None
    unit: str = ""
    length: int | None = None
    edges: bool = False
    in_matrix: bool = False
    problem: str = ""

    @property
    def values_text(self) -> str:
        """What the values are, as ``--list`` shows them: ``samples``, ``edge times``, with
        the conversion to s (``edge times, ms -> s``) and any problem."""
        text = "samples"
        if self.edges:
            unit = self.unit.lower()
            converted = unit in TIME_UNITS and TIME_UNITS[unit] != 1.0
            text = f"edge times, {self.unit} -> s" if converted else "edge times in s"
        return f"{text} ({self.problem})" if self.problem else text

    @property
    def binding(self) -> tuple[str, int | None]:
        """The ``replay.channel`` and ``replay.column`` that bind the channel."""
        if self.name and not self.in_matrix:
            return self.name, None
        return self.name, self.column

    @property
    def label(self) -> str:
        """The channel as a table shows it: its name, its column, or both."""
        if self.in_matrix:
            return f"{self.name} column {self.column}"
        return self.name or f"column {self.column}"


class ReplayFile(ABC):
    """An open replay file.

    Attributes
    ----------
    path : Path
    start_epoch : float or None
        POSIX time of the file's time 0, when the format records an absolute clock.
    notes : list of str
        What the import should report about the file without refusing it (a truncated
        WAV read as far as it goes, a time column with a gap), each ending in the file.
    """

    has_frames = False
    has_channels = False
    #: True where channels are addressed by column (``replay.column``).
    by_column = False

    def __init__(self, path: Path) -> None:
        self.path = path
        self.start_epoch: float | None = None
        self.notes: list[str] = []

    def note(self, message: str) -> None:
        """Add a note (once: several sensors may read the same channel)."""
        text = f"{message} ({self.path})"
        if text not in self.notes:
            self.notes.append(text)

    def note_gaps(self, axis: TimeAxis) -> None:
        """A note for each gap of a time axis read to its end."""
        for before, after in axis.gaps:
            self.note(
                f"{axis.label} jumps from t = {before:.9g} s to {after:.9g} s: the samples "
                "after it are a new segment"
            )

    def sample_place(self, name: str, column: int | None, index: int) -> str:
        """Where the 0-based sample ``index`` of a channel is in the file, as errors name it
        (``sample 5``; text files: ``line 12``)."""
        return f"sample {index + 1}"

    def channels(self) -> list[str]:
        """Names of the data channels (empty for CAN logs and unnamed columns)."""
        return []

    def list_channels(self) -> list[ChannelInfo]:
        """Every data channel with what the file says of it (rate, unit, length where known)."""
        return [ChannelInfo(name) for name in self.channels()]

    def holds(self, name: str, column: int | None = None) -> bool:
        """True if the file holds the channel a binding names (by name and/or column)."""
        return column is None and name in self.channels()

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        """Pieces of a data channel, in time order.

        Parameters
        ----------
        name, column
            The channel, as :meth:`holds` takes it.
        sensor : str
            The sensor it is read for (named in errors).
        fs : float, optional
            Sample rate (Hz) of files without a time base (from the configuration).

        Raises
        ------
        SourceError
            If the channel is absent, or its time axis is not uniform and increasing.
        ConfigError
            If the file has no time base and ``fs`` is not given.
        """
        raise SourceError(f"holds no data channels (sensor {sensor!r})", where=self.path)

    def read_values(
        self, name: str, *, sensor: str, column: int | None = None
    ) -> Iterator[np.ndarray]:
        """The values of a channel, in pieces, whatever its time base (encoder edge times)."""
        # the rate given only stands in for a missing time base: the values are what count
        for piece in self.read_channel(name, sensor=sensor, column=column, fs=1.0):
            yield piece.samples

    def frames(self, bus_channel: str = "") -> Iterator[np.ndarray]:
        """Raw CAN frames (times relative to ``start_epoch``), in pieces; only those of the
        logger's bus ``bus_channel`` (as the log names it: ``"1"``, ``"can0"``) when given."""
        raise SourceError("holds no CAN frames", where=self.path)

    def missing(self, name: str, sensor: str, column: int | None = None) -> SourceError:
        """The error for a channel the configuration names but the file lacks."""
        if column is not None and not self.by_column:
            return SourceError(
                f"the file names its channels: bind sensor {sensor!r} with replay.channel, "
                "not replay.column",
                where=self.path,
            )
        names = self.channels()
        listed = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        return SourceError(
            f"channel {name!r} of sensor {sensor!r} is not in the file "
            f"(channels: {listed or 'none'})",
            where=self.path,
        )

    def no_rate(self, sensor: str) -> ConfigError:
        """The error for a file without a time base read for a sensor without ``fs``."""
        return ConfigError(
            f"the file has no time base and sensor {sensor!r} no fs: set fs (Hz) in its "
            "[[sensor]] entry",
            where=self.path,
        )

    def close(self) -> None:  # noqa: B027 - most formats hold nothing open
        """Release the file."""

    @abstractmethod
    def describe(self) -> str:
        """One line saying what the file holds."""


def looks_like_edges(values: np.ndarray, *, named: bool) -> bool:
    """True when a channel's values read as edge times: its name says so (``named``), or
    its finite values increase at nearly every step (99 %, of 3 or more: a glitch or two
    in an edge list does not make it a signal; a sampled signal rises about half the time).
    """
    finite = values[np.isfinite(values)]
    if named or finite.size < 3:
        return named
    return bool(np.count_nonzero(np.diff(finite) > 0) >= 0.99 * (finite.size - 1))


def edge_problem(values: np.ndarray, *, before: float | None = None) -> int | None:
    """The 0-based index of the first finite value that does not exceed the finite value
    before it (``before``: the last of the previous piece), None when all increase."""
    finite = np.flatnonzero(np.isfinite(values))
    if finite.size == 0:
        return None
    kept = values[finite]
    joined = kept if before is None else np.concatenate([[before], kept])
    bad = np.flatnonzero(np.diff(joined) <= 0)
    if bad.size == 0:
        return None
    return int(finite[bad[0] + (1 if before is None else 0)])


def memory_pieces(samples: np.ndarray, *, t0: float, fs: float) -> Iterator[SampledPiece]:
    """An array already in memory as pieces of :data:`CHUNK_SAMPLES` samples (float64)."""
    for start in range(0, samples.size, CHUNK_SAMPLES):
        piece = np.asarray(samples[start : start + CHUNK_SAMPLES], dtype=np.float64)
        yield SampledPiece(t0 + start / fs, fs, piece)


_PYTHON_CAN_CSV_HEADER = "timestamp,arbitration_id,extended,remote,error,dlc,data"
_PACKAGE = "torsionlab.acquisition.replay"

#: Reader of each extension: a class or factory taking the path, or ``"module:name"``.
FORMATS: dict[str, str | Callable[[Path], ReplayFile]] = {
    **dict.fromkeys((".asc", ".blf", ".trc", ".log"), f"{_PACKAGE}.canlog:CanLogFile"),
    **dict.fromkeys((".mf4", ".mdf"), f"{_PACKAGE}.mdf:MdfFile"),
    ".tdms": f"{_PACKAGE}.tdms:TdmsReplay",
    **dict.fromkeys((".uff", ".unv"), f"{_PACKAGE}.uff:UffFile"),
    **dict.fromkeys((".csv", ".tsv", ".txt", ".dat"), f"{_PACKAGE}.delimited:DelimitedFile"),
    ".mat": f"{_PACKAGE}.matlab:MatFile",
    ".wav": f"{_PACKAGE}.wav:WavFile",
}
_plugins_loaded = False


def register_format(suffix: str, reader: str | Callable[[Path], ReplayFile]) -> None:
    """Register the reader of an extension (``".xyz"``): a class or factory taking the
    path, or ``"module:name"`` imported when a file of that kind is first opened."""
    if not suffix.startswith(".") or len(suffix) < 2:
        raise ValueError(f"{suffix=} must be an extension such as '.xyz'")
    FORMATS[suffix.lower()] = reader


def _reader(suffix: str) -> Callable[[Path], ReplayFile] | None:
    global _plugins_loaded
    if suffix not in FORMATS and not _plugins_loaded:
        _plugins_loaded = True
        for point in entry_points(group="torsionlab.replay"):
            FORMATS.setdefault(f".{point.name.lower().lstrip('.')}", point.value)
    reader = FORMATS.get(suffix)
    if isinstance(reader, str):
        module, _, name = reader.partition(":")
        reader = getattr(importlib.import_module(module), name)
    return reader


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
        If the extension is not a known format, or its reader's package is missing.
    """
    file = Path(path)
    if not file.is_file():
        raise SourceError("replay file not found", where=file)
    suffix = file.suffix.lower()
    try:
        if suffix == ".csv" and _is_python_can_csv(file):
            from torsionlab.acquisition.replay.canlog import CanLogFile

            return CanLogFile(file)
        reader = _reader(suffix)
        if reader is None:
            known = " ".join(sorted(FORMATS))
            raise ConfigError(f"unknown replay format {suffix!r} (known: {known})", where=file)
        return reader(file)
    except ImportError as exc:
        raise ConfigError(
            f"reading {file.suffix} files needs the package {exc.name!r}: "
            "pip install 'torsionlab[formats]'",
            where=file,
        ) from None
