"""Time integration of the driveline model: linear case against the harmonic solution and the
modes, fast path against scipy's adaptive RK45, the 1500 rpm lines; the angle, angular
velocity and acceleration of a two-DOF chain against its analytic steady state."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from torsionlab.model.description import Damping
from torsionlab.model.equations import compile_equations
from torsionlab.model.modal import modes
from torsionlab.model.response import harmonic_response
from torsionlab.model.simulate import (
    common_period_revolutions,
    reference_point,
    runup,
    steady_spectra,
    stepped_sweep,
)
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.spectra import amplitude_spectrum

from support.drivelines import J_A, J_B, RPM, TORQUE_AMPLITUDE, ZETA, K


@pytest.fixture(scope="module")
def linear(paper):
    """Backlash closed (none), constant mesh stiffness, no transmission error, U-joint angles 0;
    light modal damping (0.01) so that every station's peak sits on its mode (with eq. 12 damping
    at 0.05 the 110.7 Hz peaks lie about 1.3 % low, on the flank of the 58.9 Hz mode)."""
    return replace(
        paper,
        damping=Damping(model="modal", ratio=0.01),
        u_joints=tuple(replace(j, angle=0.0) for j in paper.u_joints),
        meshes=tuple(
            replace(m, backlash=0.0, stiffness_amplitude=0.0, error_amplitude=0.0)
            for m in paper.meshes
        ),
    )


def harmonic_rms(driveline, rpm):
    """Steady-state RMS of every station from the linear model's frequency response."""
    return {
        station: float(v[0]) for station, v in harmonic_response(driveline, np.array([rpm])).items()
    }


def test_common_period():
    # The paper's orders repeat after 27 input revolutions (assumption I-27, docs/model.md).
    assert common_period_revolutions([2.0, 2 / 1.35, 10 / 1.35]) == 27
    assert common_period_revolutions([2.0]) == 1


def test_linear_case_matches_the_harmonic_solution(linear):
    """The time response of the linear case equals the analytic steady state within 1 %."""
    rpm = np.array([1200.0, 1767.0, 2500.0, 3320.0])
    sweep = stepped_sweep(linear, rpm)
    assert sweep.settled.all()
    for i, r in enumerate(rpm):
        truth = harmonic_rms(linear, r)
        largest = max(truth.values())
        for k, station in enumerate(sweep.stations):
            # stations below a thousandth of the largest (the wheels, 1e-7 rad) keep a trace
            # of the slow 5.5 Hz transient: the sweep's settling does not wait for them
            if truth[station] > 1e-3 * largest:
                assert sweep.rms[i, k] == pytest.approx(truth[station], rel=0.01), (r, station)


def test_linear_sweep_peaks_at_the_modes(linear):
    """RMS peaks of a fine sweep across the two 2nd-order crossings lie at the modal
    frequencies within 0.5 %."""
    found = modes(linear)
    for mode, station in ((found[3], "input"), (found[4], "differential")):
        centre = 60 * mode.frequency_hz / 2
        rpm = np.arange(centre * 0.97, centre * 1.03, 3.0)
        sweep = stepped_sweep(linear, rpm)
        k = sweep.stations.index(station)
        peaks = [p for p in find_resonances(rpm, sweep.rms[:, k], order=2.0) if not p.at_edge]
        assert len(peaks) == 1
        assert peaks[0].frequency_hz == pytest.approx(mode.frequency_hz, rel=0.005)


@pytest.mark.parametrize(
    ("rpm", "bodies"), [(1300.0, False), (3000.0, True)], ids=["torsional", "with-bodies"]
)
def test_fast_path_matches_the_reference_path(paper, rpm, bodies):
    """Full nonlinear model (U-joints, time-varying mesh stiffness, error, backlash; with and
    without the gear bodies on their bearings): the compiled fixed-step RK4 and scipy's
    adaptive RK45 agree within 1 % (RK45 at rtol 1e-6: tighter changes nothing here but time)."""
    driveline = paper if bodies else replace(paper, bodies=())
    equations = compile_equations(driveline)
    sweep = stepped_sweep(
        driveline, np.array([rpm]), equations=equations, max_windows=2, tolerance=1.0
    )
    period = 27 * 60 / rpm
    duration = np.ceil(1.0 / sweep.step_s[0]) * sweep.step_s[0] + 2 * period  # same span
    reference, nfev, _ = reference_point(
        driveline, rpm, duration_s=duration, window_s=period, equations=equations, rtol=1e-6
    )
    assert nfev > 0
    for k, station in enumerate(sweep.stations):
        assert sweep.rms[0, k] == pytest.approx(reference[station], rel=0.01), station


def test_lines_at_1500_rpm(paper):
    """At 1500 rpm the torsional spectrum shows the 2nd order (50 Hz), the U-joint line
    (37.04 Hz) and the mesh (185.19 Hz) at those frequencies (Xu, Zhu, Xia 2020, section 3.1 and eq. 35)."""
    period = 27 * 60 / 1500  # 1.08 s: every line on a bin of a 1.08 s window
    result = runup(paper, rpm_start=1500, rpm_stop=1500, duration_s=1.0 + 3 * period,
                   sample_rate=2000.0)  # fmt: skip
    keep = result.t >= result.t[-1] - 3 * period
    t = result.t[keep]
    angle = result.angles["transmission_output"][keep]
    nominal = 1500 * 2 * np.pi / 60 / 1.35 * t  # the transmission output's mean rotation
    vibration = angle - nominal
    vibration -= np.polyval(np.polyfit(t, vibration, 1), t)
    f, amplitude = amplitude_spectrum(vibration, 2000.0, resolution_hz=1 / period)
    for line in (50.0, 1500 / 60 / 1.35 * 2, 1500 / 60 / 1.35 * 10):
        k = int(np.argmin(np.abs(f - line)))
        assert abs(f[k] - line) < 0.02
        neighbours = np.r_[amplitude[k - 6 : k - 2], amplitude[k + 3 : k + 7]]
        assert amplitude[k] > 10 * neighbours.max(), line


# -- a two-DOF chain's quantities (tests/support/drivelines.py) --------------------------------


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


# -- limits (docs/model.md, "Limits"): refused before anything is integrated ---------------


@pytest.mark.parametrize(
    ("rpm", "kwargs", "field", "message"),
    [
        ([1e9], {}, "rpm", "rpm=1000000000.0 must be at most 100000 rpm"),
        ([1000.0, float("nan")], {}, "rpm", "rpm=nan must be a finite number"),
        ([0.0], {}, "rpm", "rpm=0.0 must be positive"),
        ([], {}, "rpm", "must be 1 ... 100000 speeds, got 0"),
        (np.full(100_001, 1000.0), {}, "rpm", "got 100001"),
        ([1000.0], {"max_windows": 0}, "max_windows", "must be an integer 1 ... 100"),
        ([1000.0], {"tolerance": float("nan")}, "tolerance", "must be positive and finite"),
        ([1000.0], {"ramp_s": float("inf")}, "ramp_s", "must be a positive finite number"),
        ([1000.0], {"settle_s": 1e7}, "settle_s", "must be at most 1e+06 s"),
        ([1e-5], {}, "rpm", "RK4 steps at worst, more than 1e+09"),
    ],
)
def test_stepped_sweeps_beyond_the_limits_name_the_argument(two_dof, rpm, kwargs, field, message):
    """1e-5 rpm: a common period of 6e6 s, 6 windows of it at a step of 5.5 ms."""
    from torsionlab.errors import ModelError

    driveline, _ = two_dof
    with pytest.raises(ModelError) as info:
        stepped_sweep(driveline, np.asarray(rpm), **kwargs)
    assert info.value.where == field and message in info.value.message


@pytest.mark.parametrize(
    ("kwargs", "field", "message"),
    [
        ({"rpm_stop": 1e12}, "rpm_stop", "must be at most 100000 rpm"),
        ({"rpm_start": 0.0, "rpm_stop": 0.0}, "rpm_stop", "rpm_stop=0.0 must be positive"),
        ({"rpm_start": -5.0}, "rpm_start", "must not be negative"),
        ({"duration_s": 1e7}, "duration_s", "must be at most 1e+06 s"),
        ({"duration_s": float("nan")}, "duration_s", "must be a positive finite number"),
        ({"sample_rate": 1e9}, "sample_rate", "must be in (0, 1e+07] Hz"),
        ({"duration_s": 1e6}, "duration_s", "RK4 steps, more than 1e+09"),
        ({"duration_s": 1e4}, "duration_s", "samples (times x stations), more than 1e+08"),
    ],
)
def test_runups_beyond_the_limits_name_the_argument(two_dof, kwargs, field, message):
    from torsionlab.errors import ModelError

    driveline, _ = two_dof
    arguments = {"rpm_start": 1000.0, "rpm_stop": 2000.0, "duration_s": 1.0} | kwargs
    with pytest.raises(ModelError) as info:
        runup(driveline, **arguments)
    assert info.value.where == field and message in info.value.message


def test_steady_spectra_refuse_their_limits(two_dof):
    from torsionlab.errors import ModelError

    driveline, _ = two_dof
    with pytest.raises(ModelError) as info:
        steady_spectra(driveline, 1500.0, periods=0)
    assert info.value.where == "periods"
    with pytest.raises(ModelError) as info:
        steady_spectra(driveline, 1e6)
    assert info.value.where == "rpm"


def test_a_stiff_model_cannot_make_a_sweep_run_for_ever():
    """1e-6 kg m^2 on 1e6 N m/rad rings at 225 kHz: 1000 points would need 1.6e9 steps."""
    from torsionlab.errors import ModelError
    from torsionlab.model.description import parse_driveline

    stiff = parse_driveline(
        "[[inertia]]\nname = 'a'\ninertia = 1e-6\nstation = 'in'\n[[inertia]]\nname = 'b'\n"
        "inertia = 1e-6\n[[shaft]]\nbetween = ['a', 'b']\nk = 1e6\n"
    )
    with pytest.raises(ModelError) as info:
        stepped_sweep(stiff, np.linspace(1000.0, 2000.0, 1000))
    assert info.value.where == "rpm"
    assert "highest natural frequency 2.251e+05 Hz" in info.value.message
    assert stepped_sweep(stiff, np.array([1000.0]), max_windows=1).rms.shape == (1, 1)


def test_progress_counts_the_speeds_and_seconds_and_changes_no_number(two_dof, monkeypatch):
    """A sweep integrated in batches and a run-up in stretches, for their progress, give the
    numbers of one call: each point as if alone, each stretch continuing the last exactly."""
    from torsionlab.model import simulate

    driveline, _ = two_dof
    rpm = np.linspace(1000.0, 2500.0, 13)
    events: list = []
    batched = stepped_sweep(driveline, rpm, progress=events.append)
    ramp = runup(driveline, rpm_start=1000, rpm_stop=1500, duration_s=0.5, progress=events.append)
    ends = {e.name: e for e in events if e.finished}
    assert ends["simulate: stepped sweep"].done == 13 and ends["simulate: stepped sweep"].unit
    assert ends["simulate: run-up"].fraction == 1.0
    monkeypatch.setattr(simulate, "PROGRESS_STEPS", 1)  # one kernel call each
    whole = stepped_sweep(driveline, rpm)
    for name in ("rms", "velocity_rms", "acceleration_rms", "windows", "settled", "step_s"):
        assert np.array_equal(getattr(batched, name), getattr(whole, name)), name
    assert batched.rhs_evaluations == whole.rhs_evaluations
    once = runup(driveline, rpm_start=1000, rpm_stop=1500, duration_s=0.5)
    assert np.array_equal(ramp.t, once.t) and ramp.angles.keys() == once.angles.keys()
    assert all(np.array_equal(ramp.angles[s], once.angles[s]) for s in once.angles)


def test_ctrl_c_stops_a_sweep_after_its_batch(paper):
    """Ctrl-C while the compiled kernel runs: a KeyboardInterrupt once its batch is back (a
    handler run inside numba's return gave a SystemError, or a crash)."""
    import os
    import signal
    import threading
    import time

    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    started = time.monotonic()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            stepped_sweep(paper, np.arange(1000.0, 3500.0 + 5, 10.0))
    finally:
        timer.cancel()
    assert time.monotonic() - started < 30
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
