"""Delimited text (CSV, TSV): one time column and one column per channel.

The time column is the first column whose name is ``time``, ``t``, ``timestamp``
or starts with ``time`` (any case, e.g. ``"Time [s]"``), else the first column;
times are seconds. The separator is sniffed (comma, semicolon, tab); with a
semicolon, a decimal comma in the first row is recognised. UTF-8 with or without
a byte-order mark is read; undecodable bytes are replaced. Columns are read in
chunks with pandas, so large exports are never loaded whole.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from torsionlab.acquisition.replay import CHUNK_SAMPLES, ReplayFile, SampledPiece, uniform_rate
from torsionlab.errors import SourceError

__all__ = ["DelimitedFile"]


def _is_time(name: str) -> bool:
    lowered = name.strip().lower()
    return lowered in ("t", "time", "timestamp", "t_s") or lowered.startswith("time")


class DelimitedFile(ReplayFile):
    """A CSV or TSV file."""

    has_channels = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        try:
            with path.open(newline="", encoding="utf-8-sig", errors="replace") as f:
                head = f.read(65536)
            dialect = csv.Sniffer().sniff(head.splitlines()[0] if head else ",", delimiters=",;\t")
            self.separator = dialect.delimiter
            self._columns = [c.strip() for c in next(csv.reader([head.splitlines()[0]], dialect))]
        except (csv.Error, IndexError, StopIteration, OSError) as exc:
            raise SourceError(
                f"cannot read the header of the delimited file: {exc}", where=path
            ) from None
        # European exports: ';' between fields and ',' as the decimal mark
        first_row = head.splitlines()[1] if len(head.splitlines()) > 1 else ""
        self.decimal = "," if self.separator == ";" and re.search(r"\d,\d", first_row) else "."
        time_columns = [c for c in self._columns if _is_time(c)]
        self.time_column = time_columns[0] if time_columns else self._columns[0]

    def channels(self) -> list[str]:
        return [c for c in self._columns if c != self.time_column]

    def read_channel(self, name: str, *, sensor: str) -> Iterator[SampledPiece]:
        import pandas as pd

        if name not in self.channels():
            raise self.missing(name, sensor)
        fs: float | None = None
        previous: float | None = None
        try:
            reader = pd.read_csv(
                self.path,
                sep=self.separator,
                usecols=lambda c: c.strip() in (self.time_column, name),
                chunksize=CHUNK_SAMPLES,
                skipinitialspace=True,
                encoding="utf-8-sig",
                encoding_errors="replace",
                decimal=self.decimal,
            )
            for chunk in reader:
                chunk.columns = [c.strip() for c in chunk.columns]
                t = pd.to_numeric(chunk[self.time_column], errors="coerce").to_numpy(np.float64)
                values = pd.to_numeric(chunk[name], errors="coerce").to_numpy(np.float64)
                t_check = t if previous is None else np.concatenate([[previous], t])
                if not np.all(np.isfinite(t)):
                    raise SourceError(
                        f"the time column {self.time_column!r} has non-numeric values",
                        where=self.path,
                    )
                rate = (
                    uniform_rate(t_check, where=self.path, sensor=sensor)
                    if t_check.size > 1
                    else fs
                )
                if fs is not None and rate is not None and not np.isclose(rate, fs, rtol=1e-3):
                    raise SourceError(
                        f"sample rate of sensor {sensor!r} changes from {fs:.6g} to {rate:.6g} Hz "
                        f"at t={t[0]:.9g} s",
                        where=self.path,
                    )
                fs = fs or rate
                previous = float(t[-1])
                if fs is None:
                    raise SourceError(
                        f"sensor {sensor!r} has fewer than 2 samples", where=self.path
                    )
                yield SampledPiece(float(t[0]), fs, values)
        except SourceError:
            raise
        except Exception as exc:
            raise SourceError(
                f"cannot read column {name!r}: {type(exc).__name__}: {exc}", where=self.path
            ) from None

    def describe(self) -> str:
        return f"delimited text ({len(self._columns) - 1} columns beside {self.time_column!r})"
