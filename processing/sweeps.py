"""Sweeps of a run: the run-ups and coast-downs a speed profile holds, as benches record them.

A bench run is rarely one clean ramp: a run-up, a dwell at the top, a
coast-down, a stop and a restart, several sweeps in one file. Like Testlab's
tracked run-up / run-down sections, :func:`detect_sweeps` cuts the input speed
profile into sweeps, each processed and reported on its own:

1. the profile is resampled every ``SMOOTHING_S / 4`` s and smoothed by a centred
   mean over ``SMOOTHING_S`` (vibration in the speed does not turn a sweep); a
   pause in the profile longer than ``GAP_S`` (a stop: no pulses, or a gap in the
   recording) separates parts that are examined apart;
2. within a part, turning points are where the speed reverses by more than the
   hysteresis ``max(MIN_REVERSAL_RPM, REVERSAL_SHARE * range)`` (a zig-zag
   filter: wobbles smaller than that do not split a sweep);
3. each turning point is moved to the extreme of the unsmoothed profile within
   ``smoothing_s`` of it (the smoothing rounds a sharp reversal off); between two
   turning points the speed rises (``"up"``) or falls (``"down"``); the dwells at
   either end (where the speed stays within ``DWELL_SHARE`` of the
   stretch's span of its end value) are cut off, and what is left is a sweep if
   it spans at least ``min_span_rpm`` (default ``MIN_SPAN_SHARE`` of the whole
   profile's range).

Times are s, speeds rpm (named so).

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0, 100, 20_001)
>>> rpm = np.interp(t, [0, 10, 50, 60, 90, 100], [800, 800, 3000, 3000, 900, 900])
>>> [(s.direction, round(s.rpm_start), round(s.rpm_stop)) for s in detect_sweeps(t, rpm)]
[('up', 800, 3000), ('down', 3000, 900)]
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from torsionlab._validate import positive_finite

__all__ = ["Sweep", "detect_sweeps"]

#: Smoothing window of the speed profile before turning points are looked for, s.
SMOOTHING_S = 1.0
#: A pause in the profile longer than this (s) separates its parts (a stop, a gap).
GAP_S = 2.0
#: A reversal smaller than this share of the profile's speed range does not turn a sweep ...
REVERSAL_SHARE = 0.05
#: ... nor one below this many rpm.
MIN_REVERSAL_RPM = 20.0
#: A sweep spans at least this share of the profile's range unless told otherwise.
MIN_SPAN_SHARE = 0.25
#: The dwell at a sweep's end: within this share of its span of the end speed.
DWELL_SHARE = 0.003


@dataclass(frozen=True)
class Sweep:
    """One run-up or coast-down of a run.

    Attributes
    ----------
    index : int
        Position in the run (0 first).
    direction : str
        ``"up"`` (run-up) or ``"down"`` (coast-down); ``"steady"`` for a run that never
        sweeps, taken whole (it has no resonances: the speed does not pass through them).
    t_start, t_stop : float
        Where it begins and ends, s.
    rpm_start, rpm_stop : float
        Input speed there (smoothed), rpm.
    """

    index: int
    direction: str
    t_start: float
    t_stop: float
    rpm_start: float
    rpm_stop: float

    @property
    def rate_rpm_per_s(self) -> float:
        """Mean rate of the speed change, rpm/s (negative for a coast-down)."""
        return (self.rpm_stop - self.rpm_start) / (self.t_stop - self.t_start)

    @property
    def rpm_range(self) -> tuple[float, float]:
        """Lowest and highest speed of the sweep, rpm."""
        return min(self.rpm_start, self.rpm_stop), max(self.rpm_start, self.rpm_stop)

    @property
    def label(self) -> str:
        """``"sweep 1: up 600-3600 rpm"`` (numbered from 1 for people)."""
        low, high = self.rpm_range
        return f"sweep {self.index + 1}: {self.direction} {low:.0f}-{high:.0f} rpm"

    def as_dict(self) -> dict[str, float | int | str]:
        return {
            "index": self.index,
            "direction": self.direction,
            "t_start": self.t_start,
            "t_stop": self.t_stop,
            "rpm_start": self.rpm_start,
            "rpm_stop": self.rpm_stop,
            "rate_rpm_per_s": self.rate_rpm_per_s,
        }


def _parts(t: np.ndarray, rpm: np.ndarray, smoothing_s: float) -> list[tuple[np.ndarray, ...]]:
    """The profile in parts separated by pauses: each part's raw times and speeds, and
    the part on an even time grid, smoothed."""
    breaks = np.flatnonzero(np.diff(t) > max(GAP_S, 2 * smoothing_s)) + 1
    step = smoothing_s / 4
    span = 5  # points of the centred mean: smoothing_s (odd: centred)
    parts: list[tuple[np.ndarray, ...]] = []
    for ti, vi in zip(np.split(t, breaks), np.split(rpm, breaks), strict=True):
        if ti.size < 2 or ti[-1] - ti[0] < smoothing_s:
            continue
        grid = np.arange(ti[0], ti[-1] + 0.5 * step, step)
        v = np.interp(grid, ti, vi)
        cumulative = np.concatenate([[0.0], np.cumsum(v)])
        index = np.arange(v.size)
        low, high = np.maximum(index - span // 2, 0), np.minimum(index + span - span // 2, v.size)
        parts.append((ti, vi, grid, (cumulative[high] - cumulative[low]) / (high - low)))
    return parts


def _raw_extreme(t: np.ndarray, rpm: np.ndarray, near_t: float, top: bool, within: float) -> float:
    """Time of the highest (``top``) or lowest raw speed within ``within`` s of ``near_t``."""
    lo, hi = np.searchsorted(t, [near_t - within, near_t + within])
    if hi <= lo:
        return near_t
    window = rpm[lo:hi]
    return float(t[lo + int(np.argmax(window) if top else np.argmin(window))])


def _turning_points(v: np.ndarray, hysteresis: float) -> list[int]:
    """Indices of the extremes between reversals larger than ``hysteresis`` (zig-zag)."""
    points = [0]
    extreme, direction = 0, 0  # direction of the leg being followed: +1 up, -1 down, 0 unknown
    for i in range(1, v.size):
        if direction >= 0 and v[i] >= v[extreme]:
            extreme = i if direction > 0 or v[i] - v[points[-1]] > hysteresis else extreme
            if direction == 0 and v[i] - v[points[-1]] > hysteresis:
                direction = 1
        elif direction <= 0 and v[i] <= v[extreme]:
            extreme = i if direction < 0 or v[points[-1]] - v[i] > hysteresis else extreme
            if direction == 0 and v[points[-1]] - v[i] > hysteresis:
                direction = -1
        if direction > 0 and v[extreme] - v[i] > hysteresis:
            points.append(extreme)
            extreme, direction = i, -1
        elif direction < 0 and v[i] - v[extreme] > hysteresis:
            points.append(extreme)
            extreme, direction = i, 1
        if direction == 0:
            extreme = i if abs(v[i] - v[0]) > abs(v[extreme] - v[0]) else extreme
    points.append(v.size - 1 if direction == 0 else extreme)
    if points[-1] != v.size - 1:
        points.append(v.size - 1)
    return points


def detect_sweeps(
    t: np.ndarray,
    rpm: np.ndarray,
    *,
    min_span_rpm: float | None = None,
    smoothing_s: float = SMOOTHING_S,
) -> list[Sweep]:
    """The run-ups and coast-downs of a speed profile (see the module notes).

    Parameters
    ----------
    t, rpm : numpy.ndarray
        The input speed profile: times (s, increasing) and speeds (rpm; NaN unknown).
    min_span_rpm : float, optional
        Smallest speed span of a sweep, rpm; ``MIN_SPAN_SHARE`` of the profile's
        range by default.
    smoothing_s : float
        Smoothing window of the profile, s.

    Returns
    -------
    list of Sweep
        In time order; empty when the speed never sweeps (a steady run).
    """
    t = np.asarray(t, dtype=np.float64)
    rpm = np.asarray(rpm, dtype=np.float64)
    if t.shape != rpm.shape or t.ndim != 1:
        raise ValueError(f"t and rpm must be 1-D of one length, got {t.shape}, {rpm.shape}")
    smoothing_s = positive_finite("smoothing_s", smoothing_s)
    finite = rpm[np.isfinite(rpm)]
    if finite.size < 2:
        return []
    total = float(finite.max() - finite.min())
    if min_span_rpm is None:
        min_span = MIN_SPAN_SHARE * total
    else:
        min_span = positive_finite("min_span_rpm", min_span_rpm)
    hysteresis = max(MIN_REVERSAL_RPM, REVERSAL_SHARE * total)
    ok = np.isfinite(t) & np.isfinite(rpm)
    sweeps: list[Sweep] = []
    for ti, vi, grid, v in _parts(t[ok], rpm[ok], smoothing_s):
        points = _turning_points(v, hysteresis)
        for a, b in itertools.pairwise(points):
            span = v[b] - v[a]
            if abs(span) < max(min_span, hysteresis):
                continue
            rising = span > 0
            # the ends at the raw extremes (the part's own ends stay where they are)
            t_a = ti[0] if a == 0 else _raw_extreme(ti, vi, grid[a], not rising, smoothing_s)
            t_b = ti[-1] if b == v.size - 1 else _raw_extreme(ti, vi, grid[b], rising, smoothing_s)
            # the dwells at either end cut off
            leg, near = v[a : b + 1], DWELL_SHARE * abs(span)
            v_a, v_b = np.interp([t_a, t_b], ti, vi)
            at_start = np.flatnonzero(np.abs(leg - v_a) <= near)
            at_stop = np.flatnonzero(np.abs(leg - v_b) <= near)
            t_start = max(t_a, float(grid[a + at_start[-1]])) if at_start.size else t_a
            t_stop = min(t_b, float(grid[a + at_stop[0]])) if at_stop.size else t_b
            rpm_start, rpm_stop = np.interp([t_start, t_stop], ti, vi)
            if t_stop <= t_start or abs(rpm_stop - rpm_start) < min_span:
                continue
            sweeps.append(
                Sweep(
                    index=len(sweeps),
                    direction="up" if rising else "down",
                    t_start=t_start,
                    t_stop=t_stop,
                    rpm_start=float(rpm_start),
                    rpm_stop=float(rpm_stop),
                )
            )
    return sweeps
