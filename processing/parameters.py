"""The choices of a processing run (stored with its results as JSON).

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
ValueError: order 0.05 is below the order resolution of 8-revolution blocks (0.125)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torsionlab.processing.encoder import geometry_supported

__all__ = ["ProcessingParameters"]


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
        resolution = 1.0 / self.revolutions
        for order in self.orders:
            if not resolution <= order < np.inf:
                raise ValueError(
                    f"order {order:g} is below the order resolution of {self.revolutions}-"
                    f"revolution blocks ({resolution:g})"
                )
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
