"""Amplitude against speed: the RMS of a signal in bins of input speed (rpm).

The paper's amplitude-frequency curves (its Figures 7, 10, 11) are RMS values of
the torsional displacement per speed bin of a run-up. :func:`rms_per_rpm` gives
them for any signal sampled at known times, evenly or not (edge-sampled
torsional angles are even in angle, not in time): every sample is weighted by
the time it stands for. Run-up and coast-down are kept apart. Each bin carries
its sample count and a spread: the standard deviation of the RMS over four
equal parts of the bin's time.

Speeds are rpm (the edge of the API, named so); signal units pass through.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0, 10, 100_001)
>>> rpm = 1000 + 100 * t  # a slow run-up
>>> x = np.sin(2 * np.pi * 50 * t)  # RMS 1/sqrt(2) everywhere
>>> curve = rms_per_rpm(x, t, rpm=rpm, bin_rpm=100)
>>> curve.rpm[:3].tolist(), np.round(curve.rms[:3], 3).tolist()
([1050.0, 1150.0, 1250.0], [0.707, 0.707, 0.707])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torsionlab._validate import one_of, positive_finite
from torsionlab.errors import ProcessingError

__all__ = ["RpmCurve", "rms_per_rpm"]

_PARTS = 4  # parts of a bin whose RMS values give its spread


@dataclass(frozen=True)
class RpmCurve:
    """RMS of a signal per speed bin.

    Attributes
    ----------
    rpm : numpy.ndarray
        Bin centres, rpm (bins without samples are left out).
    rms : numpy.ndarray
        RMS in each bin, in the signal's unit.
    count : numpy.ndarray
        Samples in each bin.
    spread : numpy.ndarray
        Standard deviation of the RMS of four equal time parts of the bin (NaN
        where a part is empty).
    bin_rpm : float
        Bin width, rpm.
    direction : str
        ``"up"`` (run-up) or ``"down"`` (coast-down).
    """

    rpm: np.ndarray
    rms: np.ndarray
    count: np.ndarray
    spread: np.ndarray
    bin_rpm: float
    direction: str


def _centred_mean(x: np.ndarray, span: int) -> np.ndarray:
    """Running mean over ``span`` samples, centred, shorter windows at the ends (O(n))."""
    cumulative = np.concatenate([[0.0], np.cumsum(x)])
    index = np.arange(x.size)
    low = np.maximum(index - span // 2, 0)
    high = np.minimum(index + span - span // 2, x.size)
    return (cumulative[high] - cumulative[low]) / (high - low)


def _time_weights(t: np.ndarray) -> np.ndarray:
    """The time each sample stands for: half the intervals on either side, s."""
    dt = np.diff(t)
    return 0.5 * (np.concatenate([dt[:1], dt]) + np.concatenate([dt, dt[-1:]]))


def rms_per_rpm(
    x: np.ndarray,
    t: np.ndarray,
    *,
    rpm: np.ndarray,
    bin_rpm: float = 25.0,
    rpm_min: float | None = None,
    rpm_max: float | None = None,
    direction: str = "up",
) -> RpmCurve:
    """RMS of ``x`` in bins of speed.

    Parameters
    ----------
    x : numpy.ndarray
        Signal samples.
    t : numpy.ndarray
        Their times in s, increasing.
    rpm : numpy.ndarray
        Input speed at each sample, rpm.
    bin_rpm : float
        Bin width, rpm; bins are centred on multiples of it plus half a width.
    rpm_min, rpm_max : float, optional
        Range of bins; the data's range by default.
    direction : {"up", "down"}
        Use the samples where the speed rises (run-up) or falls (coast-down).

    Returns
    -------
    RpmCurve

    Raises
    ------
    ProcessingError
        If no sample has the requested direction in the range.
    """
    x = np.asarray(x, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    rpm = np.asarray(rpm, dtype=np.float64)
    if not x.shape == t.shape == rpm.shape or x.ndim != 1 or x.size < 2:
        raise ValueError(
            f"x, t and rpm must be 1-D of one length >= 2, got {x.shape}, {t.shape}, {rpm.shape}"
        )
    width = positive_finite("bin_rpm", bin_rpm)
    one_of("direction", direction, ("up", "down"))
    weights = _time_weights(t)
    # the sense of the speed change, over about a second, ignoring vibration in rpm
    span = max(1, int(np.searchsorted(t, t[0] + 1.0)))
    trend = np.gradient(_centred_mean(rpm, span))
    keep = (trend >= 0) if direction == "up" else (trend < 0)
    low = np.nanmin(rpm) if rpm_min is None else rpm_min
    high = np.nanmax(rpm) if rpm_max is None else rpm_max
    keep &= np.isfinite(x) & (rpm >= low) & (rpm < high)
    if not keep.any():
        raise ProcessingError(
            f"no samples with speed going {direction} in {low:.6g} ... {high:.6g} rpm"
        )
    index = np.floor(rpm[keep] / width).astype(np.int64)
    first = int(index.min())
    index -= first
    n_bins = int(index.max()) + 1
    energy = np.bincount(index, weights=weights[keep] * x[keep] ** 2, minlength=n_bins)
    duration = np.bincount(index, weights=weights[keep], minlength=n_bins)
    count = np.bincount(index, minlength=n_bins)
    occupied = count > 0
    rms = np.sqrt(energy[occupied] / duration[occupied])
    centres = (np.arange(n_bins)[occupied] + first + 0.5) * width
    spread = _spread(index, t[keep], x[keep], weights[keep], n_bins)[occupied]
    return RpmCurve(centres, rms, count[occupied], spread, width, direction)


def _spread(
    index: np.ndarray, t: np.ndarray, x: np.ndarray, w: np.ndarray, n_bins: int
) -> np.ndarray:
    """Standard deviation of the RMS over four equal time parts of every bin."""
    start = np.full(n_bins, np.inf)
    stop = np.full(n_bins, -np.inf)
    np.minimum.at(start, index, t)
    np.maximum.at(stop, index, t)
    length = np.where(stop > start, stop - start, np.inf)
    part = np.minimum((_PARTS * (t - start[index]) / length[index]).astype(np.int64), _PARTS - 1)
    cell = index * _PARTS + part
    energy = np.bincount(cell, weights=w * x**2, minlength=n_bins * _PARTS).reshape(n_bins, _PARTS)
    duration = np.bincount(cell, weights=w, minlength=n_bins * _PARTS).reshape(n_bins, _PARTS)
    with np.errstate(invalid="ignore", divide="ignore"):
        parts = np.sqrt(energy / duration)
    return np.std(parts, axis=1)
