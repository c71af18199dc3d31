"""The layout of a delimited text export: separator, decimal mark, preamble, header, unit row.

Exports from loggers and analysers put comment lines (``#``, ``%``, ``//``) or
free text (a title, the start time, the rate) before the header, a unit row
under it (``s;V;m/s^2`` or ``[s];[V]``), quotes around names, a delimiter at the
end of every row, a decimal comma, blank lines at the end, or nothing but
numbers. :func:`sniff_layout` finds the layout from the file's first 256 KiB:

1. the separator (tab, ``;``, ``,`` or runs of spaces) and the decimal mark are
   those under which the last rows are numbers with one field count (ties: the
   one under which the line above the numbers has that count too, then more
   fields, then tab, ``;``, ``,``, spaces);
2. the data start at the first row of numbers; every row from there on must have
   that field count and hold numbers (or NaN spellings, or nothing);
3. above the data, the nearest line with the data's field count is the header
   (or, when none is, a comment line such as numpy's ``# t,acc``); when the
   nearest is a row of units and the line above it also has the count, that
   one is the header and the units are kept per column;
4. a file whose first rows are numbers has no header.

The unit of a column is that of the unit row, else the one in brackets at the
end of its name (``Time [ms]``, ``Acc (m/s^2)``).
"""

from __future__ import annotations

import codecs
import csv
import os
import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from torsionlab.errors import SourceError

__all__ = [
    "TIME_UNITS",
    "TextLayout",
    "is_time_name",
    "ragged",
    "sniff_layout",
    "split_fields",
]

_HEAD_BYTES = 1 << 18
_TAIL_ROWS = 20
_SEPARATORS = ("\t", ";", ",", " ")  # " " stands for runs of whitespace; order breaks ties
_SEPARATOR_NAMES = {"\t": "tab", ";": "';'", ",": "','", " ": "spaces"}
_COMMENT_MARKS = ("#", "%", "//")
#: Spellings of a missing value that pandas reads as NaN (case matters).
_MISSING = {
    "", "nan", "NaN", "-nan", "-NaN", "NA", "N/A", "n/a", "#N/A", "#NA", "NULL", "null",
    "None", "<NA>",
}  # fmt: skip
_INFINITE = re.compile(r"[+-]?inf(inity)?", re.IGNORECASE)
_NUMBER = {
    ".": re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"),
    ",": re.compile(r"[+-]?(?:\d+(?:,\d*)?|,\d+)(?:[eE][+-]?\d+)?"),
}
#: Time units and their factor to s.
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "μs": 1e-6}
_UNIT_WORDS = {
    "s", "sec", "ms", "us", "µs", "μs", "min", "h", "hz", "khz", "v", "mv", "uv", "µv", "kv",
    "a", "ma", "g", "m", "mm", "um", "µm", "μm", "cm", "km", "n", "kn", "nm", "pa", "kpa", "mpa",
    "bar", "mbar", "psi", "rad", "mrad", "deg", "°", "rpm", "rev", "c", "°c", "degc", "k", "°f",
    "w", "kw", "db", "dba", "%", "-", "ohm", "lb", "lbf", "ft", "in", "counts", "count", "fs",
}  # fmt: skip
_UNIT_JOINERS = re.compile(r"[/*·.^ \-]|\d|[²³]")
_STRAY_COMMA = re.compile(r"(?<!\d),|,(?!\d)")
_BRACKETED = re.compile(r"^\s*[\[(](.*)[\])]\s*$")
_NAME_UNIT = re.compile(r"[\[(]([^\[\]()]*)[\])]\s*$")
_TIME_SUFFIX = re.compile(r"[_ ](s|ms|us)$", re.IGNORECASE)


@dataclass(frozen=True)
class TextLayout:
    """How a delimited text file is laid out.

    Attributes
    ----------
    separator : str
        ``"\\t"``, ``";"``, ``","``, or ``" "`` for runs of whitespace.
    decimal : str
        ``"."`` or ``","``.
    n_fields : int
        Fields per data row, an empty one after a trailing delimiter included.
    n_columns : int
        Columns that hold data (``n_fields`` less a trailing empty field).
    names : tuple of str, or None
        The header's column names; None for a file without a header.
    units : tuple of str
        Unit of each column ("" when the file gives none).
    time_index : int or None
        0-based index of the time column, None when there is none.
    data_offset : int
        Byte offset of the first data row.
    data_line : int
        1-based line number of the first data row.
    preamble : str
        What precedes the data: ``"header"``, ``"header + unit row"``, ``"none"``.
    encoding : str
        ``"utf-8"`` (with or without byte-order mark), else ``"cp1252"``.
    """

    separator: str
    decimal: str
    n_fields: int
    n_columns: int
    names: tuple[str, ...] | None
    units: tuple[str, ...]
    time_index: int | None
    data_offset: int
    data_line: int
    preamble: str
    encoding: str

    @property
    def separator_name(self) -> str:
        return _SEPARATOR_NAMES[self.separator]

    def time_unit(self, index: int) -> str:
        """A column's time unit as the file writes it (``"ms"``: from its unit, else from a
        name ending in ``_s``, ``_ms``, ``_us``), "" when it has none."""
        unit = self.units[index]
        if unit.lower() in TIME_UNITS:
            return unit
        if self.names is not None and (match := _TIME_SUFFIX.search(self.names[index])):
            return match.group(1)
        return ""

    def seconds_per_unit(self, index: int) -> float | None:
        """The factor from a column's values to s when its unit is a time unit, else None."""
        unit = self.time_unit(index).lower()
        return TIME_UNITS[unit] if unit else None

    def bare_name(self, index: int) -> str:
        """A column's name without a unit in brackets at its end (``"Beschl. [m/s²]"`` ->
        ``"Beschl."``); "" for a file without a header."""
        if self.names is None:
            return ""
        return _NAME_UNIT.sub("", self.names[index]).strip()


def is_time_name(name: str) -> bool:
    """True for names of a time column: ``t``, ``time``, ``timestamp``, ``t_s``, ``t_ms``,
    and any name starting with ``time`` (``"Time [s]"``)."""
    lowered = name.strip().lower()
    return lowered in ("t", "time", "timestamp", "t_s", "t_ms", "t_us") or lowered.startswith(
        "time"
    )


def split_fields(line: str, separator: str) -> list[str]:
    """The stripped fields of one line (quotes removed)."""
    if separator == " ":
        return [f.strip('"') for f in line.split()]
    if '"' in line:
        fields = next(csv.reader([line], delimiter=separator, skipinitialspace=True), [])
    else:
        fields = line.split(separator)
    return [f.strip().strip('"').strip() for f in fields]


def ragged(count: int, expected: int, *, where: str) -> SourceError:
    """The error for a row of ``count`` fields among rows of ``expected``."""
    plural = "" if count == 1 else "s"
    return SourceError(
        f"ragged rows: a row of {count} field{plural} among rows of {expected}", where=where
    )


def _is_number(field: str, decimal: str) -> bool:
    return (
        field in _MISSING
        or _NUMBER[decimal].fullmatch(field) is not None
        or _INFINITE.fullmatch(field) is not None
    )


def _numeric(fields: list[str], decimal: str) -> bool:
    """True for a row of numbers (missing values allowed, at least one number)."""
    return all(_is_number(f, decimal) for f in fields) and any(f not in _MISSING for f in fields)


def _unit_like(field: str) -> bool:
    if not field or _BRACKETED.match(field):
        return True
    parts = [p for p in _UNIT_JOINERS.split(field.lower()) if p]
    return all(p in _UNIT_WORDS for p in parts)


def _unit(field: str) -> str:
    match = _BRACKETED.match(field)
    return (match.group(1) if match else field).strip()


def _is_comment(text: str) -> bool:
    return text.lstrip().startswith(_COMMENT_MARKS)


def _uncomment(text: str) -> str:
    stripped = text.lstrip()
    for mark in _COMMENT_MARKS:
        if stripped.startswith(mark):
            return stripped[len(mark) :].strip()
    return stripped


@dataclass
class _Lines:
    """The head of a file as lines: byte offset of each line and its text."""

    offsets: list[int]
    texts: list[str]
    encoding: str


def _read_head(path: Path) -> _Lines:
    try:
        size = os.path.getsize(path)
        with path.open("rb") as f:
            raw = f.read(_HEAD_BYTES)
    except OSError as exc:
        raise SourceError(f"cannot read the file: {exc.strerror}", where=path) from None
    if not raw.strip(b" \t\r\n\x00"):
        raise SourceError("empty file: no rows of numbers", where=path)
    start = len(codecs.BOM_UTF8) if raw.startswith(codecs.BOM_UTF8) else 0
    if size > len(raw):  # drop the line the head cuts
        cut = raw.rfind(b"\n")
        if cut < start:
            raise SourceError(f"a line longer than {_HEAD_BYTES} bytes", where=path)
        raw = raw[: cut + 1]
    try:  # UTF-8, else the Windows code page most Windows exports are written in
        raw[start:].decode("utf-8")
        encoding = "utf-8"
    except UnicodeDecodeError:
        encoding = "cp1252"
    offsets, texts = [], []
    position = start
    for line in raw[start:].split(b"\n"):
        offsets.append(position)
        texts.append(line.decode(encoding, errors="replace").rstrip("\r"))
        position += len(line) + 1
    if texts and not texts[-1].strip():
        offsets.pop()
        texts.pop()
    return _Lines(offsets, texts, encoding)


@dataclass(frozen=True)
class _Candidate:
    separator: str
    decimal: str
    n_fields: int
    n_columns: int  # n_fields less an empty field after a trailing delimiter
    start: int  # index of the first data line
    matching: int  # of the last rows, those that are numbers with this field count
    header_fits: bool

    @property
    def score(self) -> tuple[int, bool, int, int]:
        return (
            self.matching,
            self.header_fits,
            self.n_fields,
            -_SEPARATORS.index(self.separator),
        )


def _content_lines(lines: _Lines) -> list[int]:
    """Indices of the lines that are neither blank nor comments."""
    return [i for i, text in enumerate(lines.texts) if text.strip() and not _is_comment(text)]


def _candidate(
    lines: _Lines, content: list[int], separator: str, decimal: str
) -> _Candidate | None:
    """The layout a separator and decimal mark give: the field count of most of the last
    rows that are numbers under them, and the first row of numbers with that count."""
    counts: Counter[int] = Counter()
    for i in content[-_TAIL_ROWS:]:
        fields = split_fields(lines.texts[i], separator)
        if _numeric(fields, decimal):
            counts[len(fields)] += 1
    if not counts:
        return None
    matching, n = max((count, n) for n, count in counts.items())
    start = next(
        i
        for i in content
        if len(fields := split_fields(lines.texts[i], separator)) == n and _numeric(fields, decimal)
    )
    rows = [split_fields(lines.texts[i], separator) for i in content[-_TAIL_ROWS:]]
    trailing = n > 1 and all(f[-1] == "" for f in rows if len(f) == n and _numeric(f, decimal))
    n_columns = n - 1 if trailing else n
    above = [i for i in content if i < start]
    fits = bool(above) and len(_header_fields(lines.texts[above[-1]], separator, n, n_columns)) in (
        n,
        n_columns,
    )
    return _Candidate(separator, decimal, n, n_columns, start, matching, fits)


def _header_fields(text: str, separator: str, n_fields: int, n_columns: int) -> list[str]:
    """The fields of a header line; names with spaces in a space-separated file are told
    apart by runs of two or more spaces (fixed-width exports)."""
    fields = split_fields(text, separator)
    if separator == " " and len(fields) not in (n_fields, n_columns):
        wide = [f.strip('"') for f in re.split(r"\s{2,}|\t", text.strip())]
        if len(wide) in (n_fields, n_columns):
            return wide
    return fields


def _diagnose(lines: _Lines, content: list[int], path: Path) -> SourceError:
    """Why no separator gives rows of numbers: text among numbers, or no numbers at all."""
    for i in content[-_TAIL_ROWS:]:
        text = lines.texts[i]
        separator = next((s for s in _SEPARATORS[:3] if s in text), " ")
        decimal = "," if separator != "," and re.search(r"\d,\d", text) else "."
        fields = split_fields(text, separator)
        if any(f not in _MISSING and _is_number(f, decimal) for f in fields):
            k, field = next((k, f) for k, f in enumerate(fields) if not _is_number(f, decimal))
            return SourceError(
                f"column {k + 1} holds text {field!r} among numbers", where=f"{path}: line {i + 1}"
            )
    return SourceError("no rows of numbers", where=path)


def _check_rows(lines: _Lines, chosen: _Candidate, n_columns: int, path: Path) -> None:
    """Every line of the head from the data start on is a row of numbers of the field count
    (``n_columns`` fields too: a last row without the trailing delimiter)."""
    for i in range(chosen.start, len(lines.texts)):
        text = lines.texts[i]
        if not text.strip():
            continue
        fields = split_fields(text, chosen.separator)
        if len(fields) not in (chosen.n_fields, n_columns):
            raise ragged(len(fields), chosen.n_fields, where=f"{path}: line {i + 1}")
        for k, field in enumerate(fields):
            if not _is_number(field, chosen.decimal):
                raise SourceError(
                    f"column {k + 1} holds text {field!r} among numbers",
                    where=f"{path}: line {i + 1}",
                )


def _header(
    lines: _Lines, content: list[int], chosen: _Candidate, n_columns: int
) -> tuple[tuple[str, ...] | None, tuple[str, ...] | None, str]:
    """The header's names and the unit row's units (each None when absent), and what they are."""

    def fitting(i: int) -> list[str] | None:
        fields = _header_fields(lines.texts[i], chosen.separator, chosen.n_fields, n_columns)
        return fields[:n_columns] if len(fields) in (chosen.n_fields, n_columns) else None

    above = [i for i in content if i < chosen.start]
    nearest = fitting(above[-1]) if above else None
    if nearest is not None:
        before = fitting(above[-2]) if len(above) > 1 else None
        if before is not None and all(_unit_like(f) for f in nearest) and any(nearest):
            return tuple(before), tuple(_unit(f) for f in nearest), "header + unit row"
        return tuple(nearest), None, "header"
    comments = [
        i for i in range(chosen.start) if _is_comment(lines.texts[i]) and _uncomment(lines.texts[i])
    ]
    if comments:  # numpy's savetxt: "# t,acc"
        fields = split_fields(_uncomment(lines.texts[comments[-1]]), chosen.separator)
        if len(fields) in (chosen.n_fields, n_columns) and not _numeric(fields, chosen.decimal):
            return tuple(fields[:n_columns]), None, "commented header"
    return None, None, "none"


def sniff_layout(path: str | os.PathLike[str]) -> TextLayout:
    """Find the layout of a delimited text file (see the module documentation).

    Raises
    ------
    SourceError
        If the file is empty, holds no rows of numbers, or its first rows are ragged or
        hold text among numbers (naming the line).
    """
    file = Path(path)
    lines = _read_head(file)
    content = _content_lines(lines)
    # a comma that is not between digits is a separator: no decimal commas then
    stray_comma = any(_STRAY_COMMA.search(lines.texts[i]) for i in content[-_TAIL_ROWS:])
    decimals = (".",) if stray_comma else (".", ",")
    candidates = [
        c
        for separator in _SEPARATORS
        for decimal in decimals
        if not (separator == "," and decimal == ",")
        and (c := _candidate(lines, content, separator, decimal)) is not None
    ]
    if not candidates:
        raise _diagnose(lines, content, file)
    chosen = max(candidates, key=lambda c: c.score)
    n_columns = chosen.n_columns
    _check_rows(lines, chosen, n_columns, file)
    names, units, preamble = _header(lines, content, chosen, n_columns)
    if units is None:
        units = tuple(
            (m.group(1).strip() if names and (m := _NAME_UNIT.search(names[k])) else "")
            for k in range(n_columns)
        )
    time_index = None
    if names is not None and n_columns > 1:
        time_index = next(
            (
                k
                for k in range(n_columns)
                if is_time_name(names[k]) or units[k].lower() in TIME_UNITS
            ),
            None,
        )
    return TextLayout(
        separator=chosen.separator,
        decimal=chosen.decimal,
        n_fields=chosen.n_fields,
        n_columns=n_columns,
        names=names,
        units=units,
        time_index=time_index,
        data_offset=lines.offsets[chosen.start],
        data_line=chosen.start + 1,
        preamble=preamble,
        encoding=lines.encoding,
    )
