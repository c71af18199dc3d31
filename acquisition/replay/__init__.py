"""Replay files: vendor exports, recorder files and CAN logs, read in chunks as typed data,
and the writers that export run files to the same formats.

One module per format, holding its reader and its writer side by side, each registered
by file name extension in a :class:`~torsionlab.acquisition.replay.registry.SuffixRegistry`
with its entry-point group:

:data:`READERS` (``torsionlab.replay``)
    A :class:`ReplayFile` class, or a factory taking the path.
:data:`CHANNEL_WRITERS` (``torsionlab.replay.channel_writers``)
    A :class:`ChannelWriter`: sampled channels (and encoder edges) of a run to a file.
:data:`CAN_LOG_WRITERS` (``torsionlab.replay.can_log_writers``)
    A :class:`CanLogWriter`: the frames of one CAN bus of a run to a log.

Other packages add formats in those groups, each entry named by the extension without
its dot (``xyz = "mypkg.xyz:XyzFile"``). :func:`open_replay` picks the reader;
:func:`torsionlab.acquisition.export.export_run` the writer. Each reader opens a
file, says what it holds (data channels, CAN frames) and its absolute start time
when the format records one, and reads a channel as a stream of (start time,
sample rate, samples) pieces or frames as structured arrays, so files larger
than memory are never loaded whole. Each writer writes through
:func:`torsionlab._files.atomic_output`: a failure leaves neither the output nor a
temporary file, and an existing file is replaced only when forced.

A channel is addressed by its name, by its column (1-based: the first column,
WAV channel or matrix column is 1), or both (a column of a named MATLAB matrix).
Files without a time base (a headerless text file without a time column) take
the sample rate the bench configuration gives.

=================== ================================= ========================= ===================
extension           format                            holds                     written from a run
=================== ================================= ========================= ===================
.asc .blf .trc .log Vector ASC/BLF, PCAN TRC, candump CAN frames                a CAN bus
.csv                python-can CSV (by its header)    CAN frames                a CAN bus
.mf4 .mdf           ASAM MDF 4 (asammdf)              channels, CAN frames      channels
.tdms               NI TDMS (npTDMS)                  channels (group/channel)  sampled channels
.uff .unv           UFF 58 (pyuff)                    records (name or index)
.csv .tsv .txt .dat delimited text                    columns (name or column)  sampled channels
.mat                MATLAB v4-v7 (scipy), v7.3 (h5py) variables, matrix columns
.wav                WAV PCM or float                  channels (by column)
=================== ================================= ========================= ===================

CAN logs are read and written by python-can, MDF 4 is written as ``.mf4`` and delimited
text as ``.csv`` (comma-separated, a ``time`` column first).
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

from torsionlab._attrs import epoch_of_utc
from torsionlab.acquisition.replay.registry import SuffixRegistry
from torsionlab.acquisition.replay.textlayout import TIME_UNITS
from torsionlab.acquisition.replay.timegrid import TimeAxis, snap_rate, uniform_rate
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import ConfigError, RunFileError, SourceError

__all__ = [
    "CAN_LOG_WRITERS",
    "CHANNEL_WRITERS",
    "CHUNK_SAMPLES",
    "READERS",
    "CanLogWriter",
    "ChannelInfo",
    "ChannelWriter",
    "ReplayFile",
    "SampledPiece",
    "TimeAxis",
    "chosen_channels",
    "edge_problem",
    "library_reports",
    "looks_like_edges",
    "memory_pieces",
    "needs_package",
    "open_replay",
    "snap_rate",
    "time_origin_epoch",
    "uniform_rate",
]

#: Samples (or frames) per piece read from a replay file.
CHUNK_SAMPLES = 1 << 20
#: Characters of a library's report quoted in a note.
_REPORT_CHARS = 160


class _Collector(logging.Handler):
    def __init__(self, reports: list[str]) -> None:
        super().__init__(logging.WARNING)
        self.reports = reports

    def emit(self, record: logging.LogRecord) -> None:
        self.reports.append(record.getMessage())


@contextlib.contextmanager
def library_reports(logger: str) -> Iterator[list[str]]:
    """Keep what a reading library reports off the terminal and collect it instead: the
    records of its ``logger`` and that logger's children (WARNING and above), Python
    warnings, and lines it prints. The list fills as they come (printed lines at the end).

    Wrap the library's calls only, never a ``yield`` (the logging state is global).

    Examples
    --------
    >>> import logging
    >>> with library_reports("vendor") as reports:
    ...     logging.getLogger("vendor.reader").warning("last segment is short")
    ...     print("block dump")
    >>> reports
    ['last segment is short', 'block dump']
    """
    reports: list[str] = []
    base = logging.getLogger(logger)
    family = [base] + [
        item
        for name, item in logging.Logger.manager.loggerDict.items()
        if name.startswith(f"{logger}.") and isinstance(item, logging.Logger)
    ]
    saved = [(item, item.handlers, item.propagate) for item in family]
    for item in family:  # the children's records reach the base, only the base's handler
        item.handlers, item.propagate = [], True
    base.handlers, base.propagate = [_Collector(reports)], False
    printed = io.StringIO()
    try:
        with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(printed):
            warnings.simplefilter("always")
            yield reports
    finally:
        for item, handlers, propagate in saved:
            item.handlers, item.propagate = handlers, propagate
    reports += [str(w.message) for w in caught]
    reports += [line for line in printed.getvalue().splitlines() if line.strip()]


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

    def note_reports(self, library: str, reports: Sequence[str]) -> None:
        """A note counting what a library reported while it read the file (see
        :func:`library_reports`), quoting the first report."""
        if reports:
            first = " ".join(reports[0].split())
            first = first if len(first) <= _REPORT_CHARS else first[: _REPORT_CHARS - 3] + "..."
            many = f"{len(reports)} problems" if len(reports) > 1 else "a problem"
            self.note(f"{library} reported {many} reading the file, the first: {first}")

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


_PACKAGE = "torsionlab.acquisition.replay"

#: Reader of each extension: a :class:`ReplayFile` class or factory taking the path.
READERS: SuffixRegistry[Callable[[Path], ReplayFile]] = SuffixRegistry(
    "torsionlab.replay",
    {
        **dict.fromkeys((".asc", ".blf", ".trc", ".log"), f"{_PACKAGE}.canlog:CanLogFile"),
        **dict.fromkeys((".mf4", ".mdf"), f"{_PACKAGE}.mdf:MdfFile"),
        ".tdms": f"{_PACKAGE}.tdms:TdmsReplay",
        **dict.fromkeys((".uff", ".unv"), f"{_PACKAGE}.uff:UffFile"),
        ".csv": f"{_PACKAGE}.delimited:open_csv",
        **dict.fromkeys((".tsv", ".txt", ".dat"), f"{_PACKAGE}.delimited:DelimitedFile"),
        ".mat": f"{_PACKAGE}.matlab:MatFile",
        ".wav": f"{_PACKAGE}.wav:WavFile",
    },
)


class ChannelWriter(Protocol):
    """Writes channels of a run to a file of its format: ``channels`` by name (every one
    the format holds when None), atomically, an existing file replaced only when ``force``;
    returns the path written."""

    def __call__(
        self,
        run: RunReader,
        path: str | os.PathLike[str],
        *,
        channels: Sequence[str] | None = None,
        force: bool = False,
    ) -> Path: ...


class CanLogWriter(Protocol):
    """Writes every frame of the CAN bus ``bus`` of a run to a log of its format,
    atomically, an existing file replaced only when ``force``; returns the path written."""

    def __call__(
        self, run: RunReader, bus: str, path: str | os.PathLike[str], *, force: bool = False
    ) -> Path: ...


#: Writer of sampled channels (and encoder edges) for each extension.
CHANNEL_WRITERS: SuffixRegistry[ChannelWriter] = SuffixRegistry(
    "torsionlab.replay.channel_writers",
    {
        ".mf4": f"{_PACKAGE}.mdf:export_mdf",
        ".tdms": f"{_PACKAGE}.tdms:export_tdms",
        ".csv": f"{_PACKAGE}.delimited:export_csv",
    },
)

#: Writer of a CAN bus's frames for each extension (python-can's writer of that extension;
#: not its MF4 writer, which dates the file by the wall clock, not by the frames).
CAN_LOG_WRITERS: SuffixRegistry[CanLogWriter] = SuffixRegistry(
    "torsionlab.replay.can_log_writers",
    dict.fromkeys((".asc", ".blf", ".csv", ".log", ".trc"), f"{_PACKAGE}.canlog:export_can_log"),
)


def time_origin_epoch(run: RunReader) -> float:
    """POSIX time (s) of a run's time 0 (0.0 when the run records no absolute time): the
    clock a writer gives a format that records one."""
    text = run.metadata.info.time_origin_utc
    if not text:
        return 0.0
    return epoch_of_utc(text)


def chosen_channels(
    available: Iterable[str], wanted: Sequence[str] | None, *, what: str, run: RunReader
) -> list[str]:
    """The channels a writer writes: ``wanted`` in its order (once each), or all
    ``available`` when None.

    Raises
    ------
    RunFileError
        If a wanted channel is not available, naming it, the run and what it holds
        (``what`` says of which kind: ``"sampled channel"``, ``"CAN bus"``).
    """
    names = list(available)
    if wanted is None:
        return names
    for name in wanted:
        if name not in names:
            held = ", ".join(names) or "none"
            raise RunFileError(f"no {what} {name!r} in the run (it holds: {held})", where=run.path)
    return list(dict.fromkeys(wanted))


def needs_package(exc: ImportError, *, doing: str, where: Path) -> ConfigError:
    """The error for a format whose package is not installed (``doing``: ``"reading"``)."""
    return ConfigError(
        f"{doing} {where.suffix} files needs the package {exc.name!r}: "
        "pip install 'torsionlab[formats]'",
        where=where,
    )


def open_replay(path: str | os.PathLike[str]) -> ReplayFile:
    """Open a replay file with the reader :data:`READERS` has for its extension (see the
    module documentation).

    Raises
    ------
    SourceError
        If the file is missing or cannot be read as its format.
    ConfigError
        If the extension is not a known format, or its reader's package is missing.
    """
    file = Path(path)
    if not file.exists():
        raise SourceError("replay file not found", where=file)
    if not file.is_file():  # a folder, FIFO or device: never opened (a FIFO would block)
        raise SourceError("not a regular file (a folder, FIFO or device)", where=file)
    suffix = file.suffix.lower()
    try:
        reader = READERS.get(suffix)
        if reader is None:
            known = " ".join(READERS.suffixes())
            raise ConfigError(f"unknown replay format {suffix!r} (known: {known})", where=file)
        return reader(file)
    except ImportError as exc:
        raise needs_package(exc, doing="reading", where=file) from None
