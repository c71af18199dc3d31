"""Edges of sampled pulse trains (analog tacho, gear-tooth pickup, zebra tape sensor).

A two-level (Schmitt trigger) comparator turns the sampled signal into pulses:
the state goes high when the signal reaches ``high`` and low when it falls to
``low``, so noise smaller than the hysteresis ``high - low`` cannot add edges.
The time of each edge is where the signal last crossed the middle level
``(low + high) / 2`` before the trigger, interpolated linearly between the two
samples that straddle it: the middle of a flank is where it is straightest, so
edge times are resolved to a small fraction of a sample period. Blocks are
processed as a stream: state, the last sample and the last middle crossings
carry over.

A pulse train is only usable if the sample rate resolves it: a pulse period of
fewer than ``min_samples_per_period`` samples (default 4) is refused with a
:class:`~torsionlab.errors.SourceError`.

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
"""

from __future__ import annotations

import numpy as np

from torsionlab._validate import finite, one_of, positive_finite, positive_int
from torsionlab.errors import SourceError

__all__ = ["PulseEdgeDetector"]


class PulseEdgeDetector:
    """Streaming edge detector with hysteresis and sub-sample interpolation.

    Parameters
    ----------
    fs : float
        Sample rate of the pulse train in Hz.
    low, high : float, optional
        Hysteresis levels in the signal's unit, ``low < high``. When omitted,
        they are set from the first block to 30 % and 70 % of its range.
    edge : {"rising", "falling", "both"}
        Which edges to report.
    min_samples_per_period : int
        Shortest pulse period, in samples, that counts as resolved.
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
        name: str = "tacho",
    ) -> None:
        self.fs = positive_finite("fs", fs)
        if (low is None) != (high is None):
            raise ValueError(f"give both low and high or neither, got {low=}, {high=}")
        if low is not None and high is not None and not finite("low", low) < finite("high", high):
            raise ValueError(f"{low=} must be below {high=}")
        self.low, self.high = low, high
        self.edge = one_of("edge", edge, ("rising", "falling", "both"))
        self.min_samples = positive_int("min_samples_per_period", min_samples_per_period)
        self.name = name
        self._state: bool | None = None
        self._last_value = 0.0
        self._last_rising: float | None = None
        self._last_mid = {"rising": np.nan, "falling": np.nan}  # carried middle crossings

    def process(self, t0: float, samples: np.ndarray) -> np.ndarray:
        """Edge times (s) found in the block of ``samples`` whose first sample is at ``t0`` s.

        Raises
        ------
        SourceError
            If the pulse period is shorter than ``min_samples_per_period`` samples.
        """
        x = np.asarray(samples, dtype=np.float64)
        if x.size == 0:
            return np.empty(0)
        if self.low is None or self.high is None:
            span = float(np.nanmax(x) - np.nanmin(x))
            if not span > 0:
                return np.empty(0)  # a flat block sets no levels; try the next one
            self.low = float(np.nanmin(x)) + 0.3 * span
            self.high = float(np.nanmin(x)) + 0.7 * span
        low, high = self.low, self.high
        if self._state is None:
            self._state = bool(x[0] >= high)
            self._last_value = float(x[0])
        # Hysteresis state per sample: set where a level is crossed, held in between.
        level = np.full(x.size, -1, dtype=np.int8)
        level[x >= high] = 1
        level[x <= low] = 0
        positions = np.where(level >= 0, np.arange(x.size), -1)
        np.maximum.accumulate(positions, out=positions)
        state = np.where(positions >= 0, level[np.maximum(positions, 0)], int(self._state))
        previous = np.concatenate([[int(self._state)], state[:-1]])
        rising = np.flatnonzero((state == 1) & (previous == 0))
        falling = np.flatnonzero((state == 0) & (previous == 1))
        before = np.concatenate([[self._last_value], x[:-1]])
        times = []
        if self.edge in ("rising", "both"):
            times.append(self._edge_times(t0, x, before, rising, "rising"))
        if self.edge in ("falling", "both"):
            times.append(self._edge_times(t0, x, before, falling, "falling"))
        self._state = bool(state[-1])
        self._last_value = float(x[-1])
        edges = np.sort(np.concatenate(times)) if times else np.empty(0)
        self._check_resolution(t0, edges)
        return edges

    def _edge_times(
        self, t0: float, x: np.ndarray, before: np.ndarray, triggers: np.ndarray, direction: str
    ) -> np.ndarray:
        """Times of the last middle-level crossing (in ``direction``) at or before each trigger."""
        assert self.low is not None and self.high is not None
        mid = 0.5 * (self.low + self.high)
        if direction == "rising":
            crossing = np.flatnonzero((before < mid) & (x >= mid))
        else:
            crossing = np.flatnonzero((before > mid) & (x <= mid))
        step = x[crossing] - before[crossing]
        fraction = np.divide(
            mid - before[crossing], step, out=np.ones(crossing.size), where=step != 0
        )
        crossing_t = t0 + (crossing - 1 + np.clip(fraction, 0.0, 1.0)) / self.fs
        which = np.searchsorted(crossing, triggers, side="right") - 1
        carried = self._last_mid[direction]
        if crossing_t.size:
            edges = np.where(which >= 0, crossing_t[np.maximum(which, 0)], carried)
        else:
            edges = np.full(triggers.size, carried)
        if crossing_t.size:
            self._last_mid[direction] = float(crossing_t[-1])
        return edges[np.isfinite(edges)]

    def _check_resolution(self, t0: float, edges: np.ndarray) -> None:
        if edges.size == 0:
            return
        series = (
            edges if self._last_rising is None else np.concatenate([[self._last_rising], edges])
        )
        self._last_rising = float(edges[-1])
        if series.size < 2:
            return
        per_edge = 2 if self.edge == "both" else 1  # both edges: two per period
        period_samples = float(np.median(np.diff(series))) * self.fs * per_edge
        if period_samples < self.min_samples:
            rate = self.fs / period_samples
            raise SourceError(
                f"pulse rate {rate:.6g} Hz at t={t0:.6g} s is not resolved by fs={self.fs:.6g} Hz "
                f"(a period spans {period_samples:.3g} samples, at least {self.min_samples} are "
                f"needed); sample faster or use edge timestamps",
                where=self.name,
            )
