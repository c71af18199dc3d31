"""Edges of sampled pulse trains: keyphasors, optical tachos, gear-tooth and inductive pickups.

A two-level (Schmitt trigger) comparator turns the sampled signal into pulses:
the state goes high when the signal rises above the upper level and low when it
falls below the lower one, so noise smaller than the hysteresis cannot add edges.
The time of an edge is where the signal last crossed the middle level before
the trigger, interpolated linearly between the two samples that straddle it:
the middle of a flank is where it is straightest, so edge times are resolved to
a small fraction of a sample period. Blocks are processed as a stream: the
comparator's state carries over, so block boundaries never change the edges.

Levels
------
*Given* (``low``, ``high``): fixed levels; the middle level is their mean.

*Automatic* (``low`` and ``high`` omitted): the levels follow the signal.

1. **Start.** Samples are held (the last ``window`` of them, and at most 8192
   more between two tries) until a stretch of them looks like a pulse train.
   Every 8192 samples the last 32768 are tried, every 65536 samples and at the
   end the whole buffer: levels at 25 % and 75 % between the robust extremes
   (0.5th and 99.5th percentiles) must give at least 4 full pulse periods that
   are regular (the median change between consecutive periods below 15 %) and
   well separated (the mean of the high half of a period minus that of the low
   half at least 1.5 times the spread within the halves). Noise, drift and a
   shaft at rest fail this; a sine, a square, a clipped or an asymmetric pulse
   pass it.
2. **Tracking.** From then on, each half-period's extreme is kept; the levels sit
   at 25 % and 75 % of the swing between the last extremes (median of three, so a
   spike does not move them), the middle level at 50 %. They follow an amplitude
   that grows or shrinks with speed (an inductive pickup), a DC offset and drift.
   The hysteresis never shrinks below 6 times the noise (the RMS of the buffered
   samples' second differences, scaled; at most an eighth of the swing the start
   was recognised on), nor below a quarter of ``min_peak_to_peak``: a shaft
   coming to rest adds no edges.
3. **The buffer** is then tracked from its beginning, so the pulses before the
   start was recognised are kept; the first pulse of the regular run that ends
   the buffer (consecutive periods within a factor of 4) is the first edge.

A pulse period of fewer than ``min_samples_per_period`` samples (default 4) is
refused with a :class:`~torsionlab.errors.SourceError`, and so is, at
:meth:`PulseEdgeDetector.finish`, a signal that never gave a pulse.

Examples
--------
>>> import numpy as np
>>> fs = 10_000.0
>>> t = np.arange(2000) / fs
>>> x = 2.5 - 2.5 * np.cos(2 * np.pi * 50 * t)  # a 50 Hz pickup signal, 0 ... 5 V
>>> detector = PulseEdgeDetector(fs, low=1.0, high=4.0)
>>> edges = np.concatenate([detector.process(0.0, x[:777]), detector.process(0.0777, x[777:])])
>>> edges.size, np.round(np.diff(edges), 9).tolist()
(10, [0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02, 0.02])

Automatic levels, a shaft at rest for 0.1 s that then turns at 50 Hz:

>>> x = np.where(t < 0.1, 0.0, 2.5 - 2.5 * np.cos(2 * np.pi * 50 * (t - 0.1)))
>>> x += np.random.default_rng(0).normal(0.0, 0.01, t.size)
>>> auto = PulseEdgeDetector(fs)
>>> blocks = [auto.process(0.0, x[:1500]), auto.process(0.15, x[1500:]), auto.finish()]
>>> np.round(np.concatenate(blocks), 4).tolist()
[0.105, 0.125, 0.145, 0.165, 0.185]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from torsionlab._validate import finite, nonnegative_int, one_of, positive_finite, positive_int
from torsionlab.errors import SourceError

__all__ = ["PulseEdgeDetector"]

#: Percentiles taken as a window's robust extremes.
_EXTREME_PERCENT = 0.5
#: A start is looked for every ``_HOP`` samples in the last ``_GATE`` samples, and every
#: ``_WHOLE`` times (and at the end) in the whole buffer.
_HOP = 8192
_GATE = 32768
_WHOLE = 8
#: What a stretch of samples must show to count as a pulse train.
_MIN_PERIODS = 4
_MAX_IRREGULARITY = 0.15  # median change between consecutive periods: 15 %
_MIN_SEPARATION = 1.5
#: Consecutive periods within this factor belong to one run of pulses (a 60-2 gap is 3).
_MAX_PERIOD_RATIO = 4.0
#: The hysteresis never shrinks below this many noise RMS.
_NOISE_FACTOR = 6.0

# Columns of the tracker's transition table.
_IDX, _DIR, _TIME, _EXT, _MEAN, _VAR, _COUNT = range(7)
_STATE_SIZE = 13
_TABLE_ROWS = 4096  # transitions written per call of the compiled loop


@njit(cache=True)
def _median_of_last(history: np.ndarray, count: float) -> float:
    """Median of the last (up to three) values of a history whose newest value is last."""
    if count <= 1:
        return history[2]
    if count == 2:
        return 0.5 * (history[1] + history[2])
    a, b, c = history[0], history[1], history[2]
    return max(min(a, b), min(max(a, b), c))


@njit(cache=True)
def _median_with(history: np.ndarray, count: float, current: float) -> float:
    """Median of the last two values of a history and the current dwell's extreme."""
    if count <= 0:
        return current
    if count == 1:
        return 0.5 * (history[2] + current)
    a, b = history[1], history[2]
    return max(min(a, b), min(max(a, b), current))


@njit(cache=True)
def _push(history: np.ndarray, value: float) -> None:
    history[0] = history[1]
    history[1] = history[2]
    history[2] = value


@njit(cache=True)
def _levels(
    fixed: bool,
    low: float,
    high: float,
    floor: float,
    highs: np.ndarray,
    nh: float,
    lows: np.ndarray,
    nl: float,
    ext: float,
    in_low: bool,
) -> tuple[float, float]:
    """Middle level and trigger level of the current dwell, whose extreme so far is ``ext``:
    a low dwell (``in_low``) ends rising past its trigger, a high one falling past it.

    Given levels: their mean, and ``high`` or ``low``. Tracked: midway between the median
    extreme of the other dwells and this dwell's, the trigger a quarter of that swing (at
    least ``floor``) beyond the middle toward the other dwells.
    """
    if fixed:
        return 0.5 * (low + high), high if in_low else low
    if in_low:
        ref, own, sense = _median_of_last(highs, nh), _median_with(lows, nl, ext), 1.0
    else:
        ref, own, sense = _median_of_last(lows, nl), _median_with(highs, nh, ext), -1.0
    mid = 0.5 * (ref + own)
    return mid, mid + sense * max(0.25 * sense * (ref - own), floor)


@njit(cache=True)
def _track(
    x: np.ndarray,
    n0: float,
    fs: float,
    anchor: float,
    fixed: bool,
    low: float,
    high: float,
    floor: float,
    st: np.ndarray,
    highs: np.ndarray,
    lows: np.ndarray,
    out: np.ndarray,
) -> tuple[int, int]:
    """Run the comparator over ``x``, one row of ``out`` per transition, until ``out`` is full.

    Returns the number of rows written and of samples used.

    ``st`` holds the state carried between calls: 0 state (-2 not started, -1 unknown,
    0 low, 1 high), 1 previous sample, 2 previous sample valid, 3 the current dwell's
    extreme, 4 time of the last middle crossing, 5-7 sum, sum of squares and count of
    the current dwell, 8 centre of the unknown band, 9-10 counts of completed high and
    low dwells, 11-12 extremes while unknown. ``highs``/``lows`` hold the last three
    completed dwell extremes.
    """
    state, prev, have, ext, last = st[0], st[1], st[2], st[3], st[4]
    s1, s2, sn, base, nh, nl, umin, umax = st[5], st[6], st[7], st[8], st[9], st[10], st[11], st[12]
    m, used = 0, x.size
    for j in range(x.size):
        v = x[j]
        if v != v:  # a missing sample: no flank is interpolated across it
            have = 0.0
            continue
        if state == -2.0:  # the first sample decides where the comparator starts
            if fixed:
                state = 1.0 if v >= high else 0.0
            elif nh > 0 and nl > 0:
                state = 1.0 if v > 0.5 * (highs[2] + lows[2]) else 0.0
            else:
                state = -1.0
            ext, umin, umax, last = v, v, v, np.nan
            s1, s2, sn = v, v * v, 1.0
            prev, have = v, 1.0
            continue
        rising = False
        falling = False
        if state == -1.0:
            umin = min(umin, v)
            umax = max(umax, v)
            rising = v > base + floor
            falling = v < base - floor
            if rising:
                ext = umin
            elif falling:
                ext = umax
        elif state == 0.0:
            ext = min(ext, v)
            mid, level = _levels(fixed, low, high, floor, highs, nh, lows, nl, ext, True)
            if have > 0.0 and prev < mid <= v:
                last = anchor + (n0 + j - 1 + (mid - prev) / (v - prev)) / fs
            rising = v >= level if fixed else v > level
        else:
            ext = max(ext, v)
            mid, level = _levels(fixed, low, high, floor, highs, nh, lows, nl, ext, False)
            if have > 0.0 and prev > mid >= v:
                last = anchor + (n0 + j - 1 + (prev - mid) / (prev - v)) / fs
            falling = v <= level if fixed else v < level
        if rising or falling:
            mean = s1 / sn
            out[m, 0] = n0 + j
            out[m, 1] = 1.0 if rising else -1.0
            out[m, 2] = last if state >= 0.0 else np.nan
            out[m, 3] = ext
            out[m, 4] = mean
            out[m, 5] = max(s2 / sn - mean * mean, 0.0)
            out[m, 6] = sn
            m += 1
            if rising:
                _push(lows, ext)
                nl += 1.0
                state = 1.0
            else:
                _push(highs, ext)
                nh += 1.0
                state = 0.0
            ext, last = v, np.nan
            s1, s2, sn = v, v * v, 1.0
            if m == out.shape[0]:
                prev, have, used = v, 1.0, j + 1
                break
        else:
            s1 += v
            s2 += v * v
            sn += 1.0
        prev, have = v, 1.0
    st[0], st[1], st[2], st[3], st[4] = state, prev, have, ext, last
    st[5], st[6], st[7], st[8], st[9], st[10], st[11], st[12] = s1, s2, sn, base, nh, nl, umin, umax
    return m, used


class _Comparator:
    """The comparator's carried state, and one call of the compiled loop per stretch of samples."""

    def __init__(
        self,
        *,
        low: float = 0.0,
        high: float = 0.0,
        fixed: bool = False,
        floor: float = 0.0,
        base: float = 0.0,
        seeds: tuple[float, float] | None = None,
    ) -> None:
        self.fixed, self.low, self.high, self.floor = fixed, low, high, floor
        self.state = np.zeros(_STATE_SIZE)
        self.state[0], self.state[4], self.state[8] = -2.0, np.nan, base
        self.highs, self.lows = np.zeros(3), np.zeros(3)
        if seeds is not None:  # the swing of a known pulse, as if it had come twice
            self.highs[1:], self.lows[1:] = seeds
            self.state[9] = self.state[10] = 2.0

    def run(self, x: np.ndarray, n0: int, fs: float, anchor: float) -> np.ndarray:
        """Transitions in ``x`` (first sample number ``n0``): a table of the ``_IDX``... columns."""
        tables, position = [], 0
        while position < x.size:
            out = np.empty((min(x.size - position, _TABLE_ROWS), 7))
            m, used = _track(
                x[position:], float(n0 + position), fs, anchor, self.fixed, self.low, self.high,
                self.floor, self.state, self.highs, self.lows, out,
            )  # fmt: skip
            tables.append(out[:m])
            position += used
        return tables[0] if len(tables) == 1 else np.concatenate([np.empty((0, 7)), *tables])

    def break_continuity(self) -> None:
        """No flank is interpolated across a gap in the samples."""
        self.state[2] = 0.0


@dataclass(frozen=True)
class _Start:
    """A stretch of samples recognised as a pulse train: its robust extremes."""

    low: float
    high: float


def _cycle_statistics(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Periods (samples, from the interpolated rising edges) and each full period's separation.

    The separation of a period is the mean of its high dwell minus that of its low
    dwell, over the pooled standard deviation within the two; the dwell before the
    first transition is partial and left out.
    """
    rising = rows[rows[:, _DIR] > 0, _TIME]
    periods = np.diff(rising[np.isfinite(rising)])
    dwells = rows[1:]
    if dwells.shape[0] < 2:
        return periods, np.empty(0)
    first, second = dwells[:-1], dwells[1:]
    sign = np.where(first[:, _DIR] < 0, 1.0, -1.0)  # a dwell ended by a falling edge was high
    gap = sign * (first[:, _MEAN] - second[:, _MEAN])
    n1, n2 = first[:, _COUNT], second[:, _COUNT]
    pooled = (first[:, _VAR] * n1 + second[:, _VAR] * n2) / (n1 + n2)
    with np.errstate(divide="ignore", invalid="ignore"):
        separation = np.where(pooled > 0, gap / np.sqrt(pooled), np.where(gap > 0, np.inf, 0.0))
    return periods, separation


def _irregularity(periods: np.ndarray) -> float:
    """Median relative change between consecutive periods (0 for a steady pulse train).

    A quarter of a sample is forgiven: the interpolated edges of a short period jitter.
    """
    if periods.size < 2:
        return np.inf
    change = np.maximum(np.abs(np.diff(periods)) - 0.25, 0.0)
    return float(np.median(change / np.minimum(periods[1:], periods[:-1])))


def _noise_rms(x: np.ndarray) -> float:
    """Noise RMS from the median absolute second difference (white noise: exact)."""
    second = np.diff(x, 2)
    second = second[np.isfinite(second)]
    if second.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(second)) / np.sqrt(6.0))


class PulseEdgeDetector:
    """Streaming edge detector with hysteresis and sub-sample interpolation.

    Parameters
    ----------
    fs : float
        Sample rate of the pulse train in Hz.
    low, high : float, optional
        Hysteresis levels in the signal's unit, ``low < high``. When both are
        omitted, the levels follow the signal (see the module's description).
    edge : {"rising", "falling", "both"}
        Which edges to report.
    min_samples_per_period : int
        Shortest pulse period, in samples, that counts as resolved.
    min_peak_to_peak : float
        Automatic levels only: the smallest swing (signal unit, peak to peak) that
        starts the pulse train; a quarter of it is the smallest hysteresis. 0: the
        noise alone sets the smallest hysteresis.
    window : int
        Automatic levels only: the most samples buffered before the start is
        recognised (2**18 by default: 2 MiB).
    name : str
        Sensor name used in error messages.
    """

    def __init__(
        self,
        fs: float,
        *,
        low: float | None = None,
        high: float | None = None,
        edge: str = "rising",
        min_samples_per_period: int = 4,
        min_peak_to_peak: float = 0.0,
        window: int = 2**18,
        name: str = "tacho",
    ) -> None:
        self.fs = positive_finite("fs", fs)
        if (low is None) != (high is None):
            raise ValueError(f"give both low and high or neither, got {low=}, {high=}")
        if low is not None and high is not None and not finite("low", low) < finite("high", high):
            raise ValueError(f"{low=} must be below {high=}")
        self.low, self.high = low, high
        self.auto = low is None
        self.edge = one_of("edge", edge, ("rising", "falling", "both"))
        self.min_samples = positive_int("min_samples_per_period", min_samples_per_period)
        if not finite("min_peak_to_peak", min_peak_to_peak) >= 0:
            raise ValueError(f"{min_peak_to_peak=} must not be negative")
        self.min_peak_to_peak = float(min_peak_to_peak)
        if nonnegative_int("window", window) < 64:
            raise ValueError(f"{window=} must be at least 64 samples")
        self.window = int(window)
        self._hop = min(_HOP, self.window // 4)
        self._gate = min(_GATE, self.window)
        self.name = name
        self._n = 0  # samples consumed
        self._anchor: float | None = None  # time of sample number 0, s
        self._comparator: _Comparator | None = None
        if low is not None and high is not None:
            self._comparator = _Comparator(low=float(low), high=float(high), fixed=True)
        self._chunks: list[np.ndarray] = [np.empty(0)]  # the buffer, in pieces
        self._buffer_start = 0  # sample number of the buffer's first sample
        self._refusal = "no samples"  # why the last stretch tried was not a pulse train
        self._last_rising: float | None = None
        self._edges = 0
        self._extremes = (np.inf, -np.inf)

    def process(self, t0: float, samples: np.ndarray) -> np.ndarray:
        """Edge times (s) found in the block of ``samples`` whose first sample is at ``t0`` s.

        With automatic levels, edges may come out later than the block that holds
        them (until the start of the pulse train is recognised, and at :meth:`finish`).

        Raises
        ------
        SourceError
            If the pulse period is shorter than ``min_samples_per_period`` samples.
        """
        x = np.asarray(samples, dtype=np.float64).ravel()
        if x.size == 0:
            return np.empty(0)
        found = [self._align(float(t0))]
        if not self.auto:
            self._note_extremes(x)
        position = 0
        while position < x.size:
            if self._comparator is not None:
                found.append(self._follow(x[position:]))
                position = x.size
            else:
                take = min(x.size - position, self._hop - self._n % self._hop)
                self._keep(x[position : position + take])
                position += take
                if self._n % self._hop == 0:
                    found.append(self._try_start(whole=self._n % (_WHOLE * self._hop) == 0))
        return np.concatenate(found)

    def flush(self) -> np.ndarray:
        """Edges still held back at the end of the recording (s): the buffer judged as it is.

        Raises
        ------
        SourceError
            If the pulse period is shorter than ``min_samples_per_period`` samples.
        """
        if self._comparator is not None:
            return np.empty(0)
        return self._try_start(whole=True)

    def finish(self) -> np.ndarray:
        """Like :meth:`flush`, and a check that the recording gave pulses at all.

        Raises
        ------
        SourceError
            If the signal never gave a pulse (the shaft never turned, the levels are wrong).
        """
        edges = self.flush()
        if self._edges == 0:
            raise SourceError(f"no pulses: {self._why_none()}", where=self.name)
        return edges

    # -- streaming ------------------------------------------------------------------

    def _align(self, t0: float) -> np.ndarray:
        """Place a block on the stream's time axis; a gap ends the stretch of samples."""
        if self._anchor is None:
            self._anchor = t0
            return np.empty(0)
        expected = self._anchor + self._n / self.fs
        if abs(t0 - expected) <= 0.5 / self.fs:
            return np.empty(0)
        edges = self._try_start(whole=True) if self._comparator is None else np.empty(0)
        self._anchor = t0 - self._n / self.fs
        if self._comparator is not None:
            self._comparator.break_continuity()
        else:
            self._chunks, self._buffer_start = [np.empty(0)], self._n
        return edges

    def _follow(self, x: np.ndarray) -> np.ndarray:
        assert self._comparator is not None and self._anchor is not None
        rows = self._comparator.run(x, self._n, self.fs, self._anchor)
        self._n += x.size
        return self._emit(rows)

    def _emit(self, rows: np.ndarray) -> np.ndarray:
        """The selected edges of a transition table, after the resolution check."""
        rising = rows[rows[:, _DIR] > 0, _IDX]
        self._check_resolution(rising)
        if self.edge == "rising":
            rows = rows[rows[:, _DIR] > 0]
        elif self.edge == "falling":
            rows = rows[rows[:, _DIR] < 0]
        edges = rows[np.isfinite(rows[:, _TIME]), _TIME]
        self._edges += edges.size
        return edges

    def _keep(self, x: np.ndarray) -> None:
        """Buffer samples while the start is looked for."""
        self._chunks.append(np.array(x))
        self._n += x.size

    def _buffered(self) -> np.ndarray:
        """The buffer: the last ``window`` samples (at most ``window + _HOP`` are ever held)."""
        buffer = np.concatenate(self._chunks) if len(self._chunks) != 1 else self._chunks[0]
        excess = buffer.size - self.window
        if excess > 0:
            buffer = buffer[excess:]
            self._buffer_start += excess
        self._chunks = [buffer]
        return buffer

    # -- the start of a pulse train -------------------------------------------------

    def _try_start(self, *, whole: bool) -> np.ndarray:
        """Look for a pulse train in the buffer; once found, track the buffer and go on.

        The last ``_GATE`` samples are tried, and with ``whole`` the whole buffer too.
        """
        buffer = self._buffered()
        recent = buffer[-self._gate :]
        start = self._looks_like_pulses(recent, self._n - recent.size)
        if start is None and whole and buffer.size > self._gate:
            start = self._looks_like_pulses(buffer, self._buffer_start)
        if start is None:
            return np.empty(0)
        assert self._anchor is not None
        floor = max(
            min(_NOISE_FACTOR * _noise_rms(buffer), 0.125 * (start.high - start.low)),
            0.25 * self.min_peak_to_peak,
            1e-3 * (start.high - start.low),
        )
        probe = _Comparator(floor=floor, base=float(buffer[np.isfinite(buffer)][0]))
        rows = probe.run(buffer, 0, self.fs, 0.0)
        comparator = _Comparator(floor=floor, seeds=self._seeds(rows, start))
        rows = comparator.run(buffer, self._buffer_start, self.fs, self._anchor)
        self._comparator = comparator
        self._chunks = [np.empty(0)]
        return self._emit(self._from_first_regular_pulse(rows))

    def _looks_like_pulses(self, x: np.ndarray, first_sample: int) -> _Start | None:
        """The robust extremes of ``x`` if it is a pulse train, else ``None`` (reason kept)."""
        values = x[np.isfinite(x)]
        if values.size < 4 * self.min_samples:
            self._refusal = f"only {values.size} samples"
            return None
        low, high = (
            float(v) for v in np.percentile(values, [_EXTREME_PERCENT, 100 - _EXTREME_PERCENT])
        )
        span = high - low
        if not span > 0:
            self._refusal = f"the signal stays at {low:.6g}"
            return None
        if span < self.min_peak_to_peak:
            self._refusal = (
                f"its swing {span:.4g} (peak to peak) stays below "
                f"min_peak_to_peak={self.min_peak_to_peak:g}"
            )
            return None
        probe = _Comparator(low=low + 0.25 * span, high=low + 0.75 * span, fixed=True)
        rows = probe.run(x, 0, 1.0, 0.0)  # times in samples
        periods, separation = _cycle_statistics(rows)
        where = f"between {low:.4g} and {high:.4g}"
        if periods.size < _MIN_PERIODS:
            self._refusal = (
                f"it swings {where} but crosses its middle level in fewer than "
                f"{_MIN_PERIODS + 1} pulses"
            )
            return None
        separated = separation.size > 0 and float(np.median(separation)) >= _MIN_SEPARATION
        if separated and float(np.median(periods)) < self.min_samples:
            self._raise_unresolved(float(np.median(periods)), first_sample + rows[0, _IDX])
        if not separated or _irregularity(periods) > _MAX_IRREGULARITY:
            self._refusal = (
                f"it swings {where} like noise or drift, not like pulses (irregular or "
                f"overlapping half-periods)"
            )
            return None
        return _Start(low, high)

    @staticmethod
    def _seeds(rows: np.ndarray, start: _Start) -> tuple[float, float]:
        """The extremes of the first full pulse the probe found (else the robust extremes)."""
        known = rows[1:]  # the first transition leaves the unknown band
        highs = known[known[:, _DIR] < 0, _EXT]
        lows = known[known[:, _DIR] > 0, _EXT]
        if highs.size and lows.size:
            return float(highs[0]), float(lows[0])
        return start.high, start.low

    def _from_first_regular_pulse(self, rows: np.ndarray) -> np.ndarray:
        """The transitions from the first pulse of the regular run that ends the table."""
        rising = rows[rows[:, _DIR] > 0, _IDX]
        if rising.size < 3:
            return rows
        periods = np.diff(rising)
        ratio = periods[1:] / periods[:-1]
        broken = np.flatnonzero((ratio > _MAX_PERIOD_RATIO) | (ratio < 1 / _MAX_PERIOD_RATIO))
        first = 0 if broken.size == 0 else int(broken[-1]) + 1
        # what comes less than a (long) period before the first pulse belongs to it
        cut = rising[first] - _MAX_PERIOD_RATIO * periods[first]
        return rows[rows[:, _IDX] > cut]

    # -- checks -----------------------------------------------------------------------

    def _check_resolution(self, rising: np.ndarray) -> None:
        if rising.size == 0:
            return
        series = (
            rising if self._last_rising is None else np.concatenate([[self._last_rising], rising])
        )
        self._last_rising = float(rising[-1])
        if series.size < 2:
            return
        period = float(np.median(np.diff(series)))
        if period < self.min_samples:
            self._raise_unresolved(period, float(rising[0]))

    def _raise_unresolved(self, period_samples: float, sample: float) -> None:
        t = (self._anchor or 0.0) + sample / self.fs
        raise SourceError(
            f"pulse rate {self.fs / period_samples:.6g} Hz at t={t:.6g} s is not resolved by "
            f"fs={self.fs:.6g} Hz (a period spans {period_samples:.3g} samples, at least "
            f"{self.min_samples} are needed); sample faster or use edge timestamps",
            where=self.name,
        )

    def _note_extremes(self, x: np.ndarray) -> None:
        values = x[np.isfinite(x)]
        if values.size:
            low, high = self._extremes
            self._extremes = (min(low, float(values.min())), max(high, float(values.max())))

    def _why_none(self) -> str:
        if self.auto:
            return (
                f"{self._refusal}; the shaft never turned, or the signal is not a pulse train "
                f"(set threshold_low and threshold_high to fixed levels if it is)"
            )
        low, high = self._extremes
        seen = f"it spans {low:.6g} ... {high:.6g}" if low <= high else "no finite sample"
        return (
            f"the signal never crosses threshold_high={self.high:g} and back below "
            f"threshold_low={self.low:g} ({seen}); the shaft never turned, or the levels are wrong"
        )
