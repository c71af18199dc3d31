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

import h5py
import numpy as np

from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.reader import open_hdf5
from torsionlab.errors import RunFileError
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.quantities import station_quantity
from torsionlab.processing.sweeps import Sweep

__all__ = ["ResultsFile", "StationCurve", "SweepPeak", "read_results"]


@dataclass(frozen=True)
class StationCurve:
    """One channel's RMS curve and resonances from a results file.

    ``quantity`` is what the curve measures (:mod:`~torsionlab.processing.quantities`;
    from the kind and unit for files without the attribute); ``radius`` (m) and
    ``axis`` tell how an accelerometer sits, where the bench configuration said.
    """

    name: str
    station: str
    kind: str
    unit: str
    rpm: np.ndarray
    rms: np.ndarray
    peaks: list[Resonance]
    quantity: str = ""
    radius: float | None = None
    axis: str = ""
    sweep_peaks: tuple[SweepPeak, ...] = ()


@dataclass(frozen=True)
class SweepPeak:
    """A resonance of one sweep's curve: the RMS curve (``curve = "rms"``, frequency for
    the primary order) or an order's cut (``curve = "order_cut"``)."""

    sweep: int
    curve: str
    order: float
    peak: Resonance


@dataclass(frozen=True)
class ResultsFile:
    """A results file's curves and provenance (its root attributes, decoded)."""

    path: Path
    order: float
    stations: dict[str, StationCurve]
    attributes: dict[str, object]
    sweeps: tuple[Sweep, ...] = ()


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
            peaks = _peaks(group["peaks"])
            kind, unit = _text(group.attrs.get("kind", "")), _text(group.attrs.get("unit", ""))
            radius = group.attrs.get("radius")
            stations[name] = StationCurve(
                name=name,
                station=_text(group.attrs.get("station", "")) or name,
                kind=kind,
                unit=unit,
                rpm=group["rms_vs_rpm/rpm"][:],
                rms=group["rms_vs_rpm/rms"][:],
                peaks=peaks,
                quantity=_text(group.attrs.get("quantity", "")) or station_quantity(kind, unit),
                radius=None if radius is None else float(radius),
                axis=_text(group.attrs.get("axis", "")),
                sweep_peaks=_sweep_peaks(group, float(parameters.get("order", 2.0))),
            )
        sweeps = _sweeps(file["sweeps"]) if "sweeps" in file else ()
    order = float(parameters.get("order", 2.0))
    return ResultsFile(path, order, stations, attributes, sweeps)


def _peaks(group: h5py.Group) -> list[Resonance]:
    damping = group["damping_ratio"][:]
    return [
        Resonance(
            rpm=float(group["rpm"][k]),
            frequency_hz=float(group["frequency_hz"][k]),
            amplitude=float(group["amplitude"][k]),
            prominence=float(group["prominence"][k]),
            damping_ratio=None if np.isnan(damping[k]) else float(damping[k]),
            at_edge=bool(group["at_edge"][k]),
        )
        for k in range(group["rpm"].shape[0])
    ]


def _sweep_peaks(station: h5py.Group, primary: float) -> tuple[SweepPeak, ...]:
    """The resonances of every sweep's curves of one station (none in files before sweeps)."""
    found: list[SweepPeak] = []
    for key, sweep in station.get("sweeps", {}).items():
        k = int(key)
        found += [SweepPeak(k, "rms", primary, p) for p in _peaks(sweep["peaks"])]
        for cut in sweep.get("order_peaks", {}).values():
            order = float(cut.attrs["order"])
            found += [SweepPeak(k, "order_cut", order, p) for p in _peaks(cut)]
    return tuple(found)


def _sweeps(group: h5py.Group) -> tuple[Sweep, ...]:
    """The run's sweeps, from the /sweeps table."""
    directions = json.loads(_text(group.attrs.get("directions", "[]")))
    columns = [group[c][:] for c in ("t_start", "t_stop", "rpm_start", "rpm_stop")]
    return tuple(Sweep(k, d, *(float(c[k]) for c in columns)) for k, d in enumerate(directions))
