"""Delimited text (CSV, TSV, TXT, DAT): columns of numbers, with or without header and time.

The layout (separator, decimal mark, comment lines and free text before the
header, a unit row, quotes, trailing delimiters) is found by
:mod:`~torsionlab.acquisition.replay.textlayout`. A channel is a column, named by
its header or by its 1-based position (``replay = { column = 2 }``; a headerless
file has only positions).

A column's name is its header text, stripped, a bracketed unit included
(``"Beschl. [m/s²]"``); a binding may leave the unit out (``"Beschl."``) where that
names one column.

The time column is the first whose name is ``time``, ``t``, ``timestamp``, ``t_s``,
``t_ms`` or starts with ``time`` (any case, ``"Time [s]"``), or whose unit is a time
unit (``s``, ``ms``, ``us``), in a file of two or more columns with a header; its
values are converted to s and fitted to a uniform grid within their rounding, a
forward jump starting a new piece (:mod:`~torsionlab.acquisition.replay.timegrid`).
Without one (a headerless file, or no such name), the sample rate is the sensor's
``fs`` and the first row is at t = 0. A one-column file is a channel, never a time
column; read as an encoder's edges, its values are edge times (converted to s when
its unit says ms or us).

The file is read in blocks of whole lines; every row is checked to have the
data's field count (a ragged row is an error naming its line) and to hold
numbers (text is an error naming the line and the column; empty fields and
``nan`` are NaN), and parsed by pandas. Memory does not grow with the file.

A ``.csv`` file whose first line is python-can's CSV header is a CAN log
(:func:`open_csv`). :func:`export_csv` writes sampled channels of one sample rate,
start and length beside a ``time`` column (s, run time), comma-separated with a
header line, as this reader reads them back.
"""

from __future__ import annotations

import io
import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from torsionlab._files import atomic_output, check_output
from torsionlab.acquisition.replay import (
    CHUNK_SAMPLES,
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    TimeAxis,
    chosen_channels,
    edge_problem,
    looks_like_edges,
    uniform_rate,
)
from torsionlab.acquisition.replay.canlog import CanLogFile, is_python_can_csv
from torsionlab.acquisition.replay.textlayout import ragged, sniff_layout, split_fields
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import RunFileError, SourceError

__all__ = ["DelimitedFile", "export_csv", "open_csv"]

_IS_SPACE = np.zeros(256, bool)
_IS_SPACE[[ord(" "), ord("\t"), ord("\r"), ord("\n"), 0]] = True


class DelimitedFile(ReplayFile):
    """A delimited text file.

    Attributes
    ----------
    layout : TextLayout
        Separator, decimal mark, header, units and time column as found in the file.
    """

    has_channels = True
    by_column = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.layout = sniff_layout(path)
        names, time = self.layout.names, self.layout.time_index
        self.time_column = names[time] if names is not None and time is not None else None

    # -- addressing ---------------------------------------------------------------------

    def channels(self) -> list[str]:
        names = self.layout.names or ()
        return [n for k, n in enumerate(names) if n and k != self.layout.time_index]

    def _named(self, name: str) -> list[int]:
        """0-based indices of the columns a name binds: those whose header is the name, else
        those whose header less its bracketed unit is (``"Beschl."`` for ``"Beschl. [m/s²]"``)."""
        names = self.layout.names
        if names is None or not name:
            return []
        exact = [k for k, n in enumerate(names) if n == name.strip()]
        if exact:
            return exact
        return [k for k in range(len(names)) if self.layout.bare_name(k) == name.strip()]

    def _index(self, name: str, column: int | None) -> int | None:
        """0-based index of the column a binding names, None when the file has none such."""
        if column is not None:
            if not 1 <= column <= self.layout.n_columns:
                return None
            if name and column - 1 not in self._named(name):
                return None
            return column - 1
        named = self._named(name)
        return named[0] if len(named) == 1 else None

    def _unique_name(self, index: int) -> str:
        """A column's name when it names that column alone, else ""."""
        names = self.layout.names
        if names is None or names.count(names[index]) != 1:
            return ""
        return names[index]

    def holds(self, name: str, column: int | None = None) -> bool:
        return self._index(name, column) is not None

    def missing(self, name: str, sensor: str, column: int | None = None) -> SourceError:
        n, names = self.layout.n_columns, self.layout.names
        if column is not None and not 1 <= column <= n:
            message = f"column {column} of sensor {sensor!r} is out of range (the file has {n})"
        elif column is not None:
            actual = names[column - 1] if names is not None else "unnamed"
            message = f"column {column} of sensor {sensor!r} is {actual!r}, not {name!r}"
        elif names is None:
            message = (
                f"the file has no header, so no channel {name!r}: bind sensor {sensor!r} by "
                f"column, replay = {{ column = N }} with N in 1-{n}"
            )
        elif len(self._named(name)) > 1:
            message = (
                f"{len(self._named(name))} columns are named {name!r}: bind sensor {sensor!r} "
                "by replay.column"
            )
        else:
            return super().missing(name, sensor)
        return SourceError(message, where=self.path)

    # -- reading ------------------------------------------------------------------------

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        index = self._index(name, column)
        if index is None:
            raise self.missing(name, sensor, column)
        time = self.layout.time_index
        if time is None or time == index:
            if fs is None:
                raise self.no_rate(sensor)
            done = 0
            for values, _ in self._blocks([index]):
                yield SampledPiece(done / fs, fs, values[:, 0])
                done += values.shape[0]
            return
        scale = self.layout.seconds_per_unit(time) or 1.0
        axis = TimeAxis(where=self.path, label=self._time_label, sensor=sensor)
        for values, lines in self._blocks([time, index]):
            for span in axis.split(values[:, 0] * scale, lines=lines):
                assert axis.fs is not None
                yield SampledPiece(span.t0, axis.fs, values[span.start : span.stop, 1])
        self.note_gaps(axis)

    @property
    def _time_label(self) -> str:
        return f"time column {self.time_column!r}"

    def sample_place(self, name: str, column: int | None, index: int) -> str:
        """The line of a channel's 0-based sample ``index`` (``line 12``)."""
        done = 0
        for _, lines in self._blocks(None):
            if index < done + lines.size:
                return f"line {int(lines[index - done])}"
            done += lines.size
        return super().sample_place(name, column, index)

    def read_values(
        self, name: str, *, sensor: str, column: int | None = None
    ) -> Iterator[np.ndarray]:
        """A column's values in pieces; in s when its unit is a time unit (edge times)."""
        index = self._index(name, column)
        if index is None:
            raise self.missing(name, sensor, column)
        scale = self.layout.seconds_per_unit(index) or 1.0
        for values, _ in self._blocks([index]):
            yield values[:, 0] * scale if scale != 1.0 else values[:, 0]

    def _blocks(self, columns: list[int] | None) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        """The data rows in blocks of whole lines: the values of ``columns`` (rows x columns;
        with ``columns=None`` an empty array) and the line number of each row."""
        block_bytes = max(1 << 12, CHUNK_SAMPLES * 2)
        line = self.layout.data_line
        carry = b""
        with self.path.open("rb") as f:
            f.seek(self.layout.data_offset)
            while True:
                chunk = f.read(block_bytes)
                data = carry + chunk
                if not data:
                    return
                if chunk:
                    cut = data.rfind(b"\n") + 1
                    if cut == 0:
                        carry = data
                        continue
                    block, carry = data[:cut], data[cut:]
                else:
                    block, carry = data, b""
                row_lines, n_lines = self._row_lines(block, line)
                if row_lines.size:
                    if columns is None:
                        yield np.empty((row_lines.size, 0)), row_lines
                    else:
                        yield self._parse(block, columns, row_lines), row_lines
                line += n_lines
                if not chunk:
                    return

    def _row_lines(self, block: bytes, first_line: int) -> tuple[np.ndarray, int]:
        """Line numbers of the rows (non-blank lines) of a block, and its number of lines.

        Raises
        ------
        SourceError
            If a row has another number of fields than the data (naming the line).
        """
        buf = np.frombuffer(block, np.uint8)
        if not buf.size:
            return np.empty(0, np.int64), 0
        # line k is buf[starts[k]:starts[k + 1]], its newline included
        starts = np.flatnonzero(buf[:-1] == 10) + 1
        starts = np.concatenate([[0], starts])
        space = _IS_SPACE[buf]
        rows = np.add.reduceat(~space, starts, dtype=np.int64) > 0
        separator = self.layout.separator
        if b'"' in block:  # a quoted field may hold the separator
            lines = block.decode("utf-8", errors="replace").split("\n")[: starts.size]
            counts = np.array([len(split_fields(x.rstrip("\r"), separator)) for x in lines])
        elif separator == " ":
            field_start = ~space & np.concatenate([[True], space[:-1]])
            counts = np.add.reduceat(field_start, starts, dtype=np.int64)
        else:
            counts = np.add.reduceat(buf == ord(separator), starts, dtype=np.int64) + 1
        allowed = (self.layout.n_fields, self.layout.n_columns)
        bad = rows & ~np.isin(counts, allowed)
        if bad.any():
            k = int(np.argmax(bad))
            raise ragged(
                int(counts[k]), self.layout.n_fields, where=f"{self.path}: line {first_line + k}"
            )
        return first_line + np.flatnonzero(rows), int(starts.size)

    def _parse(self, block: bytes, columns: list[int], row_lines: np.ndarray) -> np.ndarray:
        import pandas as pd

        wanted = sorted(set(columns))
        options = {
            "sep": r"\s+" if self.layout.separator == " " else self.layout.separator,
            "header": None,
            "usecols": wanted,
            "decimal": self.layout.decimal,
            "skipinitialspace": True,
            "skip_blank_lines": True,
            "engine": "c",
            "encoding": "utf-8",
            "encoding_errors": "replace",
        }
        error: SourceError | None = None
        try:
            frame = pd.read_csv(io.BytesIO(block), dtype=np.float64, **options)
        except pd.errors.ParserError as exc:
            error = SourceError(
                f"cannot read the rows: {exc}", where=f"{self.path}: line {row_lines[0]}"
            )
        except ValueError:  # a field that is not a number
            as_text = pd.read_csv(io.BytesIO(block), dtype=str, **options)
            error = self._text_error(as_text, row_lines)
        if error is not None:
            raise error
        if len(frame) != row_lines.size:
            raise SourceError(
                f"{len(frame)} rows parsed from {row_lines.size} lines",
                where=f"{self.path}: line {row_lines[0]}",
            )
        return np.column_stack([frame[c].to_numpy(np.float64) for c in columns])

    def _text_error(self, frame: object, row_lines: np.ndarray) -> SourceError:
        """The error naming the first field of a block that is not a number."""
        import pandas as pd

        assert isinstance(frame, pd.DataFrame)
        names = self.layout.names
        for row, values in enumerate(frame.itertuples(index=False)):
            for column, value in zip(frame.columns, values, strict=True):
                if isinstance(value, str):
                    try:
                        float(value.replace(self.layout.decimal, "."))
                    except ValueError:
                        label = f" ({names[column]!r})" if names is not None else ""
                        return SourceError(
                            f"column {column + 1}{label} holds text {value!r} among numbers",
                            where=f"{self.path}: line {row_lines[row]}",
                        )
        return SourceError("holds text among numbers", where=self.path)

    # -- what the file holds --------------------------------------------------------------

    def list_channels(self) -> list[ChannelInfo]:
        """The columns (the time column aside), the rate and edge lists judged from the first
        block of rows: a one-column file is an edge list when its name says ``edge`` or its
        values increase (see :func:`looks_like_edges`)."""
        layout = self.layout
        rows = sum(lines.size for _, lines in self._blocks(None))
        time = layout.time_index
        fs = None
        if time is not None:
            first, lines = next(self._blocks([time]))
            t = first[:, 0] * (layout.seconds_per_unit(time) or 1.0)
            fs = uniform_rate(t, where=self.path, label=self._time_label, lines=lines)
        edges, problem = False, ""
        if layout.n_columns == 1:
            head, lines = next(self._blocks([0]))
            named = layout.names is not None and "edge" in layout.names[0].lower()
            edges = looks_like_edges(head[:, 0], named=named)
            bad = edge_problem(head[:, 0]) if edges else None
            if bad is not None:
                problem = f"edge times do not increase at line {lines[bad]}"
        return [
            ChannelInfo(
                name=self._unique_name(k),
                column=k + 1,
                fs=None if edges else fs,
                unit=layout.units[k] or layout.time_unit(k),
                length=rows,
                edges=edges,
                problem=problem,
            )
            for k in range(layout.n_columns)
            if k != time
        ]

    def describe(self) -> str:
        layout = self.layout
        decimal = ", decimal comma" if layout.decimal == "," else ""
        time = (
            f"time column {self.time_column!r}"
            if self.time_column is not None
            else "no time column"
        )
        columns = (
            "one column"
            if layout.n_columns == 1
            else f"{layout.n_columns} columns separated by {layout.separator_name}"
        )
        header = "no header" if layout.names is None else layout.preamble
        return f"delimited text ({columns}{decimal}; {header}; {time})"


def open_csv(path: Path) -> ReplayFile:
    """A ``.csv`` file: python-can's CAN log when its first line is that format's header,
    else delimited text."""
    return CanLogFile(path) if is_python_can_csv(path) else DelimitedFile(path)


def export_csv(
    run: RunReader,
    path: str | os.PathLike[str],
    *,
    channels: Sequence[str] | None = None,
    force: bool = False,
) -> Path:
    """Write sampled channels (``channels`` by name, all when None) of one sample rate,
    start and length beside a ``time`` column (s), one row per sample.

    Raises
    ------
    RunFileError
        If ``path`` exists and ``force`` is false, a channel is not a sampled channel of
        the run, the channels differ in rate, start or length, or the place cannot be
        written (see :func:`torsionlab._files.atomic_output`).
    """
    check_output(path, force=force)
    names = chosen_channels(run.sampled, channels, what="sampled channel", run=run)
    blocks = [run.sampled[name].read() for name in names]
    if len({(b.fs, b.samples.size, b.t0) for b in blocks}) != 1:
        raise RunFileError(
            "CSV export needs channels of one sample rate, start and length", where=path
        )
    columns = np.column_stack([blocks[0].times(), *(b.samples.astype(np.float64) for b in blocks)])
    header = ",".join(["time", *names])
    with atomic_output(path, force=force) as file:
        np.savetxt(file, columns, delimiter=",", header=header, comments="", fmt="%.17g")
    return Path(path)
