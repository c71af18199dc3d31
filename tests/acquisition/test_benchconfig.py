"""Bench configuration: the examples load, and every mistake names the file and the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from torsionlab.acquisition.benchconfig import load_bench_config, parse_bench_config
from torsionlab.acquisition.channels import CanBus, EncoderChannel, SampledChannel
from torsionlab.errors import ConfigError

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

BASE = """
[[gear]]
input = "input"
output = "transmission_output"
ratio = 1.35
[[gear]]
input = "transmission_output"
output = "rear_axle_input"
ratio = 1.0
[[gear]]
input = "rear_axle_input"
output = "half_shaft_left"
ratio = 4.1
[[source]]
name = "bench"
type = "virtual"
"""


@pytest.mark.parametrize("example", sorted(EXAMPLES.glob("*.toml")), ids=lambda p: p.name)
def test_examples_load(example):
    config = load_bench_config(example)
    assert config.sensors and config.text == example.read_text()


def test_paper_bench_layout():
    config = load_bench_config(EXAMPLES / "paper-2020-bench.toml")
    ratios = config.shaft_layout.station_ratios
    assert ratios["transmission_output"] == pytest.approx(1 / 1.35)
    assert ratios["half_shaft_right"] == pytest.approx(1 / (1.35 * 4.1))
    kinds = [s.kind for s in config.sensors]
    assert kinds.count("accelerometer") == 5 and kinds.count("encoder") + kinds.count("tacho") == 4
    can = config.sensor("can0").spec
    assert isinstance(can, CanBus) and [s.name for s in can.signals] == [
        "BENCH_SPEED.InputSpeed",
        "BENCH_SPEED.InputTorque",
    ]
    assert len(can.database_sha256) == 64 and "BENCH_SPEED" in can.database_text


def test_sensor_specs(tmp_path):
    text = (
        BASE
        + """
[[sensor]]
name = "crank"
kind = "encoder"
station = "half_shaft_left"
ppr = 60
missing_teeth = 2
timebase_hz = 80e6
[[sensor]]
name = "mic"
kind = "analog"
quantity = "sound_pressure"
unit = "Pa"
fs = 48000
dtype = "float64"
[[sensor]]
name = "tacho"
kind = "tacho"
station = "input"
ppr = 36
fs = 51200
threshold_low = 1.0
threshold_high = 2.0
speed_ratio = 2.0
"""
    )
    config = parse_bench_config(text, path=tmp_path / "b.toml")
    crank, mic, tacho = config.channel_specs()
    assert isinstance(crank, EncoderChannel) and crank.missing_teeth == (58, 59)
    assert crank.speed_ratio == pytest.approx(1 / 1.35 / 4.1) and crank.timebase_hz == 80e6
    assert isinstance(mic, SampledChannel) and (mic.unit, mic.quantity, mic.dtype) == (
        "Pa",
        "sound_pressure",
        "float64",
    )
    assert isinstance(tacho, EncoderChannel) and tacho.speed_ratio == 2.0
    assert config.sensor("tacho").threshold_high == 2.0


@pytest.mark.parametrize(
    ("snippet", "message"),
    [
        (
            '[[sensor]]\nname = "x"\nkind = "strain"',
            "sensor 'x'.kind: unknown sensor kind 'strain'",
        ),
        ('[[sensor]]\nname = "x"\nkind = "encoder"', "sensor 'x'.ppr: is required"),
        ('[[sensor]]\nname = "x"\nkind = "encoder"\nppr = 60\npprr = 1', "unknown key 'pprr'"),
        ('[[sensor]]\nname = "x"\nkind = "encoder"\nppr = -1', "ppr: must be a positive integer"),
        (
            '[[sensor]]\nname = "x"\nkind = "encoder"\nppr = 60\nstation = "moon"',
            "'moon' is not in the shaft layout",
        ),
        ('[[sensor]]\nname = "x"\nkind = "accelerometer"', "sensor 'x'.fs: is required"),
        (
            '[[sensor]]\nname = "x"\nkind = "analog"\nfs = 1e3\nquantity = "mood"',
            "unknown quantity 'mood'",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "can"\ndatabase = "absent.dbc"',
            "sensor 'x'.database: cannot read",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "encoder"\nppr = 60\nlive = { source = "daq" }',
            "'daq' is not a declared [[source]]",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "encoder"\nppr = 6\n[[sensor]]\nname = "x"\nkind = "encoder"\nppr = 6',
            "sensor 'x': is declared twice",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "tacho"\nppr = 6\nfs = 1e4\nthreshold_low = 2\nthreshold_high = 1',
            "must be below threshold_high",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "tacho"\nppr = 6\nfs = 1e4\nthreshold_low = 2',
            "threshold_high: is required for a tacho",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "tacho"\nppr = 6\nthreshold_low = 1\nthreshold_high = 2',
            "fs: is required for a tacho",
        ),
        (
            '[[sensor]]\nname = "x"\nkind = "encoder"\nppr = 6\nmissing_teeth = 7',
            "missing_teeth: must be 0 ... 5",
        ),
        ('[[sensor]]\nname = "a b"\nkind = "encoder"\nppr = 6', "name='a b'"),
        (
            '[[gear]]\ninput = "moon"\noutput = "mars"\nratio = 2',
            "stations 'moon' are not connected",
        ),
        ('[[gear]]\ninput = "input"\noutput = "x"', "gear[3].ratio: is required"),
        ("[bench]", "top level: unknown key 'bench'"),
        ("[run]\noperator = 3", "run.operator: must be a string"),
        ("[[sensor]\n", "invalid TOML"),
    ],
)
def test_mistakes_name_file_and_field(tmp_path, snippet, message):
    path = tmp_path / "bench.toml"
    with pytest.raises(ConfigError) as info:
        parse_bench_config(BASE + snippet, path=path)
    field, _, what = message.rpartition(": ")
    assert what in info.value.message
    where = info.value.where or ""
    assert where.startswith(str(path)) and field in where


def test_top_level_types(tmp_path):
    with pytest.raises(ConfigError, match="must be an array of tables"):
        parse_bench_config("sensor = 3", path=tmp_path / "b.toml")


def test_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="bench configuration not found"):
        load_bench_config(tmp_path / "none.toml")
