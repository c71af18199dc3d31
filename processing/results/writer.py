"""Writing a results file (docs/results-format.md), atomically.

Examples
--------
>>> import tempfile, numpy as np
>>> from pathlib import Path
>>> from torsionlab.processing.parameters import ProcessingParameters
>>> from torsionlab.processing.peaks import find_resonances
>>> from torsionlab.processing.results import RunResults, StationResult, read_results
>>> from torsionlab.processing.rpmbins import RpmCurve
>>> rpm = np.arange(1000.0, 3500.0, 25.0)
>>> rms = 1 / np.abs(1 - (rpm / 1800) ** 2 + 0.1j * rpm / 1800)
>>> curve = RpmCurve(rpm, rms, np.ones(rpm.size, int), np.zeros(rpm.size), 25.0, "up")
>>> station = StationResult("enc", "torsional", "input", "rad", curve, np.empty(0), np.empty(0),
...                         peaks=find_resonances(rpm, rms, order=2.0))
>>> results = RunResults(Path("run.h5"), "0" * 64, "id", ProcessingParameters(), "enc",
...                      rpm, rpm, [station], [])
>>> path = write_results(results, Path(tempfile.mkdtemp()) / "r.h5")
>>> [round(p.frequency_hz, 1) for p in read_results(path).stations["enc"].peaks]
[59.9]
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import asdict
from pathlib import Path

import h5py
import numpy as np

import torsionlab
from torsionlab._attrs import utc_now
from torsionlab._files import atomic_output
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.quantities import station_quantity
from torsionlab.processing.results import layout as lay
from torsionlab.processing.results.data import (
    RunResults,
    StationResult,
    SteadyResult,
    order_label,
)
from torsionlab.processing.rpmbins import RpmCurve
from torsionlab.processing.sweeps import Sweep

__all__ = ["write_results"]


def write_results(results: RunResults, out: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write a results file through :func:`torsionlab._files.atomic_output` (a temporary
    file, then a rename); refuses to replace an existing file unless ``force``.

    The HDF5 image is built in memory first (a results file holds curves, not samples: a few
    MB), so a full disk or a file-size limit fails one plain write with a clean error instead
    of leaving the HDF5 library with a half-extended file.

    Raises
    ------
    RunFileError
        If ``out`` exists (without ``force``) or cannot be written, naming it.
    """
    image = io.BytesIO()  # built in memory: a full disk then fails one plain write, cleanly
    with h5py.File(image, "w") as f:
        f.attrs["format"] = lay.FORMAT_NAME
        f.attrs["format_version"] = lay.FORMAT_VERSION
        f.attrs["software_version"] = torsionlab.__version__
        f.attrs["created_utc"] = utc_now()
        f.attrs["source_file"] = str(results.source)
        f.attrs["source_sha256"] = results.source_sha256
        f.attrs["source_run_id"] = results.run_id
        f.attrs["parameters"] = json.dumps(asdict(results.parameters))
        f.attrs["reference"] = results.reference
        f.attrs["warnings"] = json.dumps(results.warnings)
        f.attrs["notes"] = json.dumps(results.notes)
        for key, value in results.provenance.items():
            f.attrs[key] = value
        _sweep_table(f.create_group(lay.SWEEPS), results.sweeps)
        speed = f.create_group(lay.SPEED)
        _dataset(speed, "t", results.speed_t, "s")
        _dataset(speed, "rpm", results.speed_rpm, "rpm")
        stations = f.create_group(lay.STATIONS, track_order=True)
        for s in results.stations:
            _station(stations.create_group(s.name), s, results.parameters.order)
        steady = f.create_group(lay.STEADY, track_order=True)
        units = {s.name: s.unit for s in results.stations}
        for k, r in enumerate(results.steady):
            _steady(steady.create_group(str(k)), r, units)
    with atomic_output(out, force=force) as temporary:
        temporary.write_bytes(image.getbuffer())
    return Path(out)


def _dataset(group: h5py.Group, name: str, data: np.ndarray, unit: str) -> None:
    dataset = group.create_dataset(name, data=np.asarray(data), compression="gzip")
    dataset.attrs["unit"] = unit


def _station(group: h5py.Group, s: StationResult, order: float) -> None:
    """One station's curves: the primary sweep's, every order's cut, per sweep, the map."""
    group.attrs.update({"kind": s.kind, "station": s.station, "unit": s.unit, "order": order})
    group.attrs.update({"dropouts": s.dropouts, "double_triggers": s.double_triggers})
    group.attrs["quantity"] = station_quantity(s.kind, s.unit)
    group.attrs.update(s.attributes)
    _rms(group.create_group(lay.RMS), s.rms, s.unit, spread=True)
    cut = group.create_group(lay.ORDER_CUT)
    cut.attrs.update({"unit": s.unit, "scaling": "rms", "order": order})
    _dataset(cut, "rpm", s.order_rpm, "rpm")
    _dataset(cut, "magnitude", s.order_magnitude, s.unit)
    _dataset(cut, "phase", s.order_phase, "rad")
    _order_cuts(group.create_group(lay.ORDER_CUTS, track_order=True), s)
    _station_sweeps(group.create_group(lay.SWEEPS, track_order=True), s)
    if s.order_map is not None:
        rpm_order = group.create_group(lay.ORDER_MAP)
        rpm_order.attrs.update({"unit": s.unit, "scaling": "rms", "bin_rpm": s.order_map.bin_rpm})
        rpm_order.attrs["average"] = "power (rms of the blocks' magnitudes)"
        _dataset(rpm_order, "rpm", s.order_map.rpm, "rpm")
        _dataset(rpm_order, "order", s.order_map.axis, "1")
        _dataset(rpm_order, "magnitude", s.order_map.magnitude, s.unit)
        _dataset(rpm_order, "count", s.order_map.count, "1")
    _peaks(group.create_group(lay.PEAKS), s.peaks, s.unit)
    _peaks(group.create_group(lay.ORDER_PEAKS), s.order_peaks, s.unit)


def _rms(group: h5py.Group, curve: RpmCurve, unit: str, *, spread: bool) -> None:
    group.attrs.update({"unit": unit, "bin_rpm": curve.bin_rpm, "direction": curve.direction})
    _dataset(group, "rpm", curve.rpm, "rpm")
    _dataset(group, "rms", curve.rms, unit)
    _dataset(group, "count", curve.count, "1")
    if spread:
        _dataset(group, "spread", curve.spread, unit)


def _peaks(group: h5py.Group, peaks: list[Resonance], unit: str) -> None:
    """A resonance table: one column per field (``PEAK_COLUMNS``)."""
    group.attrs["unit"] = unit
    values = {
        "rpm": [p.rpm for p in peaks],
        "frequency_hz": [p.frequency_hz for p in peaks],
        "amplitude": [p.amplitude for p in peaks],
        "prominence": [p.prominence for p in peaks],
        "damping_ratio": [np.nan if p.damping_ratio is None else p.damping_ratio for p in peaks],
        "at_edge": [p.at_edge for p in peaks],
    }
    for name, column_unit in lay.PEAK_COLUMNS.items():
        dtype = bool if name == "at_edge" else np.float64
        _dataset(group, name, np.asarray(values[name], dtype=dtype), column_unit or unit)


def _sweep_table(group: h5py.Group, sweeps: list[Sweep]) -> None:
    """The run's sweeps: one row each."""
    group.attrs["directions"] = json.dumps([s.direction for s in sweeps])
    values = {
        "t_start": [s.t_start for s in sweeps],
        "t_stop": [s.t_stop for s in sweeps],
        "rpm_start": [s.rpm_start for s in sweeps],
        "rpm_stop": [s.rpm_stop for s in sweeps],
        "rate": [s.rate_rpm_per_s for s in sweeps],
    }
    for name, unit in lay.SWEEP_COLUMNS.items():
        _dataset(group, name, np.asarray(values[name], dtype=np.float64), unit)


def _order_cuts(group: h5py.Group, s: StationResult) -> None:
    """Every order's cut over the whole run, each block tagged with its sweep."""
    for order, cut in s.cuts.items():
        g = group.create_group(order_label(order))
        g.attrs.update({"order": order, "unit": s.unit, "scaling": "rms"})
        sweep_of = np.full(cut.t.size, -1, dtype=np.int64)
        for k, sw in enumerate(s.sweeps):
            sweep_of[(cut.t >= sw.sweep.t_start) & (cut.t <= sw.sweep.t_stop)] = k
        _dataset(g, "t", cut.t, "s")
        _dataset(g, "rpm", cut.rpm, "rpm")
        _dataset(g, "magnitude", cut.magnitude, s.unit)
        _dataset(g, "phase", cut.phase, "rad")
        _dataset(g, "sweep", sweep_of, "1")


def _station_sweeps(group: h5py.Group, s: StationResult) -> None:
    """Each sweep's RMS curve and the resonances of its RMS curve and order cuts."""
    for k, sw in enumerate(s.sweeps):
        g = group.create_group(str(k))
        g.attrs.update(sw.sweep.as_dict())
        if sw.rms is not None:
            _rms(g.create_group(lay.RMS), sw.rms, s.unit, spread=False)
        _peaks(g.create_group(lay.PEAKS), sw.peaks, s.unit)
        cut_peaks = g.create_group(lay.ORDER_PEAKS, track_order=True)
        for order, found in sw.cut_peaks.items():
            pg = cut_peaks.create_group(order_label(order))
            pg.attrs["order"] = order
            _peaks(pg, found, s.unit)


def _steady(group: h5py.Group, r: SteadyResult, units: dict[str, str]) -> None:
    """A steady stretch: its excitation lines and every channel's spectrum."""
    group.attrs.update(
        {"rpm": r.segment.rpm, "t_start": r.segment.t_start, "t_stop": r.segment.t_stop}
    )
    group.attrs["scaling"] = "peak"
    group.attrs[lay.LINE_LABELS] = json.dumps([line.label for line in r.lines])
    _dataset(group, lay.LINE_HZ, np.array([line.frequency_hz for line in r.lines]), "Hz")
    for channel, (f_hz, amplitude) in r.spectra.items():
        spectrum = group.create_group(channel)
        spectrum.attrs["unit"] = units.get(channel, "")
        _dataset(spectrum, "f_hz", f_hz, "Hz")
        _dataset(spectrum, "amplitude", amplitude, spectrum.attrs["unit"])
