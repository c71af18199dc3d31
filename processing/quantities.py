"""What a station curve of a results file measures: its quantity, and how a sensor sits.

Every station curve (``docs/results-format.md``) has a ``quantity``: ``"angle"`` (the
torsional displacement, rad), ``"angular_velocity"`` (rad/s), ``"angular_acceleration"``
(rad/s^2) of its station's shaft about the mean rotation, ``"acceleration"`` (m/s^2: an
accelerometer, or the model's gear-body translation), or a sampled channel's own quantity
(``"torque"``, ``"voltage"``...). An acceleration curve may carry ``radius`` (m: the
sensor measures the tangential acceleration ``radius * d2theta/dt2``) and ``axis``
(``"tangential"``, or a gear body's ``"x"``, ``"y"``, ``"z"``). Comparison pairs only
curves of one quantity (:mod:`torsionlab.reports.compare`).

Results files written before the attribute existed get it from their kind and unit
(:func:`station_quantity`).

Examples
--------
>>> station_quantity("torsional", "rad")
'angle'
>>> station_quantity("sampled", "m/s^2")
'acceleration'
>>> station_quantity("sampled", "V")
'other'
"""

from __future__ import annotations

from torsionlab.acquisition.channels import SampledChannel

__all__ = [
    "ANGULAR_QUANTITIES",
    "UNITS",
    "channel_attributes",
    "station_quantity",
]

#: The SI unit of each quantity the model exports per station.
UNITS: dict[str, str] = {
    "angle": "rad",
    "angular_velocity": "rad/s",
    "angular_acceleration": "rad/s^2",
    "acceleration": "m/s^2",
}

#: The torsional quantities of a station's shaft, each the time derivative of the one before.
ANGULAR_QUANTITIES: tuple[str, ...] = ("angle", "angular_velocity", "angular_acceleration")

_BY_UNIT = {unit: quantity for quantity, unit in UNITS.items()}


def station_quantity(kind: str, unit: str) -> str:
    """The quantity of a station curve that does not name one (an older results file): an
    encoder's torsional curve is ``"angle"``; otherwise the quantity whose SI unit
    :data:`UNITS` gives ``unit``, or ``"other"``."""
    if kind == "torsional":
        return "angle"
    return _BY_UNIT.get(unit.strip(), "other")


def channel_attributes(spec: SampledChannel) -> dict[str, str | float]:
    """The station attributes a sampled channel's curve carries into a results file: its
    quantity, and for an accelerometer its radius (m) and axis where the bench
    configuration gives them."""
    attributes: dict[str, str | float] = {"quantity": spec.quantity}
    if spec.radius is not None:
        attributes["radius"] = spec.radius
    if spec.axis:
        attributes["axis"] = spec.axis
    return attributes
