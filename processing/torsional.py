"""Torsional vibration of a shaft: measured angle minus its smooth mean rotation.

The mean rotation is the measured angle smoothed in the angle domain: the edge
times are averaged over a window of whole revolutions, twice (a triangular
window S). A boxcar of N revolutions has zeros at every order that is a
multiple of 1/N and a triangular one suppresses other orders o by
``sinc(o N)**2``, so the vibration at the excitation orders stays out of the
mean (with the default 4 revolutions, order 2.7 keeps 99.9 % of its amplitude)
while the speed changes of a run-up pass into it. Averaging a curved t(angle)
(an accelerating shaft) shifts it; "twicing", ``2 S(t) - S(S(t))``, removes that
shift exactly for a constant acceleration and keeps the zeros of S.

:func:`velocity_fluctuation` gives the angular velocity about the mean rotation's.

Angles are in rad (degrees only at the edges, by the caller), times in s.

Examples
--------
>>> import numpy as np
>>> from torsionlab.processing.encoder import edge_angles
>>> revs = np.arange(60 * 50) / 60  # 50 revolutions of a 60-tooth wheel at 25 rev/s
>>> vibration = 1e-3 * np.sin(2 * 2 * np.pi * revs)  # 1 mrad at the 2nd order
>>> edges = (revs - vibration / (2 * np.pi)) / 25.0  # ahead of the mean: teeth arrive early
>>> t, theta = torsional_vibration(edge_angles(edges, ppr=60))
>>> round(float(np.sqrt(np.mean(theta**2))) * 1e3, 3)  # RMS in mrad: 1 / sqrt(2)
0.707
"""

from __future__ import annotations

import numpy as np

from torsionlab._validate import positive_finite, positive_int
from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import ShaftAngle

__all__ = ["mean_rotation", "torsional_vibration", "twist", "velocity_fluctuation"]


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (``n`` odd), valid part only."""
    cumulative = np.concatenate([[0.0], np.cumsum(x)])
    return (cumulative[n:] - cumulative[:-n]) / n


def mean_rotation(shaft: ShaftAngle, *, revolutions: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Smooth mean rotation of a shaft: (angle in rad, time in s) on the edges' angle grid.

    The edge times are resampled to an even angle grid (one point per tooth
    pitch, so dropouts and missing teeth do not bias the average) and smoothed
    as the module notes describe. The result covers the record less
    ``2 * revolutions`` revolutions at each end.

    Raises
    ------
    ProcessingError
        If the record is shorter than ``2 * revolutions + 1`` revolutions.
    """
    revolutions = positive_int("revolutions", revolutions)
    pitch = 2 * np.pi / shaft.ppr
    # whole multiples of the pitch: pieces of one long record share one grid
    first, last = np.ceil(shaft.angle[0] / pitch - 1e-6), np.floor(shaft.angle[-1] / pitch + 1e-6)
    grid = np.arange(first, last + 1) * pitch
    n = revolutions * shaft.ppr + 1
    if grid.size < 4 * n:
        raise ProcessingError(
            f"need more than {4 * revolutions + 1} revolutions to separate vibration "
            f"from the mean rotation, got {grid.size / shaft.ppr:.3g}"
        )
    origin = float(shaft.t[0])  # sums of small numbers keep their precision
    times = np.interp(grid, shaft.angle, shaft.t) - origin

    def triangle(x: np.ndarray) -> np.ndarray:  # shortens by n - 1 at each end
        return _moving_average(_moving_average(x, n), n)

    once = triangle(times)
    twice = triangle(once)
    trim = n - 1
    smooth = 2 * once[trim : once.size - trim] - twice  # twicing: no shift from acceleration
    return grid[2 * trim : grid.size - 2 * trim], smooth + origin


def torsional_vibration(
    shaft: ShaftAngle, *, revolutions: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Angular displacement of a shaft about its mean rotation, at its edge times.

    Parameters
    ----------
    shaft : ShaftAngle
        From :func:`~torsionlab.processing.encoder.edge_angles` (tooth errors
        compensated where known).
    revolutions : int
        Length of the smoothing window in revolutions (see the module notes).

    Returns
    -------
    t : numpy.ndarray
        Edge times in s (the first and last ``revolutions`` revolutions are left out).
    theta : numpy.ndarray
        Torsional angle in rad: positive when the shaft is ahead of its mean rotation.
    """
    angle_grid, smooth_t = mean_rotation(shaft, revolutions=revolutions)
    inside = (shaft.t >= smooth_t[0]) & (shaft.t <= smooth_t[-1])
    t = shaft.t[inside]
    return t, shaft.angle[inside] - np.interp(t, smooth_t, angle_grid)


def velocity_fluctuation(
    shaft: ShaftAngle, *, revolutions: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity of a shaft about its mean rotation's, between consecutive edges.

    The speed over each edge interval (the pitch over its time) minus the mean
    rotation's speed at the interval's middle: the torsional velocity, rad/s. The
    speed over an interval is its mean over the pitch, so a line of order o is seen
    smaller by sinc(o / ppr): 0.4 % at order 3 on 60 teeth.

    Parameters
    ----------
    shaft : ShaftAngle
    revolutions : int
        Smoothing window of the mean rotation, revolutions.

    Returns
    -------
    t_mid : numpy.ndarray
        Middle of each interval, s (the record less its first and last ``2 * revolutions``
        revolutions).
    omega : numpy.ndarray
        Velocity fluctuation, rad/s: positive when the shaft turns faster than its mean.

    Examples
    --------
    >>> import numpy as np
    >>> from torsionlab.processing.encoder import edge_angles
    >>> revs = np.arange(60 * 60) / 60  # 60 revolutions at 25 rev/s, 1 mrad at the 2nd order
    >>> edges = (revs - 1e-3 * np.sin(2 * 2 * np.pi * revs) / (2 * np.pi)) / 25.0
    >>> t, omega = velocity_fluctuation(edge_angles(edges, ppr=60))
    >>> round(float(np.max(np.abs(omega))), 2)  # 1 mrad x 2 pi x 50 Hz
    0.31
    """
    grid, smooth_t = mean_rotation(shaft, revolutions=revolutions)
    mean_speed = np.gradient(grid, smooth_t)
    middle = 0.5 * (shaft.t[1:] + shaft.t[:-1])
    speed = np.diff(shaft.angle) / np.diff(shaft.t)
    inside = (middle >= smooth_t[0]) & (middle <= smooth_t[-1])
    return middle[inside], speed[inside] - np.interp(middle[inside], smooth_t, mean_speed)


def twist(
    a: tuple[np.ndarray, np.ndarray],
    b: tuple[np.ndarray, np.ndarray],
    *,
    ratio_a: float,
    ratio_b: float,
    t: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Twist between two stations, referred to the input shaft (rad).

    Parameters
    ----------
    a, b : tuple of numpy.ndarray
        ``(t, theta)`` torsional vibration of each station (from
        :func:`torsional_vibration`).
    ratio_a, ratio_b : float
        Speed ratio of each station's shaft to the input shaft.
    t : numpy.ndarray, optional
        Times (s) at which to give the twist; the edge times of ``a`` by default.

    Returns
    -------
    (t, twist)
        ``theta_a / ratio_a - theta_b / ratio_b`` where both are known: the part of
        station a's vibration that station b does not share, as input-shaft angle.
    """
    ratio_a = positive_finite("ratio_a", ratio_a)
    ratio_b = positive_finite("ratio_b", ratio_b)
    times = a[0] if t is None else np.asarray(t, dtype=np.float64)
    start, stop = max(a[0][0], b[0][0]), min(a[0][-1], b[0][-1])
    times = times[(times >= start) & (times <= stop)]
    theta_a = np.interp(times, *a) / ratio_a
    theta_b = np.interp(times, *b) / ratio_b
    return times, theta_a - theta_b
