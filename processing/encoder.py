"""Shaft angle and speed from encoder or tacho edge times.

:func:`edge_angles` turns the edge times of one shaft into its angle at each
edge: every interval between consecutive edges is counted in tooth pitches
against a running median of the intervals, so

* double triggers (an interval of a fraction of a pitch) are removed,
* dropouts (an interval of two or more pitches) keep the angle right: the next
  edge is placed that many pitches on, and the gap is counted,
* a missing-tooth wheel (60-2, 36-2) is recognised by its gap, which fixes
  each edge's tooth number (and is not counted as a dropout);
* an interval of more than ``MAX_BRIDGED_PITCHES`` pitches is a pause (the shaft
  stopped, or the recording has a gap), not a dropout: it counts as one pitch;
* a coarse pickup (fewer than ``MIN_GEOMETRY_PPR`` pulses per revolution, a
  keyphasor) gets no double-trigger removal and bridges only an interval that is
  two or three times both its neighbours, within 10 % (a pulse narrower than the
  sample period missed: a shaft does not halve its speed for one revolution and
  return); every other interval is one pitch, whatever its length, since a shaft
  slowing to rest stretches its intervals by any factor.

:func:`estimate_tooth_errors` estimates the spacing error of every tooth (or
tape stripe, including a tape's butt joint) from the data itself, by averaging
each pitch's share of the revolution time over all revolutions;
:func:`compensate_teeth` applies such errors. :func:`shaft_speed` gives the
angular speed between edges, referred to the input shaft on request.

Angles are in rad, times in s, speeds in rad/s (rpm only where named so).

Examples
--------
>>> import numpy as np
>>> edges = np.arange(121) / 60 / 25.0  # 60 pulses per rev at 25 rev/s (1500 rpm)
>>> edges = np.delete(edges, 40)  # a dropout
>>> shaft = edge_angles(edges, ppr=60)
>>> shaft.dropouts, round(float(shaft.angle[-1] / (2 * np.pi)), 6)
(1, 2.0)
>>> t, omega = shaft_speed(shaft)
>>> round(float(np.median(omega) * 60 / (2 * np.pi)), 6)
1500.0
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import median_filter

from torsionlab._validate import positive_finite, positive_int
from torsionlab.errors import ProcessingError

__all__ = [
    "EdgeCount",
    "ShaftAngle",
    "compensate_teeth",
    "count_edges",
    "edge_angles",
    "estimate_tooth_errors",
    "geometry_supported",
    "pitch_sizes",
    "shaft_speed",
    "tooth_errors_from_sizes",
    "torsional_order_limit",
]

#: An interval below this share of the local pitch time is a double trigger.
DOUBLE_TRIGGER_SHARE = 0.5

#: Fewest tooth positions whose spacing errors are estimated from the data. A wheel's
#: spacing errors are orders 1 ... ppr/2 of its shaft, the same orders synchronous
#: vibration has; with fewer than this many pulses per revolution the excitation
#: orders excluded from the estimate leave it nothing to tell them apart by, and a
#: keyphasor (one pulse) has no spacing to estimate at all.
MIN_GEOMETRY_PPR = 8

#: An interval longer than this many pitches is a pause (a stop, a gap), not a dropout.
MAX_BRIDGED_PITCHES = 16


def geometry_supported(ppr: int) -> bool:
    """Whether a wheel of ``ppr`` positions supports tooth-error estimation and compensation
    (see :data:`MIN_GEOMETRY_PPR`)."""
    return positive_int("ppr", ppr) >= MIN_GEOMETRY_PPR


def torsional_order_limit(ppr: int) -> float:
    """Highest order of its own shaft whose torsional vibration a wheel of ``ppr``
    positions resolves: the angle is sampled once per pulse, so orders up to ``ppr / 2``
    (the Nyquist order); a 1-pulse tacho resolves none (below order 0.5 lies only what
    the mean rotation's smoothing over revolutions takes for speed): 0.

    Examples
    --------
    >>> torsional_order_limit(60), torsional_order_limit(1)
    (30.0, 0.0)
    """
    ppr = positive_int("ppr", ppr)
    return ppr / 2.0 if ppr > 1 else 0.0


@dataclass(frozen=True)
class ShaftAngle:
    """The angle of a shaft at its (cleaned) edge times.

    Attributes
    ----------
    t : numpy.ndarray
        Edge times in s, double triggers removed.
    angle : numpy.ndarray
        Shaft angle at each edge in rad, from 0 at the first edge (nominal tooth
        positions, or compensated ones after :func:`compensate_teeth`).
    tooth : numpy.ndarray
        Position (0 ... ppr-1) of each edge's tooth on the wheel; relative to the
        first edge unless the wheel has missing teeth.
    ppr : int
        Tooth positions per revolution, missing teeth included.
    dropouts : int
        Pulses missing from the stream (not counting the wheel's missing teeth).
    double_triggers : int
        Extra pulses removed.
    referenced : bool
        True when tooth numbers are absolute (fixed by the missing-tooth gap).
    """

    t: np.ndarray
    angle: np.ndarray
    tooth: np.ndarray
    ppr: int
    dropouts: int = 0
    double_triggers: int = 0
    referenced: bool = False


def _local_pitch_time(dt: np.ndarray, window: int) -> np.ndarray:
    """Running median of the edge intervals: the time of one pitch, robust to the
    odd gap, dropout or double trigger."""
    return median_filter(dt, size=min(window, dt.size | 1), mode="nearest")


def _remove_double_triggers(t: np.ndarray, window: int) -> tuple[np.ndarray, int]:
    removed = 0
    for _ in range(4):  # a burst of several extra pulses needs a few passes
        dt = np.diff(t)
        if dt.size < 3:
            break
        pitch = _local_pitch_time(dt, window)
        short = np.flatnonzero(dt < DOUBLE_TRIGGER_SHARE * pitch)
        if short.size == 0:
            break
        # of two edges too close together, the later one is the extra pulse; of a run
        # of short intervals only every other one is removed per pass
        keep_short = short[np.concatenate([[True], np.diff(short) > 1])]
        t = np.delete(t, keep_short + 1)
        removed += keep_short.size
    return t, removed


def _coarse_steps(dt: np.ndarray) -> np.ndarray:
    """Pitches in each interval of a coarse pickup: 2 or 3 where an interval is that many
    times both its neighbours (within 10 %), 1 elsewhere."""
    steps = np.ones(dt.size, dtype=np.int64)
    if dt.size < 3:
        return steps
    before, middle, after = dt[:-2], dt[1:-1], dt[2:]
    for multiple in (2, 3):
        near = np.abs(middle / before - multiple) < 0.1 * multiple
        near &= np.abs(middle / after - multiple) < 0.1 * multiple
        steps[1:-1][near] = multiple
    return steps


def _missing_between(
    first: np.ndarray, stop: np.ndarray, missing: tuple[int, ...], ppr: int
) -> np.ndarray:
    """How many missing-tooth positions lie in ``[first, stop)`` (position counters)."""
    in_one_rev = np.concatenate([[0], np.cumsum(np.isin(np.arange(ppr), missing))])

    def below(x: np.ndarray) -> np.ndarray:  # missing positions in [0, x)
        return (x // ppr) * len(missing) + in_one_rev[x % ppr]

    return below(stop) - below(first)


def edge_angles(
    edges: np.ndarray,
    *,
    ppr: int,
    missing_teeth: Sequence[int] = (),
    window: int | None = None,
) -> ShaftAngle:
    """Shaft angle at each edge, with double triggers removed and dropouts bridged.

    Parameters
    ----------
    edges : numpy.ndarray
        Edge times in s, increasing (one edge per tooth: rising or falling).
    ppr : int
        Tooth positions per revolution, missing teeth included (60 for 60-2).
    missing_teeth : sequence of int
        Positions of the missing teeth, consecutive (``(58, 59)`` for 60-2).
    window : int, optional
        Length (in intervals) of the running median that sets the local pitch
        time; default ``2 * ppr + 1``. Speed must not change by more than about
        30 % within it.

    Returns
    -------
    ShaftAngle

    Raises
    ------
    ProcessingError
        With fewer than three edges, or where edges go back in time.
    """
    ppr = positive_int("ppr", ppr)
    missing = tuple(sorted(int(m) for m in missing_teeth))
    window = positive_int("window", window) if window is not None else 2 * ppr + 1
    counted = count_edges(edges, ppr=ppr, missing_teeth=missing, window=window)
    return ShaftAngle(
        t=counted.t,
        angle=2 * np.pi / ppr * counted.count,
        tooth=(counted.tooth_of_first + counted.count) % ppr,
        ppr=ppr,
        dropouts=int(counted.lost.sum()),
        double_triggers=counted.removed,
        referenced=counted.referenced,
    )


@dataclass(frozen=True)
class EdgeCount:
    """Edges counted in tooth positions (what :func:`edge_angles` builds on).

    Attributes
    ----------
    t : numpy.ndarray
        Edge times in s, double triggers and exact duplicates removed.
    count : numpy.ndarray
        Tooth positions (missing teeth included) from the first edge, int64.
    tooth_of_first : int
        Position of the first edge's tooth on the wheel.
    referenced : bool
        True when ``tooth_of_first`` was fixed by a missing-tooth gap.
    lost : numpy.ndarray
        Pulses missing in each interval (``t.size - 1`` values), the wheel's
        missing teeth not counted.
    removed : int
        Edges removed (double triggers and exact duplicates).
    """

    t: np.ndarray
    count: np.ndarray
    tooth_of_first: int
    referenced: bool
    lost: np.ndarray
    removed: int


def count_edges(
    edges: np.ndarray, *, ppr: int, missing_teeth: tuple[int, ...], window: int
) -> EdgeCount:
    """Count edge intervals in tooth pitches (see :func:`edge_angles` for the parameters)."""
    t = np.asarray(edges, dtype=np.float64)
    if t.ndim != 1 or t.size < 3:
        raise ProcessingError(f"need at least 3 edge times, got {t.size}")
    if np.any(np.diff(t) < 0):
        raise ProcessingError("edge times go back in time; repair the recording first")
    t = t[np.concatenate([[True], np.diff(t) > 0])]  # exact duplicates
    duplicates = int(np.asarray(edges).size - t.size)
    repaired = ppr >= MIN_GEOMETRY_PPR
    t, doubles = _remove_double_triggers(t, window) if repaired else (t, 0)
    dt = np.diff(t)
    missing = missing_teeth
    gap_pitches = len(missing) + 1
    # the pitch time of a missing-tooth wheel's ordinary intervals
    pitch = _local_pitch_time(dt, window)
    steps = np.maximum(1, np.rint(dt / pitch)).astype(np.int64)
    steps[steps > MAX_BRIDGED_PITCHES] = 1  # a pause
    if not repaired:
        steps = _coarse_steps(dt)
    referenced = False
    tooth_of_first = 0
    if missing:
        gaps = np.flatnonzero(steps == gap_pitches)
        if gaps.size:
            # the edge after the gap is the first tooth after the missing block
            after_gap = (missing[-1] + 1) % ppr
            counts_to_gap = np.concatenate([[0], np.cumsum(steps)])[gaps[0] + 1]
            tooth_of_first = int((after_gap - counts_to_gap) % ppr)
            referenced = True
    count = np.concatenate([[0], np.cumsum(steps)])
    # pitches skipped beyond the positions the wheel lacks are dropouts
    skipped_missing = np.zeros_like(steps)
    if missing and referenced:
        absolute = tooth_of_first + count  # position counter, missing positions included
        skipped_missing = _missing_between(absolute[:-1] + 1, absolute[1:], missing, ppr)
    return EdgeCount(
        t=t,
        count=count,
        tooth_of_first=tooth_of_first,
        referenced=referenced,
        lost=np.maximum(steps - 1 - skipped_missing, 0),
        removed=doubles + duplicates,
    )


def shaft_speed(shaft: ShaftAngle, *, speed_ratio: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Angular speed between consecutive edges.

    Parameters
    ----------
    shaft : ShaftAngle
    speed_ratio : float
        This shaft's speed divided by the input shaft's; the speed returned is
        divided by it (referred to the input shaft). 1 gives the shaft's own speed.

    Returns
    -------
    t_mid : numpy.ndarray
        Middle of each interval, s.
    omega : numpy.ndarray
        Angular speed over each interval, rad/s.
    """
    ratio = positive_finite("speed_ratio", speed_ratio)
    dt = np.diff(shaft.t)
    return 0.5 * (shaft.t[1:] + shaft.t[:-1]), np.diff(shaft.angle) / dt / ratio


def estimate_tooth_errors(shaft: ShaftAngle, *, exclude_orders: Sequence[int] = ()) -> np.ndarray:
    """Spacing error of every tooth position, estimated from the data (rad).

    Each interval's share of the revolution around it (the time of the ``ppr``
    pitches centred on it) measures the angular size of its pitch; averaged over
    all revolutions, speed changes and non-synchronous vibration cancel. What is
    left is the wheel's (or tape's) geometry, plus any vibration synchronous with
    the shaft: harmonics listed in ``exclude_orders`` (the excitation orders one
    wants to measure, in orders of this shaft) are removed from the estimate,
    except from isolated pitch errors (a butt joint, a damaged tooth: pitches
    that stand out of their neighbours), which are kept whole.

    Parameters
    ----------
    shaft : ShaftAngle
        At least three revolutions.
    exclude_orders : sequence of int
        Orders of this shaft whose content is vibration, not geometry.

    Returns
    -------
    numpy.ndarray
        ``errors[j]``: angle of tooth ``j`` minus its nominal angle ``2 pi j / ppr``, rad,
        with tooth 0 at 0 and a zero mean over the teeth' pitches.

    Raises
    ------
    ProcessingError
        With fewer than three revolutions of edges.
    """
    if shaft.t.size < 3 * shaft.ppr + 1:
        raise ProcessingError(f"need at least 3 revolutions of edges, got {shaft.t.size}")
    return tooth_errors_from_sizes(*pitch_sizes(shaft), exclude_orders=exclude_orders)


def pitch_sizes(shaft: ShaftAngle, *, own: slice | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Measured angular size of every pitch, summed per tooth position, and how often
    each position was seen: the statistics behind :func:`estimate_tooth_errors`,
    which add up over the pieces of a long record.

    Parameters
    ----------
    shaft : ShaftAngle
    own : slice, optional
        Only the intervals starting at these edges count (the piece's own edges,
        when ``shaft`` holds margins from its neighbours).

    Returns
    -------
    sizes, counts : numpy.ndarray
        ``ppr`` sums of measured pitch sizes (rad) and numbers of pitches.
    """
    ppr = shaft.ppr
    pitches = np.diff(shaft.angle)
    # time of one revolution centred on each interval, from the edges' cumulative angle
    turn = 2 * np.pi
    mid_angle = 0.5 * (shaft.angle[1:] + shaft.angle[:-1])
    inside = (mid_angle - turn / 2 >= shaft.angle[0]) & (mid_angle + turn / 2 <= shaft.angle[-1])
    if own is not None:
        mine = np.zeros_like(inside)
        mine[own] = True
        inside &= mine
    t_before = np.interp(mid_angle[inside] - turn / 2, shaft.angle, shaft.t)
    t_after = np.interp(mid_angle[inside] + turn / 2, shaft.angle, shaft.t)
    dt = np.diff(shaft.t)[inside]
    share = dt / (t_after - t_before) * turn  # measured angular size of each pitch, rad
    nominal = pitches[inside]
    first_tooth = shaft.tooth[:-1][inside]
    sizes = np.zeros(ppr)
    counts = np.zeros(ppr)
    # a pitch spanning a missing tooth or a dropout covers several positions: share its
    # deviation out evenly over them
    positions = np.rint(nominal / (turn / ppr)).astype(np.int64)
    for width in np.unique(positions):
        sel = positions == width
        for k in range(width):
            tooth = (first_tooth[sel] + k) % ppr
            sizes += np.bincount(tooth, weights=share[sel] / width, minlength=ppr)
            counts += np.bincount(tooth, minlength=ppr)
    return sizes, counts


def tooth_errors_from_sizes(
    sizes: np.ndarray, counts: np.ndarray, *, exclude_orders: Sequence[int] = ()
) -> np.ndarray:
    """Per-tooth angle errors (rad) from summed pitch sizes (see :func:`pitch_sizes`
    and, for ``exclude_orders`` and the result, :func:`estimate_tooth_errors`).

    Raises
    ------
    ProcessingError
        If some tooth position was never seen.
    """
    turn = 2 * np.pi
    ppr = sizes.size
    if np.any(counts == 0):
        raise ProcessingError("some tooth positions were never seen")
    size = sizes / counts
    size *= turn / size.sum()
    deviation = size - turn / ppr
    if exclude_orders:
        # Isolated pitch errors (a tape's butt joint, a damaged tooth) stand out of their
        # neighbours; they are geometry whole, with all their harmonics. Only the rest,
        # which synchronous vibration would pollute, loses the excluded orders.
        spikes = _isolated(deviation)
        spikes -= spikes.mean()  # the other pitches make up for them
        spectrum = np.fft.rfft(deviation - spikes)
        for order in exclude_orders:
            if 0 < order < spectrum.size:
                spectrum[order] = 0.0
        deviation = spikes + np.fft.irfft(spectrum, n=ppr)
    # tooth j starts after pitches 0 ... j-1
    return np.concatenate([[0.0], np.cumsum(deviation)[:-1]])


def _isolated(deviation: np.ndarray, *, threshold: float = 6.0) -> np.ndarray:
    """The pitch deviations that stand out of a circular running median of their
    neighbours by more than ``threshold`` robust standard deviations (0 elsewhere)."""
    n = deviation.size
    wrapped = np.concatenate([deviation[-3:], deviation, deviation[:3]])
    baseline = median_filter(wrapped, size=7, mode="nearest")[3 : 3 + n]
    residual = deviation - baseline
    scale = 1.4826 * np.median(np.abs(residual - np.median(residual)))
    if scale == 0:
        scale = np.finfo(np.float64).tiny
    return np.where(np.abs(residual) > threshold * scale, residual, 0.0)


def compensate_teeth(
    shaft: ShaftAngle, errors: np.ndarray, *, zero_tooth: int | None = None
) -> ShaftAngle:
    """The shaft angle with each edge moved to its tooth's true position.

    Parameters
    ----------
    shaft : ShaftAngle
    errors : numpy.ndarray
        Per-tooth angle errors (rad), as :func:`estimate_tooth_errors` gives them.
    zero_tooth : int, optional
        The tooth whose angle stays as it is; the first edge's by default (give the
        record's first tooth when compensating one piece of a long record).
    """
    errors = np.asarray(errors, dtype=np.float64)
    if errors.shape != (shaft.ppr,):
        raise ValueError(
            f"errors must have one value per tooth position ({shaft.ppr}), got {errors.shape}"
        )
    zero = int(shaft.tooth[0]) if zero_tooth is None else zero_tooth
    corrected = shaft.angle + errors[shaft.tooth] - errors[zero]
    return replace(shaft, angle=corrected)
