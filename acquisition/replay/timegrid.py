"""Time columns and time vectors: the uniform grid they lie on, within their rounding.

Exports round their time columns: 1302 Hz written with ``%.4f`` steps 0.0007 or
0.0008 s, with ``%.3f`` it even repeats values; float32 times near t = 1000 s are
61 us apart. A time vector is accepted when every time lies within

    h = max(0.01 / fs, r / 2 + float noise)

of one grid ``t0 + k / fs``, where ``r`` is its resolution: the decimal quantum all
its values are written in (0.0001 s for ``%.4f``), or float32's spacing when the
values are float32. The rate is fitted over the first piece read (up to
:data:`~torsionlab.acquisition.replay.CHUNK_SAMPLES` samples) and snapped to a
whole Hz when the whole-Hz grid fits as well; ``t0`` is the grid's, not the
rounded first time. Later pieces must stay on that grid (a slow drift of less than
half a sample per piece is followed).

A forward jump of more than 1.5 steps between two stretches on grids of that
rate (a dropped block) starts a new stretch with its own ``t0``; the run file
records it as a new segment and :attr:`TimeAxis.gaps` lists it. Times that go
back, repeat where the rounding cannot make them repeat, or stray off the grid
are refused, naming the line (text) or sample.

Examples
--------
>>> import numpy as np
>>> t = np.round(np.arange(13020) / 1302.0, 4)  # written with %.4f
>>> axis = TimeAxis(where="runup.csv", label="time column 'time'")
>>> [(s.start, s.stop, round(s.t0, 6)) for s in axis.split(t)], axis.fs
([(0, 13020, 0.0)], 1302.0)
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from torsionlab.errors import SourceError

__all__ = ["Span", "TimeAxis", "snap_rate", "time_resolution", "uniform_rate"]

#: A step longer than this many sample periods (plus the resolution) is a gap.
GAP_STEPS = 1.5
#: Relative jitter of the time steps tolerated beyond the rounding.
JITTER = 0.01
_DECIMALS = 12  # finest decimal quantum looked for: 1e-12 s
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def snap_rate(fs: float) -> float:
    """A sample rate computed from a rounded time step, snapped to a whole Hz when it is
    within the step's precision (1e-5 relative; 1/1.52588e-05 s -> 65536 Hz)."""
    whole = round(fs)
    return float(whole) if whole and abs(fs - whole) <= 1e-5 * fs else fs


def time_resolution(t: np.ndarray) -> float:
    """The resolution (s) of finite times ``t``: the coarsest decimal quantum 10^-d (d up
    to 12) all of them are multiples of, or float32's spacing at the largest time when they
    are float32 values (whichever is larger); 0.0 when neither is found.

    Examples
    --------
    >>> time_resolution(np.array([0.0, 0.0008, 0.0015]))
    0.0001
    >>> time_resolution(np.arange(4) / 3.0)
    0.0
    """
    if t.size == 0:
        return 0.0
    largest = float(np.max(np.abs(t)))
    quantum = 0.0
    probe = t[:1000]
    for d in range(_DECIMALS + 1):
        scale = 10.0**d
        if largest * scale > 1e9:  # finer quanta than 1e-9 of the times do not matter
            break
        tolerance = 1e-6 + 8 * np.spacing(largest * scale)  # the decimal parse's rounding
        if np.max(np.abs(probe * scale - np.rint(probe * scale))) <= tolerance:
            scaled = t * scale
            if np.max(np.abs(scaled - np.rint(scaled))) <= tolerance:
                quantum = 1.0 / scale
                break
    if largest < 1e38:
        as_float32 = t.astype(np.float32).astype(np.float64)
        if np.max(np.abs(t - as_float32)) <= max(quantum / 2, 4 * np.spacing(largest)):
            quantum = max(quantum, float(np.spacing(np.float32(largest))))
    return quantum


@dataclass(frozen=True)
class Span:
    """Samples ``start:stop`` of a piece of times lie on one grid whose first is at ``t0`` s."""

    start: int
    stop: int
    t0: float


class TimeAxis:
    """A time vector read in pieces, fitted to one uniform grid (see the module docs).

    Parameters
    ----------
    where : path
        The file (named in errors).
    label : str
        The time vector as errors name it (``"time column 'Zeit [s]'"``).
    sensor : str, optional
        The sensor it is read for, named in errors too.

    Attributes
    ----------
    fs : float or None
        The fitted sample rate (Hz), once a piece of two or more times was read.
    gaps : list of tuple of float
        ``(t_before, t_after)`` (s) of each forward jump that started a new stretch.
    """

    def __init__(self, *, where: str | os.PathLike[str], label: str, sensor: str = "") -> None:
        self.where = where
        self.label = label
        self._subject = f"{label} (read for sensor {sensor!r})" if sensor else label
        self.fs: float | None = None
        self.step: float | None = None
        self.resolution = 0.0
        self.gaps: list[tuple[float, float]] = []
        self._noise = 0.0
        self._count = 0  # times read
        self._last: float | None = None
        self._anchor = 0.0  # grid time of the open stretch's first sample
        self._k = 0  # samples in the open stretch
        self._low = self._high = 0.0  # range of the open stretch's residuals

    @property
    def half_width(self) -> float:
        """How far (s) a time may lie from the grid: rounding, float noise, 1 % jitter."""
        step = self.step or 0.0
        return max(JITTER * step, 0.5 * self.resolution + self._noise)

    # -- errors -------------------------------------------------------------------------

    def _place(self, index: int, lines: Sequence[int] | np.ndarray | None) -> str:
        if lines is not None:
            return f"{os.fspath(self.where)}: line {int(lines[index])}"
        return f"{os.fspath(self.where)}: sample {self._count + index + 1}"

    def _not_increasing(
        self, t: np.ndarray, index: int, before: float, lines: Sequence[int] | np.ndarray | None
    ) -> SourceError:
        return SourceError(
            f"{self._subject} does not increase: t = {t[index]:.9g} s after {before:.9g} s",
            where=self._place(index, lines),
        )

    def _off_grid(
        self,
        t: np.ndarray,
        start: int,
        residuals: np.ndarray,
        centre: float,
        lines: Sequence[int] | np.ndarray | None,
    ) -> SourceError:
        """The error for a stretch whose times do not fit the grid: a repeated time if the
        rounding cannot explain one, else the first time farther than allowed from the
        grid's ``centre`` residual (s)."""
        assert self.step is not None and self.fs is not None
        run = t[start : start + residuals.size]
        previous = self._last if start == 0 else t[start - 1]
        steps = np.diff(run, prepend=run[0] if previous is None else previous)
        if previous is None:
            steps[0] = self.step
        if self.step > 2 * self.half_width:
            repeats = np.flatnonzero(steps <= self._noise)
            if repeats.size:
                k = int(repeats[0])
                before = run[k - 1] if k else previous
                assert before is not None
                return self._not_increasing(t, start + k, float(before), lines)
        off = np.abs(residuals - centre) > self.half_width
        k = int(np.argmax(off)) if off.any() else int(np.argmax(np.abs(residuals - centre)))
        return SourceError(
            f"{self._subject} is not sampled at a constant rate: t = {run[k]:.9g} s lies "
            f"{abs(residuals[k] - centre) * 1e3:.3g} ms off the {self.fs:.9g} Hz grid "
            f"(allowed: {self.half_width * 1e3:.3g} ms)",
            where=self._place(start + k, lines),
        )

    # -- fitting ------------------------------------------------------------------------

    @staticmethod
    def _spread(run: np.ndarray, step: float) -> float:
        residuals = run - step * np.arange(run.size)
        return float(residuals.max() - residuals.min())

    def _fit_step(self, run: np.ndarray) -> tuple[float, float]:
        """The step (s) and rate (Hz) of a stretch of two or more times without gaps: the
        whole-Hz rate if its grid fits, else least squares, else the step that minimises the
        largest distance from the grid."""
        n = run.size
        k = np.arange(n) - (n - 1) / 2
        least_squares = float(np.dot(k, run - run.mean()) / np.dot(k, k))
        if not least_squares > 0:
            raise SourceError(
                f"{self._subject} does not increase (t = {run[0]:.9g} ... {run[-1]:.9g} s)",
                where=self.where,
            )
        limit = 2 * max(JITTER * least_squares, 0.5 * self.resolution + self._noise)
        whole = round(1.0 / least_squares)
        if whole >= 1 and self._spread(run, 1.0 / whole) <= limit:
            return 1.0 / whole, float(whole)
        spread = self._spread(run, least_squares)
        if spread <= limit:
            return least_squares, 1.0 / least_squares
        # the largest distance is convex in the step: golden-section search around it
        low, high = least_squares - 2 * spread / (n - 1), least_squares + 2 * spread / (n - 1)
        for _ in range(60):
            a, b = high - _GOLDEN * (high - low), low + _GOLDEN * (high - low)
            if self._spread(run, a) < self._spread(run, b):
                high = b
            else:
                low = a
        best = (low + high) / 2 if self._spread(run, (low + high) / 2) < spread else least_squares
        if self._spread(run, best) > limit:  # the times are bad: judge them by their usual step
            usual = float(np.median(np.diff(run)))
            if usual > self.resolution:
                whole = round(1.0 / usual)
                return (1.0 / whole, float(whole)) if whole >= 1 else (usual, 1.0 / usual)
        return best, 1.0 / best

    def _gaps(self, steps: np.ndarray, step: float) -> np.ndarray:
        return np.flatnonzero(steps > GAP_STEPS * step + self.resolution + self._noise)

    def split(
        self, t: np.ndarray, *, lines: Sequence[int] | np.ndarray | None = None
    ) -> list[Span]:
        """The stretches of the next piece of times ``t`` (s), each on the grid.

        Parameters
        ----------
        t : ndarray
            The next times (s), in file order.
        lines : sequence of int, optional
            The file's line number of each time (text files): errors name the line,
            else the sample (1-based over the whole vector).

        Raises
        ------
        SourceError
            If a time is not a number, times go back or repeat, stray off the grid, or
            change rate; or the vector has fewer than 2 times.
        """
        t = np.asarray(t, dtype=np.float64)
        if t.size == 0:
            return []
        finite = np.isfinite(t)
        if not finite.all():
            index = int(np.argmin(finite))
            raise SourceError(
                f"{self._subject} holds {float(t[index])} where a time should be",
                where=self._place(index, lines),
            )
        self.resolution = max(self.resolution, time_resolution(t))
        self._noise = max(self._noise, 8 * float(np.spacing(np.max(np.abs(t)))))
        joined = t if self._last is None else np.concatenate([[self._last], t])
        steps = np.diff(joined)
        shift = 1 if self._last is None else 0  # steps[j] ends at t[j + shift]
        back = np.flatnonzero(steps < -self._noise)
        if back.size:
            j = int(back[0])
            raise self._not_increasing(t, j + shift, float(joined[j]), lines)
        if self.step is None:
            if t.size < 2:
                raise SourceError(f"{self._subject} has fewer than 2 times", where=self.where)
            rough = float(np.median(steps))
            cuts = np.concatenate([[0], self._gaps(steps, rough) + shift, [t.size]])
            longest = int(np.argmax(np.diff(cuts)))
            if cuts[longest + 1] - cuts[longest] < 2:  # every step a jump
                raise SourceError(
                    f"{self._subject} is not sampled at a constant rate "
                    f"(steps {steps.min():.6g} ... {steps.max():.6g} s)",
                    where=self.where,
                )
            self.step, self.fs = self._fit_step(t[cuts[longest] : cuts[longest + 1]])
        starts = self._gaps(steps, self.step) + shift
        continues = self._last is not None and not (starts.size and starts[0] == 0)
        spans = []
        for start, stop in zip(
            np.concatenate([[0], starts]), np.concatenate([starts, [t.size]]), strict=True
        ):
            if stop > start:
                opened = continues and start == 0
                spans.append(self._stretch(t, int(start), int(stop), lines, continues=opened))
        self._count += t.size
        self._last = float(t[-1])
        return spans

    def _stretch(
        self,
        t: np.ndarray,
        start: int,
        stop: int,
        lines: Sequence[int] | np.ndarray | None,
        *,
        continues: bool,
    ) -> Span:
        """Fit ``t[start:stop]`` (no gap inside) to the open stretch when it ``continues``
        it, else open a new one."""
        assert self.step is not None
        run = t[start:stop]
        h2 = 2 * self.half_width
        if continues:
            residuals = run - (self._anchor + self.step * (self._k + np.arange(run.size)))
            low = min(self._low, float(residuals.min()))
            high = max(self._high, float(residuals.max()))
            if high - low > h2:  # a slow drift: follow it if this piece alone fits
                own_low, own_high = float(residuals.min()), float(residuals.max())
                centre = (own_low + own_high) / 2
                if own_high - own_low > h2 or abs(centre) >= 0.5 * self.step:
                    reference = (self._low + self._high) / 2
                    raise self._off_grid(t, start, residuals, reference, lines)
                self._anchor += centre
                low, high = own_low - centre, own_high - centre
            self._low, self._high = low, high
            t0 = self._anchor + self.step * self._k
            self._k += run.size
            return Span(start, stop, t0)
        if self._last is not None or start > 0:  # a gap closes the open stretch
            before = float(t[start - 1]) if start else float(self._last or 0.0)
            if self._k < 2:
                raise SourceError(
                    f"{self._subject} is not sampled at a constant rate: a step of "
                    f"{run[0] - before:.6g} s among steps of {self.step:.6g} s",
                    where=self._place(start, lines),
                )
            self.gaps.append((before, float(run[0])))
        residuals = run - self.step * np.arange(run.size)
        low, high = float(residuals.min()), float(residuals.max())
        if high - low > h2:  # judged from the grid through its first times
            reference = float(np.median(residuals[: min(residuals.size, 16)]))
            raise self._off_grid(t, start, residuals, reference, lines)
        # the first time itself when it is on the grid (an exact or rounded start), else
        # the middle of the residuals
        on_grid = max(high - residuals[0], residuals[0] - low) <= self.half_width
        self._anchor = float(residuals[0]) if on_grid else (low + high) / 2
        self._low, self._high = low - self._anchor, high - self._anchor
        self._k = run.size
        return Span(start, stop, self._anchor)


def uniform_rate(
    t: np.ndarray,
    *,
    where: str | os.PathLike[str],
    label: str,
    lines: Sequence[int] | np.ndarray | None = None,
) -> float:
    """The sample rate (Hz) of a time vector on one uniform grid (see :class:`TimeAxis`).

    Raises
    ------
    SourceError
        As :meth:`TimeAxis.split`.
    """
    axis = TimeAxis(where=where, label=label)
    axis.split(t, lines=lines)
    assert axis.fs is not None
    return axis.fs
