"""The choices of a processing run (stored with its results as JSON).

Every choice is checked when the parameters are made, against the limits of
docs/cli.md ("Limits"), before any run is read: a bad one raises
:class:`~torsionlab.errors.ProcessingError` whose ``where`` is the field's name.

Examples
--------
>>> p = ProcessingParameters(order=2.0, more_orders=(1.0, 4.0), bin_rpm=20.0)
>>> p.orders
(2.0, 1.0, 4.0)
>>> p.compensates(1), p.compensates(60)
(False, True)
>>> ProcessingParameters(order=0.05)
Traceback (most recent call last):
...
torsionlab.errors.ProcessingError: order 0.05 is below the order resolution ... (0.125) (order)
>>> ProcessingParameters(bin_rpm=1e9).bin_rpm
Traceback (most recent call last):
...
torsionlab.errors.ProcessingError: must be 0.1 ... 10000 rpm, got 1e+09 (bin_rpm)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from torsionlab.acquisition.kinematics import MAX_DURATION_S, MAX_RPM
from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import geometry_supported
from torsionlab.processing.rpmbins import bin_width

__all__ = ["MAX_ORDER", "MAX_REVOLUTIONS", "MIN_RESOLUTION_HZ", "ProcessingParameters"]

#: Highest order cut, of the input shaft: 1000 (a 100-tooth mesh on a shaft 10 times the
#: input's speed); the angle-domain resampling allocates samples per revolution from it.
MAX_ORDER = 1000.0
#: Longest block of an order spectrum, revolutions.
MAX_REVOLUTIONS = 1024
#: Finest resolution of the fixed-speed spectra, Hz (a 1000 s window).
MIN_RESOLUTION_HZ = 1e-3


def _number(name: str, value: object, low: float, high: float, *, low_open: bool = True) -> float:
    """``value`` as a float in ``(low, high]`` (``[low, high]`` without ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ProcessingError(f"must be a number, got {value!r}", where=name)
    number = float(value)
    above = number > low if low_open else number >= low
    if not (above and number <= high):  # NaN fails too
        left = "(" if low_open else "["
        raise ProcessingError(f"must be in {left}{low:g}, {high:g}], got {number:g}", where=name)
    return number


@dataclass(frozen=True)
class ProcessingParameters:
    """Choices of a processing run (stored with the results).

    ``order`` is relative to the input shaft (the primary order: the frequencies of
    the RMS curves' resonances, the first order cut); ``more_orders`` further orders
    cut with their resonances; ``bin_rpm`` the width of the speed bins;
    ``revolutions`` the block length of order spectra; ``sweep_min_rpm`` the
    smallest speed span of a sweep (see :mod:`~torsionlab.processing.sweeps`). Stretches where the
    speed stays within ``+- steady_tolerance`` for ``steady_min_s`` s or more get
    fixed-speed spectra at ``resolution_hz``.

    Orders are at most :data:`MAX_ORDER`, ``bin_rpm`` within the bounds of
    :func:`~torsionlab.processing.rpmbins.bin_width`, ``revolutions`` at most
    :data:`MAX_REVOLUTIONS`, ``resolution_hz`` at least :data:`MIN_RESOLUTION_HZ`.

    Raises
    ------
    ProcessingError
        A choice out of its bounds; ``where`` names the field.
    """

    order: float = 2.0
    more_orders: tuple[float, ...] = ()
    bin_rpm: float = 25.0
    revolutions: int = 8
    max_order: float = 20.0
    compensate_geometry: bool = True
    steady_tolerance: float = 0.002
    steady_min_s: float = 4.0
    resolution_hz: float = 0.5
    sweep_min_rpm: float | None = None

    def __post_init__(self) -> None:
        revolutions = self.revolutions
        if (
            isinstance(revolutions, bool)
            or not isinstance(revolutions, int)
            or not 1 <= revolutions <= MAX_REVOLUTIONS
        ):
            raise ProcessingError(
                f"must be an integer 1 ... {MAX_REVOLUTIONS}, got {revolutions!r}",
                where="revolutions",
            )
        resolution = 1.0 / revolutions
        _number("order", self.order, 0.0, MAX_ORDER)
        for order in self.more_orders:
            _number("more_orders", order, 0.0, MAX_ORDER)
        for name, order in (("order", self.order), *(("more_orders", o) for o in self.more_orders)):
            if not resolution <= order < math.inf:
                raise ProcessingError(
                    f"order {order:g} is below the order resolution of {self.revolutions}-"
                    f"revolution blocks ({resolution:g})",
                    where=name,
                )
        object.__setattr__(self, "bin_rpm", bin_width(self.bin_rpm))
        _number("max_order", self.max_order, 0.0, MAX_ORDER)
        _number("steady_tolerance", self.steady_tolerance, 0.0, 1.0)
        _number("steady_min_s", self.steady_min_s, 0.0, MAX_DURATION_S)
        _number("resolution_hz", self.resolution_hz, MIN_RESOLUTION_HZ, 1e6, low_open=False)
        if self.sweep_min_rpm is not None:
            _number("sweep_min_rpm", self.sweep_min_rpm, 0.0, MAX_RPM)
        # the angle-domain rate must carry every order asked
        object.__setattr__(self, "max_order", max(self.max_order, *self.orders))

    def compensates(self, ppr: int) -> bool:
        """Whether a wheel of ``ppr`` positions gets its tooth geometry estimated and
        compensated (asked for, and the wheel fine enough:
        :func:`~torsionlab.processing.encoder.geometry_supported`)."""
        return self.compensate_geometry and geometry_supported(ppr)

    @property
    def orders(self) -> tuple[float, ...]:
        """Every order cut: the primary one first, each once."""
        return tuple(dict.fromkeys((self.order, *self.more_orders)))
