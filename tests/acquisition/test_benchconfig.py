"""Bench configuration: the examples load, and every mistake names the file and the field;
an accelerometer's radius and axis; a tacho's threshold levels."""

from __future__ import annotations

import pytest

from torsionlab.acquisition.benchconfig import load_bench_config, parse_bench_config
from torsionlab.acquisition.channels import CanBus, EncoderChannel, SampledChannel
from torsionlab.errors import ConfigError

from support.paths import EXAMPLES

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


#: The example bench configurations (the examples' study files are tests/model/test_study.py's).
BENCH_EXAMPLES = sorted(p for p in EXAMPLES.glob("*.toml") if not p.name.startswith("study-"))


@pytest.mark.parametrize("example", BENCH_EXAMPLES, ids=lambda p: p.name)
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


def sensor(extra: str, kind: str = "accelerometer") -> str:
    return f"""
[[sensor]]
name = "acc_gearbox"
kind = "{kind}"
station = "transmission_output"
fs = 1000.0
{extra}
"""


@pytest.mark.parametrize(
    ("extra", "radius", "axis"),
    [
        ("", None, ""),
        ("radius = 0.05", 0.05, "tangential"),
        ('radius = 0.05\naxis = "tangential"', 0.05, "tangential"),
        ('axis = "z"', None, "z"),
    ],
)
def test_radius_and_axis(extra, radius, axis):
    (spec,) = parse_bench_config(sensor(extra), path="bench.toml").channel_specs()
    assert isinstance(spec, SampledChannel)
    assert (spec.radius, spec.axis) == (radius, axis)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("radius = -0.05", "must be positive, got -0.05 (bench.toml: sensor 'acc_gearbox'.radius)"),
        ('radius = "5 cm"', "must be a number"),
        ('axis = "tangential"', "axis='tangential' needs the radius (m)"),
        ('radius = 0.05\naxis = "z"', "is for the tangential axis, not axis='z'"),
        ('axis = "w"', "axis='w' must be one of tangential, x, y, z"),
    ],
)
def test_mistakes_name_the_sensor_and_key(extra, message):
    with pytest.raises(ConfigError) as caught:
        parse_bench_config(sensor(extra), path="bench.toml")
    assert message in str(caught.value)
    assert "acc_gearbox" in str(caught.value)


def test_only_accelerometers_take_them():
    with pytest.raises(ConfigError, match="radius"):
        parse_bench_config(sensor('radius = 0.05\nquantity = "torque"', "analog"), path="b.toml")
    with pytest.raises(ValueError, match="describe an acceleration channel"):
        SampledChannel(name="t", fs=10.0, unit="N m", quantity="torque", radius=0.05)


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        ("", (None, None, 0.0)),
        (
            'threshold_low = "auto"\nthreshold_high = "auto"\nmin_peak_to_peak = 0.2',
            (None, None, 0.2),
        ),
        ("threshold_low = 1.5\nthreshold_high = 3.5", (1.5, 3.5, 0.0)),  # as before
        (
            'threshold_low = 1.5\nthreshold_high = "auto"',
            "threshold_high: cannot be automatic with threshold_low = 1.5",
        ),
        (
            "threshold_high = 3.5",
            "threshold_low: is required for a tacho with threshold_high = 3.5",
        ),
        (
            "threshold_low = 1.5\nthreshold_high = 3.5\nmin_peak_to_peak = 1",
            "min_peak_to_peak: goes with automatic thresholds only",
        ),
        ("min_peak_to_peak = -1", "min_peak_to_peak: must be >= 0"),
        ('threshold_low = "automatic"\nthreshold_high = 2', "threshold_low: must be a number"),
    ],
)
def test_tacho_level_keys(tmp_path, keys, expected):
    text = f'[[sensor]]\nname = "kp"\nkind = "tacho"\nppr = 1\nfs = 1000.0\n{keys}\n'
    if isinstance(expected, str):
        with pytest.raises(ConfigError) as info:
            parse_bench_config(text, path=tmp_path / "bench.toml")
        field, _, what = expected.partition(": ")
        assert what in info.value.message
        assert (info.value.where or "").endswith(f"sensor 'kp'.{field}")
        return
    sensor = parse_bench_config(text, path=tmp_path / "bench.toml").sensor("kp")
    assert (sensor.threshold_low, sensor.threshold_high, sensor.min_peak_to_peak) == expected


# -- limits (docs/bench-config.md, "Limits") ------------------------------------------------


@pytest.mark.parametrize(
    ("sensor_text", "field", "what"),
    [
        ('kind = "encoder"\nppr = 1000000000000', "ppr", "must be at most 1048576"),
        ('kind = "encoder"\nppr = 1048577', "ppr", "must be at most 1048576"),
        ('kind = "tacho"\nppr = 2000000\nfs = 1e4', "ppr", "must be at most 1048576"),
        ('kind = "accelerometer"\nfs = 1e15', "fs", "fs=1e+15 must be at most 1e+07 Hz"),
        ('kind = "accelerometer"\nfs = nan', "fs", "must be a number, got nan"),
        ('kind = "analog"\nfs = inf', "fs", "must be a number, got inf"),
        ('kind = "tacho"\nppr = 1\nfs = 2e7', "fs", "must be at most 1e+07 Hz"),
        ('kind = "encoder"\nppr = 60\ntimebase_hz = 1e15', "timebase_hz", "at most 1e+10 Hz"),
        ('kind = "encoder"\nppr = 60\ntimebase_hz = nan', "timebase_hz", "must be a number"),
        ('kind = "encoder"\nppr = 60\nspeed_ratio = 1e-300', "speed_ratio", "[0.001, 1000]"),
        ('kind = "encoder"\nppr = 60\nspeed_ratio = 1e6', "speed_ratio", "[0.001, 1000]"),
        ('kind = "accelerometer"\nfs = 1e3\nradius = 1e6', "radius", "at most 10 m"),
        ('kind = "can"\nbitrate = 1000000000000', "bitrate", "at most 2e+07 bit/s"),
        ('kind = "can"\ndata_bitrate = 100000000', "data_bitrate", "at most 2e+07 bit/s"),
    ],
)
def test_values_beyond_the_limits_are_refused_naming_the_field(tmp_path, sensor_text, field, what):
    path = tmp_path / "bench.toml"
    with pytest.raises(ConfigError) as info:
        parse_bench_config(f'[[sensor]]\nname = "x"\n{sensor_text}\n', path=path)
    assert info.value.where == f"{path}: sensor 'x'.{field}"
    assert what in info.value.message


def test_the_limits_themselves_are_accepted():
    text = (
        '[[sensor]]\nname = "fine"\nkind = "encoder"\nppr = 1048576\ntimebase_hz = 1e10\n'
        '[[sensor]]\nname = "fast"\nkind = "accelerometer"\nfs = 1e7\nradius = 10.0\n'
    )
    fine, fast = parse_bench_config(text).channel_specs()
    assert isinstance(fine, EncoderChannel) and fine.ppr == 2**20
    assert isinstance(fast, SampledChannel) and fast.fs == 1e7


@pytest.mark.parametrize(
    "text",
    ["", '[run]\ntitle = "t"\n', "sensor = []\n", '[[source]]\nname = "b"\ntype = "virtual"\n'],
    ids=["empty", "run-only", "empty-array", "sources-only"],
)
def test_a_configuration_without_sensors_is_refused(tmp_path, text):
    """It would record an empty run and exit 0."""
    path = tmp_path / "bench.toml"
    with pytest.raises(ConfigError) as info:
        parse_bench_config(text, path=path)
    assert info.value.where == f"{path}: sensor"
    assert "at least one [[sensor]]" in info.value.message


def _can_sensor(tmp_path, database: str):
    return parse_bench_config(
        f'[[sensor]]\nname = "bus"\nkind = "can"\ndatabase = "{database}"\n',
        path=tmp_path / "bench.toml",
    )


def test_a_fifo_or_folder_as_database_is_refused_without_waiting(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.dbc")
    (tmp_path / "folder.dbc").mkdir()
    for name in ("fifo.dbc", "folder.dbc"):
        with pytest.raises(ConfigError) as info:
            _can_sensor(tmp_path, name)
        assert info.value.where == f"{tmp_path / 'bench.toml'}: sensor 'bus'.database"
        assert "CAN database is not a regular file" in info.value.message


def test_a_database_larger_than_the_limit_is_refused(tmp_path):
    from torsionlab.acquisition.benchconfig import MAX_FILE_BYTES

    with open(tmp_path / "huge.dbc", "wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(ConfigError) as info:
        _can_sensor(tmp_path, "huge.dbc")
    assert info.value.where == f"{tmp_path / 'bench.toml'}: sensor 'bus'.database"
    assert "larger than 16 MiB" in info.value.message


@pytest.mark.parametrize("kind", ["fifo", "folder", "device", "random bytes", "huge"])
def test_the_configuration_file_must_be_regular_small_utf8_text(tmp_path, kind):
    import os

    from torsionlab.acquisition.benchconfig import MAX_FILE_BYTES

    path = tmp_path / "bench.toml"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "folder":
        path.mkdir()
    elif kind == "device":
        path = "/dev/null"
    elif kind == "random bytes":
        path.write_bytes(b"[run]\xa3\xff\x00\x9c")
    else:
        with open(path, "wb") as f:
            f.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(ConfigError) as info:
        load_bench_config(path)
    assert info.value.where == str(path)
    expected = {
        "random bytes": "is not UTF-8 text (byte 5 is 0xa3)",
        "huge": "is larger than 16 MiB",
    }.get(kind, "bench configuration is not a regular file")
    assert expected in info.value.message


def test_acquire_refuses_them_in_one_line_and_writes_nothing(capsys, tmp_path):
    from support.cli import assert_one_line_error, run_cli

    config = tmp_path / "bench.toml"
    source = '[[source]]\nname = "b"\ntype = "virtual"\nduration = 1.0\nrealtime = false\n'
    out = tmp_path / "run.h5"
    for text, where in (
        (source + '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 1000000000000\n'
         'live = { source = "b" }\n', f"({config}: sensor 'enc'.ppr)"),
        (source, f"({config}: sensor)"),
        ("", f"({config}: sensor)"),
    ):  # fmt: skip
        config.write_text(text)
        code, _, err = run_cli(capsys, "acquire", "--config", str(config), "--out", str(out))
        assert_one_line_error(code, err, where)
        assert not list(tmp_path.glob("run*"))
