"""Kinematics of the synthetic sources: speed ramp, shaft angle, encoder edges, speed frames.

Everything that makes a shaft line turn on paper lives here, once, for the synthetic
run files (:mod:`~torsionlab.acquisition.synthetic`), the virtual bench
(:mod:`~torsionlab.acquisition.sources.virtual`) and the run files of simulated
run-ups (:mod:`~torsionlab.model.output`):

* :func:`checked_rpm` and :func:`checked_duration`: the bounds of every speed and length of
  a run a user gives (:data:`MAX_RPM`, :data:`MAX_DURATION_S`; docs/bench-config.md, "Limits");
* :class:`SpeedRamp`: the input speed over time (a linear run-up or coast-down that
  holds its end speed afterwards, or a steady speed) and its integral, the mean
  rotation angle of the input shaft;
* :func:`edge_times`: the times at which a turning shaft's angle passes the edges of
  a wheel's teeth (or a tape's stripes), spacing errors included;
  :func:`spacing_errors` draws such errors and :class:`WheelEdges` follows a wheel
  block by block, with its missing teeth;
* :func:`speed_frames` and :func:`decode_speed_frames`: the CAN frame that carries
  the input speed and torque, id :data:`SPEED_FRAME_ID` as ``examples/virtual-bench.dbc``
  describes it (message ``BENCH_SPEED``, 8 bytes): ``InputSpeed`` in bytes 0-1 (uint16
  little-endian, 0.25 rpm/bit) and ``InputTorque`` in bytes 2-3 (int16 little-endian,
  0.1 N m/bit). Decoded with that database its signals are :data:`SPEED_SIGNAL` and
  :data:`TORQUE_SIGNAL`.

Units are SI (s, rad, N m) except speeds, which are in rpm and named so.

Examples
--------
A run-up of 1000 -> 3000 rpm in 3 s turns the shaft (1000 + 3000) / 2 / 60 * 3 = 100
times; a 60-tooth wheel passes 6000 pitches, 6001 edges counting the one at the start:

>>> import numpy as np
>>> ramp = SpeedRamp(rpm_start=1000.0, rpm_stop=3000.0, duration=3.0)
>>> t = np.arange(0.0, 3.0 + FINE_DT_S / 2, FINE_DT_S)
>>> angle = ramp.angle(t)
>>> round(float(angle[-1] / (2 * np.pi)), 9)
100.0
>>> edge_times(angle, t, ppr=60).size
6001
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from torsionlab._validate import finite, positive_finite, positive_int
from torsionlab.acquisition.blocks import make_frames

__all__ = [
    "FINE_DT_S",
    "MAX_DURATION_S",
    "MAX_RPM",
    "MAX_TORQUE_NM",
    "SPEED_FRAME_ID",
    "SPEED_SIGNAL",
    "TORQUE_SIGNAL",
    "SpeedRamp",
    "WheelEdges",
    "checked_duration",
    "checked_rpm",
    "decode_speed_frames",
    "edge_times",
    "spacing_errors",
    "speed_frames",
]

#: CAN id of the speed/torque frame (``BENCH_SPEED``, 256, in ``examples/virtual-bench.dbc``).
SPEED_FRAME_ID = 0x100
#: The input speed decoded from that frame with ``examples/virtual-bench.dbc`` (rpm).
SPEED_SIGNAL = "BENCH_SPEED.InputSpeed"
#: The input torque decoded from that frame with ``examples/virtual-bench.dbc`` (N m).
TORQUE_SIGNAL = "BENCH_SPEED.InputTorque"
#: Step of the time grid on which angles are inverted into edge times, s. Linear
#: interpolation misplaces an edge by about ``alpha dt^2 / (8 omega)``: some 1e-11 s for a
#: 2e-3 rad vibration at 120 Hz on a shaft at 1000 rpm, far below an 80 MHz counter's tick.
FINE_DT_S = 1e-5

_SPEED_SCALE = 0.25  # rpm per bit
_TORQUE_SCALE = 0.1  # N m per bit
_RPM_TO_RAD_S = 2 * np.pi / 60.0


#: Fastest shaft speed anywhere in torsionlab, rpm: a bench's input, a model's sweep, a speed
#: bin's range. Above any powertrain (turbochargers reach some 300 000 rpm but are not
#: drivelines); it bounds the edges, samples and bins that speeds turn into.
MAX_RPM = 100_000.0
#: Largest torque of a bench or a model, N m (10 MN m, above the largest marine propulsion
#: shafts); the speed frame carries +-3276.7 N m.
MAX_TORQUE_NM = 1e7
#: Longest run or ramp a user may ask for, s (11.6 days): bounds the samples of synthetic
#: and simulated runs.
MAX_DURATION_S = 1e6


def checked_rpm(name: str, value: object, *, zero: bool = True) -> float:
    """``value`` as a speed in rpm: finite, not above :data:`MAX_RPM`, not negative (and
    not 0 unless ``zero``), else ``ValueError`` naming ``name``.

    Examples
    --------
    >>> checked_rpm("rpm_stop", 3500)
    3500.0
    >>> checked_rpm("rpm_stop", 1e12)
    Traceback (most recent call last):
    ...
    ValueError: rpm_stop=1000000000000.0 must be at most 100000 rpm
    """
    rpm = finite(name, value)
    if rpm < 0 or (rpm == 0 and not zero):
        relation = "must not be negative" if rpm < 0 else "must be positive"
        raise ValueError(f"{name}={value!r} {relation}")
    if rpm > MAX_RPM:
        raise ValueError(f"{name}={value!r} must be at most {MAX_RPM:g} rpm")
    return rpm


def checked_duration(name: str, value: object) -> float:
    """``value`` as a length of time in s: positive, finite and at most
    :data:`MAX_DURATION_S`, else ``ValueError`` naming ``name``.

    Examples
    --------
    >>> checked_duration("duration", 60)
    60.0
    """
    duration = positive_finite(name, value)
    if duration > MAX_DURATION_S:
        raise ValueError(f"{name}={value!r} must be at most {MAX_DURATION_S:g} s")
    return duration


@dataclass(frozen=True, kw_only=True)
class SpeedRamp:
    """The input speed over time: a linear ramp from ``rpm_start`` at t = 0 to ``rpm_stop``
    at t = ``duration``, constant at ``rpm_start`` before and at ``rpm_stop`` after.

    ``rpm_stop > rpm_start`` is a run-up, ``rpm_stop < rpm_start`` a coast-down and equal
    speeds a steady run (:meth:`steady`, which never ends).

    Parameters
    ----------
    rpm_start, rpm_stop : float
        Speed at the start and at the end of the ramp, rpm (0 ... :data:`MAX_RPM`).
    duration : float
        Length of the ramp, s (positive, at most :data:`MAX_DURATION_S`; infinite only for
        a steady run).

    Raises
    ------
    ValueError
        A speed negative, not finite or above :data:`MAX_RPM`, or a duration that is not
        positive or too long.

    Examples
    --------
    >>> import numpy as np
    >>> ramp = SpeedRamp(rpm_start=3000.0, rpm_stop=1000.0, duration=4.0)  # a coast-down
    >>> ramp.rpm(np.array([0.0, 1.0, 4.0, 5.0])).tolist()
    [3000.0, 2500.0, 1000.0, 1000.0]
    """

    rpm_start: float
    rpm_stop: float
    duration: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "rpm_start", checked_rpm("rpm_start", self.rpm_start))
        object.__setattr__(self, "rpm_stop", checked_rpm("rpm_stop", self.rpm_stop))
        duration = self.duration
        if isinstance(duration, bool) or not isinstance(duration, int | float) or not duration > 0:
            raise ValueError(f"duration={duration!r} must be a positive number of seconds")
        if math.isinf(duration) and not self.is_steady:
            raise ValueError(f"duration={duration!r} must be finite for a ramp")
        if not math.isinf(duration):
            checked_duration("duration", duration)
        object.__setattr__(self, "duration", float(duration))

    @classmethod
    def steady(cls, rpm: float) -> SpeedRamp:
        """A steady speed of ``rpm`` (rpm) from t = 0 on, without end.

        Examples
        --------
        >>> ramp = SpeedRamp.steady(1500.0)
        >>> ramp.is_steady, float(ramp.rpm(1e6))
        (True, 1500.0)
        """
        rpm = checked_rpm("rpm", rpm)
        return cls(rpm_start=rpm, rpm_stop=rpm, duration=math.inf)

    @property
    def is_steady(self) -> bool:
        """True when the speed never changes (``rpm_start == rpm_stop``).

        Examples
        --------
        >>> SpeedRamp(rpm_start=1000.0, rpm_stop=1000.0, duration=5.0).is_steady
        True
        """
        return self.rpm_start == self.rpm_stop

    def rpm(self, t: np.ndarray | float) -> np.ndarray:
        """Speed at times ``t`` (s), rpm.

        Examples
        --------
        >>> ramp = SpeedRamp(rpm_start=1000.0, rpm_stop=3500.0, duration=10.0)
        >>> ramp.rpm([-1.0, 2.0, 12.0]).tolist()
        [1000.0, 1500.0, 3500.0]
        """
        t = np.asarray(t, dtype=np.float64)
        if math.isinf(self.duration):  # steady without end
            return np.full(t.shape, self.rpm_start)
        fraction = np.clip(t / self.duration, 0.0, 1.0)
        return self.rpm_start + (self.rpm_stop - self.rpm_start) * fraction

    def angle(self, t: np.ndarray | float) -> np.ndarray:
        """Rotation angle at times ``t`` (s) from 0 at t = 0, rad: the integral of :meth:`rpm`.

        Over the ramp it is ``2 pi / 60 (rpm_start t + (rpm_stop - rpm_start) t^2 / (2
        duration))``; before and after it grows at the constant end speeds.

        Examples
        --------
        >>> import numpy as np
        >>> ramp = SpeedRamp(rpm_start=0.0, rpm_stop=600.0, duration=2.0)
        >>> revolutions = ramp.angle([1.0, 2.0, 3.0]) / (2 * np.pi)
        >>> np.round(revolutions, 12).tolist()  # 150 rpm mean over the first second
        [2.5, 10.0, 20.0]
        """
        t = np.asarray(t, dtype=np.float64)
        if math.isinf(self.duration):  # steady without end
            return _RPM_TO_RAD_S * self.rpm_start * t
        rate = (self.rpm_stop - self.rpm_start) / self.duration  # rpm/s
        ramp = np.minimum(t, self.duration)
        during = self.rpm_start * ramp + 0.5 * rate * ramp**2
        angle = _RPM_TO_RAD_S * (during + self.rpm_stop * np.maximum(t - self.duration, 0.0))
        if t.size and t.min() < 0.0:  # before the ramp (runs start at 0: rarely asked for)
            angle = np.where(t < 0.0, _RPM_TO_RAD_S * self.rpm_start * t, angle)
        return angle


def edge_times(
    angle: np.ndarray,
    t: np.ndarray,
    *,
    ppr: int,
    counts: np.ndarray | None = None,
    spacing_errors: np.ndarray | None = None,
) -> np.ndarray:
    """Times at which a shaft's angle passes the edges of a wheel's teeth, s.

    Edge ``k`` (the ``k``-th since angle 0, on tooth ``k % ppr``) sits at the angle
    ``k * 2 pi / ppr + spacing_errors[k % ppr]``; its time is interpolated linearly in
    ``angle(t)``, which must increase. Edges beyond the ends of ``angle`` take the end
    times, so sample ``angle`` a little beyond the edges asked for.

    Parameters
    ----------
    angle : numpy.ndarray
        Shaft angle on the time grid ``t``, rad, increasing.
    t : numpy.ndarray
        Times of ``angle``, s (fine enough for linear interpolation:
        :data:`FINE_DT_S`).
    ppr : int
        Teeth (edges) per revolution of the full wheel, missing teeth included.
    counts : numpy.ndarray of int, optional
        The edge counts ``k`` to place; by default every edge with
        ``angle[0] <= k * 2 pi / ppr <= angle[-1]``.
    spacing_errors : numpy.ndarray, optional
        Angle error of each of the ``ppr`` tooth positions, rad (:func:`spacing_errors`).

    Returns
    -------
    numpy.ndarray
        Edge times, s, one per count.

    Examples
    --------
    A shaft at 600 rpm (10 rev/s) past a 4-tooth wheel: an edge every 25 ms.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 0.1, 11)
    >>> edge_times(2 * np.pi * 10 * t, t, ppr=4).round(6).tolist()
    [0.0, 0.025, 0.05, 0.075, 0.1]
    >>> errors = np.array([0.0, 0.1, 0.0, 0.0])  # tooth 1 sits 0.1 rad late
    >>> edge_times(2 * np.pi * 10 * t, t, ppr=4, counts=np.array([1]), spacing_errors=errors)
    array([0.02659155])
    """
    ppr = positive_int("ppr", ppr)
    pitch = 2 * np.pi / ppr
    if counts is None:
        counts = np.arange(np.ceil(angle[0] / pitch), np.floor(angle[-1] / pitch) + 1)
    targets = counts * pitch
    if spacing_errors is not None:
        targets = targets + spacing_errors[np.asarray(counts, dtype=np.int64) % ppr]
    return np.interp(targets, angle, t)


def spacing_errors(
    ppr: int, *, sd_rad: float, butt_joint_rad: float = 0.0, rng: np.random.Generator
) -> np.ndarray:
    """Angle errors of a wheel's ``ppr`` tooth (or stripe) positions, rad, with zero mean.

    Each position is off by a normal random error of standard deviation ``sd_rad``
    (none are drawn when it is 0) and position 0 by ``butt_joint_rad`` more (the butt
    joint of a zebra tape); the mean is taken out, as it is only a shift of the wheel.

    Parameters
    ----------
    ppr : int
        Tooth positions of the wheel.
    sd_rad : float
        Standard deviation of the spacing errors, rad.
    butt_joint_rad : float
        Extra error of position 0, rad.
    rng : numpy.random.Generator
        Source of the random errors.

    Returns
    -------
    numpy.ndarray
        ``ppr`` errors, rad, for :func:`edge_times` and :class:`WheelEdges`.

    Examples
    --------
    >>> import numpy as np
    >>> errors = spacing_errors(4, sd_rad=0.0, butt_joint_rad=0.04, rng=np.random.default_rng(0))
    >>> errors.round(6).tolist()
    [0.03, -0.01, -0.01, -0.01]
    """
    ppr = positive_int("ppr", ppr)
    errors = rng.normal(0.0, sd_rad, ppr) if sd_rad else np.zeros(ppr)
    errors[0] += butt_joint_rad
    return errors - errors.mean()


class WheelEdges:
    """A wheel turning past its pickup, followed block by block: every edge comes once.

    Each call of :meth:`next_edges` places the edges not given yet whose times fall
    before the block's end; the edge count carries over, so the blocks together give
    the edges of the whole run whatever their lengths.

    Parameters
    ----------
    ppr : int
        Tooth positions of the full wheel, missing teeth included.
    spacing_errors : numpy.ndarray, optional
        Angle error of each position, rad (:func:`spacing_errors`).
    missing_teeth : tuple of int
        Positions (0 ... ppr-1) that have no tooth and give no edge.

    Examples
    --------
    A 60-2 wheel on a run-up of 1000 -> 2000 rpm in 1 s (25 revolutions) in two blocks
    that end just after 1 s: the edges are those of one pass over the whole run, less the
    missing teeth.

    >>> import numpy as np
    >>> ramp = SpeedRamp(rpm_start=1000.0, rpm_stop=2000.0, duration=1.0)
    >>> wheel = WheelEdges(60, missing_teeth=(58, 59))
    >>> pieces = []
    >>> for t0, t1 in ((0.0, 0.37), (0.37, 1.0002)):
    ...     t = np.arange(t0, t1 + 2 * FINE_DT_S, FINE_DT_S)
    ...     times, present = wheel.next_edges(ramp.angle(t), t, t_stop=t1)
    ...     pieces.append(times[present])
    >>> edges = np.concatenate(pieces)
    >>> edges.size  # 25 x 58 teeth and the edge at 1 s
    1451
    >>> t = np.arange(0.0, 1.0002, FINE_DT_S)
    >>> whole = edge_times(ramp.angle(t), t, ppr=60)
    >>> teeth = np.arange(whole.size) % 60 < 58
    >>> bool(np.allclose(edges, whole[teeth]))
    True
    """

    def __init__(
        self,
        ppr: int,
        *,
        spacing_errors: np.ndarray | None = None,
        missing_teeth: tuple[int, ...] = (),
    ) -> None:
        self.ppr = positive_int("ppr", ppr)
        if spacing_errors is not None and np.shape(spacing_errors) != (self.ppr,):
            raise ValueError(
                f"spacing_errors has shape {np.shape(spacing_errors)}, expected ({self.ppr},)"
            )
        self.spacing_errors = spacing_errors
        self.missing_teeth = tuple(missing_teeth)
        self.next_count = 0  # count of the next edge to give

    def next_edges(
        self, angle: np.ndarray, t: np.ndarray, *, t_stop: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """The edges not given yet that pass before ``t_stop``.

        Parameters
        ----------
        angle : numpy.ndarray
            Shaft angle on ``t``, rad, increasing; from the end of the last block (or 0)
            to a little beyond ``t_stop`` (two :data:`FINE_DT_S` steps, so spacing errors
            near the end are placed).
        t : numpy.ndarray
            Times of ``angle``, s.
        t_stop : float
            End of the block, s: edges at or after it come with the next call.

        Returns
        -------
        times : numpy.ndarray
            Edge times, s, of every tooth position passed, missing teeth included.
        present : numpy.ndarray of bool
            Which of them are real teeth (False at the missing teeth).

        Examples
        --------
        >>> import numpy as np
        >>> wheel = WheelEdges(4, missing_teeth=(3,))
        >>> t = np.linspace(0.0, 0.2, 21)
        >>> times, present = wheel.next_edges(2 * np.pi * 10 * t, t, t_stop=0.1)
        >>> times.round(6).tolist(), present.tolist()
        ([0.0, 0.025, 0.05, 0.075], [True, True, True, False])
        >>> wheel.next_count
        4
        """
        pitch = 2 * np.pi / self.ppr
        first = self.next_count
        last = max(first, int(np.ceil(angle[-1] / pitch)) + 2)
        counts = np.arange(first, last, dtype=np.int64)
        times = edge_times(
            angle, t, ppr=self.ppr, counts=counts, spacing_errors=self.spacing_errors
        )
        passed = times < t_stop
        counts, times = counts[passed], times[passed]
        if counts.size:
            self.next_count = int(counts[-1]) + 1
        present = ~np.isin(counts % self.ppr, self.missing_teeth)
        return times, present


def speed_frames(
    t: np.ndarray,
    rpm: np.ndarray,
    torque: np.ndarray | None = None,
    **flags: Any,
) -> np.ndarray:
    """CAN frames of id :data:`SPEED_FRAME_ID` carrying speed and torque (see the module notes).

    Values are rounded to the frame's resolution (0.25 rpm, 0.1 N m) and clipped to its
    range (0 ... 16383.75 rpm, -3276.8 ... 3276.7 N m).

    Parameters
    ----------
    t : numpy.ndarray
        Frame times, s.
    rpm : numpy.ndarray
        Input speed at those times, rpm.
    torque : numpy.ndarray, optional
        Input torque at those times, N m (0 when omitted).
    **flags
        Boolean frame fields (``is_rx``, ...), as :func:`~torsionlab.acquisition.blocks.make_frames`
        takes them.

    Returns
    -------
    numpy.ndarray
        Frames, a structured array of :data:`~torsionlab.acquisition.blocks.FRAME_DTYPE`.

    Examples
    --------
    >>> frames = speed_frames([0.0, 0.01], [1500.0, 1500.3], [150.0, -12.34])
    >>> hex(int(frames["arbitration_id"][0])), frames["dlc"].tolist()
    ('0x100', [8, 8])
    >>> [bytes(d[:8]).hex() for d in frames["data"]]
    ['7017dc0500000000', '711785ff00000000']
    """
    rpm = np.asarray(rpm, dtype=np.float64)
    torque = np.zeros(rpm.shape) if torque is None else np.asarray(torque, dtype=np.float64)
    speed_raw = np.clip(np.round(rpm / _SPEED_SCALE), 0, 65535).astype("<u2")
    torque_raw = np.clip(np.round(torque / _TORQUE_SCALE), -32768, 32767).astype("<i2")
    payloads = [
        s.tobytes() + q.tobytes() + bytes(4) for s, q in zip(speed_raw, torque_raw, strict=True)
    ]
    return make_frames(t, np.full(len(payloads), SPEED_FRAME_ID), payloads, **flags)


def decode_speed_frames(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Times, speeds and torques of the speed frames among ``frames``.

    Frames of other ids, extended ids, error and remote frames and frames shorter than 4
    bytes are left out.

    Parameters
    ----------
    frames : numpy.ndarray
        Frames, a structured array of :data:`~torsionlab.acquisition.blocks.FRAME_DTYPE`.

    Returns
    -------
    t : numpy.ndarray
        Frame times, s.
    rpm : numpy.ndarray
        Input speed, rpm.
    torque : numpy.ndarray
        Input torque, N m.

    Examples
    --------
    >>> t, rpm, torque = decode_speed_frames(speed_frames([0.0, 0.01], [1500.3, 0.0], [-12.34, 0]))
    >>> rpm.tolist(), torque.round(6).tolist()
    ([1500.25, 0.0], [-12.3, 0.0])
    """
    ours = frames[
        (frames["arbitration_id"] == SPEED_FRAME_ID)
        & ~frames["is_extended"]
        & ~frames["is_error"]
        & ~frames["is_remote"]
        & (frames["dlc"] >= 4)
    ]
    data = np.ascontiguousarray(ours["data"][:, :4])
    speed = data[:, 0:2].copy().view("<u2")[:, 0] * _SPEED_SCALE
    torque = data[:, 2:4].copy().view("<i2")[:, 0] * _TORQUE_SCALE
    return ours["timestamp"].astype(np.float64), speed, torque
