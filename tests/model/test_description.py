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


# -- limits, connectivity and the file (docs/model.md, "Limits") ---------------------------

SHAFT = "[[shaft]]\nbetween = ['a', 'b']\n"
MESH = (
    "[[mesh]]\npinion = 'a'\ngear = 'b'\npinion_teeth = 10\ngear_teeth = 10\n"
    "stiffness = 1e8\nlever = 0.02\n"
)


@pytest.mark.parametrize(
    ("text", "field", "message"),
    [
        (TWO.replace("inertia = 1\n", "inertia = 1e-300\n", 1) + SHAFT + "k = 1e4\n",
         "inertia 'a'.inertia", "must be 1e-09 ... 1e+06 kg m^2, got 1e-300"),
        (TWO.replace("inertia = 1\n", "inertia = 1e300\n", 1) + SHAFT + "k = 1e4\n",
         "inertia 'a'.inertia", "got 1e+300"),
        (TWO.replace("inertia = 1\n", "inertia = nan\n", 1) + SHAFT + "k = 1e4\n",
         "inertia 'a'.inertia", "must be a number, got nan"),
        (TWO.replace("inertia = 1\n", "inertia = 1\nmass = 1e9\n", 1) + SHAFT + "k = 1e4\n",
         "inertia 'a'.mass", "must be 1e-06 ... 1e+06 kg"),
        (TWO.replace("inertia = 1\n", "inertia = 1\nspeed_ratio = 1e9\n", 1) + SHAFT + "k = 1\n",
         "inertia 'a'.speed_ratio", "must be 0.001 ... 1000"),
        (TWO + SHAFT + "k = 1e300\n", "shaft 'a-b'.k", "must be 0.001 ... 1e+15 N m/rad"),
        (TWO + SHAFT + "k = inf\n", "shaft 'a-b'.k", "must be a number, got inf"),
        (TWO + SHAFT + "k = 1e4\ndamping_ratio = 100\n", "shaft 'a-b'.damping_ratio",
         "must be 0 ... 10"),
        (TWO + SHAFT + "shear_modulus = 1\nouter_diameter = 0.03\nlength = 0.5\n",
         "shaft 'a-b'.shear_modulus", "must be 1e+06 ... 1e+12 Pa"),
        (TWO + SHAFT + "shear_modulus = 79e9\nouter_diameter = 1e5\nlength = 0.5\n",
         "shaft 'a-b'.outer_diameter", "must be 1e-06 ... 1000 m"),
        (TWO + SHAFT + "shear_modulus = 1e12\nouter_diameter = 900\nlength = 1e-6\n",
         "shaft 'a-b' (k from its geometry)", "must be 0.001 ... 1e+15 N m/rad"),
        (TWO + MESH.replace("1e8", "1e20"), "mesh 'mesh0'.stiffness", "1e+15 N/m, got 1e+20"),
        (TWO + MESH + "backlash = 1.0\n", "mesh 'mesh0'.backlash", "must be -0.01 ... 0.01 m"),
        (TWO + MESH + "error_mean = -1.0\n", "mesh 'mesh0'.error_mean", "-0.01 ... 0.01 m"),
        (TWO + MESH.replace("lever = 0.02", "lever = 1e9"), "mesh 'mesh0'.lever", "1000 m"),
        (TWO + MESH.replace("= 10\ngear", "= 1000000\ngear"), "mesh 'mesh0'.pinion_teeth",
         "must be 1 ... 10000 teeth"),
        (TWO + SHAFT + "k = 1e4\n[excitation]\nnode = 'a'\ntorque_amplitude = 1e300\n",
         "excitation.torque_amplitude", "must be -1e+07 ... 1e+07 N m"),
        (TWO + SHAFT + "k = 1e4\n[excitation]\nnode = 'a'\norder = 1e9\n",
         "excitation.order", "must be 0.001 ... 1000 per revolution"),
        (TWO + SHAFT + "k = 1e4\n[excitation]\nnode = 'a'\ntorque_mean = 10\n"
         "[[load]]\nnode = 'b'\nshare = 2.0\n", "load[0].share", "must be 0 ... 1"),
        (TWO + SHAFT + "k = 1e4\n[[load]]\nnode = 'b'\ntorque = -inf\n", "load[0].torque",
         "must be a number"),
        ("[model]\nrigid_above = 1e300\n" + TWO + SHAFT + "k = 1e4\n", "model.rigid_above",
         "must be 0.001 ... 1e+15 N m/rad"),
        (TWO + SHAFT + "k = 1e4\n[damping]\nmodel = 'modal'\nratio = 1e3\n", "damping.ratio",
         "must be 0 ... 10"),
        # one driveline: every node joined to the input
        (TWO, "inertia 'b'", "is connected to nothing (no shaft, U-joint, gear or mesh)"),
        (TWO + "[[inertia]]\nname = 'c'\ninertia = 1\n" + SHAFT + "k = 10\n", "inertia 'c'",
         "is connected to nothing"),
        (TWO + "[[inertia]]\nname = 'c'\ninertia = 1\n[[inertia]]\nname = 'd'\ninertia = 1\n"
         + SHAFT + "k = 10\n[[shaft]]\nbetween = ['c', 'd']\nk = 10\n", "inertia 'c'",
         "is not connected to the input 'a'"),
    ],
)  # fmt: skip
def test_values_beyond_their_limits_name_the_field(text, field, message):
    from torsionlab.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        parse_driveline(text)
    assert info.value.where == f"<model>: {field}"
    assert message in info.value.message


def test_links_of_every_kind_connect():
    """Shafts, U-joints, gear stages and meshes all join nodes; a lone node is a model."""
    text = (
        "[[inertia]]\nname = 'a'\ninertia = 1\n[[inertia]]\nname = 'b'\ninertia = 1\n"
        "[[inertia]]\nname = 'c'\ninertia = 1\n[[inertia]]\nname = 'd'\ninertia = 1\n"
        "[[u_joint]]\ninput = 'a'\noutput = 'b'\nangle_deg = 5\n"
        "[[gear]]\ninput = 'b'\noutput = 'c'\nratio = 2\n"
        "[[mesh]]\npinion = 'c'\ngear = 'd'\npinion_teeth = 10\ngear_teeth = 20\n"
        "stiffness = 1e8\nlever = 0.02\n"
    )
    assert [n.name for n in parse_driveline(text).inertias] == ["a", "b", "c", "d"]
    assert parse_driveline("[[inertia]]\nname = 'a'\ninertia = 1\n").input_node == "a"


def test_a_model_file_must_be_regular_utf8_text(tmp_path):
    """Never a UnicodeDecodeError, never a wait on a FIFO: one error naming the file (the
    reading is the bench configuration's, tests/acquisition/test_benchconfig.py)."""
    import os

    from torsionlab.errors import ConfigError
    from torsionlab.model.description import load_driveline

    noise, fifo, folder = tmp_path / "noise.toml", tmp_path / "fifo.toml", tmp_path / "dir.toml"
    noise.write_bytes(bytes(range(256)) * 4)
    os.mkfifo(fifo)
    folder.mkdir()
    refused = {
        noise: "model description is not UTF-8 text (byte 128 is 0x80)",
        fifo: "model description is not a regular file",
        folder: "model description is not a regular file",
        tmp_path / "absent.toml": "no such model file or built-in model (built-in: paper-2020)",
    }
    for path, message in refused.items():
        with pytest.raises(ConfigError) as info:
            load_driveline(path)
        assert (info.value.where, info.value.message) == (str(path), message)
