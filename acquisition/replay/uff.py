"""Universal File Format dataset 58 (function at nodal DOF) through pyuff: time records.

A record is named by its ID line 1 (``id1``, e.g. ``"Mic 01.0Scalar"``) when no other
record has the same, or by its position among the type-58 records: ``replay.column``
(1-based, as for every format) or, kept for older configurations, its 0-based index as
the channel name (``"0"``, ``"1"``, ...).
Only evenly spaced time records (function type 1) are read;
the sample rate is the inverse of ``abscissa_inc``, snapped to a whole Hz within the
precision UFF stores it with.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.acquisition.replay import (
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    memory_pieces,
    snap_rate,
)
from torsionlab.errors import SourceError

__all__ = ["UffFile"]


class UffFile(ReplayFile):
    """A UFF file."""

    has_channels = True
    by_column = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        import pyuff

        try:
            uff = pyuff.UFF(str(path))
            types = list(uff.get_set_types())
            self._records: list[dict[str, Any]] = [
                uff.read_sets(i) for i, t in enumerate(types) if t == 58
            ]
        except Exception as exc:
            raise SourceError(
                f"corrupt UFF file: {type(exc).__name__}: {exc}", where=path
            ) from None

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
