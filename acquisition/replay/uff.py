"""Universal File Format dataset 58 (function at nodal DOF) through pyuff: time records.

A record is named by its index among the type-58 records (``"0"``, ``"1"``, ...) or by
its ID line 1 (``id1``, e.g. ``"Mic 01.0Scalar"``) when no other record has the same.
Only evenly spaced time records (function type 1) are read;
the sample rate is the inverse of ``abscissa_inc``, snapped to a whole Hz within the
precision UFF stores it with.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.acquisition.replay import ReplayFile, SampledPiece, snap_rate
from torsionlab.errors import SourceError

__all__ = ["UffFile"]


class UffFile(ReplayFile):
    """A UFF file."""

    has_channels = True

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

    def read_channel(self, name: str, *, sensor: str) -> Iterator[SampledPiece]:
        record = self._record(name, sensor)
        if record is None:
            raise self.missing(name, sensor)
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
        yield SampledPiece(
            float(record.get("abscissa_min", 0.0)),
            snap_rate(1.0 / increment),
            samples.astype(np.float64),
        )

    def units(self, name: str) -> str:
        """The ordinate unit label of a record."""
        record = self._record(name)
        return "" if record is None else str(record.get("ordinate_axis_units_lab", "")).strip()

    def describe(self) -> str:
        return f"UFF ({len(self._records)} type-58 records)"
