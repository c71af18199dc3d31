"""Driveline descriptions: every mistake names the field; shafts from their geometry;
meshes roll without slip; speed ratios that disagree are refused; physical values are
referred to the input through gear stages."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.model.description import parse_driveline
from torsionlab.model.modal import modes

from support.drivelines import TWO, chain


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
