"""The model's per-station quantities: angle, angular velocity and acceleration of a stepped
sweep against the analytic steady state of a two-DOF chain, |X(jw)| w^n / sqrt(2); the results
file they are written to (names, units, quantity attributes); the gear bodies' translations."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.model.description import load_driveline, parse_driveline
from torsionlab.model.output import write_sweep
from torsionlab.model.simulate import stepped_sweep
from torsionlab.processing.results import read_results

J_A, J_B, K, ZETA = 0.1, 0.3, 1.0e4, 0.05  # kg m^2, kg m^2, N m/rad, shaft damping ratio
TORQUE_AMPLITUDE = 5.0  # N m, 2nd order of the input
TWO_DOF = f"""
[model]
name = "two-dof"
input = "a"
[[inertia]]
name = "a"
inertia = {J_A}
station = "input"
[[inertia]]
name = "b"
inertia = {J_B}
station = "output"
[[shaft]]
between = ["a", "b"]
k = {K}
damping_ratio = {ZETA}
[excitation]
node = "a"
torque_mean = 10.0
torque_amplitude = {TORQUE_AMPLITUDE}
order = 2.0
[[load]]
node = "b"
share = 1.0
"""
# about the resonance sqrt(K (1/J_A + 1/J_B)) / 2 pi = 58.1 Hz (1743 rpm), below and above it
RPM = np.array([1000.0, 1500.0, 1743.0, 2500.0])


def analytic(rpm: float) -> dict[str, complex]:
    """Complex angle amplitude of each station at the 2nd order: (K - w^2 M + i w C) X = F,
    C the shaft's damper (eq. 12: 2 zeta sqrt(k Ja Jb / (Ja + Jb))) and the load's speed
    regulator (sum J / 2 s, the equations' SPEED_CONTROL_S) on b."""
    w = 2 * rpm / 60 * 2 * np.pi
    c = 2 * ZETA * np.sqrt(K * J_A * J_B / (J_A + J_B))
    regulator = (J_A + J_B) / 2.0
    stiffness = np.array([[K, -K], [-K, K]])
    damping = np.array([[c, -c], [-c, c + regulator]])
    x = np.linalg.solve(stiffness - w**2 * np.diag([J_A, J_B]) + 1j * w * damping,
                        np.array([TORQUE_AMPLITUDE, 0.0]))  # fmt: skip
    return {"input": x[0], "output": x[1]}


@pytest.fixture(scope="module")
def two_dof():
    driveline = parse_driveline(TWO_DOF, name="two-dof")
    return driveline, stepped_sweep(driveline, RPM)


def test_velocity_and_acceleration_match_the_analytic_steady_state(two_dof):
    """RMS angular velocity |X| w / sqrt(2) and acceleration |X| w^2 / sqrt(2) within 0.1 %;
    the angle |X| / sqrt(2) within 1 % (its linear trend removal takes a little of it)."""
    _, sweep = two_dof
    assert sweep.settled.all()
    for i, rpm in enumerate(RPM):
        w = 2 * rpm / 60 * 2 * np.pi
        for k, station in enumerate(sweep.stations):
            rms = abs(analytic(rpm)[station]) / np.sqrt(2)
            assert sweep.velocity_rms[i, k] == pytest.approx(w * rms, rel=1e-3), (rpm, station)
            assert sweep.acceleration_rms[i, k] == pytest.approx(w**2 * rms, rel=1e-3)
            assert sweep.rms[i, k] == pytest.approx(rms, rel=0.01)
    assert sweep.body_translations == [] and sweep.body_acceleration_rms.shape == (RPM.size, 0)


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
