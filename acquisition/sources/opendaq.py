"""openDAQ devices live: any device the openDAQ SDK opens by a connection string.

The `openDAQ <https://opendaq.com>`_ SDK (``pip install 'torsionlab[daq]'``) opens its
bundled reference devices (``daqref://device0``), its simulator (``daq.simulator://...``) and
hardware or other openDAQ instances over the network (``daq.nd://HOST`` native protocol,
``daq.opcua://HOST``). Options of a ``[[source]]`` with ``type = "opendaq"``:

================== ========== =====================================================
option             default    meaning
================== ========== =====================================================
connection         required   the device's connection string
sample_rate        none       Hz: set the device's sample rate property
                              (``GlobalSampleRate`` or ``SampleRate``); refused for a
                              device that has neither
properties         {}         device property values to set: ``{ Name = value }``; a
                              selection takes its index or its text
                              (``Waveform = "Rect"``)
channel_properties {}         the same per channel: ``{ RefCh1 = { Frequency = 20.0 } }``
open_timeout_s     10.0       seconds the device gets to open
stall_timeout_s    5.0        seconds a sampled signal may deliver nothing before the
                              recording stops with an error
clock              "device"   ``"device"``: times from the device's clock and its
                              origin; ``"host"``: the first sample of each clock at the
                              wall time of the first read
================== ========== =====================================================

Each sensor it feeds binds ``live = { source = "daq", channel = "RefCh0" }``: a channel's
name (its first signal with a time domain is read), or a signal's name, local id, global id
or the end of one (``"RefFBModuleTrigger_1/Sig/output"``).

Every signal is read by its own ``opendaq.StreamReader`` (values as float64, int64 for counts
and ticks; the domain as int64 ticks; ``ReadTimeoutType.Any``; events not skipped, so that a
changed descriptor is seen); a read waits at most the recorder's timeout, on one reader only.
What a sensor gets:

* ``accelerometer``, ``analog``, ``tacho``: a signal on a linear time domain (rule
  ``start + delta * i`` ticks) becomes :class:`~torsionlab.acquisition.blocks.SampledBlock`
  s; its sample rate is ``1 / (delta * tick_resolution)`` and must equal the sensor's
  ``fs``, its unit (the value descriptor's symbol) the sensor's ``unit`` (tachos keep no
  unit to compare).
* ``encoder`` (counters; **not tested against hardware**, only through the reference
  trigger function block and constructed arrays): a signal on an explicit time domain is
  one edge per sample at its domain tick (values 0/1, as the reference trigger block's,
  are levels: ``edge`` keeps rising, falling or both); a signal on a linear domain holds
  cumulative counts (the edges counted between two samples spread evenly over the
  interval, a count that falls wraps at the value range or restarts from 0); a signal
  without a domain whose values are times (unit ``s``: a domain signal itself) holds the
  edge times. With ``timebase_hz`` edges are written as the device's ticks, which must
  tick at that rate.

Times: a tick is ``tick_resolution`` s after the domain's origin (ISO 8601, usually the
Unix epoch), so run time is ``(tick - origin_tick) * tick_resolution`` with ``origin_tick``
the tick at the recording's ``origin_epoch`` (exact integers, no rounding in between). A
domain without an origin, or ``clock = "host"``, anchors its first tick at the wall time of
the first read. A device clock more than :data:`MAX_CLOCK_OFFSET_S` off the computer's is
refused (synchronise it, or use ``clock = "host"``).

Refused in one line naming the source and the field: a missing ``opendaq`` package, unknown
options, an unknown connection prefix, a device that does not open within
``open_timeout_s``, an unknown or read-only property, a value the device refuses or
changes (a clamped sample rate), a channel or signal the device does not have (the ones it
has are listed), a sample rate, unit or counter timebase other than the sensor's, and
samples that are not numbers. During the recording a lost connection (a network device's
status leaves ``Connected``), a sampled signal silent for ``stall_timeout_s`` or a
descriptor the device changes (another rate or unit) stop it with a
:class:`~torsionlab.errors.SourceError`; what arrived until then is kept. :meth:`~Source.stop`
removes the device from the openDAQ instance, within :data:`RELEASE_TIMEOUT_S`.

openDAQ's own log is switched off; the OPC UA client library under ``daq.opcua://`` prints
its connection messages on stdout whatever the log level (prefer ``daq.nd://``).
"""

from __future__ import annotations

import contextlib
import importlib
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from fractions import Fraction
from typing import Any

import numpy as np

from torsionlab._tablecheck import TableChecker
from torsionlab.acquisition.benchconfig import SensorConfig, SourceConfig
from torsionlab.acquisition.blocks import Block, EdgeBlock, SampledBlock
from torsionlab.acquisition.channels import MAX_FS_HZ, EncoderChannel, SampledChannel, at_most
from torsionlab.acquisition.sources import Source, call_within
from torsionlab.errors import ConfigError, SourceError

__all__ = [
    "MAX_CLOCK_OFFSET_S",
    "MAX_EDGES_PER_READ",
    "MISSING_PACKAGE",
    "OPEN_TIMEOUT_S",
    "OPTIONS",
    "RELEASE_TIMEOUT_S",
    "SAMPLE_RATE_PROPERTIES",
    "STALL_TIMEOUT_S",
    "OpenDaqSource",
    "SignalLayout",
    "TickClock",
    "edges_from_counts",
    "level_edges",
    "origin_posix",
    "signal_layout",
]

#: The options of a ``[[source]]`` with ``type = "opendaq"``.
OPTIONS = frozenset(
    {
        "connection",
        "sample_rate",
        "properties",
        "channel_properties",
        "open_timeout_s",
        "stall_timeout_s",
        "clock",
    }
)
#: Seconds a device gets to open, unless ``open_timeout_s`` says otherwise.
OPEN_TIMEOUT_S = 10.0
#: Seconds a sampled signal may stay silent, unless ``stall_timeout_s`` says otherwise.
STALL_TIMEOUT_S = 5.0
#: Seconds removing the device from the instance gets when the source stops.
RELEASE_TIMEOUT_S = 5.0
#: Largest ``open_timeout_s`` and ``stall_timeout_s``, s.
MAX_TIMEOUT_S = 600.0
#: Largest difference between a device's clock and the computer's, s.
MAX_CLOCK_OFFSET_S = 60.0
#: Most edges one read of a counter may give (a larger jump is a broken counter).
MAX_EDGES_PER_READ = 10_000_000
#: Device properties ``sample_rate`` sets, the first the device has.
SAMPLE_RATE_PROPERTIES = ("GlobalSampleRate", "SampleRate")
#: The one line a missing SDK gives.
MISSING_PACKAGE = "the openDAQ source needs the opendaq package: pip install 'torsionlab[daq]'"

_SAMPLED_KINDS = ("accelerometer", "analog", "tacho")
_NUMERIC_TYPES = frozenset(
    {"Int8", "Int16", "Int32", "Int64", "UInt8", "UInt16", "UInt32", "UInt64"}
    | {"Float32", "Float64"}
)
_INTEGER_TYPES = frozenset(t for t in _NUMERIC_TYPES if "Int" in t)
_TIME_UNITS = frozenset({"s"})
_WAIT_CHUNK = 65536  # samples one waiting read may return
_READS_PER_CALL = 64  # reads of one signal in one call at most (between events)
_DESCRIPTOR_CHANGED = "DATA_DESCRIPTOR_CHANGED"


def origin_posix(origin: str) -> float | None:
    """POSIX time in s of an openDAQ domain origin (ISO 8601 text), None when there is none.

    A time without a zone is UTC; text that is not ISO 8601 counts as no origin.

    Examples
    --------
    >>> origin_posix("1970-01-01T00:00:00Z")
    0.0
    >>> origin_posix("2024-01-01T01:00:00+01:00")
    1704067200.0
    >>> origin_posix("") is None, origin_posix("power-on") is None
    (True, True)
    """
    text = origin.strip()
    if not text:
        return None
    try:
        moment = datetime.fromisoformat(text)
    except ValueError:
        return None
    if moment.tzinfo is None:
        moment = moment.replace(tzinfo=UTC)
    return moment.timestamp()


@dataclass(frozen=True)
class TickClock:
    """A device clock in run time: ``t = (tick - origin_tick) * resolution`` s.

    Parameters
    ----------
    resolution : Fraction
        Seconds per tick.
    origin_tick : int or float
        The tick at run time 0 (float for clocks whose "ticks" are seconds).

    Examples
    --------
    >>> from fractions import Fraction
    >>> clock = TickClock.from_origin(Fraction(1, 10**6), device_origin=0.0, run_origin=1000.5)
    >>> clock.origin_tick, clock.rate_hz
    (1000500000, 1000000.0)
    >>> clock.seconds(np.array([1_000_500_000, 1_000_750_000]))
    array([0.  , 0.25])
    >>> TickClock.anchored(Fraction(1, 1000), 77, at=0.5).seconds(np.array([77, 78]))
    array([0.5  , 0.501])
    """

    resolution: Fraction
    origin_tick: int | float

    @classmethod
    def from_origin(
        cls, resolution: Fraction, *, device_origin: float, run_origin: float
    ) -> TickClock:
        """The clock whose tick 0 is at POSIX time ``device_origin``, for a run starting at
        POSIX time ``run_origin`` (s)."""
        return cls(resolution, round((Fraction(run_origin) - Fraction(device_origin)) / resolution))

    @classmethod
    def anchored(cls, resolution: Fraction, first_tick: float, *, at: float) -> TickClock:
        """The clock whose tick ``first_tick`` is at run time ``at`` s."""
        if isinstance(first_tick, int):
            return cls(resolution, first_tick - round(Fraction(at) / resolution))
        return cls(resolution, first_tick - at / float(resolution))

    @property
    def rate_hz(self) -> float:
        """Ticks per second."""
        return float(1 / self.resolution)

    def run_ticks(self, ticks: np.ndarray) -> np.ndarray:
        """Ticks since run time 0 (int64 for integer ticks)."""
        return np.asarray(ticks) - self.origin_tick

    def seconds(self, ticks: np.ndarray) -> np.ndarray:
        """Run times of ``ticks`` in s (float64)."""
        return self.run_ticks(ticks) * float(self.resolution)


def edges_from_counts(
    ticks: np.ndarray,
    counts: np.ndarray,
    previous: tuple[int, int] | None = None,
    modulus: int | None = None,
) -> tuple[np.ndarray, tuple[int, int] | None]:
    """Edge ticks of a sampled edge counter.

    The edges counted between two samples are spread evenly over the interval between them,
    the last at the later sample; the first sample of a stream (``previous`` None) only sets
    the count. A count that falls wraps at ``modulus`` or, without one, restarts from 0.

    Parameters
    ----------
    ticks : numpy.ndarray
        Domain ticks of the samples (integers, increasing).
    counts : numpy.ndarray
        The counter's value at each sample.
    previous : (int, int), optional
        Tick and count of the sample before ``ticks[0]`` (what the last call returned).
    modulus : int, optional
        The counter's range (``2**32`` for a 32-bit counter).

    Returns
    -------
    (numpy.ndarray, (int, int) or None)
        The edge ticks (int64) and the last sample's tick and count, for the next call.

    Raises
    ------
    ValueError
        If the counts jump by more than :data:`MAX_EDGES_PER_READ`.

    Examples
    --------
    >>> edges, last = edges_from_counts(np.array([0, 10, 20]), np.array([5, 6, 8]))
    >>> edges.tolist(), last
    ([10, 15, 20], (20, 8))
    >>> edges_from_counts(np.array([30]), np.array([1]), previous=(20, 65535), modulus=65536)[0]
    array([25, 30])
    """
    ticks = np.asarray(ticks, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    if ticks.size == 0:
        return np.empty(0, np.int64), previous
    if previous is not None:
        ticks_all = np.concatenate([np.array([previous[0]], np.int64), ticks])
        counts_all = np.concatenate([np.array([previous[1]], np.int64), counts])
    else:
        ticks_all, counts_all = ticks, counts
    steps = np.diff(counts_all)
    if modulus:
        steps %= modulus
    else:
        steps = np.where(steps < 0, np.maximum(counts_all[1:], 0), steps)
    total = int(steps.sum())
    if total > MAX_EDGES_PER_READ:
        raise ValueError(
            f"the counter jumped by {total} edges in {ticks.size} samples "
            f"(more than {MAX_EDGES_PER_READ}): not an edge counter, or it was reset"
        )
    interval = np.repeat(np.arange(steps.size), steps)
    within = np.arange(total) - np.repeat(np.cumsum(steps) - steps, steps) + 1
    start = ticks_all[:-1][interval]
    span = np.diff(ticks_all)[interval]
    edges = start + span * within // steps[interval]
    return edges, (int(ticks[-1]), int(counts[-1]))


def level_edges(ticks: np.ndarray, levels: np.ndarray, edge: str) -> np.ndarray:
    """The event ticks an encoder's ``edge`` keeps: ``rising`` (level not 0), ``falling``
    (level 0) or ``both``.

    Examples
    --------
    >>> level_edges(np.array([5, 9, 14]), np.array([1.0, 0.0, 1.0]), "rising").tolist()
    [5, 14]
    >>> level_edges(np.array([5, 9, 14]), np.array([1.0, 0.0, 1.0]), "falling").tolist()
    [9]
    """
    if edge == "both":
        return np.asarray(ticks)
    levels = np.asarray(levels)
    keep = levels != 0 if edge == "rising" else levels == 0
    return np.asarray(ticks)[keep]


@dataclass(frozen=True)
class SignalLayout:
    """What a bound signal delivers, from its descriptors (compared again when they change).

    ``kind`` is ``"samples"`` (linear domain, for sampled sensors), ``"counts"`` (linear
    domain, an edge counter), ``"events"`` (explicit domain, one edge a sample) or
    ``"times"`` (no domain, values are edge times).
    """

    kind: str
    sample_type: str
    unit: str
    #: Seconds per tick of the clock its times are on (None: the values are seconds).
    resolution: Fraction | None
    #: The clock's origin (ISO 8601, empty when it has none).
    origin: str
    #: Ticks between samples (linear domains).
    delta: int | None = None
    #: Events whose values are levels 0/1.
    levels: bool = False
    #: A counter's range (its wrap).
    modulus: int | None = None

    @property
    def fs(self) -> float | None:
        """Sample rate of a linear domain, Hz."""
        if self.delta is None or self.resolution is None:
            return None
        return float(1 / (self.delta * self.resolution))

    def differences(self, other: SignalLayout) -> str:
        """What differs from ``other``, for the error of a descriptor changed mid-run."""
        said = []
        if self.fs != other.fs:
            said.append(f"sample rate {self.fs or 0:g} Hz -> {other.fs or 0:g} Hz")
        if self.unit != other.unit:
            said.append(f"unit {self.unit!r} -> {other.unit!r}")
        if self.sample_type != other.sample_type:
            said.append(f"sample type {self.sample_type} -> {other.sample_type}")
        return "; ".join(said) or f"{self} -> {other}"


def _resolution(descriptor: Any) -> Fraction | None:
    ratio = descriptor.tick_resolution
    if ratio is None or not int(ratio.numerator) or not int(ratio.denominator):
        return None
    return Fraction(int(ratio.numerator), int(ratio.denominator))


def _unit(descriptor: Any) -> str:
    unit = descriptor.unit
    return str(unit.symbol) if unit is not None and unit.symbol is not None else ""


def _value_range(descriptor: Any) -> tuple[float, float] | None:
    span = descriptor.value_range
    if span is None:
        return None
    return float(span.low_value), float(span.high_value)


def signal_layout(kind: str, value: Any, domain: Any | None) -> SignalLayout:
    """The layout of a signal from its value and domain descriptors, for a sensor ``kind``.

    Raises
    ------
    ValueError
        Saying what the signal is not (its sentence starts with a verb: "holds Struct
        samples, not numbers").
    """
    sample_type = str(value.sample_type.name)
    if sample_type not in _NUMERIC_TYPES:
        raise ValueError(f"holds {sample_type} samples, not numbers")
    if len(list(value.dimensions)):
        raise ValueError("holds an array a sample (a spectrum?), not one number")
    unit = _unit(value)
    if kind in _SAMPLED_KINDS or (domain is not None and unit not in _TIME_UNITS):
        if domain is None:
            raise ValueError("has no time domain")
        resolution = _resolution(domain)
        if resolution is None:
            raise ValueError("has a time domain without a tick resolution")
        rule = domain.rule
        rule_type = str(rule.type.name)
        origin = str(domain.origin or "")
        if kind in _SAMPLED_KINDS:
            if rule_type != "Linear":
                raise ValueError(f"is not sampled at a constant rate (its domain is {rule_type})")
            delta = int(rule.parameters["delta"])
            return SignalLayout("samples", sample_type, unit, resolution, origin, delta=delta)
        span = _value_range(value)
        if rule_type == "Linear":
            modulus = None
            if span is not None and sample_type in _INTEGER_TYPES and span[0] == 0:
                modulus = int(span[1]) + 1
            delta = int(rule.parameters["delta"])
            return SignalLayout(
                "counts", sample_type, unit, resolution, origin, delta=delta, modulus=modulus
            )
        return SignalLayout(
            "events", sample_type, unit, resolution, origin, levels=span == (0.0, 1.0)
        )
    if domain is not None:
        raise ValueError(f"gives values in {unit!r} on a time domain (periods?), not edges")
    if unit not in _TIME_UNITS:
        raise ValueError(f"has no time domain and its values are in {unit!r}, not in s")
    return SignalLayout("times", sample_type, unit, _resolution(value), str(value.origin or ""))


def _opendaq(where: str) -> Any:
    """The opendaq package, or the one-line error that it is missing."""
    try:  # by name: type checkers do not read the SDK's stubs (they do not parse)
        return importlib.import_module("opendaq")
    except ImportError:
        raise SourceError(MISSING_PACKAGE, where=where) from None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


@dataclass
class _Stream:
    """One bound signal: its sensor, reader, layout and what the last read left."""

    sensor: SensorConfig
    label: str  # "channel 'RefCh0'" or "signal '.../AI0'"
    signal: Any
    reader: Any
    layout: SignalLayout
    value_descriptor: Any
    domain_descriptor: Any
    last_data: float = field(default_factory=time.monotonic)
    last_count: tuple[int, int] | None = None

    @property
    def periodic(self) -> bool:
        """True for signals that deliver all the time (linear domains)."""
        return self.layout.kind in ("samples", "counts")


class OpenDaqSource(Source):
    """An openDAQ device (see the module documentation for its options)."""

    type_name = "opendaq"

    def __init__(self, config: SourceConfig, sensors: Sequence[SensorConfig]) -> None:
        super().__init__(config, sensors)
        self._daq = _opendaq(config.where())
        check = TableChecker(config.origin)
        where = f"source {self.name!r}"
        options = dict(config.options)
        check.keys(options, set(OPTIONS), where)
        self.connection = check.string(options, "connection", where).strip()
        if not self.connection:
            raise check.fail(f"{where}.connection", "must name a device (daqref://device0)")
        self.sample_rate = check.number(options, "sample_rate", where)
        if self.sample_rate is not None:
            try:
                at_most("sample_rate", self.sample_rate, MAX_FS_HZ, "Hz")
            except ValueError as exc:
                raise check.fail(f"{where}.sample_rate", str(exc)) from None
        self.open_timeout_s = self._timeout(check, options, "open_timeout_s", OPEN_TIMEOUT_S)
        self.stall_timeout_s = self._timeout(check, options, "stall_timeout_s", STALL_TIMEOUT_S)
        self.clock = check.string(options, "clock", where, "device")
        if self.clock not in ("device", "host"):
            raise check.fail(f"{where}.clock", f"must be 'device' or 'host', got {self.clock!r}")
        self.properties = self._scalars(check, options.get("properties", {}), f"{where}.properties")
        channel_tables = check.table(
            options.get("channel_properties", {}), f"{where}.channel_properties"
        )
        self.channel_properties = {
            channel: self._scalars(check, values, f"{where}.channel_properties.{channel}")
            for channel, values in channel_tables.items()
        }
        for sensor in self.sensors:
            if sensor.kind not in (*_SAMPLED_KINDS, "encoder"):
                raise check.fail(
                    f"sensor {sensor.name!r}.live",
                    f"an openDAQ source feeds encoders, tachos, accelerometers and analog "
                    f"sensors, not a {sensor.kind} sensor",
                )
            if sensor.live is None or not sensor.live.channel:
                raise check.fail(
                    f"sensor {sensor.name!r}.live.channel",
                    f"is required: the device's channel or signal "
                    f'(live = {{ source = "{self.name}", channel = "RefCh0" }})',
                )
        self._instance: Any = None
        self._device: Any = None
        self._streams: list[_Stream] = []
        self._clocks: dict[tuple[Fraction | None, str], TickClock] = {}

    def _timeout(
        self, check: TableChecker, options: Mapping[str, Any], key: str, default: float
    ) -> float:
        where = f"source {self.name!r}"
        value = check.number(options, key, where, positive=True)
        value = default if value is None else value
        if value > MAX_TIMEOUT_S:
            raise check.fail(
                f"{where}.{key}", f"must be at most {MAX_TIMEOUT_S:g} s, got {value:g}"
            )
        return value

    @staticmethod
    def _scalars(check: TableChecker, value: object, field_name: str) -> dict[str, Any]:
        table = check.table(value, field_name)
        for name, item in table.items():
            if not isinstance(item, bool | int | float | str):
                raise check.fail(
                    f"{field_name}.{name}", f"must be a number, true/false or text, got {item!r}"
                )
        return table

    # -- state ------------------------------------------------------------------------------

    @property
    def instance(self) -> Any:
        """The openDAQ instance while the source runs, else None."""
        return self._instance

    @property
    def device(self) -> Any:
        """The opened openDAQ device while the source runs, else None."""
        return self._device

    def _where(self, key: str = "") -> str:
        return self.config.where(key)

    def _sensor_where(self, sensor: SensorConfig, key: str) -> str:
        return f"{self.config.origin}: sensor {sensor.name!r}.{key}, source {self.name!r}"

    # -- opening ------------------------------------------------------------------------------

    def _start(self) -> None:
        daq = self._daq
        try:
            builder = daq.InstanceBuilder()  # the package's own: its modules' folder set
            builder.global_log_level = daq.LogLevel.Off
            self._instance = daq.InstanceFromBuilder(builder)
        except RuntimeError as exc:
            raise SourceError(
                f"cannot start openDAQ: {_one_line(exc)}", where=self._where()
            ) from None
        try:
            self._device = self._open_device()
            self._configure()
            self._streams = sorted(
                (self._bind(sensor) for sensor in self.sensors),
                key=lambda stream: not stream.periodic,  # wait on one that delivers for sure
            )
        except BaseException:
            self._release()
            raise

    def _open_device(self) -> Any:
        instance, connection = self._instance, self.connection
        where = self._where("connection")
        prefixes = sorted(
            {str(getattr(t, "Prefix", "")) for t in instance.available_device_types.values()} - {""}
        )
        prefix = connection.split("://", 1)[0] if "://" in connection else ""
        if prefix not in prefixes:
            known = ", ".join(f"{p}://" for p in prefixes)
            raise ConfigError(
                f"unknown kind of connection {connection!r} (openDAQ opens: {known})", where=where
            )

        def release_late(device: Any) -> None:
            instance.remove_device(device)

        try:
            return call_within(
                self.open_timeout_s, lambda: instance.add_device(connection), release_late
            )
        except TimeoutError:
            raise SourceError(
                f"cannot open the openDAQ device {connection!r}: no answer within "
                f"{self.open_timeout_s:g} s",
                where=where,
            ) from None
        except RuntimeError as exc:
            raise SourceError(
                f"cannot open the openDAQ device {connection!r}: nothing there answers, or it "
                f"refused ({_one_line(exc)})",
                where=where,
            ) from None

    def _configure(self) -> None:
        device = self._device
        for name, value in self.properties.items():
            self._set_property(device, name, value, "the device", self._where(f"properties.{name}"))
        if self.sample_rate is not None:
            self._set_sample_rate(self.sample_rate)
        for channel_name, values in self.channel_properties.items():
            where = self._where(f"channel_properties.{channel_name}")
            matches = [c for c in device.channels_recursive if channel_name in _names(c)]
            if len(matches) != 1:
                raise ConfigError(self._not_found(channel_name, len(matches)), where=where)
            for name, value in values.items():
                what = f"channel {channel_name!r}"
                self._set_property(matches[0], name, value, what, f"{where}.{name}")

    def _set_sample_rate(self, rate: float) -> None:
        device, where = self._device, self._where("sample_rate")
        names = [n for n in SAMPLE_RATE_PROPERTIES if device.has_property(n)]
        if not names:
            raise ConfigError(
                f"the device has no sample rate property ({' or '.join(SAMPLE_RATE_PROPERTIES)}):"
                " leave sample_rate out and give each sensor the device's rate as fs",
                where=where,
            )
        prop = device.get_property(names[0])
        value: float | int = rate
        if prop.value_type == self._daq.CoreType.ctInt:
            if not float(rate).is_integer():
                raise ConfigError(
                    f"the device takes whole Hz ({names[0]}), got {rate:g}", where=where
                )
            value = int(rate)
        self._set_property(device, names[0], value, "the device", where)

    def _set_property(self, owner: Any, name: str, value: Any, what: str, where: str) -> None:
        if not owner.has_property(name):
            known = ", ".join(str(p.name) for p in owner.visible_properties)
            raise ConfigError(f"{what} has no property {name!r} (it has: {known})", where=where)
        prop = owner.get_property(name)
        if prop.read_only:
            raise ConfigError(f"{name} is read-only on {what}", where=where)
        try:
            wanted = self._property_value(prop, value)
        except ValueError as exc:
            raise ConfigError(f"{name} {exc}", where=where) from None
        try:
            owner.set_property_value(name, wanted)
        except RuntimeError as exc:
            raise ConfigError(
                f"{what} refused {name} = {value!r} ({_one_line(exc)})", where=where
            ) from None
        actual = owner.get_property_value(name)
        same = (
            math.isclose(float(actual), float(wanted), rel_tol=1e-9)
            if isinstance(wanted, float)
            else actual == wanted
        )
        if not same:
            low, high = (None if v is None else float(v) for v in (prop.min_value, prop.max_value))
            span = "" if low is None or high is None else f"; it takes {low:g} ... {high:g}"
            raise ConfigError(f"{what} set {name} to {actual!r}, not {value!r}{span}", where=where)

    def _property_value(self, prop: Any, value: Any) -> Any:
        """``value`` as the property takes it (a selection's text as its index)."""
        core = self._daq.CoreType
        kind = prop.value_type
        selection = prop.selection_values
        if selection is not None:
            if self._daq.IDict.can_cast_from(selection):
                choices = {int(k): str(v) for k, v in self._daq.IDict.cast_from(selection).items()}
            else:
                choices = dict(enumerate(str(v) for v in selection))
            by_text = {text: index for index, text in choices.items()}
            if isinstance(value, str) and value in by_text:
                return by_text[value]
            if isinstance(value, int) and not isinstance(value, bool) and value in choices:
                return value
            raise ValueError(f"must be one of {', '.join(choices.values())}, got {value!r}")
        if kind == core.ctBool and isinstance(value, bool):
            return value
        if kind == core.ctInt and isinstance(value, int) and not isinstance(value, bool):
            return value
        if kind == core.ctFloat and isinstance(value, int | float) and not isinstance(value, bool):
            return float(value)
        if kind == core.ctString and isinstance(value, str):
            return value
        if kind in (core.ctBool, core.ctInt, core.ctFloat, core.ctString):
            wanted = {"ctBool": "true or false", "ctInt": "an integer", "ctFloat": "a number"}
            raise ValueError(f"must be {wanted.get(kind.name, 'text')}, got {value!r}")
        raise ValueError(
            f"is a {str(kind.name)[2:]} property: the bench configuration cannot set it"
        )

    def _not_found(self, key: str, matches: int, what: str = "channel") -> str:
        device = self._device
        if matches > 1:
            return f"{key!r} names {matches} {what}s of {self.connection}: give its global id"
        channels = ", ".join(str(c.name) for c in device.channels_recursive) or "none"
        if what == "channel":
            return f"{key!r} is not a channel of {self.connection} (channels: {channels})"
        signals = ", ".join(str(s.name) for s in device.signals_recursive) or "none"
        return (
            f"{key!r} is neither a channel nor a signal of {self.connection} "
            f"(channels: {channels}; signals: {signals})"
        )

    def _find_signal(self, sensor: SensorConfig) -> tuple[Any, str]:
        """The signal a sensor's ``live.channel`` names, and how errors name it."""
        assert sensor.live is not None
        key = sensor.live.channel
        where = self._sensor_where(sensor, "live.channel")
        device = self._device
        channels = [c for c in device.channels_recursive if key in _names(c)]
        if len(channels) > 1:
            raise ConfigError(self._not_found(key, len(channels)), where=where)
        if channels:
            signals = list(channels[0].signals_recursive)
            timed = [s for s in signals if s.domain_signal is not None]
            if not signals:
                raise ConfigError(f"channel {key!r} has no signals", where=where)
            return (timed or signals)[0], f"channel {key!r}"
        signals = [
            s
            for s in device.signals_recursive
            if key in _names(s) or str(s.global_id).endswith("/" + key)
        ]
        if len(signals) != 1:
            raise ConfigError(self._not_found(key, len(signals), "signal"), where=where)
        return signals[0], f"signal {key!r}"

    def _bind(self, sensor: SensorConfig) -> _Stream:
        """The checked stream of one sensor, its reader made."""
        signal, label = self._find_signal(sensor)
        value = signal.descriptor
        domain_signal = signal.domain_signal
        domain = domain_signal.descriptor if domain_signal is not None else None
        if value is None:
            raise ConfigError(
                f"{label} has no data descriptor yet",
                where=self._sensor_where(sensor, "live.channel"),
            )
        try:
            layout = signal_layout(sensor.kind, value, domain)
        except ValueError as exc:
            raise ConfigError(
                f"{label} {exc}", where=self._sensor_where(sensor, "live.channel")
            ) from None
        self._check_against_sensor(sensor, layout, label)
        daq = self._daq
        integer_values = layout.kind == "counts" or (
            layout.kind == "times" and layout.resolution is not None
        )
        reader = daq.StreamReader(
            signal,
            value_type=daq.SampleType.Int64 if integer_values else daq.SampleType.Float64,
            domain_type=daq.SampleType.Int64,
            read_mode=daq.ReadMode.Scaled,
            timeout_type=daq.ReadTimeoutType.Any,
            skip_events=0,  # a changed descriptor must be seen, not skipped
        )
        return _Stream(sensor, label, signal, reader, layout, value, domain)

    def _check_against_sensor(self, sensor: SensorConfig, layout: SignalLayout, label: str) -> None:
        spec = sensor.spec
        if layout.kind == "samples":
            device_fs = layout.fs
            assert device_fs is not None and sensor.fs is not None
            if not math.isclose(device_fs, sensor.fs, rel_tol=1e-9):
                raise ConfigError(
                    f"the device samples {label} at {device_fs:g} Hz, the sensor's fs is "
                    f"{sensor.fs:g} Hz (set fs = {device_fs:g}, or sample_rate = {sensor.fs:g} "
                    "on the source)",
                    where=self._sensor_where(sensor, "fs"),
                )
            if isinstance(spec, SampledChannel) and not _same_unit(layout.unit, spec.unit):
                raise ConfigError(
                    f"the device gives {label} in {layout.unit!r}, the sensor's unit is "
                    f"{spec.unit!r}",
                    where=self._sensor_where(sensor, "unit"),
                )
            return
        assert isinstance(spec, EncoderChannel)
        if spec.timebase_hz is None:
            return
        where = self._sensor_where(sensor, "timebase_hz")
        if layout.resolution is None:
            raise ConfigError(
                f"the device gives {label}'s edge times in s, not counter ticks: leave "
                "timebase_hz out",
                where=where,
            )
        rate = float(1 / layout.resolution)
        if not math.isclose(rate, spec.timebase_hz, rel_tol=1e-9):
            raise ConfigError(
                f"the device stamps {label} with ticks at {rate:g} Hz, the sensor's "
                f"timebase_hz is {spec.timebase_hz:g} (set timebase_hz = {rate:g}, or leave it "
                "out for edge times in s)",
                where=where,
            )

    # -- reading ------------------------------------------------------------------------------

    def _read_blocks(self, timeout: float) -> list[Block]:
        deadline = time.monotonic() + timeout
        blocks: list[Block] = []
        try:
            self._check_connection()
            for index, stream in enumerate(self._streams):
                wait_ms = 0
                if index == 0:
                    wait_ms = int(max(0.0, deadline - time.monotonic()) * 1000)
                blocks.extend(self._read_stream(stream, wait_ms))
        except RuntimeError as exc:  # what openDAQ raises
            raise SourceError(
                f"the openDAQ device failed: {_one_line(exc)}", where=self._where()
            ) from None
        self._check_stall()
        return blocks

    def _check_connection(self) -> None:
        statuses = self._device.connection_status_container.statuses
        for name, status in statuses.items():
            state = str(getattr(status, "name", status))
            if state != "Connected":
                raise SourceError(
                    f"lost the openDAQ device {self.connection!r}: {name} is {state}",
                    where=self._where(),
                )

    def _check_stall(self) -> None:
        now = time.monotonic()
        for stream in self._streams:
            if stream.periodic and now - stream.last_data > self.stall_timeout_s:
                raise SourceError(
                    f"no data from {stream.label} for {self.stall_timeout_s:g} s: the device "
                    "stopped sending",
                    where=self._sensor_where(stream.sensor, "live.channel"),
                )

    def _read_stream(self, stream: _Stream, wait_ms: int) -> list[Block]:
        reader = stream.reader
        read_status = self._daq.ReadStatus
        blocks: list[Block] = []
        for _ in range(_READS_PER_CALL):
            # an event waiting at the front counts no samples: a read of 1 takes it
            available = int(reader.available_count)
            count = available or (_WAIT_CHUNK if wait_ms else 1)
            if stream.layout.kind == "times":  # read_with_domain of a domain signal crashes
                values, status = reader.read(count, wait_ms, return_status=True)
                ticks = values
            else:
                values, ticks, status = reader.read_with_domain(count, wait_ms, return_status=True)
            wait_ms = 0
            if len(values):
                blocks.extend(self._blocks(stream, np.asarray(values), np.asarray(ticks)))
                stream.last_data = time.monotonic()
            if status.read_status == read_status.Event:
                self._descriptor_event(stream, status.event_packet)
                continue
            if status.read_status == read_status.Fail or not status.valid:
                raise SourceError(
                    f"the openDAQ reader of {stream.label} failed ({status.read_status.name})",
                    where=self._sensor_where(stream.sensor, "live.channel"),
                )
            if not len(values):
                break
        return blocks

    def _descriptor_event(self, stream: _Stream, packet: Any) -> None:
        """Check a changed descriptor: the recording stops when the data are no longer what
        the run file declares."""
        if packet is None or str(packet.event_id) != _DESCRIPTOR_CHANGED:
            return  # a gap: the ticks carry it
        describe = self._daq.IDataDescriptor
        parameters = packet.parameters
        value, domain = (
            describe.cast_from(parameters[key]) if parameters[key] is not None else None
            for key in ("DataDescriptor", "DomainDataDescriptor")
        )
        value = value if value is not None else stream.value_descriptor
        domain = domain if domain is not None else stream.domain_descriptor
        if stream.layout.kind == "times":  # a domain signal: what the event names is itself
            domain = None
        where = self._sensor_where(stream.sensor, "live.channel")
        try:
            layout = signal_layout(stream.sensor.kind, value, domain)
        except ValueError as exc:
            raise SourceError(
                f"the device changed {stream.label} mid-run: it {exc}", where=where
            ) from None
        if layout != stream.layout:
            raise SourceError(
                f"the device changed {stream.label} mid-run: {stream.layout.differences(layout)}",
                where=where,
            )
        stream.value_descriptor, stream.domain_descriptor = value, domain

    def _clock(self, layout: SignalLayout, first_tick: float) -> TickClock:
        """The run-time clock of a layout's ticks, made at its first read."""
        key = (layout.resolution, layout.origin)
        clock = self._clocks.get(key)
        if clock is not None:
            return clock
        resolution = layout.resolution or Fraction(1)
        device_origin = None if self.clock == "host" else origin_posix(layout.origin)
        now = time.time() - self.origin_epoch
        if device_origin is None:
            clock = TickClock.anchored(resolution, first_tick, at=now)
        else:
            clock = TickClock.from_origin(
                resolution, device_origin=device_origin, run_origin=self.origin_epoch
            )
            offset = float(clock.seconds(np.array([first_tick]))[0]) - now
            if abs(offset) > MAX_CLOCK_OFFSET_S:
                raise SourceError(
                    f"the device clock is {offset:+.1f} s off this computer's: synchronise it "
                    '(PTP, NTP) or set clock = "host" on the source',
                    where=self._where("clock"),
                )
        self._clocks[key] = clock
        return clock

    def _blocks(self, stream: _Stream, values: np.ndarray, ticks: np.ndarray) -> list[Block]:
        layout, name = stream.layout, stream.sensor.name
        clock = self._clock(layout, ticks[0].item())
        if layout.kind == "samples":
            assert layout.fs is not None
            breaks = np.flatnonzero(np.diff(ticks) != layout.delta) + 1  # gaps: new blocks
            starts = np.concatenate([[0], breaks])
            stops = np.concatenate([breaks, [values.size]])
            t0s = clock.seconds(ticks[starts])
            return [
                SampledBlock(name, float(t0), layout.fs, values[start:stop])
                for t0, start, stop in zip(t0s, starts, stops, strict=True)
            ]
        if layout.kind == "counts":
            try:
                edges, stream.last_count = edges_from_counts(
                    ticks, values, stream.last_count, layout.modulus
                )
            except ValueError as exc:
                where = self._sensor_where(stream.sensor, "live.channel")
                raise SourceError(f"{stream.label}: {exc}", where=where) from None
        elif layout.kind == "events":
            edges = level_edges(ticks, values, _edge(stream.sensor)) if layout.levels else ticks
        else:
            edges = values
        if not edges.size:
            return []
        spec = stream.sensor.spec
        assert isinstance(spec, EncoderChannel)
        if spec.timebase_hz is None:
            return [EdgeBlock(name, clock.seconds(edges).astype(np.float64))]
        run_ticks = clock.run_ticks(edges.astype(np.int64)) + spec.tick_offset
        return [
            EdgeBlock(name, run_ticks, timebase_hz=spec.timebase_hz, tick_offset=spec.tick_offset)
        ]

    # -- closing ------------------------------------------------------------------------------

    def _stop(self) -> None:
        self._release()

    def _release(self) -> None:
        """Drop the readers and remove the device from the instance; safe to repeat."""
        self._streams = []
        device, instance = self._device, self._instance
        self._device = None
        self._instance = None
        if device is not None and instance is not None:
            with contextlib.suppress(TimeoutError, RuntimeError):  # a hang here is left behind
                call_within(RELEASE_TIMEOUT_S, lambda: instance.remove_device(device))


def _names(component: Any) -> tuple[str, ...]:
    """The names a binding may call a channel or signal by."""
    return (str(component.name), str(component.local_id), str(component.global_id))


def _edge(sensor: SensorConfig) -> str:
    spec = sensor.spec
    return spec.edge if isinstance(spec, EncoderChannel) else "rising"


def _same_unit(device_unit: str, sensor_unit: str) -> bool:
    """True when two unit symbols are the same (``m/s²`` is ``m/s^2``).

    Examples
    --------
    >>> _same_unit("m/s²", "m/s^2"), _same_unit("V", "mV")
    (True, False)
    """

    def plain(unit: str) -> str:
        return unit.replace(" ", "").replace("²", "^2").replace("³", "^3").replace("**", "^")

    return plain(device_unit) == plain(sensor_unit)
