"""The quantity of a station curve in files written before the attribute existed."""

from __future__ import annotations

import pytest

from torsionlab.processing.quantities import station_quantity


@pytest.mark.parametrize(
    ("kind", "unit", "quantity"),
    [
        ("torsional", "rad", "angle"),
        ("simulated", "rad", "angle"),
        ("simulated", "rad/s", "angular_velocity"),
        ("simulated", "rad/s^2", "angular_acceleration"),
        ("sampled", "m/s^2", "acceleration"),
        ("sampled", "g", "other"),
        ("sampled", "N m", "other"),
    ],
)
def test_quantity_of_older_files(kind, unit, quantity):
    assert station_quantity(kind, unit) == quantity
