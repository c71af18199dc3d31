"""Modal analysis against published answers (the sources are named in each test) and the
paper's chain (docs/model.md)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from torsionlab.cli import main
from torsionlab.model.description import load_driveline, parse_driveline
from torsionlab.model.modal import campbell, excitation_orders, modes


def chain(inertias, stiffnesses):
    text = "".join(f'[[inertia]]\nname = "n{i}"\ninertia = {j!r}\n' for i, j in enumerate(inertias))
    text += "".join(
        f'[[shaft]]\nbetween = ["n{i}", "n{i + 1}"]\nk = {k!r}\n' for i, k in enumerate(stiffnesses)
    )
    return parse_driveline(text)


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


def test_modal_command(capsys):
    assert main(["modal", "--rigid-mesh", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"] == "paper-2020"
    first = summary["modes"][1]
    assert set(first) == {"frequency_hz", "damping_ratio", "dominant_stations", "shape"}
    assert first["frequency_hz"] == pytest.approx(5.55, rel=5e-3)
    assert main(["modal", "--model", "no-such-model"]) == 2
    assert "no such model" in capsys.readouterr().err
    assert main(["modal", "--fix", "bogus"]) == 2
    assert "bogus" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "[[inertia]]\nname = 'a'\ninertia = -1\n",
            "must be positive, got -1 (<model>: inertia 'a'.inertia)",
        ),
        (
            "[[inertia]]\nname = 'a'\ninertia = 1\n[[shaft]]\nbetween = ['a', 'b']\nk = 1\n",
            "'b' is not a declared",
        ),
        (
            "[[inertia]]\nname = 'a'\ninertia = 1\n[[inertia]]\nname = 'b'\ninertia = 1\n[[shaft]]\nbetween = ['a', 'b']\n",
            "needs k, or shear_modulus",
        ),
        ("[[inertia]]\nname = 'a'\ninertia = 1\nspeed = 3\n", "unknown key 'speed'"),
        ("[model]\nname = 1\n[[inertia]]\nname = 'a'\ninertia = 1\n", "must be a string"),
        ("", "at least one [[inertia]]"),
        ("x = [", "invalid TOML"),
    ],
)
def test_bad_descriptions_name_the_field(text, message):
    from torsionlab.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        parse_driveline(text)
    assert message in str(info.value)


def test_shaft_from_geometry_and_eq12_damping():
    """Eq. (12): k = G pi (D^4 - d^4) / (32 L) and c = 2 zeta sqrt(k Ja Jb / (Ja + Jb))."""
    d = parse_driveline(
        "[[inertia]]\nname = 'a'\ninertia = 0.002\n[[inertia]]\nname = 'b'\ninertia = 0.003\n"
        "[[shaft]]\nbetween = ['a', 'b']\nshear_modulus = 79e9\nouter_diameter = 0.073\n"
        "inner_diameter = 0.065\nlength = 0.6\ndamping_ratio = 0.05\n"
    )
    k = 79e9 * np.pi * (0.073**4 - 0.065**4) / (32 * 0.6)
    assert d.shafts[0].stiffness == pytest.approx(k)
    assert d.shafts[0].damping == pytest.approx(2 * 0.05 * np.sqrt(k * 0.002 * 0.003 / 0.005))


def test_a_mesh_must_roll_without_slip():
    """Speed ratios given against the teeth are refused; not given, they follow the teeth."""
    from torsionlab.errors import ConfigError

    text = (
        "[[inertia]]\nname = 'p'\ninertia = 1\nspeed_ratio = 1\n"
        "[[inertia]]\nname = 'g'\ninertia = 1\nspeed_ratio = 1\n"
        "[[mesh]]\npinion = 'p'\ngear = 'g'\npinion_teeth = 10\ngear_teeth = 41\n"
        "stiffness = 1e8\nlever = 0.02\n"
    )
    with pytest.raises(ConfigError, match="roll without slip"):
        parse_driveline(text)
    ok = parse_driveline(
        text.replace("ratio = 1\n[[mesh]]", "ratio = 0.24390243902439024\n[[mesh]]")
    )
    assert ok.meshes[0].gear_teeth == 41
    derived = parse_driveline(text.replace("speed_ratio = 1\n", ""))
    assert derived.node("g").speed_ratio == pytest.approx(10 / 41)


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


TWO = "[[inertia]]\nname = 'a'\ninertia = 1\n[[inertia]]\nname = 'b'\ninertia = 1\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (TWO + "[[shaft]]\nbetween = ['a', 'a']\nk = 1\n", "two different inertias"),
        (
            TWO + "[[gear]]\ninput = 'a'\noutput = 'c'\nratio = 2\n",
            "'c' is not a declared [[inertia]] (<model>: gear[0].output)",
        ),
        (TWO + "[[u_joint]]\ninput = 'a'\noutput = 'a'\nangle_deg = 1\n", "input and output"),
        (TWO + "[damping]\nmodel = 'modal'\nratio = -0.1\n", "must not be negative"),
        (TWO + "[[inertia]]\nname = 'c'\ninertia = 1\nstation = 'x/y'\n", "must be letters"),
        (
            TWO.replace("name = 'b'", "name = 'b'\nstation = 's'").replace(
                "name = 'a'", "name = 'a'\nstation = 's'"
            ),
            "already another",
        ),
        (TWO + "[excitation]\nnode = 'a'\ntorque_mean = 10\n", "run away"),
        (
            TWO + "[excitation]\nnode = 'a'\ntorque_mean = 10\n[[load]]\nnode = 'b'\nshare = 0.5\n",
            "run away",
        ),
        (
            TWO + "[[mesh]]\npinion = 'a'\ngear = 'b'\npinion_teeth = 10\ngear_teeth = 10\n"
            "stiffness = 1e8\npressure_angle_deg = 95\nspiral_angle_deg = 10\npinion_radius = 0.04\n",
            "[0, 90) degrees",
        ),
        (
            TWO + "[[mesh]]\npinion = 'a'\ngear = 'b'\npinion_teeth = 10\ngear_teeth = 10\n"
            "stiffness = 1e8\nstiffness_amplitude = 2e8\nlever = 0.02\n",
            "below the mean stiffness",
        ),
        (
            TWO + "[[mesh]]\npinion = 'a'\ngear = 'b'\npinion_teeth = 10\ngear_teeth = 10\n"
            "stiffness = 1e8\nbacklash = -1e-4\nlever = 0.02\n",
            "must not be negative",
        ),
    ],
)
def test_more_bad_descriptions(text, message):
    """Review findings: inputs the parser let through before."""
    from torsionlab.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        parse_driveline(text)
    assert message in str(info.value)


def test_loops_are_refused():
    from torsionlab.errors import ConfigError

    loop = (
        TWO
        + "[[u_joint]]\ninput = 'a'\noutput = 'b'\nangle_deg = 2\n[[shaft]]\nbetween = ['a', 'b']\nk = 100\n"
    )
    with pytest.raises(ConfigError, match="move together"):
        modes(parse_driveline(loop))
    joints = (
        TWO
        + "[[u_joint]]\ninput = 'a'\noutput = 'b'\nangle_deg = 2\n[[u_joint]]\ninput = 'b'\noutput = 'a'\nangle_deg = 3\n"
    )
    with pytest.raises(ConfigError, match="closes a loop"):
        modes(parse_driveline(joints))


def test_u_joint_behind_a_speed_change_uses_its_own_shafts_ratio():
    """A -rigid(referred gear)- B -U-joint- C with B, C at twice A's speed: C's angle is the
    Cardan function of B's physical angle (review finding: the node's own ratio was used)."""
    import math

    from torsionlab.model.equations import compile_equations, node_state

    text = (
        "[[inertia]]\nname = 'a'\ninertia = 1\n"
        "[[inertia]]\nname = 'b'\ninertia = 1\nspeed_ratio = 2\n"
        "[[inertia]]\nname = 'c'\ninertia = 1\nspeed_ratio = 2\n"
        "[[shaft]]\nbetween = ['a', 'b']\nk = 1e12\n"
        "[[u_joint]]\ninput = 'b'\noutput = 'c'\nangle_deg = 30\n"
    )
    e = compile_equations(parse_driveline(text))
    y = np.array([0.4, 0.0])
    nodes = 3
    theta, rate, d1, d2 = (np.empty(nodes) for _ in range(4))
    node_state(y, e.params[0], e.params[2], e.params[3], theta, rate, d1, d2)
    physical_b = 2 * 0.4
    expected = math.atan2(math.tan(physical_b), math.cos(math.radians(30))) / 2
    assert theta[2] == pytest.approx(expected, rel=1e-12)


def test_physical_values_through_a_gear_stage_are_referred():
    """Eqs. (4)-(8): a chain given in physical values with a rigid gear stage (ratio 1.35) has
    the modes of its chain referred to the input shaft (J / i^2, k / i^2 behind the stage)."""
    physical = parse_driveline(
        "[model]\ninput = 'a'\nvalues = 'physical'\n"
        "[[inertia]]\nname = 'a'\ninertia = 0.05\n[[inertia]]\nname = 'b'\ninertia = 0.2086\n"
        "[[inertia]]\nname = 'c'\ninertia = 0.01\n[[inertia]]\nname = 'd'\ninertia = 0.5\n"
        "[[shaft]]\nbetween = ['a', 'b']\nk = 5500\n"
        "[[gear]]\ninput = 'b'\noutput = 'c'\nratio = 1.35\n"
        "[[shaft]]\nbetween = ['c', 'd']\nk = 2000\n"
    )
    assert physical.node("d").speed_ratio == pytest.approx(1 / 1.35)
    i2 = 1.35**2
    referred = chain((0.05, 0.2086 + 0.01 / i2, 0.5 / i2), (5500, 2000 / i2))
    np.testing.assert_allclose(
        [m.frequency_hz for m in modes(physical)][1:],
        [m.frequency_hz for m in modes(referred)][1:],
        rtol=1e-9,
    )


def test_speed_ratios_that_disagree_are_refused():
    from torsionlab.errors import ConfigError

    text = (
        "[[inertia]]\nname = 'a'\ninertia = 1\nspeed_ratio = 1\n"
        "[[inertia]]\nname = 'b'\ninertia = 1\nspeed_ratio = 1\n"
        "[[gear]]\ninput = 'a'\noutput = 'b'\nratio = 2\n"
    )
    with pytest.raises(ConfigError, match="speeds it links disagree"):
        parse_driveline(text)
    with pytest.raises(ConfigError, match="speeds it links disagree"):
        parse_driveline(
            "[[inertia]]\nname = 'a'\ninertia = 1\nspeed_ratio = 1\n"
            "[[inertia]]\nname = 'b'\ninertia = 1\nspeed_ratio = 2\n"
            "[[shaft]]\nbetween = ['a', 'b']\nk = 10\n"
        )
