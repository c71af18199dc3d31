"""Results files: the data model, the layout, writing and reading (docs/results-format.md).

The one home of the results format. ``process`` and ``simulate`` build a :class:`RunResults`
and :func:`write_results` stores it; :func:`read_results` gives a :class:`ResultsFile` with
everything the file holds. Nothing else opens a results file with h5py: compare, reports,
views and notebooks go through :func:`read_results`.

Modules
-------
layout
    Format name and version, group and dataset names, the version check.
data
    :class:`RunResults`, :class:`StationResult`, :class:`SteadyResult`: what processing finds.
writer
    :func:`write_results`, atomic.
reader
    :func:`read_results`, :class:`ResultsFile`, :class:`StationCurve`, :class:`SweepPeak`.
campaign
    A campaign's summary tables (CSV and Parquet): :class:`Campaign`,
    :func:`read_campaign`, :func:`write_campaign_tables`.
"""

from __future__ import annotations

from torsionlab.processing.results.campaign import (
    SUMMARY_RESONANCES,
    SUMMARY_RUNS,
    Campaign,
    read_campaign,
    write_campaign_tables,
)
from torsionlab.processing.results.data import (
    OrderCut,
    RunResults,
    StationResult,
    SteadyResult,
    SweepCurves,
)
from torsionlab.processing.results.layout import FORMAT_NAME, FORMAT_VERSION, is_results_file
from torsionlab.processing.results.reader import (
    ResultsFile,
    StationCurve,
    SweepPeak,
    read_results,
)
from torsionlab.processing.results.writer import write_results

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "SUMMARY_RESONANCES",
    "SUMMARY_RUNS",
    "Campaign",
    "OrderCut",
    "ResultsFile",
    "RunResults",
    "StationCurve",
    "StationResult",
    "SteadyResult",
    "SweepCurves",
    "SweepPeak",
    "is_results_file",
    "read_campaign",
    "read_results",
    "write_campaign_tables",
    "write_results",
]
