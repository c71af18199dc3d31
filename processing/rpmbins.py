"""Amplitude against speed: the RMS of a signal in bins of input speed (rpm).

The paper's amplitude-frequency curves (its Figures 7, 10, 11) are RMS values of
the torsional displacement per speed bin of a run-up. :func:`rms_per_rpm` gives
them for any signal sampled at known times, evenly or not (edge-sampled
torsional angles are even in angle, not in time): every sample is weighted by
the time it stands for. Run-up and coast-down are kept apart. Each bin carries
its sample count and a spread: the standard deviation of the RMS over four
equal parts of the bin's time.

Speeds are rpm (the edge of the API, named so); signal units pass through. A curve or map
has at most :data:`MAX_SPEED_BINS` bins, each :data:`MIN_BIN_RPM` ... :data:`MAX_BIN_RPM`
wide (docs/cli.md, "Limits"): checked before the bins are allocated.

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

import math
from dataclasses import dataclass

import numpy as np

from torsionlab._validate import one_of
from torsionlab.acquisition.kinematics import MAX_RPM
from torsionlab.errors import ProcessingError

__all__ = [
    "MAX_BIN_RPM",
    "MAX_FREQUENCY_MAP_CELLS",
    "MAX_SPEED_BINS",
    "MIN_BIN_RPM",
    "RpmBinner",
    "RpmCurve",
    "RpmMap",
    "RpmMapResult",
    "bin_width",
    "rms_per_rpm",
    "speed_rising",
]

_PARTS = 4  # parts of a bin whose RMS values give its spread

#: Most speed bins of one curve or map: 1e6 (each holds a few float64 per part and order),
#: and one more where the range ends on a bin's edge.
MAX_SPEED_BINS = 1_000_000
#: Narrowest speed bin, rpm: the whole speed range (0 ... MAX_RPM) fits in MAX_SPEED_BINS.
MIN_BIN_RPM = MAX_RPM / MAX_SPEED_BINS
#: Widest speed bin, rpm: wider bins would blur every curve into a point or two.
MAX_BIN_RPM = 10_000.0


def bin_width(value: object, *, name: str = "bin_rpm") -> float:
    """``value`` as a speed bin width in rpm, :data:`MIN_BIN_RPM` ... :data:`MAX_BIN_RPM`;
    else a :class:`~torsionlab.errors.ProcessingError` naming ``name``.

    Examples
    --------
    >>> bin_width(25)
    25.0
    >>> bin_width(1e-9)
    Traceback (most recent call last):
    ...
    torsionlab.errors.ProcessingError: must be 0.1 ... 10000 rpm, got 1e-09 (bin_rpm)
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.number):
        raise ProcessingError(f"must be a number of rpm, got {value!r}", where=name)
    width = float(value)
    if not MIN_BIN_RPM <= width <= MAX_BIN_RPM:  # NaN fails too
        raise ProcessingError(
            f"must be {MIN_BIN_RPM:g} ... {MAX_BIN_RPM:g} rpm, got {width:g}", where=name
        )
    return width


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
        ``"up"`` (run-up), ``"down"`` (coast-down), ``"any"`` (every sample the caller
        gave), or a sweep's ``"steady"``.
    """

    rpm: np.ndarray
    rms: np.ndarray
    count: np.ndarray
    spread: np.ndarray
    bin_rpm: float
    direction: str


class _SpeedBins:
    """Bins ``width`` rpm wide centred on multiples of it plus half a width, from the bin
    holding ``low`` rpm to the one holding ``high``."""

    def __init__(self, width: float, low: float, high: float) -> None:
        if not (math.isfinite(low) and math.isfinite(high) and low <= high):
            raise ProcessingError(
                f"the speed range {low:g} ... {high:g} rpm must be finite and increasing",
                where="rpm_min",
            )
        bins = math.floor(high / width) - math.floor(low / width) + 1
        if bins > MAX_SPEED_BINS + 1:  # one more: the bin a range's top edge opens
            raise ProcessingError(
                f"{width:g} rpm bins over {low:.6g} ... {high:.6g} rpm would be {bins:.3g} "
                f"bins, more than {MAX_SPEED_BINS:.0e}: widen them",
                where="bin_rpm",
            )
        self.width = width
        self.first = int(np.floor(low / width))
        self.n = int(np.floor(high / width)) - self.first + 1

    def index(self, rpm: np.ndarray) -> np.ndarray:
        """The bin of each speed (rpm): below 0 or from ``n`` on outside the bins."""
        return np.floor(rpm / self.width).astype(np.int64) - self.first

    def centres(self, occupied: np.ndarray) -> np.ndarray:
        """Centres of the bins where ``occupied`` (bool per bin), rpm."""
        return (np.arange(self.n)[occupied] + self.first + 0.5) * self.width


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


def speed_rising(t: np.ndarray, rpm: np.ndarray) -> np.ndarray:
    """Where a speed profile rises: the sense of its change over about a second, s and
    rpm in, bool per point out (vibration in the speed does not flip it)."""
    span = max(1, int(np.searchsorted(t, t[0] + 1.0)))
    finite = np.isfinite(rpm)
    if not finite.all() and finite.any():  # bridge unknown speeds
        rpm = np.interp(t, t[finite], rpm[finite])
    if rpm.size < 2:
        return np.ones(rpm.shape, dtype=bool)
    return np.gradient(_centred_mean(rpm, span)) >= 0


class RpmBinner:
    """Accumulates the RMS per speed bin over a signal read in pieces (memory stays flat).

    Parameters
    ----------
    speed_t, speed_rpm : numpy.ndarray
        The input speed profile (s, rpm): gives each sample's speed, the run-up or
        coast-down sense, and each bin's time span (for the spread).
    bin_rpm : float
        Bin width, rpm.
    rpm_min, rpm_max : float, optional
        Range of bins; the profile's range by default.
    direction : {"up", "down", "any"}
        Keep the samples where the speed rises (run-up) or falls (coast-down), or all
        of them (the caller has chosen the samples: one sweep's).
    rising : numpy.ndarray, optional
        Where the speed profile rises (bool per profile point), when the caller
        has it (:func:`speed_rising`); computed otherwise.
    """

    def __init__(
        self,
        *,
        speed_t: np.ndarray,
        speed_rpm: np.ndarray,
        bin_rpm: float = 25.0,
        rpm_min: float | None = None,
        rpm_max: float | None = None,
        direction: str = "up",
        rising: np.ndarray | None = None,
    ) -> None:
        self.t = np.asarray(speed_t, dtype=np.float64)
        self.rpm = np.asarray(speed_rpm, dtype=np.float64)
        if self.t.shape != self.rpm.shape or self.t.size < 2:
            raise ValueError(
                f"speed_t and speed_rpm must be 1-D of one length >= 2, got {self.t.shape}"
            )
        width = bin_width(bin_rpm)
        self.direction = one_of("direction", direction, ("up", "down", "any"))
        if direction == "any":
            self.rising = np.ones(self.t.shape, dtype=bool)
        elif rising is None:
            self.rising = speed_rising(self.t, self.rpm)
        else:
            self.rising = np.asarray(rising)
        if self.rising.shape != self.t.shape:
            raise ValueError(f"rising must have the profile's shape {self.t.shape}")
        wanted = self.rising if direction != "down" else ~self.rising
        self.low = float(np.nanmin(self.rpm)) if rpm_min is None else float(rpm_min)
        self.high = float(np.nanmax(self.rpm)) if rpm_max is None else float(rpm_max)
        in_range = wanted & (self.rpm >= self.low) & (self.rpm <= self.high)
        if not in_range.any():
            raise ProcessingError(
                f"no speed going {direction} in {self.low:.6g} ... {self.high:.6g} rpm"
            )
        self.bins = _SpeedBins(width, self.low, self.high)
        n_bins = self.bins.n
        index = self.bins.index(self.rpm[in_range])
        self.start = np.full(n_bins, np.inf)
        self.stop = np.full(n_bins, -np.inf)
        np.minimum.at(self.start, index, self.t[in_range])
        np.maximum.at(self.stop, index, self.t[in_range])
        self.energy = np.zeros(n_bins * _PARTS)
        self.duration = np.zeros(n_bins * _PARTS)
        self.count = np.zeros(n_bins, np.int64)

    def add(self, x: np.ndarray, t: np.ndarray, *, samples_per_value: int = 1) -> None:
        """Add samples ``x`` at times ``t`` (s, increasing; one piece of the signal).

        ``samples_per_value`` > 1 when each value is the RMS of that many samples
        (the bins then count samples, not values)."""
        x = np.asarray(x, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        if x.shape != t.shape or x.ndim != 1:
            raise ValueError(f"x and t must be 1-D of one length, got {x.shape}, {t.shape}")
        if x.size < 2:
            return
        weights = _time_weights(t)
        rpm = np.interp(t, self.t, self.rpm, left=np.nan, right=np.nan)
        nearest = np.clip(np.searchsorted(self.t, t), 0, self.t.size - 1)
        sense = self.rising[nearest]
        keep = (sense if self.direction != "down" else ~sense) & np.isfinite(x) & np.isfinite(rpm)
        keep &= (rpm >= self.low) & (rpm <= self.high)
        index = self.bins.index(rpm[keep])
        valid = (index >= 0) & (index < self.bins.n)
        index, tk = index[valid], t[keep][valid]
        xk, wk = x[keep][valid], weights[keep][valid]
        length = np.where(self.stop > self.start, self.stop - self.start, np.inf)[index]
        # a bin the profile's points skip (a fast speed change) has no time span: part 0
        start = self.start[index]
        offset = np.where(np.isfinite(start), tk - start, 0.0)
        part = np.clip((_PARTS * offset / length).astype(np.int64), 0, _PARTS - 1)
        cell = index * _PARTS + part
        self.energy += np.bincount(cell, weights=wk * xk**2, minlength=self.energy.size)
        self.duration += np.bincount(cell, weights=wk, minlength=self.duration.size)
        self.count += samples_per_value * np.bincount(index, minlength=self.bins.n)

    def curve(self) -> RpmCurve:
        """The RMS per bin of everything added (bins without samples left out)."""
        energy = self.energy.reshape(self.bins.n, _PARTS)
        duration = self.duration.reshape(self.bins.n, _PARTS)
        occupied = self.count > 0
        if not occupied.any():
            raise ProcessingError("no samples fell into the speed bins")
        rms = np.sqrt(energy.sum(axis=1)[occupied] / duration.sum(axis=1)[occupied])
        with np.errstate(invalid="ignore", divide="ignore"):
            spread = np.std(np.sqrt(energy / duration), axis=1)[occupied]
        centres = self.bins.centres(occupied)
        return RpmCurve(centres, rms, self.count[occupied], spread, self.bins.width, self.direction)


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
    """RMS of ``x`` in bins of speed, for a signal held whole (see :class:`RpmBinner`).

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
    binner = RpmBinner(
        speed_t=t,
        speed_rpm=rpm,
        bin_rpm=bin_rpm,
        rpm_min=rpm_min,
        rpm_max=rpm_max,
        direction=direction,
    )
    binner.add(x, t)
    return binner.curve()


@dataclass(frozen=True)
class RpmMapResult:
    """Spectra averaged per speed bin: an rpm-order (or rpm-frequency) map.

    Attributes
    ----------
    rpm : numpy.ndarray
        Bin centres, rpm (bins without blocks are left out).
    axis : numpy.ndarray
        The spectra's axis (orders, or Hz).
    magnitude : numpy.ndarray
        (bins, axis) power-averaged magnitudes: ``sqrt(mean(|X|**2))`` over the bin's blocks.
    count : numpy.ndarray
        Blocks in each bin.
    bin_rpm : float
        Bin width, rpm.
    """

    rpm: np.ndarray
    axis: np.ndarray
    magnitude: np.ndarray
    count: np.ndarray
    bin_rpm: float

    def to_frequency(
        self, *, resolution_hz: float | None = None, max_hz: float | None = None
    ) -> RpmMapResult:
        """This rpm-order map re-axised to frequency: each bin's order spectrum placed at
        ``f = order * rpm / 60`` (Hz) and interpolated linearly onto one regular grid.

        Parameters
        ----------
        resolution_hz : float, optional
            Grid step, Hz. By default the finest order step of the axis at the lowest
            speed, ``min(rpm) / 60 * d_order``: no bin loses resolution.
        max_hz : float, optional
            Top of the grid, Hz; ``max(order) * max(rpm) / 60`` by default.

        Returns
        -------
        RpmMapResult
            The same bins (``rpm``, ``count``, ``bin_rpm``) with ``axis`` in Hz (``0,
            resolution_hz, ...`` up to ``max_hz``). A bin's row is NaN outside the
            frequencies its orders reach (above ``max(order) * rpm / 60``; below the
            lowest order's frequency when the axis does not start at order 0).

        Raises
        ------
        ProcessingError
            If the map has no bin of positive speed or fewer than two orders, the
            resolution or the top is not a positive finite number, or the grid would
            hold more than :data:`MAX_FREQUENCY_MAP_CELLS` values.

        Examples
        --------
        >>> import numpy as np
        >>> orders = np.arange(5) / 2  # 0, 0.5, ..., 2
        >>> line = np.where(orders == 1.0, 1.0, 0.0)  # one order-1 line
        >>> m = RpmMapResult(np.array([600.0, 1200.0]), orders, np.vstack([line, line]),
        ...                  np.array([3, 4]), 600.0)
        >>> f = m.to_frequency()  # 600 rpm / 60 * 0.5 = 5 Hz steps up to 2 * 1200 / 60
        >>> f.axis.tolist()
        [0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
        >>> [float(f.axis[np.nanargmax(row)]) for row in f.magnitude]  # 1 x rpm / 60
        [10.0, 20.0]
        >>> bool(np.isnan(f.magnitude[0, -1]))  # 600 rpm reaches 2 x 10 = 20 Hz only
        True
        """
        orders = np.asarray(self.axis, dtype=np.float64)
        rpm = np.asarray(self.rpm, dtype=np.float64)
        positive = rpm[np.isfinite(rpm) & (rpm > 0)]
        steps = np.diff(orders)
        if positive.size == 0 or orders.size < 2 or not np.all(steps > 0):
            raise ProcessingError(
                "the map needs a bin of positive speed and two or more increasing orders "
                f"({rpm.size} bins, {orders.size} orders)",
                where="rpm_order_map",
            )
        if resolution_hz is None:
            resolution_hz = float(positive.min() / 60.0 * steps.min())
        if max_hz is None:
            max_hz = float(orders[-1] * positive.max() / 60.0)
        for name, value in (("resolution_hz", resolution_hz), ("max_hz", max_hz)):
            if not (math.isfinite(value) and value > 0):
                raise ProcessingError(f"must be a positive number of Hz, got {value!r}", where=name)
        n_frequencies = math.floor(max_hz / resolution_hz * (1 + 1e-12)) + 1
        if n_frequencies * max(rpm.size, 1) > MAX_FREQUENCY_MAP_CELLS:
            raise ProcessingError(
                f"{rpm.size} bins x {n_frequencies} frequencies ({resolution_hz:g} Hz steps up "
                f"to {max_hz:g} Hz) would be more than {MAX_FREQUENCY_MAP_CELLS:.0e} values: "
                "coarsen the resolution or lower the top",
                where="resolution_hz",
            )
        frequency = np.arange(n_frequencies) * resolution_hz
        magnitude = np.full((rpm.size, n_frequencies), np.nan)
        for k, speed in enumerate(rpm):
            if np.isfinite(speed) and speed > 0:
                magnitude[k] = np.interp(
                    frequency, orders * speed / 60.0, self.magnitude[k], left=np.nan, right=np.nan
                )
        return RpmMapResult(self.rpm, frequency, magnitude, self.count, self.bin_rpm)


#: Most values of a map re-axised to frequency (:meth:`RpmMapResult.to_frequency`): 2e7
#: float64, 160 MB.
MAX_FREQUENCY_MAP_CELLS = 20_000_000


class RpmMap:
    """Accumulates block spectra into speed bins (memory: bins x axis, whatever the run length).

    Parameters
    ----------
    axis : numpy.ndarray
        The spectra's axis (orders, or Hz); spectra added are cut to its length.
    bin_rpm : float
        Bin width, rpm; bins are centred on multiples of it plus half a width.
    rpm_min, rpm_max : float
        Range of the bins, rpm.

    Examples
    --------
    >>> import numpy as np
    >>> m = RpmMap(np.arange(4) / 2, bin_rpm=100, rpm_min=1000, rpm_max=1200)
    >>> spectra = np.array([[0, 3, 0, 0], [0, 4, 0, 0], [0, 0, 1, 0]])
    >>> m.add(np.array([1010.0, 1020.0, 1150.0]), spectra)
    >>> r = m.result()
    >>> r.rpm.tolist(), r.magnitude[:, 1].round(3).tolist(), r.count.tolist()
    ([1050.0, 1150.0], [3.536, 0.0], [2, 1])
    """

    def __init__(
        self, axis: np.ndarray, *, bin_rpm: float = 25.0, rpm_min: float, rpm_max: float
    ) -> None:
        self.axis = np.asarray(axis, dtype=np.float64)
        width = bin_width(bin_rpm)
        if not rpm_max >= rpm_min:
            raise ValueError(f"{rpm_max=} must not be below {rpm_min=}")
        self.bins = _SpeedBins(width, rpm_min, rpm_max)
        self.power = np.zeros((self.bins.n, self.axis.size))
        self.count = np.zeros(self.bins.n, np.int64)

    def add(self, rpm: np.ndarray, magnitude: np.ndarray) -> None:
        """Add the spectra ``magnitude`` (blocks, axis) of blocks at speeds ``rpm``."""
        rpm = np.asarray(rpm, dtype=np.float64)
        magnitude = np.asarray(magnitude, dtype=np.float64)[:, : self.axis.size]
        finite = np.isfinite(rpm)
        index = np.full(rpm.shape, -1, np.int64)
        index[finite] = self.bins.index(rpm[finite])
        keep = (index >= 0) & (index < self.bins.n)
        np.add.at(self.power, index[keep], magnitude[keep] ** 2)
        self.count += np.bincount(index[keep], minlength=self.bins.n)

    def result(self) -> RpmMapResult:
        """The map of everything added (bins without blocks left out)."""
        occupied = self.count > 0
        magnitude = np.sqrt(self.power[occupied] / self.count[occupied, None])
        centres = self.bins.centres(occupied)
        return RpmMapResult(centres, self.axis, magnitude, self.count[occupied], self.bins.width)
