"""Reading a results file (``docs/results-format.md``): what ``process`` or ``simulate`` wrote.

:func:`read_results` gives every station's RMS curve and resonances, and the file's
provenance, for comparison and reports.

Examples
--------
>>> import tempfile, numpy as np
>>> from pathlib import Path
>>> from torsionlab.processing.rpmbins import RpmCurve
>>> from torsionlab.processing.runprocess import (ProcessingParameters, RunResults,
...     StationResult, write_results)
>>> from torsionlab.processing.peaks import find_resonances
>>> rpm = np.arange(1000.0, 3500.0, 25.0)
>>> rms = 1 / np.abs(1 - (rpm / 1800) ** 2 + 0.1j * rpm / 1800)
>>> curve = RpmCurve(rpm, rms, np.ones(rpm.size, int), np.zeros(rpm.size), 25.0, "up")
>>> station = StationResult("enc", "torsional", "input", "rad", curve, np.empty(0), np.empty(0),
...                         peaks=find_resonances(rpm, rms, order=2.0))
>>> results = RunResults(Path("run.h5"), "0" * 64, "id", ProcessingParameters(), "enc",
...                      rpm, rpm, [station], [])
>>> path = write_results(results, Path(tempfile.mkdtemp()) / "r.h5")
>>> read = read_results(path)
>>> [round(p.frequency_hz, 1) for p in read.stations["enc"].peaks]
[59.9]
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torsionlab.acquisition import runformat as fmt
from torsionlab.acquisition.runreader import open_hdf5
from torsionlab.errors import RunFileError
from torsionlab.processing.peaks import Resonance

__all__ = ["ResultsFile", "StationCurve", "read_results"]


@dataclass(frozen=True)
class StationCurve:
    """One channel's RMS curve and resonances from a results file."""

    name: str
    station: str
    kind: str
    unit: str
    rpm: np.ndarray
    rms: np.ndarray
    peaks: list[Resonance]


@dataclass(frozen=True)
class ResultsFile:
    """A results file's curves and provenance (its root attributes, decoded)."""

    path: Path
    order: float
    stations: dict[str, StationCurve]
    attributes: dict[str, object]


def _text(value: object) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def read_results(path: str | os.PathLike[str]) -> ResultsFile:
    """Read a results file.

    Raises
    ------
    RunFileError
        If the file is missing, not HDF5, or not a torsionlab results file.
    """
    path = Path(path)
    file, _ = open_hdf5(path)
    with file:
        if _text(file.attrs.get("format", "")) != fmt.RESULTS_FORMAT_NAME:
            raise RunFileError(
                "not a torsionlab results file (process or simulate writes one)", where=path
            )
        attributes = {
            k: (_text(v) if isinstance(v, bytes | str) else v) for k, v in file.attrs.items()
        }
        parameters = json.loads(_text(file.attrs.get("parameters", "{}")))
        stations = {}
        for name, group in file.get("stations", {}).items():
            peaks_group = group["peaks"]
            damping = peaks_group["damping_ratio"][:]
            peaks = [
                Resonance(
                    rpm=float(peaks_group["rpm"][k]),
                    frequency_hz=float(peaks_group["frequency_hz"][k]),
                    amplitude=float(peaks_group["amplitude"][k]),
                    prominence=float(peaks_group["prominence"][k]),
                    damping_ratio=None if np.isnan(damping[k]) else float(damping[k]),
                    at_edge=bool(peaks_group["at_edge"][k]),
                )
                for k in range(peaks_group["rpm"].shape[0])
            ]
            stations[name] = StationCurve(
                name=name,
                station=_text(group.attrs.get("station", "")) or name,
                kind=_text(group.attrs.get("kind", "")),
                unit=_text(group.attrs.get("unit", "")),
                rpm=group["rms_vs_rpm/rpm"][:],
                rms=group["rms_vs_rpm/rms"][:],
                peaks=peaks,
            )
    return ResultsFile(path, float(parameters.get("order", 2.0)), stations, attributes)
