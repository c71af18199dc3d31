"""The study file format (STUDY.toml): parsing and its one-line refusals, targets, the plans
of grid, list and random sampling, variants, and one point's work."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.errors import ConfigError
from torsionlab.model.description import BUILT_IN, parse_driveline
from torsionlab.model.output import sweep_resonances
from torsionlab.model.simulate import stepped_sweep
from torsionlab.model.study import (
    evaluate_point,
    load_study_spec,
    parse_study_spec,
    plan,
    spec_sha256,
    variant,
)

from support.drivelines import TWO_DOF, K
from support.studies import GRID, study_text, write_study

PAPER = """
[study]
model = "paper-2020"
[sweep]
rpm = "1500:1600:50"
"""


def paper_study(parameters: str, sampling: str = "") -> str:
    return PAPER + sampling + parameters


def test_a_grid_study_is_parsed_planned_and_its_units_known(tmp_path):
    spec = load_study_spec(write_study(tmp_path))
    assert (spec.title, spec.model_name, spec.method, spec.points) == (
        "two-dof study", "two-dof", "grid", 6,
    )  # fmt: skip
    assert spec.units == {"k": "", "td2": "N m"}
    assert spec.rpm[0] == 1000 and spec.rpm[-1] == 2900 and spec.rpm.size == 20
    points = plan(spec)
    assert points.index.name == "point" and list(points.index) == list(range(6))
    assert points["k"].tolist() == [0.9, 0.9, 1.0, 1.0, 1.1, 1.1]  # the first slowest
    assert points["td2"].tolist() == [2.0, 5.0] * 3


def test_start_stop_num_and_list_sampling(tmp_path):
    spec = parse_study_spec(
        paper_study(
            '[[parameter]]\nname = "td2"\ntarget = "excitation.torque_amplitude"\n'
            "start = 25\nstop = 200\nnum = 8\n"
        )
    )
    assert plan(spec)["td2"].tolist() == [25, 50, 75, 100, 125, 150, 175, 200]
    zipped = parse_study_spec(
        paper_study(
            '[[parameter]]\nname = "a"\ntarget = "excitation.torque_amplitude"\n'
            "values = [10, 20, 30]\n"
            '[[parameter]]\nname = "b"\ntarget = "mesh[hypoid].backlash"\n'
            "values = [1e-4, 2e-4, 3e-4]\n",
            '[sampling]\nmethod = "list"\n',
        )
    )
    points = plan(zipped)
    assert len(points) == 3 and points.iloc[2].tolist() == [30.0, 3e-4]
    assert zipped.units == {"a": "N m", "b": "m"}


RANDOM = """
[[parameter]]
name = "k"
target = ["shaft[k11].k", "shaft[k12].k"]
relative = true
distribution = "uniform"
low = 0.8
high = 1.2
[[parameter]]
name = "angle"
target = 'u_joint["U-joint 1"].angle_deg'
distribution = "triangular"
low = 1.0
mode = 1.5
high = 3.0
[[parameter]]
name = "mesh"
target = "mesh[hypoid].stiffness"
relative = true
distribution = "lognormal"
median = 1.0
sigma = 0.1
[[parameter]]
name = "td2"
target = "excitation.torque_amplitude"
distribution = "normal"
mean = 100.0
std = 5.0
"""


def test_random_sampling_is_reproducible_by_its_seed():
    def drawn(seed):
        sampling = f'[sampling]\nmethod = "random"\nsamples = 200\nseed = {seed}\n'
        return plan(parse_study_spec(paper_study(RANDOM, sampling)))

    first, again, other = drawn(2020), drawn(2020), drawn(7)
    assert first.equals(again) and not first.equals(other)
    assert first.shape == (200, 4)
    assert first["k"].between(0.8, 1.2).all()
    assert first["angle"].between(1.0, 3.0).all()
    assert (first["mesh"] > 0).all() and abs(np.median(first["mesh"]) - 1) < 0.05
    assert abs(first["td2"].mean() - 100) < 1.5


def test_targets_address_single_tables_named_tables_and_default_names(tmp_path):
    document = parse_study_spec(paper_study(RANDOM, '[sampling]\nmethod = "random"\nsamples = '
                                            "2\nseed = 1\n"))  # fmt: skip
    assert [p.targets for p in document.parameters][:2] == [
        ("shaft[k11].k", "shaft[k12].k"), ('u_joint["U-joint 1"].angle_deg',),
    ]  # fmt: skip
    assert document.units == {"k": "", "angle": "deg", "mesh": "", "td2": "N m"}
    # an unnamed shaft is named by its ends, as the description's parser names it
    assert plan(load_study_spec(write_study(tmp_path))).shape == (6, 2)


def test_relative_values_are_factors_and_a_variant_equals_the_hand_edited_description():
    targets = {
        "half_shafts": (("shaft[k11].k", "shaft[k12].k"), True),
        "angle": (('u_joint["U-joint 2"].angle_deg',), False),
        "lash": (("mesh[hypoid].backlash",), True),
    }
    values = {"half_shafts": 0.9, "angle": 2.5, "lash": 2.0}
    text = BUILT_IN["paper-2020"].read_text()
    made = variant(text, targets, values)
    edited = (
        text.replace("k = 12032.114", f"k = {12032.114 * 0.9!r}")
        .replace("angle_deg = 1.3044", "angle_deg = 2.5")
        .replace("backlash = 0.15e-3", f"backlash = {0.15e-3 * 2.0!r}")
    )
    assert made == parse_driveline(edited)
    k11 = next(s for s in made.shafts if s.name == "k11")
    assert k11.stiffness == pytest.approx(0.9 * 12032.114)


def test_the_hash_covers_the_study_and_the_model_text(tmp_path):
    path = write_study(tmp_path)
    first = spec_sha256(load_study_spec(path))
    assert first == load_study_spec(path).sha256 and len(first) == 64
    (tmp_path / "two.toml").write_text(TWO_DOF.replace("torque_mean = 10.0", "torque_mean = 9.0"))
    assert load_study_spec(path).sha256 != first
    path.write_text(study_text(GRID.replace("0.9,", "0.8,")))
    assert load_study_spec(path).sha256 not in (first,)


TD2 = '[[parameter]]\nname = "td2"\ntarget = "excitation.torque_amplitude"\nvalues = [50]\n'


@pytest.mark.parametrize(
    ("text", "fragments"),
    [
        ("[study\n", ["invalid TOML"]),
        (PAPER + TD2 + "[extra]\n", ["unknown key 'extra'", "top level"]),
        (PAPER.replace('"paper-2020"', '"nowhere.toml"') + TD2, ["no such file", "study.model"]),
        (PAPER.replace("[sweep]\nrpm", "[sweep]\nspeeds") + TD2, ["unknown key 'speeds'"]),
        (PAPER.replace("1500:1600:50", "1500:1600") + TD2, ["START:STOP:STEP", "sweep.rpm"]),
        (PAPER.replace("1500:1600:50", "1600:1500:50") + TD2, ["below START", "sweep.rpm"]),
        (PAPER.replace("1500:1600:50", "1:100000:0.5") + TD2, ["more than", "sweep.rpm"]),
        (PAPER.replace("1500:1600:50", "0:100:5") + TD2, ["START must be", "sweep.rpm"]),
        (PAPER, ["at least one [[parameter]]"]),
        (PAPER + '[sampling]\nmethod = "sobol"\n' + TD2, ["grid, list, random", "sampling.method"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 4\n' + TD2, ["sampling.seed"]),
        (PAPER + '[sampling]\nseed = 4\n' + TD2, ["random sampling only", "sampling.seed"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 0\nseed = 1\n' + TD2,
         ["sampling.samples"]),
        (PAPER + TD2.replace('"td2"', '"f_hz"'), ["reserved"]),
        (PAPER + TD2 + TD2, ["'td2'", "declared twice"]),
        (PAPER + TD2.replace("excitation.torque_amplitude", "excitation.torque"),
         ["not a value a study can vary"]),
        (PAPER + TD2.replace("excitation.torque_amplitude", "shaft[k99].k"),
         ["no shaft named 'k99'", "k11"]),
        (PAPER + TD2.replace("excitation.torque_amplitude", "shaft.k"), ["needs a name"]),
        (PAPER + TD2.replace("excitation.torque_amplitude", "shaft k"), ["table[name].key"]),
        (PAPER + TD2.replace("excitation.torque_amplitude", "damping.ratio"),
         ["the model has no [damping]"]),
        (PAPER + TD2 + "relative = true\n".replace("x", ""),
         []),  # a factor of 50 on 100 N m is fine (5000 N m)
        (PAPER + TD2.replace("values = [50]", "values = [50, 1e9]"),
         ["point 1", "'td2' = 1e+09", "excitation.torque_amplitude", "must be"]),
        (PAPER + TD2.replace("values = [50]", 'values = ["x"]'), ["finite number"]),
        (PAPER + TD2.replace("values = [50]", "start = 1\nstop = 2"), ["num", "is required"]),
        (PAPER + TD2.replace("values = [50]", "values = [1]\nnum = 3"), ["not both"]),
        (PAPER + TD2.replace("values = [50]", 'distribution = "uniform"\nlow = 1\nhigh = 2'),
         ["for random sampling"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 4\nseed = 1\n' + TD2,
         ["draws its values"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 4\nseed = 1\n'
         + TD2.replace("values = [50]", 'distribution = "uniform"\nlow = 2\nhigh = 1'),
         ["above low"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 4\nseed = 1\n'
         + TD2.replace("values = [50]", 'distribution = "normal"\nmean = 2\nstd = 0'),
         ["must be positive"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 4\nseed = 1\n'
         + TD2.replace("values = [50]", 'distribution = "beta"'), ["uniform, normal"]),
        (PAPER + '[sampling]\nmethod = "random"\nsamples = 4\nseed = 1\n'
         + TD2.replace("values = [50]", 'distribution = "uniform"\nlow = 1'),
         ["high", "is required"]),
        (PAPER + '[sampling]\nmethod = "list"\n' + TD2
         + TD2.replace("td2", "b").replace("[50]", "[1, 2]"), ["one length"]),
        (PAPER + TD2.replace("values = [50]", "start = 1\nstop = 2\nnum = 400")
         + TD2.replace("td2", "b").replace("values = [50]", "start = 1\nstop = 2\nnum = 400"),
         ["160,000 points"]),
        (PAPER + TD2.replace('"excitation.torque_amplitude"',
                             '["excitation.torque_amplitude", "mesh[hypoid].backlash"]'),
         ["different units"]),
        (PAPER + TD2.replace('"excitation.torque_amplitude"', """'u_joint["U-joint 1"].angle_deg'""")
         .replace("[50]", "[50]\nrelative = false"), ["point 0", "angle_deg", "45"]),
    ],
)  # fmt: skip
def test_a_bad_study_is_refused_in_one_line(text, fragments):
    if not fragments:
        parse_study_spec(text)
        return
    with pytest.raises(ConfigError) as caught:
        parse_study_spec(text, path="s.toml")
    message = str(caught.value)
    assert "\n" not in message and "s.toml" in message, message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_relative_needs_a_base_value():
    text = (
        PAPER
        + TD2.replace("excitation.torque_amplitude", "mesh[hypoid].lever")
        + ("relative = true\n")
    )
    with pytest.raises(ConfigError, match="relative values need its base value"):
        parse_study_spec(text)


def test_a_point_is_the_variant_s_sweep_with_its_modes_and_peaks(tmp_path):
    spec = load_study_spec(write_study(tmp_path))
    result = evaluate_point(spec.task_text, {"k": 1.1, "td2": 5.0})
    assert result.stations == ["input", "output"]
    assert {q: v.shape for q, v in result.rms.items()} == {
        q: (2, 20) for q in ("angle", "angular_velocity", "angular_acceleration")
    }
    expected_hz = np.sqrt(1.1 * K * (1 / 0.1 + 1 / 0.3)) / (2 * np.pi)
    assert result.natural_frequencies == pytest.approx([expected_hz], abs=1e-6)  # elastic only
    # the peaks are those a results file of the same sweep holds
    line = parse_driveline(TWO_DOF.replace(f"k = {K}", f"k = {1.1 * K!r}"))
    sweep = stepped_sweep(line, spec.rpm)
    expected = sweep_resonances(line, spec.rpm, sweep.rms[:, 1])
    found = result.peaks[(result.peaks.station == "output") & (result.peaks.quantity == "angle")]
    assert found["rpm"].tolist() == pytest.approx([p.rpm for p in expected])
    assert np.array_equal(result.rms["angle"], sweep.rms.T)
    assert evaluate_point(spec, {"k": 1.1, "td2": 5.0}).rms["angle"] == pytest.approx(
        result.rms["angle"]
    )


@pytest.mark.parametrize(
    ("name", "points", "speeds"),
    [("study-torque.toml", 8, 251), ("study-sensitivity.toml", 64, 101)],
)
def test_the_example_studies_are_valid(name, points, speeds):
    from support.paths import EXAMPLES

    spec = load_study_spec(EXAMPLES / name)
    assert (spec.points, len(plan(spec)), spec.rpm.size) == (points, points, speeds)
