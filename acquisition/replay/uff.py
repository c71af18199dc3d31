"""Universal File Format dataset 58 (function at nodal DOF) through pyuff: time records.

A record is named by its ID line 1 (``id1``, e.g. ``"Mic 01.0Scalar"``) when no other
record has the same, or by its position among the type-58 records: ``replay.column``
(1-based, as for every format) or, kept for older configurations, its 0-based index as
the channel name (``"0"``, ``"1"``, ...).
Only evenly spaced time records (function type 1) are read;
the sample rate is the inverse of ``abscissa_inc``, snapped to a whole Hz within the
precision UFF stores it with.

A file cut short inside a dataset (its closing ``    -1`` line missing) is refused: pyuff
would leave that dataset out without a word. A record holding fewer values than its
header declares is read as far as it goes, with a note giving both counts.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.acquisition.replay import (
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    library_reports,
    memory_pieces,
    snap_rate,
)
from torsionlab.errors import SourceError

__all__ = ["UffFile"]

#: The line that opens and closes every dataset.
_DELIMITER = re.compile(rb"^    -1 *\r?$", re.MULTILINE)


def _unclosed(path: Path) -> int | None:
    """The line of the delimiter that opens a dataset never closed (a file cut short), or
    None (a delimiter with nothing after it is a stray one, not a dataset)."""
    data = path.read_bytes()
    delimiters = list(_DELIMITER.finditer(data))
    if len(delimiters) % 2 == 0 or not data[delimiters[-1].end() :].strip():
        return None
    return data.count(b"\n", 0, delimiters[-1].start()) + 1


class UffFile(ReplayFile):
    """A UFF file."""

    has_channels = True
    by_column = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        import pyuff

        line = _unclosed(path)
        if line is not None:
            raise SourceError(
                f"truncated UFF file: the dataset opened at line {line} has no closing "
                "'    -1' line",
                where=path,
            )
        try:
            with library_reports("pyuff") as reports:
                uff = pyuff.UFF(str(path))
                types = list(uff.get_set_types())
                self._records: list[dict[str, Any]] = [
                    uff.read_sets(i) for i, t in enumerate(types) if t == 58
                ]
        except Exception as exc:
            raise SourceError(
                f"corrupt UFF file: {type(exc).__name__}: {exc}", where=path
            ) from None
        self.note_reports("pyuff", reports)
        for k, record in enumerate(self._records):
            declared, held = record.get("num_pts"), np.asarray(record.get("data", ())).size
            if isinstance(declared, int | np.integer) and held < declared:
                name = str(record.get("id1", "")).strip()
                self.note(
                    f"record {k + 1} ({name!r}) declares {int(declared)} values, the file holds "
                    f"{held}: read as far as it goes"
                )

    def _names(self) -> list[str]:
        return [str(r.get("id1", "")).strip() for r in self._records]

    def channels(self) -> list[str]:
        """Every record by its index, and by its ID line 1 where that names one record."""
        names = self._names()
        unique = [n for n in names if n and names.count(n) == 1]
        return [str(i) for i in range(len(self._records))] + unique

    def _record(self, name: str, sensor: str = "") -> dict[str, Any] | None:
        if name.isdigit() and int(name) < len(self._records):
            return self._records[int(name)]
        matches = [r for r, n in zip(self._records, self._names(), strict=True) if n == name]
        if len(matches) > 1:
            raise SourceError(
                f"{len(matches)} records have ID line {name!r}; name the record of sensor "
                f"{sensor!r} by its index instead",
                where=self.path,
            )
        return matches[0] if matches else None

    def holds(self, name: str, column: int | None = None) -> bool:
        if column is not None:
            return not name and 1 <= column <= len(self._records)
        return name in self.channels()

    def missing(self, name: str, sensor: str, column: int | None = None) -> SourceError:
        if column is not None and name:
            return SourceError(
                f"sensor {sensor!r}: name a record or give its column, not both", where=self.path
            )
        if column is not None:
            return SourceError(
                f"column {column} of sensor {sensor!r} is out of range (the file has "
                f"{len(self._records)} type-58 records)",
                where=self.path,
            )
        return super().missing(name, sensor)

    def list_channels(self) -> list[ChannelInfo]:
        infos = []
        for k, (record, name) in enumerate(zip(self._records, self._names(), strict=True)):
            increment = float(record.get("abscissa_inc", 0.0) or 0.0)
            infos.append(
                ChannelInfo(
                    name if name and self._names().count(name) == 1 else "",
                    column=k + 1,
                    fs=snap_rate(1.0 / increment) if increment > 0 else None,
                    unit=str(record.get("ordinate_axis_units_lab", "")).strip(),
                    length=int(np.asarray(record.get("data", ())).size),
                )
            )
        return infos

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        if not self.holds(name, column):
            raise self.missing(name, sensor, column)
        record = self._record(str(column - 1) if column is not None else name, sensor)
        assert record is not None
        if record.get("func_type") != 1 or record.get("abscissa_spacing") != 1:
            raise SourceError(
                f"record {name!r} of sensor {sensor!r} is not an evenly spaced time record",
                where=self.path,
            )
        increment = float(record["abscissa_inc"])
        if not increment > 0:
            raise SourceError(f"record {name!r} has abscissa_inc={increment}", where=self.path)
        samples = np.asarray(record["data"])
        if np.iscomplexobj(samples):
            raise SourceError(
                f"record {name!r} of sensor {sensor!r} is complex, not a time record",
                where=self.path,
            )
        yield from memory_pieces(
            samples, t0=float(record.get("abscissa_min", 0.0)), fs=snap_rate(1.0 / increment)
        )

    def units(self, name: str) -> str:
        """The ordinate unit label of a record."""
        record = self._record(name)
        return "" if record is None else str(record.get("ordinate_axis_units_lab", "")).strip()

    def describe(self) -> str:
        return f"UFF ({len(self._records)} type-58 records)"
