"""A campaign's summary: every run's outcome and every resonance of every run, in two tables.

``torsionlab process RUN... --out RESULTS_DIR`` (:mod:`torsionlab.workflows.campaign`) writes
one results file per run into ``RESULTS_DIR`` and, over all the runs of the campaign, two
tables beside them, each as CSV and as Parquet (the same rows; Parquet keeps the column
types and, in its schema metadata, the units):

``campaign-runs.csv`` / ``.parquet`` (:data:`SUMMARY_RUNS`)
    One row per run, columns :data:`RUN_COLUMNS`: ``run`` (the results file's stem, unique),
    ``run_path``, ``results_path`` (``""`` if it failed), ``status`` (``"processed"``,
    ``"skipped"``: already processed with the same input and parameters, or ``"failed"``),
    ``error`` (one line, ``""`` unless failed), ``tags`` (the run's tags joined by ``"; "``),
    ``input_sha256``, ``rpm_min`` and ``rpm_max`` (the input speed's range, rpm; NaN if
    failed), ``wall_s`` (the task's time, s).
``campaign-resonances.csv`` / ``.parquet`` (:data:`SUMMARY_RESONANCES`)
    One row per resonance of each sweep of every channel of every run, columns
    :data:`RESONANCE_COLUMNS`: ``run``, ``tags``, ``station``, ``channel``, ``unit`` (the
    channel's unit: that of ``amplitude``), ``curve`` (``"rms"`` or ``"order_cut"``),
    ``order`` (the order of the input shaft whose frequency ``frequency_hz`` is), ``sweep``
    (its index in the run; -1 for a run without sweeps), ``direction`` (``"up"``,
    ``"down"``, ...), ``rpm`` (rpm), ``frequency_hz`` (Hz), ``amplitude`` (``unit``),
    ``damping_ratio`` (1, NaN where the half-power points are not both found), ``at_edge``.

:func:`read_campaign` gives them back as a :class:`Campaign` (the report's families of
curves by tag and the spread of each resonance across runs are drawn from it).

Examples
--------
>>> import tempfile, pathlib, pandas as pd
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> runs = pd.DataFrame([{"run": "r1", "run_path": "/data/r1.h5", "results_path": "",
...     "status": "failed", "error": "not a run file (/data/r1.h5)", "tags": "gear3; hot",
...     "input_sha256": "", "rpm_min": float("nan"), "rpm_max": float("nan"), "wall_s": 0.1}])
>>> paths = write_campaign_tables(runs, empty_resonances(), folder, force=False)
>>> [p.name for p in paths]  # doctest: +NORMALIZE_WHITESPACE
['campaign-runs.csv', 'campaign-runs.parquet', 'campaign-resonances.csv',
 'campaign-resonances.parquet']
>>> campaign = read_campaign(folder)
>>> campaign.runs.loc[0, "status"], campaign.tags(), len(campaign.resonances)
('failed', ['gear3', 'hot'], 0)
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from torsionlab._files import atomic_output
from torsionlab.errors import RunFileError
from torsionlab.processing.results.reader import ResultsFile, read_results

if TYPE_CHECKING:  # pandas is imported when a table is made or read
    import pandas as pd

__all__ = [
    "RESONANCE_COLUMNS",
    "ROW_UNIT",
    "RUN_COLUMNS",
    "STATUSES",
    "SUMMARY_RESONANCES",
    "SUMMARY_RUNS",
    "TAG_SEPARATOR",
    "Campaign",
    "empty_resonances",
    "read_campaign",
    "resonance_rows",
    "write_campaign_tables",
]

#: Stem of the runs table in a campaign's folder (``.csv`` and ``.parquet``).
SUMMARY_RUNS = "campaign-runs"
#: Stem of the resonances table in a campaign's folder (``.csv`` and ``.parquet``).
SUMMARY_RESONANCES = "campaign-resonances"
#: The suffixes each table is written with.
SUFFIXES = (".csv", ".parquet")
#: What a run's row says happened to it.
STATUSES = ("processed", "skipped", "failed")
#: Between the tags of a run in the ``tags`` columns.
TAG_SEPARATOR = "; "
#: The unit of a column that is given per row, by the ``unit`` column (``amplitude``).
ROW_UNIT = "<unit>"
#: Key of the Parquet schema metadata holding the tables' format and column units.
PARQUET_KEY = b"torsionlab"
#: Name and version of the tables' format (in the Parquet metadata).
FORMAT_NAME = "torsionlab-campaign"
FORMAT_VERSION = 1

#: The runs table's columns: type and unit ("" for text and flags).
RUN_COLUMNS: dict[str, tuple[type, str]] = {
    "run": (str, ""),
    "run_path": (str, ""),
    "results_path": (str, ""),
    "status": (str, ""),
    "error": (str, ""),
    "tags": (str, ""),
    "input_sha256": (str, ""),
    "rpm_min": (float, "rpm"),
    "rpm_max": (float, "rpm"),
    "wall_s": (float, "s"),
}
#: The resonances table's columns: type and unit (:data:`ROW_UNIT`: the row's ``unit``).
RESONANCE_COLUMNS: dict[str, tuple[type, str]] = {
    "run": (str, ""),
    "tags": (str, ""),
    "station": (str, ""),
    "channel": (str, ""),
    "unit": (str, ""),
    "curve": (str, ""),
    "order": (float, "1"),
    "sweep": (int, "1"),
    "direction": (str, ""),
    "rpm": (float, "rpm"),
    "frequency_hz": (float, "Hz"),
    "amplitude": (float, ROW_UNIT),
    "damping_ratio": (float, "1"),
    "at_edge": (bool, ""),
}
_TABLES = {SUMMARY_RUNS: RUN_COLUMNS, SUMMARY_RESONANCES: RESONANCE_COLUMNS}
_DTYPES = {str: "str", float: "float64", int: "int64", bool: "bool"}


@dataclass(frozen=True)
class Campaign:
    """A campaign's summary tables (see the module documentation) and its folder."""

    folder: Path
    runs: pd.DataFrame
    resonances: pd.DataFrame

    def results(self, run: str) -> ResultsFile:
        """The results file of ``run`` (a value of the ``run`` column), read.

        A results path that no longer exists is looked for in :attr:`folder` by its name
        (a campaign folder moved or copied whole).

        Raises
        ------
        RunFileError
            If the campaign has no such run, the run failed, or its file cannot be read.
        """
        rows = self.runs[self.runs["run"] == run]
        if rows.empty:
            raise RunFileError(f"the campaign has no run {run!r}", where=self.folder)
        stored = str(rows["results_path"].iloc[0])
        if not stored:
            raise RunFileError(f"run {run!r} failed: it has no results", where=self.folder)
        path = Path(stored)
        if not path.exists() and (self.folder / path.name).exists():
            path = self.folder / path.name
        return read_results(path)

    def tags(self) -> list[str]:
        """Every tag of the campaign's runs, sorted."""
        return sorted({tag for text in self.runs["tags"] for tag in split_tags(text)})


def split_tags(text: str) -> list[str]:
    """The tags of a ``tags`` cell (joined by :data:`TAG_SEPARATOR`)."""
    return [tag for tag in str(text).split(TAG_SEPARATOR) if tag]


def resonance_rows(results: ResultsFile, run: str, tags: str) -> list[dict[str, Any]]:
    """The rows of :data:`RESONANCE_COLUMNS` of one run's results file: every resonance of
    every sweep of every channel (a channel without sweeps: its own curves', sweep -1)."""
    rows: list[dict[str, Any]] = []
    for curve in results.stations.values():
        found = [
            (p.sweep, p.curve, p.order, p.peak, results.sweeps[p.sweep].direction)
            for p in curve.sweep_peaks
        ]
        if not curve.sweeps:
            direction = curve.curve.direction if curve.curve is not None else ""
            found = [(-1, "rms", curve.order, p, direction) for p in curve.peaks] + [
                (-1, "order_cut", curve.order, p, direction) for p in curve.order_peaks
            ]
        for sweep, kind, order, peak, direction in found:
            rows.append(
                {
                    "run": run,
                    "tags": tags,
                    "station": curve.station,
                    "channel": curve.name,
                    "unit": curve.unit,
                    "curve": kind,
                    "order": float(order),
                    "sweep": int(sweep),
                    "direction": direction,
                    "rpm": float(peak.rpm),
                    "frequency_hz": float(peak.frequency_hz),
                    "amplitude": float(peak.amplitude),
                    "damping_ratio": math.nan
                    if peak.damping_ratio is None
                    else float(peak.damping_ratio),
                    "at_edge": bool(peak.at_edge),
                }
            )
    return rows


def _typed(table: pd.DataFrame, columns: dict[str, tuple[type, str]], name: str) -> pd.DataFrame:
    """``table``'s columns in their order and types, its units in ``attrs["units"]``."""
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{name} table lacks the columns {', '.join(missing)}")
    typed = table[list(columns)].astype({c: _DTYPES[t] for c, (t, _) in columns.items()})
    typed = typed.reset_index(drop=True)
    typed.attrs["units"] = {c: unit for c, (_, unit) in columns.items()}
    return typed


def _empty(columns: dict[str, tuple[type, str]], name: str) -> pd.DataFrame:
    import pandas as pd

    return _typed(pd.DataFrame({c: [] for c in columns}), columns, name)


def empty_resonances() -> pd.DataFrame:
    """A resonances table without rows, typed."""
    return _empty(RESONANCE_COLUMNS, SUMMARY_RESONANCES)


def _metadata(columns: dict[str, tuple[type, str]]) -> bytes:
    units = {c: unit for c, (_, unit) in columns.items()}
    return json.dumps({"format": FORMAT_NAME, "version": FORMAT_VERSION, "units": units}).encode()


def _write_table(table: pd.DataFrame, path: Path, columns: dict[str, tuple[type, str]],
                 *, force: bool) -> None:  # fmt: skip
    """One table to ``path`` (CSV or Parquet by its suffix), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    with atomic_output(path, force=force) as temporary:
        if path.suffix == ".csv":
            # floats as their shortest exact text; NaN as an empty cell
            table.to_csv(temporary, index=False, na_rep="", lineterminator="\n")
            return
        arrow = pa.Table.from_pandas(table, preserve_index=False)
        metadata = {**(arrow.schema.metadata or {}), PARQUET_KEY: _metadata(columns)}
        pq.write_table(arrow.replace_schema_metadata(metadata), temporary)


def write_campaign_tables(
    runs: pd.DataFrame, resonances: pd.DataFrame, folder: Path, *, force: bool
) -> list[Path]:
    """Write the runs and resonances tables into ``folder``, each as CSV and Parquet, every
    file atomically (:func:`torsionlab._files.atomic_output`); the paths written.

    Raises
    ------
    ValueError
        If a table lacks one of its columns (:data:`RUN_COLUMNS`, :data:`RESONANCE_COLUMNS`).
    RunFileError
        If a table's file exists (without ``force``) or cannot be written, naming it.
    """
    folder = Path(folder)
    tables = {SUMMARY_RUNS: runs, SUMMARY_RESONANCES: resonances}
    typed = {name: _typed(tables[name], columns, name) for name, columns in _TABLES.items()}
    written = []
    for name, columns in _TABLES.items():
        table = typed[name]
        for suffix in SUFFIXES:
            path = folder / f"{name}{suffix}"
            _write_table(table, path, columns, force=force)
            written.append(path)
    return written


def _read_table(folder: Path, name: str) -> pd.DataFrame:
    """A table of the folder: from its Parquet file, else from its CSV file."""
    import pandas as pd
    import pyarrow.parquet as pq

    columns = _TABLES[name]
    parquet, csv = folder / f"{name}.parquet", folder / f"{name}.csv"
    try:
        if parquet.exists():
            table = pq.read_table(parquet).to_pandas()
        elif csv.exists():
            text = {c for c, (t, _) in columns.items() if t is str}
            table = pd.read_csv(
                csv, keep_default_na=False, na_values={c: [""] for c in columns if c not in text},
                dtype={c: "str" for c in text},
            )  # fmt: skip
            flags = [c for c, (t, _) in columns.items() if t is bool]
            for c in flags:
                table[c] = table[c].astype(str).map({"True": True, "False": False})
        else:
            raise RunFileError(
                f"no campaign summary ({name}.parquet or .csv): process RUN... --out "
                "FOLDER writes one",
                where=folder,
            )
        return _typed(table, columns, name)
    except (OSError, ValueError, KeyError) as exc:
        if isinstance(exc, RunFileError):
            raise
        raise RunFileError(
            f"cannot read the campaign summary {name}: {exc}", where=folder
        ) from None


def read_campaign(folder: str | os.PathLike[str]) -> Campaign:
    """Read a campaign's summary tables (Parquet, or CSV where there is no Parquet file).

    Raises
    ------
    RunFileError
        If the folder holds no campaign summary, or a table cannot be read (naming the
        folder).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFileError("campaign folder not found", where=folder)
    return Campaign(
        folder=folder,
        runs=_read_table(folder, SUMMARY_RUNS),
        resonances=_read_table(folder, SUMMARY_RESONANCES),
    )


def finite_range(values: np.ndarray) -> tuple[float, float]:
    """The smallest and largest finite value (NaN, NaN if none): a run's speed range."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    if not finite.size:
        return math.nan, math.nan
    return float(finite.min()), float(finite.max())
