"""The notebook API: open run files, read results as labelled data, plot and compare them.

``import torsionlab`` gives these functions at the top level:

* :func:`open_run` - a run file's channels (:class:`~torsionlab.acquisition.runfile.RunReader`);
* :func:`read_results` - a results file (:class:`~torsionlab.reports.plots.Results`): xarray
  Datasets of its curves (``rms()``), order cuts (``order_cuts(channel)``), maps
  (``order_map``, ``frequency_map``) and spectra (``spectra()``); pandas DataFrames of its
  resonances (``peaks()``) and sweeps; and ``plot``, the report's figures;
* :func:`compare` - measured against simulated, like with like
  (:class:`~torsionlab.reports.compare.Comparison`, with DataFrames of its matches);
* :func:`load_model` - a driveline description (a built-in name or a TOML file).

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
from torsionlab.processing.results import ResultsFile
from torsionlab.processing.results import read_results as _read_results
from torsionlab.reports.compare import TOLERANCE, Comparison
from torsionlab.reports.compare import compare as _compare
from torsionlab.reports.plots import Results

__all__ = ["compare", "load_model", "open_run", "read_results"]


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
