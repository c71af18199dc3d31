"""Declarations of what a run records: sampled channels, encoders, CAN buses.

A run file is created from a list of these declarations, and a reader hands
them back unchanged. They carry metadata only; the data arrive later in blocks
(:mod:`torsionlab.acquisition.blocks`).

Units are SI inside torsionlab: sample rates in Hz, times in s. The ``unit`` of a
sampled channel is the unit of its stored samples (``"m/s^2"``, ``"V"``, ``"Pa"``,
``"rad"``...), written as text and never inferred from a name.

Every declaration refuses values beyond the documented limits (docs/bench-config.md,
"Limits"): :data:`MAX_PPR`, :data:`MAX_FS_HZ`, :data:`MAX_TIMEBASE_HZ`,
:data:`SPEED_RATIO_RANGE`, :data:`MAX_RADIUS_M`, :data:`MAX_BITRATE`, whoever makes it (a
bench configuration, an import, a run file's reader).

Examples
--------
>>> from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
>>> acc = SampledChannel(name="acc_gearbox", fs=51200.0, unit="m/s^2",
...                      quantity="acceleration", station="gearbox")
>>> enc = EncoderChannel(name="enc_input", ppr=60, station="input", timebase_hz=80e6)
>>> enc.pulses_per_rev, enc.uses_ticks
(60, True)
>>> EncoderChannel(name="crank", ppr=60, missing_teeth=(58, 59)).pulses_per_rev
58
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from torsionlab._validate import (
    finite,
    identifier,
    nonnegative_int,
    one_of,
    positive_finite,
    positive_int,
)

__all__ = [
    "ACCELERATION_AXES",
    "MAX_BITRATE",
    "MAX_FS_HZ",
    "MAX_PPR",
    "MAX_RADIUS_M",
    "MAX_TAG_LENGTH",
    "MAX_TIMEBASE_HZ",
    "QUANTITIES",
    "SAMPLE_DTYPES",
    "SPEED_RATIO_RANGE",
    "CanBus",
    "CanSignal",
    "ChannelSpec",
    "EncoderChannel",
    "RunInfo",
    "SampledChannel",
    "at_most",
    "checked_ppr",
    "checked_speed_ratio",
    "checked_tag",
]

#: Sample types a sampled channel can store.
SAMPLE_DTYPES: tuple[str, ...] = ("float32", "float64", "int16", "int32")

#: Quantity kinds of sampled channels.
QUANTITIES: tuple[str, ...] = (
    "acceleration",
    "velocity",
    "displacement",
    "angle",
    "angular_velocity",
    "angular_acceleration",
    "torque",
    "force",
    "sound_pressure",
    "pulse_train",
    "voltage",
    "current",
    "temperature",
    "other",
)

#: How an acceleration channel's sensitive axis lies: along the circumference at
#: ``radius`` (``"tangential"``), or along a gear body's x, y or z axis (docs/model.md).
ACCELERATION_AXES: tuple[str, ...] = ("tangential", "x", "y", "z")

#: Which encoder edges are time-stamped.
EDGE_POLARITIES: tuple[str, ...] = ("rising", "falling", "both")

# -- limits (docs/bench-config.md, "Limits") ------------------------------------------------

#: Most pulses per revolution of a wheel or tape: 2**20, the finest optical encoders' line
#: count; a wheel's tooth geometry (one value per position) is allocated from it.
MAX_PPR = 2**20
#: Highest sample rate of a sampled channel, Hz: 10 MHz, above any vibration DAQ; a block's
#: samples are allocated from it.
MAX_FS_HZ = 10e6
#: Fastest counter timebase of an encoder, Hz: 10 GHz, above any counter card (80 MHz is
#: usual); keeps a day of ticks far inside int64.
MAX_TIMEBASE_HZ = 10e9
#: Largest radius of an accelerometer from its shaft axis, m.
MAX_RADIUS_M = 10.0
#: Fastest CAN bit rate, bit/s: 20 Mbit/s, above any CAN FD or CAN XL data phase.
MAX_BITRATE = 20_000_000
#: The speed ratio of a shaft to the input shaft (and of a model's node to its frame), from
#: 1/1000 to 1000: gear trains of every driveline lie well inside.
SPEED_RATIO_RANGE = (1e-3, 1e3)

#: Longest run tag, characters.
MAX_TAG_LENGTH = 64
_TAG_PATTERN = re.compile(rf"[A-Za-z0-9_.\-=:]{{1,{MAX_TAG_LENGTH}}}")


def at_most(name: str, value: float, bound: float, unit: str) -> float:
    """``value`` if it is at most ``bound``, else ``ValueError`` naming ``name``.

    Examples
    --------
    >>> at_most("fs", 51200.0, MAX_FS_HZ, "Hz")
    51200.0
    >>> at_most("fs", 1e15, MAX_FS_HZ, "Hz")
    Traceback (most recent call last):
    ...
    ValueError: fs=1e+15 must be at most 1e+07 Hz
    """
    if value > bound:
        raise ValueError(f"{name}={value:g} must be at most {bound:g} {unit}".rstrip())
    return value


def checked_ppr(value: object) -> int:
    """``value`` as pulses per revolution: an integer 1 ... :data:`MAX_PPR`.

    Examples
    --------
    >>> checked_ppr(60)
    60
    >>> checked_ppr(10**12)
    Traceback (most recent call last):
    ...
    ValueError: ppr=1000000000000 must be at most 1048576 (2**20)
    """
    ppr = positive_int("ppr", value)
    if ppr > MAX_PPR:
        raise ValueError(f"ppr={ppr!r} must be at most {MAX_PPR} (2**20)")
    return ppr


def checked_speed_ratio(name: str, value: object) -> float:
    """``value`` as a speed ratio: finite, within :data:`SPEED_RATIO_RANGE`.

    Examples
    --------
    >>> checked_speed_ratio("speed_ratio", 1 / 1.35) == 1 / 1.35
    True
    """
    ratio = positive_finite(name, value)
    low, high = SPEED_RATIO_RANGE
    if not low <= ratio <= high:
        raise ValueError(f"{name}={value!r} must be in [{low:g}, {high:g}]")
    return ratio


def checked_tag(name: str, value: object) -> str:
    """``value`` as a run tag: 1 to :data:`MAX_TAG_LENGTH` letters, digits, ``_``, ``.``,
    ``-``, ``=`` or ``:`` (``gear3``, ``hot``, ``torque=150Nm``: a ``key=value`` tag is
    what campaign reports group by).

    Examples
    --------
    >>> checked_tag("tag", "torque=150Nm")
    'torque=150Nm'
    >>> checked_tag("tag", "hot gear")
    Traceback (most recent call last):
    ...
    ValueError: tag='hot gear' must be 1 to 64 letters, digits, '_', '.', '-', '=' or ':'
    """
    if not isinstance(value, str) or not _TAG_PATTERN.fullmatch(value):
        raise ValueError(
            f"{name}={value!r} must be 1 to {MAX_TAG_LENGTH} letters, digits, "
            "'_', '.', '-', '=' or ':'"
        )
    return value


@dataclass(frozen=True, kw_only=True)
class SampledChannel:
    """A channel sampled at a constant rate: accelerometer, analog tacho, microphone, ...

    Parameters
    ----------
    name : str
        Unique name of the sensor in the run.
    fs : float
        Sample rate in Hz, at most :data:`MAX_FS_HZ`.
    unit : str
        Unit of the stored samples (after the sensitivity is applied), e.g. ``"m/s^2"``.
    quantity : str
        Quantity kind, one of :data:`QUANTITIES`.
    station : str
        Where on the powertrain the sensor sits (``"input"``, ``"gearbox"``, ...).
    sensitivity : float, optional
        Sensor sensitivity in ``sensitivity_unit`` (kept as metadata).
    sensitivity_unit : str
        Unit of ``sensitivity``, e.g. ``"mV/(m/s^2)"``.
    serial : str
        Serial number of the sensor.
    dtype : str
        Stored sample type, one of :data:`SAMPLE_DTYPES`.
    radius : float, optional
        An acceleration channel's distance from its station's shaft axis, m: it measures
        the tangential acceleration ``radius * d2theta/dt2`` of the torsional vibration.
    axis : str
        An acceleration channel's axis, one of :data:`ACCELERATION_AXES`, or empty
        when unknown; ``"tangential"`` (implied by ``radius``) needs ``radius``.
    """

    kind: ClassVar[str] = "sampled"

    name: str
    fs: float
    unit: str
    quantity: str = "other"
    station: str = ""
    sensitivity: float | None = None
    sensitivity_unit: str = ""
    serial: str = ""
    dtype: str = "float32"
    radius: float | None = None
    axis: str = ""

    def __post_init__(self) -> None:
        identifier("name", self.name)
        fs = at_most("fs", positive_finite("fs", self.fs), MAX_FS_HZ, "Hz")
        object.__setattr__(self, "fs", fs)
        one_of("quantity", self.quantity, QUANTITIES)
        one_of("dtype", self.dtype, SAMPLE_DTYPES)
        if self.radius is not None or self.axis:
            if self.quantity != "acceleration":
                raise ValueError(
                    f"radius and axis describe an acceleration channel, not {self.quantity!r}"
                )
            if self.axis:
                one_of("axis", self.axis, ACCELERATION_AXES)
        if self.radius is not None:
            radius = at_most("radius", positive_finite("radius", self.radius), MAX_RADIUS_M, "m")
            object.__setattr__(self, "radius", radius)
            if self.axis not in ("", "tangential"):
                raise ValueError(
                    f"radius={self.radius!r} is for the tangential axis, not axis={self.axis!r}"
                )
            object.__setattr__(self, "axis", "tangential")
        elif self.axis == "tangential":
            raise ValueError("axis='tangential' needs the radius (m)")
        if self.sensitivity is not None:
            object.__setattr__(self, "sensitivity", finite("sensitivity", self.sensitivity))


@dataclass(frozen=True, kw_only=True)
class EncoderChannel:
    """An encoder, tacho or gear-tooth pickup delivered as edge timestamps.

    Parameters
    ----------
    name : str
        Unique name of the sensor in the run.
    ppr : int
        Pulses per revolution of the full wheel: the number of equally spaced
        tooth (or tape stripe) positions, missing ones included (60 for a 60-2 wheel);
        at most :data:`MAX_PPR`.
    station : str
        Where on the powertrain the sensor sits.
    speed_ratio : float
        Speed of this shaft divided by the speed of the input shaft (1/1.35 for a
        gearbox output behind a 1.35 transmission ratio).
    missing_teeth : tuple of int
        Positions (0 ... ppr-1) of the missing teeth; ``(58, 59)`` for a 60-2 wheel.
    timebase_hz : float, optional
        Counter frequency in Hz when edges are stored as integer counter ticks;
        ``None`` when edges are stored as float64 seconds.
    tick_offset : int
        Counter value at run time 0 (ticks runs only): ``t = (tick - tick_offset) / timebase_hz``.
    edge : str
        Which edges are stamped: ``"rising"``, ``"falling"`` or ``"both"``.
    """

    kind: ClassVar[str] = "encoder"

    name: str
    ppr: int
    station: str = ""
    speed_ratio: float = 1.0
    missing_teeth: tuple[int, ...] = ()
    timebase_hz: float | None = None
    tick_offset: int = 0
    edge: str = "rising"

    def __post_init__(self) -> None:
        identifier("name", self.name)
        checked_ppr(self.ppr)
        object.__setattr__(
            self, "speed_ratio", checked_speed_ratio("speed_ratio", self.speed_ratio)
        )
        teeth = tuple(nonnegative_int("missing_teeth", int(t)) for t in self.missing_teeth)
        if len(set(teeth)) != len(teeth) or any(t >= self.ppr for t in teeth):
            raise ValueError(
                f"missing_teeth={teeth!r} must be distinct positions below ppr={self.ppr}"
            )
        if len(teeth) >= self.ppr:
            raise ValueError(f"missing_teeth={teeth!r} leaves no tooth of ppr={self.ppr}")
        object.__setattr__(self, "missing_teeth", tuple(sorted(teeth)))
        if self.timebase_hz is not None:
            timebase = positive_finite("timebase_hz", self.timebase_hz)
            object.__setattr__(
                self, "timebase_hz", at_most("timebase_hz", timebase, MAX_TIMEBASE_HZ, "Hz")
            )
        if isinstance(self.tick_offset, bool) or not isinstance(self.tick_offset, int | np.integer):
            raise ValueError(f"tick_offset={self.tick_offset!r} must be an integer")
        object.__setattr__(self, "tick_offset", int(self.tick_offset))
        one_of("edge", self.edge, EDGE_POLARITIES)

    @property
    def pulses_per_rev(self) -> int:
        """Edges per revolution actually seen: ``ppr`` less the missing teeth
        (twice that when both edges are stamped)."""
        pulses = self.ppr - len(self.missing_teeth)
        return 2 * pulses if self.edge == "both" else pulses

    def revolution_rpm(self, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Speed of this shaft over each full revolution of ``edges`` (s), in rpm.

        Every revolution spans ``pulses_per_rev`` intervals, so tooth spacing errors
        and missing teeth cancel. Returns the time at the end of each revolution and
        its mean speed; revolutions that do not advance in time are left out.

        Examples
        --------
        >>> enc = EncoderChannel(name="e", ppr=4)
        >>> enc.revolution_rpm(np.arange(10) * 0.25)[1].tolist()  # 1 rev/s
        [60.0, 60.0, 60.0, 60.0, 60.0, 60.0]
        """
        edges = np.asarray(edges, dtype=np.float64)
        n = self.pulses_per_rev
        if edges.size <= n:
            return np.empty(0), np.empty(0)
        duration = edges[n:] - edges[:-n]
        keep = duration > 0
        return edges[n:][keep], 60.0 / duration[keep]

    @property
    def uses_ticks(self) -> bool:
        """True when edges are stored as integer counter ticks."""
        return self.timebase_hz is not None


@dataclass(frozen=True, kw_only=True)
class CanSignal:
    """A decoded CAN signal, stored as a (t, value) series.

    Parameters
    ----------
    name : str
        ``"<message>.<signal>"``, e.g. ``"EEC1.EngineSpeed"``.
    unit : str
        Unit of the decoded value as the database gives it (``"rpm"``, ``"N m"``...).
    """

    name: str
    unit: str = ""

    def __post_init__(self) -> None:
        identifier("name", self.name)


@dataclass(frozen=True, kw_only=True)
class CanBus:
    """A CAN or CAN FD bus: raw frames, and the signals decoded from them.

    Parameters
    ----------
    name : str
        Unique name of the bus in the run.
    fd : bool
        True for CAN FD (frames of up to 64 data bytes), False for classic CAN (8).
    bitrate, data_bitrate : int, optional
        Nominal and (CAN FD) data bit rates in bit/s.
    interface, device : str
        python-can interface and its channel (``"socketcan"``, ``"can0"``), or empty for replays.
    database_name : str
        File name of the signal database (DBC, ARXML, KCD...).
    database_text : str
        The database file's text, kept so the decoding can be repeated.
    database_sha256 : str
        SHA-256 of the database file; computed from ``database_text`` when empty.
    signals : tuple of CanSignal
        The decoded signals the run stores.
    """

    kind: ClassVar[str] = "can"

    name: str
    fd: bool = False
    bitrate: int | None = None
    data_bitrate: int | None = None
    interface: str = ""
    device: str = ""
    database_name: str = ""
    database_text: str = ""
    database_sha256: str = ""
    signals: tuple[CanSignal, ...] = field(default=())

    def __post_init__(self) -> None:
        identifier("name", self.name)
        for rate_name in ("bitrate", "data_bitrate"):
            rate = getattr(self, rate_name)
            if rate is not None:
                at_most(rate_name, positive_int(rate_name, rate), MAX_BITRATE, "bit/s")
        object.__setattr__(self, "signals", tuple(self.signals))
        names = [s.name for s in self.signals]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(
                f"signals={duplicates!r} are declared more than once on bus {self.name}"
            )
        if self.database_text and not self.database_sha256:
            digest = hashlib.sha256(self.database_text.encode()).hexdigest()
            object.__setattr__(self, "database_sha256", digest)

    @property
    def data_width(self) -> int:
        """Maximum data bytes per frame: 64 for CAN FD, 8 for classic CAN."""
        return 64 if self.fd else 8


ChannelSpec = SampledChannel | EncoderChannel | CanBus


@dataclass(frozen=True, kw_only=True)
class RunInfo:
    """Descriptive metadata of a run, written to the run file's root.

    Parameters
    ----------
    operator : str
        Who ran the bench.
    notes : str
        Free text.
    bench_config : str
        Text of the bench configuration (TOML) that produced the run.
    time_origin_utc : str
        UTC time (ISO 8601) of run time 0, when an absolute clock is known.
    tags : tuple of str
        Short labels of the run (``gear3``, ``hot``, ``torque=150Nm``), each a
        :func:`checked_tag`; kept in the order given, each once.

    Raises
    ------
    ValueError
        If a tag is not a :func:`checked_tag`, naming it.

    Examples
    --------
    >>> info = RunInfo(notes="warm-up", tags=("gear3", "hot", "gear3"))
    >>> info.tags
    ('gear3', 'hot')
    >>> more = info.annotated(notes=["oil 90 C"], tags=["torque=150Nm", "hot"])
    >>> more.notes, more.tags
    ('warm-up\\noil 90 C', ('gear3', 'hot', 'torque=150Nm'))
    """

    operator: str = ""
    notes: str = ""
    bench_config: str = ""
    time_origin_utc: str = ""
    tags: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.tags, str):
            raise ValueError(f"tags={self.tags!r} must be a sequence of tags, not one text")
        tags = tuple(checked_tag("tag", tag) for tag in self.tags)
        object.__setattr__(self, "tags", tuple(dict.fromkeys(tags)))

    def annotated(self, *, notes: Iterable[str] = (), tags: Iterable[str] = ()) -> RunInfo:
        """This metadata with more ``notes`` (each a line after the notes it has) and more
        ``tags`` (after its own; one already there is not repeated).

        Raises
        ------
        ValueError
            If a tag is not a :func:`checked_tag`.
        """
        lines = [self.notes] if self.notes else []
        lines += [note for note in notes if note]
        return replace(self, notes="\n".join(lines), tags=(*self.tags, *tags))
