"""What a simulation writes: a stepped sweep's results file holds every quantity (names,
units, quantity attributes) and the gear bodies' translation accelerations."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.model.description import load_driveline
from torsionlab.model.output import write_sweep
from torsionlab.model.simulate import stepped_sweep
from torsionlab.processing.results import read_results


def test_the_results_file_holds_every_quantity(two_dof, tmp_path):
    driveline, sweep = two_dof
    path, _ = write_sweep(sweep, driveline, tmp_path / "sim.h5")
    curves = read_results(path).stations
    expected = {
        "input": ("angle", "rad", sweep.rms[:, 0]),
        "input.angular_velocity": ("angular_velocity", "rad/s", sweep.velocity_rms[:, 0]),
        "input.angular_acceleration": (
            "angular_acceleration", "rad/s^2", sweep.acceleration_rms[:, 0]
        ),
        "output.angular_acceleration": (
            "angular_acceleration", "rad/s^2", sweep.acceleration_rms[:, 1]
        ),
    }  # fmt: skip
    assert len(curves) == 6
    for name, (quantity, unit, values) in expected.items():
        curve = curves[name]
        assert (curve.quantity, curve.unit, curve.station, curve.kind) == (
            quantity, unit, name.split(".")[0], "simulated"
        )  # fmt: skip
        assert curve.rms == pytest.approx(values, rel=1e-12)


def test_gear_bodies_export_their_translation_accelerations(tmp_path):
    """paper-2020 at one speed: three translations of each gear body, station its name,
    attribute axis; all finite and positive (the mesh moves them)."""
    paper = load_driveline("paper-2020")
    sweep = stepped_sweep(paper, np.array([1500.0]), max_windows=2, tolerance=1.0)
    names = [f"{b}.{axis}" for b in ("pinion_body", "gear_body") for axis in "xyz"]
    assert sweep.body_translations == names
    assert np.all(np.isfinite(sweep.body_acceleration_rms))
    assert np.all(sweep.body_acceleration_rms > 0)
    path, _ = write_sweep(sweep, paper, tmp_path / "sim.h5")
    curves = read_results(path).stations
    z = curves["pinion_body.z.acceleration"]
    assert (z.station, z.quantity, z.unit, z.axis) == ("pinion_body", "acceleration", "m/s^2", "z")
    assert z.rms[0] == pytest.approx(sweep.body_acceleration_rms[0, 2])
