"""Results files with known resonances (tests import it): a measured/simulated pair whose
modes sit at the paper's bench frequencies and its model's offsets from them, curves of
single-degree-of-freedom modes in the 2nd order."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from torsionlab.acquisition.channels import SampledChannel
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.quantities import channel_attributes
from torsionlab.processing.results import RunResults, StationResult, write_results
from torsionlab.processing.rpmbins import RpmCurve

MEASURED_HZ = (35.0, 55.7, 88.3)
OFFSETS_PCT = (-4.857, -4.309, +5.663)  # the paper's model against its bench, in our convention
SIMULATED_HZ = [f * (1 + d / 100) for f, d in zip(MEASURED_HZ, OFFSETS_PCT, strict=True)]
RPM = np.arange(800.0, 3000.0, 1.0)
OMEGA = 2.0 * RPM / 60 * 2 * np.pi  # the 2nd order, rad/s
RADIUS = 0.05  # m


def curve(rpm, modes_hz, zeta=0.005, order=2.0):
    """RMS of a sum of SDOF responses excited by the order (rad)."""
    f = order * rpm / 60
    total = np.zeros(rpm.size, complex)
    for fn in modes_hz:
        r = f / fn
        total += 1e-4 / (1 - r**2 + 2j * zeta * r)
    return np.abs(total)


def station_result(name, station, unit, rms, *, kind="torsional", attributes=None):
    return StationResult(
        name=name,
        kind=kind,
        station=station,
        unit=unit,
        rms=RpmCurve(RPM, rms, np.ones(RPM.size, int), np.zeros(RPM.size), 2.0, "up"),
        order_rpm=np.empty(0),
        order_magnitude=np.empty(0),
        peaks=find_resonances(RPM, rms, order=2.0),
        attributes=attributes or {},
    )


def write_curves(path: Path, stations: list[StationResult]) -> Path:
    results = RunResults(path, "0" * 64, "id", ProcessingParameters(bin_rpm=2.0), "enc",
                         RPM, RPM, stations, [])  # fmt: skip
    return write_results(results, path)


def results_file(path: Path, station: str, unit: str, modes_hz, *, name=None, kind="torsional"):
    return write_curves(path, [station_result(name or station, station, unit, curve(RPM, modes_hz),
                                              kind=kind)])  # fmt: skip


def accelerometer(**mounting) -> dict:
    spec = SampledChannel(name="acc", fs=1000.0, unit="m/s^2", quantity="acceleration",
                          **mounting)  # fmt: skip
    return channel_attributes(spec)
