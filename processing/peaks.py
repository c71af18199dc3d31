"""Resonances on amplitude-against-speed curves.

:func:`find_resonances` picks the peaks of an RMS-per-rpm curve (or an order
cut): the peak speed is refined between bins by a parabola through the three
highest points, the excitation frequency follows from the order
(``f = order * rpm / 60``; the 2nd order of the input at 1500 rpm is 50 Hz), and
the half-power width gives a damping estimate, ``zeta = (rpm2 - rpm1) / (2 rpm)``,
where the curve has fallen to ``1/sqrt(2)`` of the peak on either side. A peak at
either end of the sweep (the paper's first one sits at its 1000 rpm edge) is
reported as such, with no refined speed or damping: its top may lie outside. So
is a peak beside a gap in the curve (a gap in the recording, bins or blocks with
unknown values: a speed step more than ``GAP_STEP`` times the steps around it), and
one within ``EDGE_POINTS`` points of an end or a gap whose curve does not fall to
half power on that side (a sparsely filled end bin, a curve still rising).

Examples
--------
>>> import numpy as np
>>> rpm = np.arange(1000.0, 3500.0, 25.0)
>>> r = 2 * rpm / 60 / 50.0  # a mode at 50 Hz under the 2nd order: 1500 rpm
>>> amplitude = 1 / np.sqrt((1 - r**2) ** 2 + (2 * 0.05 * r) ** 2)
>>> (peak,) = find_resonances(rpm, amplitude, order=2)
>>> round(peak.rpm), round(peak.frequency_hz, 1), round(peak.damping_ratio, 3)
(1496, 49.9, 0.05)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import find_peaks

from torsionlab._validate import positive_finite

__all__ = ["Resonance", "curve_noise", "find_resonances"]


@dataclass(frozen=True)
class Resonance:
    """A peak of an amplitude-against-speed curve.

    Attributes
    ----------
    rpm : float
        Speed of the peak, rpm (refined between bins).
    frequency_hz : float
        Excitation frequency there for the curve's order, Hz.
    amplitude : float
        Peak value, in the curve's unit.
    prominence : float
        Height above the higher of the lowest points on either side.
    damping_ratio : float or None
        Half-power estimate; None where the curve does not fall to half power
        on both sides within the sweep.
    at_edge : bool
        The highest value is the first or last point of the sweep.
    """

    rpm: float
    frequency_hz: float
    amplitude: float
    prominence: float
    damping_ratio: float | None
    at_edge: bool = False


#: A speed step this many times the steps around it is a gap in the curve.
GAP_STEP = 1.8
#: A peak this close (points) to an end or a gap must fall to half power on that side.
EDGE_POINTS = 2


def _segments(rpm: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """Number of the gap-free stretch each point belongs to (see the module notes)."""
    step = np.abs(np.diff(rpm))
    if step.size == 0:
        return np.zeros(rpm.size, dtype=np.int64)
    typical = median_filter(step, size=min(7, step.size | 1), mode="nearest")
    finite = np.isfinite(amplitude)
    breaks = (step > GAP_STEP * typical) | ~finite[1:] | ~finite[:-1]
    return np.concatenate([[0], np.cumsum(breaks)])


def _crossing(
    rpm: np.ndarray, amplitude: np.ndarray, level: float, start: int, step: int,
    bounds: tuple[int, int],
) -> float | None:  # fmt: skip
    """Speed where the curve first falls below ``level`` walking from ``start`` by ``step``,
    within the points ``bounds`` (first, last)."""
    i = start
    while bounds[0] <= i + step <= bounds[1]:
        j = i + step
        if amplitude[j] < level:
            fraction = (amplitude[i] - level) / (amplitude[i] - amplitude[j])
            return float(rpm[i] + fraction * (rpm[j] - rpm[i]))
        i = j
    return None


#: Prominences below this share of a curve's largest value are never resonances.
MIN_SHARE_OF_LARGEST = 0.02
#: ... nor those below this many times the curve's scatter from point to point (the largest
#: of some hundred noise values stands about 5 of their standard deviations above the rest).
NOISE_FACTOR = 8.0


def curve_noise(amplitude: np.ndarray) -> float:
    """The point-to-point scatter of a curve: a robust standard deviation from its second
    differences at a lag of two points (which a smooth curve's slope does not enter, and
    neighbours correlated by overlapping blocks do not shrink; for white noise of standard
    deviation s they have standard deviation sqrt(6) s), in the curve's unit."""
    a = amplitude[np.isfinite(amplitude)]
    if a.size < 7:
        return 0.0
    second = a[4:] - 2 * a[2:-2] + a[:-4]
    return float(1.4826 * np.median(np.abs(second)) / np.sqrt(6.0))


def find_resonances(
    rpm: np.ndarray,
    amplitude: np.ndarray,
    *,
    order: float,
    min_prominence: float = 0.05,
    edges: bool = True,
    floor: float = 0.0,
) -> list[Resonance]:
    """Peaks of an amplitude-against-speed curve, in order of speed.

    Parameters
    ----------
    rpm : numpy.ndarray
        Bin centres, rpm, increasing.
    amplitude : numpy.ndarray
        Curve values (RMS or peak, as the curve states).
    order : float
        Excitation order relative to the speed axis; sets ``frequency_hz``.
    min_prominence : float
        Smallest prominence that counts, as a fraction of the peak's own value (a
        small resonance beside a large one still counts; noise bumps on a curve do
        not); prominences below ``MIN_SHARE_OF_LARGEST`` of the curve's largest value,
        or below ``NOISE_FACTOR`` times its point-to-point scatter
        (:func:`curve_noise`), never count: a curve that is noise has no resonance.
    edges : bool
        Report a maximum at the first or last point as an edge resonance.
    floor : float
        Smallest prominence that counts, in the curve's unit (the resolution of the
        measurement: below it a curve holds rounding, not vibration).

    Returns
    -------
    list of Resonance
    """
    rpm = np.asarray(rpm, dtype=np.float64)
    amplitude = np.asarray(amplitude, dtype=np.float64)
    if rpm.shape != amplitude.shape or rpm.ndim != 1:
        raise ValueError(
            f"rpm and amplitude must be 1-D of one length, got {rpm.shape}, {amplitude.shape}"
        )
    order = positive_finite("order", order)
    if amplitude.size < 3 or not np.isfinite(amplitude).any():
        return []
    threshold = max(
        MIN_SHARE_OF_LARGEST * float(np.nanmax(amplitude)),
        NOISE_FACTOR * curve_noise(amplitude),
        floor,
    )
    # pad with the curve's minimum so that maxima at either end are found too
    lowest = float(np.nanmin(amplitude))
    padded = np.concatenate([[lowest], amplitude, [lowest]])
    index, properties = find_peaks(np.nan_to_num(padded, nan=lowest), prominence=threshold)
    segment = _segments(rpm, amplitude)
    found = []
    for k, prominence in zip(index - 1, properties["prominences"], strict=True):
        if prominence < min_prominence * amplitude[k]:
            continue
        same = np.flatnonzero(segment == segment[k])
        bounds = (int(same[0]), int(same[-1]))
        half = amplitude[k] / np.sqrt(2.0)
        at_edge = k in bounds or any(
            abs(k - end) <= EDGE_POINTS and _crossing(rpm, amplitude, half, k, side, bounds) is None
            for end, side in ((bounds[0], -1), (bounds[1], 1))
        )
        if at_edge and not edges:
            continue
        peak_rpm, peak = float(rpm[k]), float(amplitude[k])
        damping = None
        if not at_edge:
            a, b, c = amplitude[k - 1 : k + 2]
            curvature = a - 2 * b + c
            if curvature < 0:
                shift = 0.5 * (a - c) / curvature  # parabola vertex, in bins
                step = rpm[k + 1] - rpm[k] if shift > 0 else rpm[k] - rpm[k - 1]
                peak_rpm += shift * step
                peak = float(b - 0.25 * (a - c) * shift)
            level = peak / np.sqrt(2.0)
            low = _crossing(rpm, amplitude, level, k, -1, bounds)
            high = _crossing(rpm, amplitude, level, k, +1, bounds)
            if low is not None and high is not None:
                damping = (high - low) / (2 * peak_rpm)
        found.append(
            Resonance(
                rpm=float(peak_rpm),
                frequency_hz=float(order * peak_rpm / 60.0),
                amplitude=float(peak),
                prominence=float(prominence),
                damping_ratio=None if damping is None else float(damping),
                at_edge=bool(at_edge),
            )
        )
    return found
