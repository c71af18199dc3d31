"""The choices of a processing run: each checked against its limit when it is made
(docs/cli.md, "Limits"), the error naming the field."""

from __future__ import annotations

import pytest

from torsionlab.errors import ProcessingError
from torsionlab.processing.parameters import ProcessingParameters


@pytest.mark.parametrize(
    ("kwargs", "field", "message"),
    [
        ({"order": 1e9}, "order", "must be in (0, 1000], got 1e+09"),
        ({"order": float("nan")}, "order", "got nan"),
        ({"order": 0.05}, "order", "below the order resolution of 8-revolution blocks"),
        ({"more_orders": (4.0, float("inf"))}, "more_orders", "got inf"),
        ({"more_orders": (0.01,)}, "more_orders", "below the order resolution"),
        ({"bin_rpm": 1e-9}, "bin_rpm", "must be 0.1 ... 10000 rpm, got 1e-09"),
        ({"bin_rpm": 1e9}, "bin_rpm", "got 1e+09"),
        ({"revolutions": 0}, "revolutions", "must be an integer 1 ... 1024"),
        ({"revolutions": 4096}, "revolutions", "must be an integer 1 ... 1024"),
        ({"max_order": float("inf")}, "max_order", "got inf"),
        ({"steady_tolerance": 2.0}, "steady_tolerance", "must be in (0, 1]"),
        ({"steady_min_s": 1e9}, "steady_min_s", "must be in (0, 1e+06]"),
        ({"resolution_hz": 1e-9}, "resolution_hz", "must be in [0.001, 1e+06]"),
        ({"sweep_min_rpm": 1e9}, "sweep_min_rpm", "must be in (0, 100000]"),
        ({"sweep_min_rpm": -5.0}, "sweep_min_rpm", "must be in (0, 100000]"),
    ],
)
def test_choices_beyond_their_limits_name_the_field(kwargs, field, message):
    with pytest.raises(ProcessingError) as info:
        ProcessingParameters(**kwargs)
    assert info.value.where == field and message in info.value.message


def test_the_limits_themselves_are_accepted():
    p = ProcessingParameters(order=1000.0, bin_rpm=0.1, revolutions=1024, sweep_min_rpm=1e5)
    assert p.max_order == 1000.0 and p.bin_rpm == 0.1
    assert ProcessingParameters(bin_rpm=10_000.0).bin_rpm == 10_000.0
