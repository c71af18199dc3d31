"""Modal analysis against published answers (the sources are named in each test) and the
paper's chain (docs/model.md)."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.model.description import load_driveline, parse_driveline
from torsionlab.model.modal import campbell, excitation_orders, modes

from support.drivelines import chain


@pytest.mark.parametrize(
    ("inertias", "stiffnesses", "expected"),
    [
        ((211.4, 8.3), (9.775e6,), (0.0, 176.1)),
        (
            (3.5e-3, 3.5e-3, 3.5e-3, 0.15, 0.05),
            (12e3, 12e3, 14e3, 10e3),
            (0.0, 81.21, 141.21, 378.95, 536.36),
        ),
    ],
    ids=["2-DOF", "5-DOF"],
)
def test_textbook_chains(inertias, stiffnesses, expected):
    """Friswell et al., Dynamics of Rotating Machines (2010), ch. 9 examples, as reproduced in the
    openTorsion tests: natural frequencies to the published digits (within 0.1 %)."""
    found = [m.frequency_hz for m in modes(chain(inertias, stiffnesses))]
    assert found[0] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(found[1:], expected[1:], rtol=1e-3)


def test_textbook_geared_system():
    """Friswell et al. (2010), ch. 9, as in the openTorsion tests: a motor (Im) on a shaft km to
    a gear pair of ratio 1 (two gears Ig, mesh rigid) driving two rotors (Ir) on shafts kR:
    425.4, 634.1, 3247.2 Hz (non-zero modes), within 0.1 %."""
    geared = parse_driveline(
        "[[inertia]]\nname = 'motor'\ninertia = 400e-6\n"
        "[[inertia]]\nname = 'pinion'\ninertia = 25e-6\n"
        "[[inertia]]\nname = 'wheel'\ninertia = 25e-6\n"
        "[[inertia]]\nname = 'rotor1'\ninertia = 700e-6\n"
        "[[inertia]]\nname = 'rotor2'\ninertia = 700e-6\n"
        "[[shaft]]\nbetween = ['motor', 'pinion']\nk = 1e4\n"
        "[[gear]]\ninput = 'pinion'\noutput = 'wheel'\nratio = 1.0\n"
        "[[shaft]]\nbetween = ['wheel', 'rotor1']\nk = 5e3\n"
        "[[shaft]]\nbetween = ['wheel', 'rotor2']\nk = 5e3\n"
    )
    found = [m.frequency_hz for m in modes(geared)]
    assert found[0] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(found[1:], [425.4, 634.1, 3247.2], rtol=1e-3)


def test_paper_chain_free_free_and_wheels_fixed():
    """The paper's Table 1 as one chain (assumption I-9, docs/model.md: referred to the drive
    shaft): U-joints at ratio 1, mesh rigid, undamped; the 1e11 couplings rigid. Free-free 0,
    5.55, 8.36, 58.91, 110.92, 228.54, 515.91 Hz; wheels fixed 8.26, 58.91, 110.80 Hz (an
    independent eigenvalue computation of Table 1's chain; docs/model.md, "The paper's
    powertrain"); within 0.5 %."""
    paper = load_driveline("paper-2020")
    free = [m.frequency_hz for m in modes(paper, rigid_meshes=True)]
    assert free[0] == pytest.approx(0.0, abs=1e-6)
    np.testing.assert_allclose(free[1:7], [5.55, 8.36, 58.91, 110.92, 228.54, 515.91], rtol=5e-3)
    fixed = modes(paper, rigid_meshes=True, fixed=("wheel_left", "wheel_right"))
    np.testing.assert_allclose(
        [m.frequency_hz for m in fixed[:3]], [8.26, 58.91, 110.80], rtol=5e-3
    )


def test_the_rigid_couplings_change_no_mode():
    """k4, k6, k10 = 1e11 kept as springs instead of rigid: no mode below 3 kHz moves by more
    than 0.01 Hz (why the model makes them rigid; docs/model.md, "Assumptions")."""
    paper = load_driveline("paper-2020")
    rigid = [m.frequency_hz for m in modes(paper, rigid_meshes=True)]
    kept = [m.frequency_hz for m in modes(_with_rigid_above(paper, 1e12), rigid_meshes=True)]
    below = [f for f in kept if f < 3000]
    assert len(below) == len([f for f in rigid if f < 3000])
    np.testing.assert_allclose(below, [f for f in rigid if f < 3000], atol=0.01)


def _with_rigid_above(driveline, threshold):
    from dataclasses import replace

    return replace(driveline, rigid_above=threshold)


def test_mesh_as_a_spring_and_damping():
    """With the mesh as its torsional spring k_m (eps3 R_p)^2 = 5.66e5 N m/rad (the gear bodies
    left out) the upper modes drop to 110.73 and 226.61 Hz (docs/model.md, "The paper's powertrain"); eq. (12) damping
    leaves the 8.4 Hz shuffle mode almost undamped (modal zeta 0.0008) and the 5.55 Hz mode at
    0.003 (assumption I-15, docs/model.md)."""
    from dataclasses import replace

    paper = replace(load_driveline("paper-2020"), bodies=())
    assert paper.meshes[0].stiffness * paper.meshes[0].lever ** 2 == pytest.approx(5.66e5, rel=2e-3)
    found = modes(paper)
    freqs = [m.frequency_hz for m in found]
    np.testing.assert_allclose(freqs[3:6], [58.91, 110.73, 226.61], rtol=2e-3)
    assert found[1].damping_ratio == pytest.approx(0.003, rel=0.1)
    assert found[2].damping_ratio == pytest.approx(0.0008, rel=0.1)
    assert "input" in found[3].dominant_stations  # 58.9 Hz: J1 against J2 on k1


def test_modal_damping_model_gives_every_mode_its_ratio():
    text = load_driveline("paper-2020")
    from dataclasses import replace

    from torsionlab.model.description import Damping

    damped = replace(text, damping=Damping(model="modal", ratio=0.03))
    ratios = [m.damping_ratio for m in modes(damped)[1:8]]
    np.testing.assert_allclose(ratios, 0.03, rtol=1e-6)


def test_campbell_lines_of_the_paper():
    """Excitation lines as input orders: 2nd order, U-joint 2/i1 (37.04 Hz at 1500 rpm), mesh
    10/i1 (185.19 Hz at 1500 rpm); crossings where the line meets a mode."""
    paper = load_driveline("paper-2020")
    orders = excitation_orders(paper)
    assert orders["order 2"] == pytest.approx(2.0)
    assert 1500 / 60 * orders["U-joint 2x drive_shaft"] == pytest.approx(37.037, abs=1e-3)
    assert 1500 / 60 * orders["hypoid mesh"] == pytest.approx(185.185, abs=1e-3)
    found = modes(paper)
    crossings = campbell(paper, found, rpm_range=(1000, 3500))
    second = [c for c in crossings if c.line == "order 2"]
    assert [round(c.rpm) for c in second] == [
        round(60 * found[3].frequency_hz / 2),
        round(60 * found[4].frequency_hz / 2),
    ]


def test_gear_bodies_move_the_torsional_modes_little():
    """The pinion and gear translations and rocking on 5e8 N/m bearings: 21 coordinates (the
    paper's 26 less the three rigid couplings and the uncoupled intermediate support); the
    torsional modes move by less than 4 % (assumption I-16, docs/model.md: 106.4 ... 110.7 Hz for
    bearings from 1e8 N/m to rigid)."""
    from dataclasses import replace

    paper = load_driveline("paper-2020")
    with_bodies = modes(paper)
    without = modes(replace(paper, bodies=()))
    assert len(with_bodies) == 21 and len(without) == 11
    for k in (1, 2, 3, 4):  # 5.55, 8.35, 58.9, 110.7 Hz
        assert with_bodies[k].frequency_hz == pytest.approx(without[k].frequency_hz, rel=0.04)
    assert 106.8 < with_bodies[4].frequency_hz < 110.73
    assert any(s.startswith("pinion_body.") for m in with_bodies for s in m.dominant_stations)


@pytest.mark.parametrize(
    ("rpm_range", "message"),
    [
        ((0.0, 3500.0), "rpm_range=0.0 must be positive"),
        ((1000.0, float("inf")), "rpm_range=inf must be a finite number"),
        ((1000.0, 1e9), "rpm_range=1000000000.0 must be at most 100000 rpm"),
        ((3500.0, 1000.0), "must run from a lower to a higher speed"),
    ],
)
def test_campbell_refuses_speed_ranges_beyond_the_limits(paper, rpm_range, message):
    with pytest.raises(ValueError) as info:
        campbell(paper, [], rpm_range=rpm_range)
    assert message in str(info.value)
