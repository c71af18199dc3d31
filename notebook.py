"""The notebook API: open run files, read results as labelled data, plot and compare them.

``import torsionlab`` gives these functions at the top level:

* :func:`open_run` - a run file's channels (:class:`~torsionlab.acquisition.runfile.RunReader`);
* :func:`read_results` - a results file (:class:`~torsionlab.reports.plots.Results`): xarray
  Datasets of its curves (``rms()``), order cuts (``order_cuts(channel)``), maps
  (``order_map``, ``frequency_map``) and spectra (``spectra()``); pandas DataFrames of its
  resonances (``peaks()``) and sweeps; and ``plot``, the report's figures;
* :func:`compare` - measured against simulated, like with like
  (:class:`~torsionlab.reports.compare.Comparison`, with DataFrames of its matches);
* :func:`load_model` - a driveline description (a built-in name or a TOML file);
* :func:`read_campaign` - a campaign's summary (``process RUN... --out FOLDER``): pandas
  DataFrames of its runs and of every resonance of every run, and each run's results;
* :func:`read_study` - a parameter study's file (``study``): its parameter table, xarray
  families of RMS curves and natural frequencies, its peaks and sensitivity table.

docs/tutorial.py walks through them on the demo's files.

Examples
--------
>>> import torsionlab
>>> results = torsionlab.read_results("demo-output/results.h5")  # doctest: +SKIP
>>> results.rms()["enc_rear_axle_input"].attrs["units"]  # doctest: +SKIP
'rad'
"""

from __future__ import annotations

import os

from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.acquisition.runfile.reader import open_run as _open_run
from torsionlab.model.description import Driveline, load_driveline
from torsionlab.model.studyfile import Study
from torsionlab.model.studyfile import read_study as _read_study
from torsionlab.processing.results import Campaign, ResultsFile
from torsionlab.processing.results import read_campaign as _read_campaign
from torsionlab.processing.results import read_results as _read_results
from torsionlab.reports.compare import TOLERANCE, Comparison
from torsionlab.reports.compare import compare as _compare
from torsionlab.reports.plots import Results

__all__ = ["compare", "load_model", "open_run", "read_campaign", "read_results", "read_study"]


def open_run(path: str | os.PathLike[str], *, allow_damage: bool = False) -> RunReader:
    """Open a run file for reading (its channels, metadata, integrity); see
    :func:`torsionlab.acquisition.runfile.reader.open_run`."""
    return _open_run(path, allow_damage=allow_damage)


def read_results(path: str | os.PathLike[str]) -> Results:
    """Read a results file of ``process`` or ``simulate``, with labelled views and plots."""
    return Results.of(_read_results(path))


def compare(
    measured: ResultsFile, simulated: ResultsFile, *, tolerance: float = TOLERANCE
) -> Comparison:
    """Compare a measurement's results with a model's (``tolerance``: largest relative
    frequency difference of a match); see :func:`torsionlab.reports.compare.compare`."""
    return _compare(measured, simulated, tolerance=tolerance)


def load_model(name: str | os.PathLike[str]) -> Driveline:
    """A driveline description: a built-in name (``"paper-2020"``) or a model file."""
    return load_driveline(name)


def read_campaign(folder: str | os.PathLike[str]) -> Campaign:
    """Read a campaign's summary tables (``runs``, ``resonances``; ``results(run)`` reads a
    run's results); see :func:`torsionlab.processing.results.campaign.read_campaign`."""
    return _read_campaign(folder)


def read_study(path: str | os.PathLike[str]) -> Study:
    """Read a parameter study's file, finished or in progress (``parameters``, ``rms``,
    ``natural_frequencies``, ``peaks``, ``sensitivity``, ``curves(station)``); see
    :func:`torsionlab.model.studyfile.read_study`."""
    return _read_study(path)
