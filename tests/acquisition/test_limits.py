"""Limit alarms of a bench (acquisition/limits.py): ``[[limit]]`` tables, ``--limit`` specs."""

from __future__ import annotations

import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.limits import Limit, parse_limit
from torsionlab.errors import ConfigError

SENSORS = """
[[sensor]]
name = "enc_in"
kind = "encoder"
station = "input"
ppr = 60
[[sensor]]
name = "enc_out"
kind = "encoder"
station = "input"
ppr = 60
[[sensor]]
name = "acc"
kind = "accelerometer"
fs = 1000.0
[[sensor]]
name = "can0"
kind = "can"
"""


def test_limit_tables_are_read_in_order():
    config = parse_bench_config(
        SENSORS
        + """
[[limit]]
kind = "order"
channel = "acc"
order = 2
above = 5.0
[[limit]]
kind = "twist"
channel = "enc_in"
other = "enc_out"
above = 0.01
"""
    )
    assert config.limits == (
        Limit("order", "acc", 5.0, order=2.0),
        Limit("twist", "enc_in", 0.01, other="enc_out"),
    )


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            'kind = "order"\nchannel = "acc"\nabove = 1',
            "needs a positive order, got None (<bench config>: limit[0].order)",
        ),
        (
            'kind = "peak"\nchannel = "acc"\nabove = 1',
            "limit kind 'peak' is not one of order, twist (<bench config>: limit[0].kind)",
        ),
        (
            'kind = "order"\nchannel = "acc"\norder = 2\nabove = -1',
            "must be a positive number (<bench config>: limit[0].above)",
        ),
        (
            'kind = "order"\nchannel = "acc"\norder = 2',
            "is required (<bench config>: limit[0].above)",
        ),
        (
            'kind = "order"\nchannel = "acc"\norder = "2"\nabove = 1',
            "must be a number, got '2' (<bench config>: limit[0].order)",
        ),
        ('kind = "order"\nchannel = "acc"\norder = 2\nabove = 1\nlevel = 3', "unknown key 'level'"),
        (
            'kind = "order"\nchannel = "nope"\norder = 2\nabove = 1',
            "no sensor 'nope' (<bench config>: limit[0])",
        ),
        (
            'kind = "order"\nchannel = "can0"\norder = 2\nabove = 1',
            "'can0' is a can sensor; order limits watch encoder, tacho, accelerometer, analog sensors",
        ),
        (
            'kind = "twist"\nchannel = "enc_in"\nother = "acc"\nabove = 1',
            "'acc' is a accelerometer sensor; twist limits watch encoder, tacho sensors",
        ),
    ],
)
def test_bad_limit_tables_name_the_field(table, message):
    with pytest.raises(ConfigError) as info:
        parse_bench_config(SENSORS + "[[limit]]\n" + table + "\n")
    assert message in str(info.value)


def test_limits_given_later_are_checked_against_the_sensors():
    config = parse_bench_config(SENSORS)
    more = config.with_limits([parse_limit("order:enc_out:4:1e-3")])
    assert more.limits == (Limit("order", "enc_out", 1e-3, order=4.0),)
    with pytest.raises(ConfigError, match=r"no sensor 'x' \(--limit\)"):
        config.with_limits([parse_limit("twist:enc_in:x:1")])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("order:acc:2", "must be order:CHANNEL:ORDER:ABOVE"),
        ("peak:acc:2:1", "must be order:CHANNEL:ORDER:ABOVE"),
        ("order:acc:two:1", "with numbers"),
        ("order:acc:2:-1", "must be a positive number"),
        ("order:acc:0:1", "needs a positive order"),
    ],
)
def test_bad_limits_are_refused_with_their_reason(text, message):
    with pytest.raises(ValueError, match=message):
        parse_limit(text)
