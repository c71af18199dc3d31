"""The speed reference of a run: the input shaft's angle and speed that every channel follows.

The reference comes from the encoder or tacho on the input station (or, failing
that, the one whose speed ratio is closest to 1, referred to the input), as its
mean rotation (:func:`~torsionlab.processing.pieces.survey_record`); a run
without any takes a CAN speed signal (unit rpm), integrated to an angle.

Few pulses per revolution
-------------------------
A keyphasor gives the angle once per revolution. Between pulses the angle is
interpolated smoothly: the time at which the shaft reaches each angle, ``t(angle)``,
is a cubic spline through the mean rotation's points (one per pulse), and the
reference is evaluated from it at ``PROFILE_POINTS_PER_REV`` points per
revolution with the speed from the spline's derivative, so the angle, the speed
and the acceleration are continuous (a piecewise-linear angle would make the
speed a staircase of one step per revolution, whose steps modulate every order
tracked). What a pickup of ``ppr`` pulses can and cannot give:

* its own shaft's torsional vibration up to order ``ppr / 2`` (the angle is
  sampled once per pulse; :func:`~torsionlab.processing.encoder.torsional_order_limit`);
  a 1-pulse tacho gives the speed only;
* the speed changes slower than the mean rotation's smoothing (4 revolutions):
  within that, the reference follows the spline, so a channel tracked against it
  keeps any vibration of the reference shaft itself as phase modulation of its
  orders (with a keyphasor there is nothing to remove it with);
* the orders of a sampled channel up to ``fs / (2.56 f_max)`` (``fs`` the channel's
  rate, ``f_max`` the top shaft speed in rev/s; 2.56 the usual anti-alias margin
  of a DAQ) and at most ``max_order``.

Times are s, angles rad, speeds rpm where named so.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.interpolate import CubicSpline

from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.acquisition.runfile.reader import EncoderReader, RunReader
from torsionlab.processing.orders import angle_from_rpm
from torsionlab.processing.pieces import RecordSurvey
from torsionlab.processing.rpmbins import RpmBinner

__all__ = [
    "MAX_SPEED_SPAN",
    "PROFILE_POINTS_PER_REV",
    "SpeedReference",
    "can_reference",
    "encoder_reference",
    "profile_points",
    "reference_encoder",
    "reference_spec",
    "samples_per_rev",
]

#: Points per revolution the input speed profile keeps (it is smooth over revolutions).
PROFILE_POINTS_PER_REV = 4
#: Largest ratio of top to bottom speed the angle-domain rate is sized for.
MAX_SPEED_SPAN = 16.0
#: A step between profile points this many times their median is a gap (a pause).
GAP_STEPS = 20.0


@dataclass(frozen=True)
class SpeedReference:
    """The input shaft's speed profile that every channel is binned and tracked against.

    Attributes
    ----------
    name : str
        Where it comes from (an encoder, or ``bus/signal`` of a CAN speed).
    t, rpm, angle : numpy.ndarray
        Times (s), input speed (rpm) and input shaft angle (rad) at them.
    """

    name: str
    t: np.ndarray
    rpm: np.ndarray
    angle: np.ndarray

    def binner(self, bin_rpm: float, *, span: slice = slice(None)) -> RpmBinner:
        """Speed bins for one channel's RMS per rpm over the profile points ``span`` (one
        sweep's: every sample in it counts, whichever way the speed goes)."""
        return RpmBinner(
            speed_t=self.t[span], speed_rpm=self.rpm[span], bin_rpm=bin_rpm, direction="any"
        )

    @cached_property
    def parts(self) -> list[tuple[int, int]]:
        """The profile's gap-free parts, (first, stop) indices of points: a step more than
        ``GAP_STEPS`` times the median one is a gap (a pause)."""
        t = self.t
        gap = GAP_STEPS * float(np.median(np.diff(t))) if t.size > 1 else np.inf
        after_gap = np.flatnonzero(np.diff(t) > gap) + 1
        starts = np.concatenate([[0], after_gap])
        stops = np.concatenate([after_gap, [t.size]])
        return [(int(a), int(b)) for a, b in zip(starts, stops, strict=True)]

    def spans(self, t0: float, fs: float, own: slice) -> list[tuple[int, int, slice]]:
        """The parts of a sampled block's own samples ``own`` (block starting at ``t0`` s,
        rate ``fs`` Hz) that the profile covers without a gap: ``(lo, hi, near)`` with
        the samples ``lo:hi`` and the profile points ``near`` around them."""
        t = self.t
        out = []
        for a, b in self.parts:
            lo = max(own.start, int(np.ceil((t[a] - t0) * fs)))
            hi = min(own.stop, int(np.floor((t[b - 1] - t0) * fs)) + 1)
            if hi <= lo:
                continue
            first = max(int(a), int(np.searchsorted(t, t0 + lo / fs)) - 2)
            last = min(int(b), int(np.searchsorted(t, t0 + hi / fs)) + 2)
            out.append((lo, hi, slice(first, last)))
        return out

    def rpm_at(self, t: np.ndarray) -> np.ndarray:
        """Input speed (rpm) at times ``t`` (NaN outside the profile)."""
        return np.interp(t, self.t, self.rpm, left=np.nan, right=np.nan)

    @property
    def rpm_range(self) -> tuple[float, float]:
        return float(np.nanmin(self.rpm)), float(np.nanmax(self.rpm))

    def samples_per_rev(self, max_order: float) -> int:
        """Angle-domain rate for order tracking over the whole run: see
        :func:`samples_per_rev`, the range counted from the profile's 1st percentile."""
        return samples_per_rev(max_order, float(np.nanpercentile(self.rpm, 1)), self.rpm_range[1])


def samples_per_rev(max_order: float, rpm_low: float, rpm_high: float) -> int:
    """Angle-domain rate for order tracking (see
    :func:`~torsionlab.processing.orders.angle_resample`): enough for ``max_order`` over
    speeds from ``rpm_low`` to ``rpm_high``, at most ``MAX_SPEED_SPAN`` to one (slower
    stretches keep fewer orders).

    Examples
    --------
    >>> samples_per_rev(20.0, 1000.0, 3500.0)
    256
    """
    span = min(rpm_high / max(rpm_low, 1e-9), MAX_SPEED_SPAN)
    return 1 << int(np.ceil(np.log2(2.5 * max_order * span)))


def encoder_reference(encoder: EncoderReader, survey: RecordSurvey) -> SpeedReference:
    """The reference from an encoder's mean rotation, referred to the input shaft; with
    fewer than ``PROFILE_POINTS_PER_REV`` points per revolution, densified along a cubic
    spline of time against angle (see the module notes). Where the survey left points out
    around a pause of the record (:attr:`RecordSurvey.pauses`), the profile has a gap:
    nothing is interpolated across it."""
    spec = encoder.spec
    return SpeedReference(
        spec.name, *profile_points(survey.grid, survey.smooth_t, speed_ratio=spec.speed_ratio)
    )


def profile_points(
    grid: np.ndarray, t: np.ndarray, *, speed_ratio: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A speed profile from a shaft's mean rotation: the angles ``grid`` (rad) reached at
    times ``t`` (s), referred to the input shaft by ``speed_ratio``.

    A wheel of fewer than ``PROFILE_POINTS_PER_REV`` points per revolution is densified
    along a cubic spline of time against angle; a break in the grid (points left out
    around a pause) is a gap: nothing is interpolated across it.

    Returns
    -------
    (t, rpm, angle)
        Times (s), input speed (rpm) and input angle (rad).

    Examples
    --------
    >>> grid = np.arange(200) * 2 * np.pi / 4  # 4 points per revolution, 1500 rpm
    >>> t, rpm, angle = profile_points(grid, grid / (2 * np.pi * 25.0), speed_ratio=1.0)
    >>> float(rpm.min().round(6)), float(rpm.max().round(6))
    (1500.0, 1500.0)
    """
    step = float(np.median(np.diff(grid))) if grid.size > 1 else 2 * np.pi
    breaks = np.flatnonzero(np.diff(grid) > 1.5 * step) + 1
    angles, times, omegas = [], [], []
    for g, tg in zip(np.split(grid, breaks), np.split(t, breaks), strict=True):
        if g.size < 2:
            continue
        if 2 * np.pi / step < PROFILE_POINTS_PER_REV - 1e-9 and g.size >= 4:
            spline = CubicSpline(g, tg)
            fine = 2 * np.pi / PROFILE_POINTS_PER_REV
            g = np.arange(np.ceil(g[0] / fine - 1e-9), np.floor(g[-1] / fine + 1e-9) + 1) * fine
            tg, omega = spline(g), 1.0 / spline(g, 1)
        else:
            omega = np.gradient(g, tg)
        angles.append(g)
        times.append(tg)
        omegas.append(omega)
    if not angles:
        empty = np.empty(0)
        return empty, empty, empty
    angle = np.concatenate(angles) / speed_ratio
    rpm = np.concatenate(omegas) / speed_ratio * 60 / (2 * np.pi)
    return np.concatenate(times), rpm, angle


def can_reference(run: RunReader) -> SpeedReference | None:
    """The first CAN signal in rpm with enough positive values, as the speed reference
    of a run without encoders."""
    for bus in run.can.values():
        for signal in bus.spec.signals:
            if signal.unit.strip().lower() != "rpm":
                continue
            t, values = bus.signal(signal.name)
            ok = np.isfinite(values) & (values > 0)
            t, values = t[ok], values[ok]
            if t.size >= 10 and np.all(np.diff(t) > 0):
                _, angle = angle_from_rpm(t, values)
                return SpeedReference(f"{bus.spec.name}/{signal.name}", t, values, angle)
    return None


def reference_spec(specs: Iterable[EncoderChannel]) -> EncoderChannel | None:
    """Of a run's encoders, the one the speed reference comes from (see the module notes):
    the first on the input station, else the one whose speed ratio is closest to 1; None
    without encoders."""
    specs = list(specs)
    if not specs:
        return None
    on_input = [s for s in specs if s.station == "input"]
    if on_input:
        return on_input[0]
    return min(specs, key=lambda s: abs(np.log(s.speed_ratio)))


def reference_encoder(run: RunReader) -> EncoderReader | None:
    """The encoder the speed reference comes from (see :func:`reference_spec`), or None."""
    spec = reference_spec(e.spec for e in run.encoders.values())
    return None if spec is None else run.encoders[spec.name]
