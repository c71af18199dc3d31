"""Time integration of the driveline model: linear case against the harmonic solution and the
modes, fast path against scipy's adaptive RK45, the 1500 rpm lines, and the simulate command."""

from __future__ import annotations

import json
from dataclasses import replace

import h5py
import numpy as np
import pytest

from torsionlab.cli import main
from torsionlab.model.description import Damping, load_driveline
from torsionlab.model.equations import compile_equations
from torsionlab.model.modal import modes
from torsionlab.model.response import harmonic_response
from torsionlab.model.simulate import (
    common_period_revolutions,
    reference_point,
    runup,
    stepped_sweep,
)
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.spectra import amplitude_spectrum


@pytest.fixture(scope="module")
def paper():
    return load_driveline("paper-2020")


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


def test_simulate_command_stepped_and_runup(tmp_path, capsys):
    out = tmp_path / "sweep.h5"
    assert main(["simulate", "--rpm", "1600:1900:20", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mode"] == "stepped" and summary["cost"]["rhs_evaluations"] > 0
    peaks = [p for p in summary["peaks"] if p["channel"] == "input" and not p["at_edge"]]
    assert len(peaks) == 1 and peaks[0]["frequency_hz"] == pytest.approx(58.9, rel=0.01)
    with h5py.File(out) as f:
        assert f.attrs["model"] == "paper-2020" and len(f.attrs["model_sha256"]) == 64
        assert f["stations/input/rms_vs_rpm/rms"].attrs["unit"] == "rad"
    assert main(["simulate", "--rpm", "1600:1900:20", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err

    run = tmp_path / "runup.h5"
    code = main(
        ["simulate", "--mode", "runup", "--rpm", "1500:2000:10", "--duration", "6",
         "--out", str(run), "--json"]
    )  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    low, high = summary["rpm_range"]
    assert 1490 < low < 1560 and 1940 < high < 2010
    # the run file is processed like a measurement: the 58.9 Hz resonance near 1767 rpm
    peaks = [p for p in summary["peaks"] if p["channel"] == "enc_input" and not p["at_edge"]]
    assert peaks and min(abs(p["frequency_hz"] - 58.9) for p in peaks) < 0.03 * 58.9


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rpm", "3500:1000:10"], "--rpm"),
        (["--mode", "sideways"], "--mode"),
        (["--td2", "-1"], "--td2"),
        (["--model", "nope"], "no such model"),
    ],
)
def test_simulate_refuses_bad_input(tmp_path, capsys, args, message):
    assert main(["simulate", "--out", str(tmp_path / "x.h5"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("torque", [150.0, -150.0])
def test_static_windup_is_an_equilibrium_on_either_flank(paper, torque):
    """At the static wind-up, turning at the nominal speed with the harmonics off, nothing
    accelerates; a negative mean torque closes the mesh on its coast flank (review finding)."""
    from torsionlab.model.equations import rhs

    driveline = replace(paper, excitation=replace(paper.excitation, torque_mean=torque))
    equations = compile_equations(driveline)
    omega = 150.0
    y = np.concatenate([equations.static_q, np.zeros(equations.n)])
    y[equations.n : equations.n + equations.torsional] = omega
    out = np.empty_like(y)
    run = equations.run_vector(omega, 0.0, 0.0, scale=0.0)
    rhs(1.0, y, out, np.empty(equations.work_size()), *equations.params, run)
    assert np.abs(out[equations.n :]).max() < 1e-3  # rad/s^2, m/s^2


def test_runup_that_cannot_be_processed_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "short.h5"
    code = main(["simulate", "--mode", "runup", "--rpm", "1500:1600:10", "--duration", "0.3",
                 "--out", str(out)])  # fmt: skip
    assert code == 2
    assert "revolutions" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.iterdir())
