"""The virtual bench: a simulated test bench that stands in for hardware.

It emits what the real bench's sensors would deliver for a run-up or a steady
speed: encoder edges (counter-quantized, with tooth or tape spacing errors, a
tape butt joint, missing and extra pulses), sampled tacho pulse trains,
accelerometer and analog samples, and CAN frames carrying speed and torque, in
real time or as fast as possible. The demo, the tests and operator training
use it in place of hardware.

Its response comes from a pluggable response model (:class:`ResponseModel`).
The built-in :class:`ModalStandIn` superposes single-degree-of-freedom modes
excited by one order of the input speed; by default the modes sit at the
torsional resonances the reference paper measured on its bench (35, 55.7 and
88.3 Hz, Xu, Zhu, Xia 2020, section 4), so the virtual bench looks like that
bench. The powertrain model of the model stage can replace it.

Options of a ``[[source]]`` with ``type = "virtual"`` (SI units, speeds in rpm):

==================== ============ ===================================================
option               default      meaning
==================== ============ ===================================================
profile              "runup"      "runup" (linear ramp) or "steady"
rpm_start, rpm_stop  1000, 3500   ramp of the input speed, rpm
rpm                  1500         speed of a steady run, rpm
duration             60.0         length of the run in s (a steady run without it
                                  runs until stopped)
realtime             true         pace blocks by the wall clock
block_s              0.1          length of each block, s
order                2.0          excitation order of the input shaft
modes                see above    [{frequency_hz, damping_ratio, shape = {station = factor}}]
static_amplitude_rad 2e-4         angular amplitude of each mode far below resonance
                                  at 100 N m of torque fluctuation (the response is
                                  linear in torque_amplitude)
torque_mean          150.0        mean input torque, N m
torque_amplitude     100.0        amplitude of the 2nd-order torque fluctuation, N m
lever_m              0.05         radius at which accelerometers see the torsion, m
noise_rms            0.02         noise of sampled channels, in their unit
tooth_error_deg      0.0          standard deviation of tooth / stripe spacing errors
butt_joint_deg       0.0          extra spacing error of tooth 0 (a tape's butt joint)
missing_pulse_rate   0.0          probability that an edge is lost
extra_pulse_rate     0.0          probability that an edge is doubled (2 us later)
can_period_s         0.01         period of the speed/torque frame, s
filler_frames_per_s  0            extra frames of other ids, for load tests
send_to              none         {interface, channel}: send frames on a python-can bus
seed                 0            random seed
==================== ============ ===================================================

Every option is checked against its limit when the bench opens (speeds 0 ... 100 000 rpm,
blocks of at most :data:`MAX_BLOCK_VALUES` samples or edges per sensor, ...;
docs/bench-config.md, "Limits"), refused naming the file, the source and the option.

The speed ramp, the shaft angles' integration, the edge times of the teeth and the
speed/torque frame (id 0x100, ``BENCH_SPEED`` of ``examples/virtual-bench.dbc``) come from
:mod:`~torsionlab.acquisition.kinematics`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from torsionlab.acquisition.benchconfig import SensorConfig, SourceConfig
from torsionlab.acquisition.blocks import Block, EdgeBlock, FrameBlock, SampledBlock, make_frames
from torsionlab.acquisition.channels import MAX_RADIUS_M, EncoderChannel, SampledChannel
from torsionlab.acquisition.kinematics import (
    FINE_DT_S,
    MAX_TORQUE_NM,
    SpeedRamp,
    WheelEdges,
    checked_duration,
    checked_rpm,
    spacing_errors,
    speed_frames,
)
from torsionlab.acquisition.sources import Source
from torsionlab.errors import ConfigError, SourceError

__all__ = ["ModalStandIn", "ResponseModel", "VirtualBench"]

#: Options a ``[[source]]`` of type ``virtual`` accepts (see the module documentation).
OPTIONS = frozenset(
    {
        "profile", "rpm_start", "rpm_stop", "rpm", "duration", "realtime", "block_s", "order",
        "modes", "static_amplitude_rad", "torque_mean", "torque_amplitude", "lever_m",
        "noise_rms", "tooth_error_deg", "butt_joint_deg", "missing_pulse_rate",
        "extra_pulse_rate", "can_period_s", "filler_frames_per_s", "send_to", "seed",
    }
)  # fmt: skip

_DOUBLE_TRIGGER_S = 2e-6


class ResponseModel(Protocol):
    """What the virtual bench asks of a response model (angles in rad, times in s)."""

    def vibration(self, station: str, theta_input: np.ndarray, rpm: np.ndarray) -> np.ndarray:
        """Torsional angle of ``station`` about its mean rotation, rad."""
        ...


@dataclass(frozen=True)
class Mode:
    """One mode of the stand-in: frequency, damping ratio, participation per station."""

    frequency_hz: float
    damping_ratio: float
    shape: Mapping[str, float] = field(default_factory=dict)


PAPER_BENCH_MODES = (Mode(35.0, 0.05), Mode(55.7, 0.04), Mode(88.3, 0.04))

#: The torque fluctuation at which ``static_amplitude_rad`` is given, N m (the paper's bench).
REFERENCE_TORQUE_NM = 100.0


@dataclass(frozen=True)
class ModalStandIn:
    """Superposed SDOF modes excited by one order of the input speed.

    Each mode responds with ``static_amplitude * shape[station] / |1 - r^2 + 2j zeta r|``
    and the matching phase lag, where ``r = order * rpm / 60 / frequency``; stations
    absent from a mode's shape take part with factor 1.
    """

    modes: tuple[Mode, ...] = PAPER_BENCH_MODES
    order: float = 2.0
    static_amplitude: float = 2e-4

    def vibration(self, station: str, theta_input: np.ndarray, rpm: np.ndarray) -> np.ndarray:
        """Torsional angle of ``station`` about its mean rotation, rad."""
        total = np.zeros_like(theta_input)
        for mode in self.modes:
            r = self.order * rpm / 60.0 / mode.frequency_hz
            response = 1.0 / (1.0 - r**2 + 2j * mode.damping_ratio * r)
            factor = mode.shape.get(station, 1.0) * self.static_amplitude
            total += (
                factor * np.abs(response) * np.sin(self.order * theta_input + np.angle(response))
            )
        return total


# -- limits (docs/bench-config.md, "Limits") ------------------------------------------------

#: Longest block a virtual bench computes at once, s.
MAX_BLOCK_S = 10.0
#: Most values (samples, edges or frames) one sensor gets in one block: 1e7, 80 MB of float64.
MAX_BLOCK_VALUES = 10_000_000
#: Shortest period of the speed/torque frame, s (100 000 frames/s, above a CAN FD bus's load).
MIN_CAN_PERIOD_S = 1e-5
#: Most filler frames per second (the same bus load).
MAX_FILLER_FRAMES_PER_S = 100_000.0
#: Highest excitation order of the stand-in and highest frequency of its modes, Hz.
MAX_ORDER = 1000.0
MAX_MODE_HZ = 1e6
#: Largest spacing error of a tooth, degrees (a tooth 10 degrees off is no wheel).
MAX_TOOTH_ERROR_DEG = 10.0


def _number(
    options: Mapping[str, Any],
    key: str,
    default: float,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    low_open: bool = False,
    unit: str = "",
) -> float:
    """A number option: finite and in ``[low, high]`` (``(low, high]`` with ``low_open``);
    errors name the option (``where=key``)."""
    value = options.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"must be a number, got {value!r}", where=key)
    if not math.isfinite(value):
        raise ConfigError(f"must be a finite number, got {value!r}", where=key)
    if value < low or value > high or (low_open and value == low):
        if low_open and high == math.inf and low == 0:
            raise ConfigError(f"must be positive, got {value!r}", where=key)
        left = "(" if low_open else "["
        span = f"{left}{low:g}, {high:g}]" + (f" {unit}" if unit else "")
        raise ConfigError(f"must be in {span}, got {value!r}", where=key)
    return float(value)


def _checked(check: Any, key: str, value: object) -> float:
    """``check(key, value)`` (a kinematics limit), its ValueError an error naming the option."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"must be a number, got {value!r}", where=key)
    try:
        return float(check(key, value))
    except ValueError as exc:
        raise ConfigError(str(exc), where=key) from None


def _option(options: Mapping[str, Any], key: str, default: Any, kind: type) -> Any:
    value = options.get(key, default)
    if value is None:
        return None
    if (isinstance(value, bool) and kind is not bool) or not isinstance(value, kind):
        raise ConfigError(f"must be {kind.__name__}, got {value!r}", where=key)
    return value


class VirtualBench(Source):
    """A simulated bench (see the module documentation for its options)."""

    type_name = "virtual"

    def __init__(
        self,
        config: SourceConfig,
        sensors: Sequence[SensorConfig],
        *,
        model: ResponseModel | None = None,
    ) -> None:
        super().__init__(config, sensors)
        o = config.options
        unknown = sorted(set(o) - OPTIONS)
        if unknown:
            raise ConfigError(
                f"unknown option {unknown[0]!r} of a virtual bench "
                f"(options: {', '.join(sorted(OPTIONS))})",
                where=config.where(),
            )
        try:
            self.profile = _option(o, "profile", "runup", str)
            if self.profile not in ("runup", "steady"):
                raise ConfigError(
                    f"must be 'runup' or 'steady', got {self.profile!r}", where="profile"
                )
            rpm_start = _checked(checked_rpm, "rpm_start", o.get("rpm_start", 1000.0))
            rpm_stop = _checked(checked_rpm, "rpm_stop", o.get("rpm_stop", 3500.0))
            rpm_steady = _checked(checked_rpm, "rpm", o.get("rpm", 1500.0))
            default_duration = 60.0 if self.profile == "runup" else None
            duration = o.get("duration", default_duration)
            self.duration = (
                None if duration is None else _checked(checked_duration, "duration", duration)
            )
            self.realtime = bool(_option(o, "realtime", True, bool))
            self.block_s = _number(o, "block_s", 0.1, low=0, high=MAX_BLOCK_S, low_open=True)
            self.torque_mean, self.torque_amplitude = (
                _number(o, key, default, low=-MAX_TORQUE_NM, high=MAX_TORQUE_NM, unit="N m")
                for key, default in (("torque_mean", 150.0), ("torque_amplitude", 100.0))
            )
            self.lever = _number(o, "lever_m", 0.05, low=0, high=MAX_RADIUS_M, low_open=True)
            self.noise = _number(o, "noise_rms", 0.02, low=0)
            tooth = _number(o, "tooth_error_deg", 0.0, low=0, high=MAX_TOOTH_ERROR_DEG)
            butt = _number(
                o, "butt_joint_deg", 0.0, low=-MAX_TOOTH_ERROR_DEG, high=MAX_TOOTH_ERROR_DEG
            )
            self.tooth_error, self.butt_joint = np.deg2rad(tooth), np.deg2rad(butt)
            self.missing_rate = _number(o, "missing_pulse_rate", 0.0, low=0, high=1)
            self.extra_rate = _number(o, "extra_pulse_rate", 0.0, low=0, high=1)
            self.can_period = _number(
                o, "can_period_s", 0.01, low=MIN_CAN_PERIOD_S, high=MAX_BLOCK_S, unit="s"
            )
            self.filler_rate = _number(
                o, "filler_frames_per_s", 0, low=0, high=MAX_FILLER_FRAMES_PER_S
            )
            self.send_to = _option(o, "send_to", None, dict)
            seed = o.get("seed", 0)
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise ConfigError(f"must be an integer >= 0, got {seed!r}", where="seed")
            order = _number(o, "order", 2.0, low=0, high=MAX_ORDER, low_open=True)
            static = _number(o, "static_amplitude_rad", 2e-4, low=0, high=1, unit="rad")
            modes = tuple(_mode(m) for m in _option(o, "modes", [], list)) or PAPER_BENCH_MODES
        except ConfigError as exc:
            raise ConfigError(exc.message, where=config.where(exc.where or "")) from None
        if self.profile == "runup" and self.duration is None:
            raise ConfigError("a run-up needs a duration", where=config.where("duration"))
        try:
            if self.duration is None or self.profile == "steady":
                self.ramp = SpeedRamp.steady(rpm_steady)
            else:
                self.ramp = SpeedRamp(
                    rpm_start=rpm_start, rpm_stop=rpm_stop, duration=self.duration
                )
        except ValueError as exc:
            raise ConfigError(str(exc), where=config.where()) from None
        self._check_block_sizes(config)
        # a linear stand-in: its response scales with the torque fluctuation that drives it
        scaled = static * abs(self.torque_amplitude) / REFERENCE_TORQUE_NM
        self.model: ResponseModel = model or ModalStandIn(modes, order, scaled)
        self.rng = np.random.default_rng(seed)
        self._wheels = {
            s.name: WheelEdges(
                s.spec.ppr,
                spacing_errors=spacing_errors(
                    s.spec.ppr,
                    sd_rad=self.tooth_error,
                    butt_joint_rad=self.butt_joint,
                    rng=self.rng,
                ),
                missing_teeth=s.spec.missing_teeth,
            )
            for s in self.sensors
            if isinstance(s.spec, EncoderChannel)
        }
        self._block = 0
        self._wall_start = 0.0
        self._can_count = 0
        self._bus: Any = None

    def _check_block_sizes(self, config: SourceConfig) -> None:
        """Refuse blocks of more than :data:`MAX_BLOCK_VALUES` samples or edges per sensor
        (before anything is allocated), naming ``block_s``."""
        fastest = max(self.ramp.rpm_start, self.ramp.rpm_stop) / 60.0  # rev/s of the input
        # CAN frames need no check: their period and filler rate bound them to 2e6 a block
        for sensor in self.sensors:
            spec = sensor.spec
            if sensor.fs is not None:
                values, what = sensor.fs * self.block_s, f"samples (fs {sensor.fs:g} Hz)"
            elif isinstance(spec, EncoderChannel):
                edges_per_s = spec.ppr * spec.speed_ratio * fastest * (1 + self.extra_rate)
                values = edges_per_s * self.block_s
                what = f"edges (ppr {spec.ppr} at {fastest * 60 * spec.speed_ratio:g} rpm)"
            else:
                continue
            if values > MAX_BLOCK_VALUES:
                raise ConfigError(
                    f"gives sensor {sensor.name!r} {values:.3g} {what} per block, more than "
                    f"{MAX_BLOCK_VALUES:.0e}: shorten the blocks",
                    where=config.where("block_s"),
                )

    # -- kinematics ----------------------------------------------------------------------

    def station_angle(self, station: str, ratio: float, t: np.ndarray) -> np.ndarray:
        """Angle of a station's shaft (rad): mean rotation plus the model's vibration."""
        theta = self.ramp.angle(t)
        return ratio * theta + self.model.vibration(station, theta, self.ramp.rpm(t))

    def input_torque(self, t: np.ndarray) -> np.ndarray:
        """Input torque T_m + T_d2 cos(2 theta), N m."""
        return self.torque_mean + self.torque_amplitude * np.cos(2 * self.ramp.angle(t))

    # -- blocks --------------------------------------------------------------------------

    @property
    def finite(self) -> bool:
        return self.duration is not None

    @property
    def finished(self) -> bool:
        return self.duration is not None and self._block * self.block_s >= self.duration - 1e-12

    def _start(self) -> None:
        self._wall_start = time.monotonic()
        if self.send_to is not None:
            import can

            try:
                self._bus = can.Bus(**self.send_to)
            except (can.CanError, OSError, ValueError, ImportError, TypeError) as exc:
                raise SourceError(
                    f"cannot open the CAN bus to send on: {exc}",
                    where=f"source {self.name!r}.send_to",
                ) from None

    def _stop(self) -> None:
        if self._bus is not None:
            self._bus.shutdown()

    def _read_blocks(self, timeout: float) -> list[Block]:
        if self.finished:
            time.sleep(min(timeout, 0.05))
            return []
        t0 = self._block * self.block_s
        t1 = (self._block + 1) * self.block_s  # the same float as the next block's t0
        if self.duration is not None:
            t1 = min(t1, self.duration)
        if self.realtime:
            wait = self._wall_start + t1 - time.monotonic()
            if wait > timeout:
                time.sleep(timeout)
                return []
            if wait > 0:
                time.sleep(wait)
        self._block += 1
        blocks: list[Block] = []
        for sensor in self.sensors:
            blocks.extend(self._sensor_blocks(sensor, t0, t1))
        frames = self._frames(t0, t1)
        if self._bus is not None:
            self._send(frames)
        else:
            blocks.extend(FrameBlock(s.name, frames) for s in self.sensors if s.kind == "can")
        return blocks

    def _sensor_blocks(self, sensor: SensorConfig, t0: float, t1: float) -> list[Block]:
        spec = sensor.spec
        if isinstance(spec, EncoderChannel) and sensor.kind == "encoder":
            return [self._edges(sensor.name, spec, t0, t1)]
        if sensor.kind == "tacho":
            assert isinstance(spec, EncoderChannel) and sensor.fs is not None
            return [self._pulse_train(sensor.name, spec, sensor.fs, t0, t1)]
        if isinstance(spec, SampledChannel):
            return [self._samples(spec, t0, t1)]
        return []

    def _sample_times(self, fs: float, t0: float, t1: float) -> np.ndarray:
        first, last = int(np.ceil(t0 * fs - 1e-9)), int(np.ceil(t1 * fs - 1e-9))
        return np.arange(first, last) / fs

    def _edges(self, name: str, spec: EncoderChannel, t0: float, t1: float) -> EdgeBlock:
        """Edges of the teeth passing in [t0, t1): each tooth count is used exactly once."""
        t = np.arange(t0, t1 + 2 * FINE_DT_S, FINE_DT_S)
        angle = self.station_angle(spec.station, spec.speed_ratio, t)
        times, keep = self._wheels[name].next_edges(angle, t, t_stop=t1)
        if self.missing_rate:
            keep &= self.rng.random(keep.size) >= self.missing_rate
        times = times[keep]
        if self.extra_rate:
            doubled = times[self.rng.random(times.size) < self.extra_rate] + _DOUBLE_TRIGGER_S
            times = np.sort(np.concatenate([times, doubled]))
        if spec.timebase_hz is None:
            return EdgeBlock(name, times)
        ticks = np.floor(times * spec.timebase_hz).astype(np.int64) + spec.tick_offset
        return EdgeBlock(name, ticks, timebase_hz=spec.timebase_hz, tick_offset=spec.tick_offset)

    def _pulse_train(
        self, name: str, spec: EncoderChannel, fs: float, t0: float, t1: float
    ) -> SampledBlock:
        t = self._sample_times(fs, t0, t1)
        phase = spec.ppr * self.station_angle(spec.station, spec.speed_ratio, t)
        volts = 2.5 + 2.5 * np.tanh(4.0 * np.sin(phase)) + self.rng.normal(0.0, self.noise, t.size)
        return SampledBlock(name, float(t[0]) if t.size else t0, fs, volts)

    def _samples(self, spec: SampledChannel, t0: float, t1: float) -> SampledBlock:
        t = self._sample_times(spec.fs, t0, t1)
        theta = self.ramp.angle(t)
        rpm = self.ramp.rpm(t)
        if spec.quantity == "acceleration":
            omega = getattr(self.model, "order", 2.0) * 2 * np.pi * rpm / 60.0
            values = -self.lever * omega**2 * self.model.vibration(spec.station, theta, rpm)
        elif spec.quantity == "torque":
            values = self.input_torque(t)
        elif spec.quantity == "angular_velocity":
            values = 2 * np.pi * rpm / 60.0
        else:
            values = np.zeros_like(t)
        values = values + self.rng.normal(0.0, self.noise, t.size)
        return SampledBlock(spec.name, float(t[0]) if t.size else t0, spec.fs, values)

    def _frames(self, t0: float, t1: float) -> np.ndarray:
        first, last = (
            int(np.ceil(t0 / self.can_period - 1e-9)),
            int(np.ceil(t1 / self.can_period - 1e-9)),
        )
        t = np.arange(first, last) * self.can_period
        speed = speed_frames(t, self.ramp.rpm(t), self.input_torque(t))
        if not self.filler_rate:
            return speed
        n = round((t1 - t0) * self.filler_rate)
        t_fill = np.sort(self.rng.uniform(t0, t1, n))
        ids = 0x200 + self.rng.integers(0, 32, n)
        payloads = [bytes(p) for p in self.rng.integers(0, 256, (n, 8), dtype=np.uint8)]
        filler = make_frames(t_fill, ids, payloads)
        frames = np.concatenate([speed, filler])
        return frames[np.argsort(frames["timestamp"], kind="stable")]

    def _send(self, frames: np.ndarray) -> None:
        import can

        for frame in frames:
            message = can.Message(
                timestamp=float(frame["timestamp"]),
                arbitration_id=int(frame["arbitration_id"]),
                is_extended_id=bool(frame["is_extended"]),
                data=frame["data"][: frame["dlc"]].tobytes(),
            )
            self._bus.send(message)


def _mode(value: object) -> Mode:
    if not isinstance(value, dict) or "frequency_hz" not in value:
        raise ConfigError(f"each mode needs frequency_hz, got {value!r}", where="modes")
    unknown = set(value) - {"frequency_hz", "damping_ratio", "shape"}
    if unknown:
        raise ConfigError(f"unknown key {sorted(unknown)[0]!r} in a mode", where="modes")
    shape = value.get("shape", {})
    if not isinstance(shape, dict):
        raise ConfigError(
            f"shape must be a table of station = factor, got {shape!r}", where="modes"
        )
    try:
        frequency = _number(value, "frequency_hz", 0, low=0, high=MAX_MODE_HZ, low_open=True)
        damping = _number(value, "damping_ratio", 0.05, low=0, high=10, low_open=True)
        factors = {str(station): _number(shape, station, 0) for station in shape}
    except ConfigError as exc:
        raise ConfigError(f"{exc.where} {exc.message}", where="modes") from None
    return Mode(frequency, damping, factors)
