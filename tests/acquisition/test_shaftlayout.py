"""The shaft layout shared by the bench configuration and the model description: one
``[[gear]]`` table, one propagation of speed ratios."""

from __future__ import annotations

import pytest

from torsionlab.acquisition.benchconfig import load_bench_config, parse_shaft_layout
from torsionlab.acquisition.shaftlayout import (
    INPUT_STATION,
    GearStage,
    Link,
    ShaftLayout,
    gear_stages,
    propagate_speed_ratios,
)
from torsionlab.errors import ConfigError
from torsionlab.model.description import load_driveline, parse_driveline

from support.paths import EXAMPLES

# the [[gear]] array of tables written inline (top-level keys come first in a TOML file)
TWO_STAGES = """gear = [
    { input = "input", output = "gearbox_out", ratio = 1.6 },
    { input = "gearbox_out", output = "wheel", ratio = 3.9, teeth = 11, u_joints = 3, note = "axle" },
]
"""


def _fails(call, message: str, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        call()
    assert message in info.value.message
    assert (info.value.where or "").startswith("layout.toml: ")
    assert (info.value.where or "").endswith(field)


class TestGearStages:
    def test_every_key(self):
        (first, second) = gear_stages(
            [
                {"input": "input", "output": "a", "ratio": 2},
                {"input": "a", "output": "b", "ratio": 3, "teeth": 9, "u_joints": 2, "note": "x"},
            ]
        )
        assert first == GearStage("input", "a", 2.0)
        assert second == GearStage("a", "b", 3.0, teeth=9, u_joints=2)

    @pytest.mark.parametrize("ratio", [0, -1.35])
    def test_a_ratio_that_is_not_positive(self, ratio):
        table = {"input": "input", "output": "a", "ratio": ratio}
        _fails(
            lambda: gear_stages([table], source="layout.toml"), "must be positive", "gear[0].ratio"
        )

    @pytest.mark.parametrize(
        ("table", "message", "field"),
        [
            ({"input": "input", "output": "a"}, "is required", "gear[0].ratio"),
            ({"output": "a", "ratio": 2}, "is required", "gear[0].input"),
            ({"input": "input", "output": "a", "ratio": 2, "gears": 1}, "unknown key", "gear[0]"),
            ({"input": "a", "output": "a", "ratio": 2}, "different stations", "gear[0]"),
            ({"input": "input", "output": "a", "ratio": 2, "teeth": 0}, "positive", "teeth"),
            ({"input": "input", "output": "a", "ratio": 2, "u_joints": -1}, ">= 0", "u_joints"),
        ],
    )
    def test_mistakes_name_the_field(self, table, message, field):
        _fails(lambda: gear_stages([table], source="layout.toml"), message, field)

    def test_not_an_array(self):
        _fails(lambda: gear_stages({"ratio": 2}, source="layout.toml"), "array of tables", "gear")


class TestPropagation:
    def test_through_two_stages(self):
        layout = parse_shaft_layout(TWO_STAGES)
        assert layout.station_ratios == {
            INPUT_STATION: 1.0,
            "gearbox_out": pytest.approx(1 / 1.6),
            "wheel": pytest.approx(1 / (1.6 * 3.9)),
        }
        assert layout.meshes == {"gearbox_out": (11, pytest.approx(1 / 1.6))}
        assert layout.u_joint_shafts == {"wheel": pytest.approx(1 / (1.6 * 3.9))}

    def test_both_ways_from_a_given_ratio(self):
        links = [Link("a", "b", 2.0, "gear[0]"), Link("b", "c", 4.0, "gear[1]")]
        assert propagate_speed_ratios(links, {"b": 1.0}) == {"b": 1.0, "c": 0.25, "a": 2.0}

    def test_unlinked_stations_start_at_one(self):
        links = [Link("a", "b", 2.0, "gear[0]")]
        ratios = propagate_speed_ratios(links, {}, ["b", "c"])
        assert ratios == {"b": 1.0, "a": 2.0, "c": 1.0}

    def test_a_contradiction_names_the_link(self):
        links = [Link("a", "b", 2.0, "gear[0]"), Link("b", "c", 1.0, "shaft[0]", "they slip")]
        _fails(
            lambda: propagate_speed_ratios(links, {"a": 1.0, "c": 1.0}, source="layout.toml"),
            "do not fit it: they slip",
            "shaft[0]",
        )

    def test_a_station_the_layout_does_not_reach(self):
        text = TWO_STAGES.replace("]\n", '{ input = "moon", output = "mars", ratio = 2 }]\n')
        _fails(
            lambda: parse_shaft_layout(text, path="layout.toml"),
            "stations 'moon' are not connected to 'input'",
            "gear",
        )

    @pytest.mark.parametrize(
        "stages",
        [
            [GearStage("input", "a", 2.0), GearStage("input", "a", 2.0)],  # a duplicate
            [GearStage("input", "a", 2.0), GearStage("a", "b", 1.0), GearStage("b", "a", 1.0)],
            [GearStage("input", "a", 2.0), GearStage("a", "input", 0.5)],  # back to the input
        ],
        ids=["duplicate", "cycle", "cycle through the input"],
    )
    def test_a_station_reached_twice(self, stages):
        _fails(
            lambda: ShaftLayout.from_stages(stages, source="layout.toml"),
            "is reached twice",
            "gear",
        )


class TestBenchAndModelAgree:
    def test_the_papers_layout(self):
        """The paper's bench configuration and the built-in model of the same powertrain give
        every station of the bench the same speed ratio to the input."""
        bench = load_bench_config(EXAMPLES / "paper-2020-bench.toml").shaft_layout
        model = load_driveline("paper-2020").station_ratios
        assert set(bench.station_ratios) <= set(model)
        for station, ratio in bench.station_ratios.items():
            assert model[station] == pytest.approx(ratio, rel=1e-12), station

    def test_one_gear_table_read_by_both(self):
        """The same ``[[gear]]`` stages between inertias named like the stations."""
        nodes = ("input", "gearbox_out", "wheel")
        text = "".join(
            f'[[inertia]]\nname = "{n}"\ninertia = 1.0\nstation = "{n}"\n' for n in nodes
        )
        model = parse_driveline(TWO_STAGES + text + "[model]\ninput = 'input'\n")
        assert model.station_ratios == pytest.approx(parse_shaft_layout(TWO_STAGES).station_ratios)
        assert model.gears == (
            GearStage("input", "gearbox_out", 1.6),
            GearStage("gearbox_out", "wheel", 3.9, teeth=11, u_joints=3),
        )
