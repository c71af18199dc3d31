"""Speed triggers: a recording written only while the input speed says so.

A trigger sits between the recorder's pipeline and its sinks (:class:`SpeedTrigger`,
one per recording). It measures the input speed from the edges of one encoder (the
trigger's ``channel``; by default the encoder of the ``input`` station, else the first
encoder or tacho, its speed referred to the input by its speed ratio) and lets blocks
through only while it is open:

* ``range``: open while the input speed is inside [``rpm_low``, ``rpm_high``];
* ``rising`` / ``falling``: open when the speed crosses ``rpm_start`` upward / downward
  (a speed already past it at the start does not count: it must have been on the other
  side first); an optional ``rpm_stop`` crossed in the same direction closes it,
  otherwise it stays open until the recording ends.

A condition counts once it has held for one revolution of the trigger encoder (every
per-revolution speed over that revolution), so a speed hovering at a threshold does not
open and close the trigger at once; its time is the first speed that met it, the middle
of that speed's revolution. The speed of a revolution is its mean, so a ramp's crossing
is found at its exact time.

Until the trigger opens, blocks are held in a ring buffer of ``pre_s`` seconds (by the
blocks' own times), written when it opens: the run starts ``pre_s`` before the opening.
Blocks are cut at their own times, a sampled block at the first sample at or after the
start, edges, frames and signal values likewise, so every channel of the run file starts
within one sample of the same time. The buffer holds at most :data:`MAX_HELD_BYTES`;
beyond that its oldest blocks are dropped and counted in the run file's drop counters
(``dropped_samples`` ...), like blocks a full queue drops. Once the stop condition is met,
``post_s`` more seconds are written and the trigger closes: the recording then ends (one
trigger makes one run). While the trigger is open, blocks wait for the trigger encoder's
edges of their time (at most :data:`HOLD_S` of data time), so the run ends at the same
time on every channel too.

The trigger's events mark the run file: ``trigger start at 1503 rpm`` at the opening and
``trigger stop at 2998 rpm`` at the stop condition.

Examples
--------
>>> spec = TriggerSpec.parse("range:1200:3000", pre_s=0.5)
>>> spec.describe()
'range 1200-3000 rpm'
>>> TriggerSpec.parse("rising:1500:3000").rpm_stop
3000.0
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from torsionlab.acquisition.blocks import (
    Block,
    CountBlock,
    EdgeBlock,
    EventBlock,
    FrameBlock,
    SampledBlock,
    SignalBlock,
    block_channel,
    block_size,
    drop_counter,
)
from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.acquisition.kinematics import MAX_DURATION_S, checked_rpm
from torsionlab.errors import ConfigError

__all__ = [
    "HOLD_S",
    "MAX_HELD_BYTES",
    "MAX_HELD_EVENTS",
    "TRIGGER_KEYS",
    "TRIGGER_MODES",
    "SpeedTrigger",
    "TriggerSpec",
    "speed_trigger",
    "trigger_encoder",
    "trigger_options",
]

#: The kinds of speed trigger.
TRIGGER_MODES: tuple[str, ...] = ("range", "rising", "falling")
#: Keys of a bench configuration's ``[trigger]`` table.
TRIGGER_KEYS: tuple[str, ...] = (
    "mode",
    "rpm_low",
    "rpm_high",
    "rpm_start",
    "rpm_stop",
    "pre_s",
    "post_s",
    "channel",
)
#: Most bytes of data the pre-trigger buffer holds (256 MiB: 10 minutes of a 51.2 kHz
#: float64 channel); beyond that its oldest blocks are dropped and counted.
MAX_HELD_BYTES = 256 * 2**20
#: Most events the trigger holds while armed (the latest are kept).
MAX_HELD_EVENTS = 10_000
#: Longest data time (s) a block waits, while the trigger is open, for the trigger
#: encoder's edges of its time (a lagging or silent encoder holds up nothing for longer).
HOLD_S = 2.0

_CLI_FORMS = "range:LOW:HIGH, rising:START[:STOP], falling:START[:STOP] (rpm) or off"


@dataclass(frozen=True)
class TriggerSpec:
    """What opens and closes a speed trigger (a bench configuration's ``[trigger]``).

    Parameters
    ----------
    mode : str
        ``"range"``, ``"rising"`` or ``"falling"`` (:data:`TRIGGER_MODES`).
    rpm_low, rpm_high : float, optional
        The speed range of a ``range`` trigger, input rpm.
    rpm_start : float, optional
        The speed a ``rising`` or ``falling`` trigger opens at, input rpm.
    rpm_stop : float, optional
        The speed it closes at (above ``rpm_start`` for ``rising``, below for
        ``falling``); open until the recording ends without it.
    pre_s : float
        Seconds recorded before the opening (the pre-trigger buffer).
    post_s : float
        Seconds recorded after the stop condition.
    channel : str
        The encoder or tacho whose speed counts; ``""``: the one at the ``input``
        station, else the first.

    Raises
    ------
    ConfigError
        On a value out of its limits or a key that does not go with the mode; ``where``
        names the field (``rpm_low``), for the caller to prefix.
    """

    mode: str
    rpm_low: float | None = None
    rpm_high: float | None = None
    rpm_start: float | None = None
    rpm_stop: float | None = None
    pre_s: float = 0.0
    post_s: float = 0.0
    channel: str = ""

    def __post_init__(self) -> None:
        if self.mode not in TRIGGER_MODES:
            raise ConfigError(
                f"unknown trigger mode {self.mode!r} (modes: {', '.join(TRIGGER_MODES)})",
                where="mode",
            )
        for key in ("rpm_low", "rpm_high", "rpm_start", "rpm_stop"):
            value = getattr(self, key)
            if value is not None:
                try:
                    object.__setattr__(self, key, checked_rpm(key, value))
                except ValueError as exc:
                    raise ConfigError(str(exc), where=key) from None
        for key in ("pre_s", "post_s"):
            object.__setattr__(self, key, _seconds(key, getattr(self, key)))
        if not isinstance(self.channel, str):
            raise ConfigError(f"must be a sensor name, got {self.channel!r}", where="channel")
        if self.mode == "range":
            self._check_range()
        else:
            self._check_crossing()

    def _check_range(self) -> None:
        for key in ("rpm_start", "rpm_stop"):
            if getattr(self, key) is not None:
                raise ConfigError("goes with a rising or falling trigger, not range", where=key)
        for key in ("rpm_low", "rpm_high"):
            if getattr(self, key) is None:
                raise ConfigError("is required for a range trigger", where=key)
        assert self.rpm_low is not None and self.rpm_high is not None
        if not self.rpm_low < self.rpm_high:
            raise ConfigError(
                f"must be below rpm_high ({self.rpm_low:g} >= {self.rpm_high:g})", where="rpm_low"
            )

    def _check_crossing(self) -> None:
        for key in ("rpm_low", "rpm_high"):
            if getattr(self, key) is not None:
                raise ConfigError(f"goes with a range trigger, not {self.mode}", where=key)
        start, stop = self.rpm_start, self.rpm_stop
        if start is None:
            raise ConfigError(f"is required for a {self.mode} trigger", where="rpm_start")
        if stop is not None and (stop <= start if self.mode == "rising" else stop >= start):
            side, sign = ("above", "<=") if self.mode == "rising" else ("below", ">=")
            raise ConfigError(
                f"must be {side} rpm_start for a {self.mode} trigger ({stop:g} {sign} {start:g})",
                where="rpm_stop",
            )

    @property
    def has_stop(self) -> bool:
        """True when a speed closes the trigger (a range, or a crossing with ``rpm_stop``)."""
        return self.mode == "range" or self.rpm_stop is not None

    def describe(self) -> str:
        """The trigger in a few words: ``"range 1200-3000 rpm"``, ``"rising 1500 rpm"``,
        ``"falling 3000 rpm, stop at 1000 rpm"``."""
        if self.mode == "range":
            return f"range {self.rpm_low:g}-{self.rpm_high:g} rpm"
        stop = "" if self.rpm_stop is None else f", stop at {self.rpm_stop:g} rpm"
        return f"{self.mode} {self.rpm_start:g} rpm{stop}"

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> TriggerSpec:
        """A bench configuration's ``[trigger]`` table, validated.

        Raises
        ------
        ConfigError
            Naming the field as ``trigger.KEY`` (for the caller to prefix with the file).

        Examples
        --------
        >>> TriggerSpec.from_table({"mode": "rising", "rpm_start": 1500, "pre_s": 2})
        TriggerSpec(mode='rising', rpm_low=None, rpm_high=None, rpm_start=1500.0, ...)
        >>> TriggerSpec.from_table({"mode": "range", "rpm_low": 3000, "rpm_high": 1200})
        Traceback (most recent call last):
        ...
        torsionlab.errors.ConfigError: must be below rpm_high (3000 >= 1200) (trigger.rpm_low)
        """
        unknown = sorted(set(table) - set(TRIGGER_KEYS))
        if unknown:
            raise ConfigError(
                f"unknown key {unknown[0]!r} (allowed: {', '.join(sorted(TRIGGER_KEYS))})",
                where="trigger",
            )
        if "mode" not in table:
            raise ConfigError(f"is required ({', '.join(TRIGGER_MODES)})", where="trigger.mode")
        values: dict[str, Any] = {}
        for key, value in table.items():
            text_key = key in ("mode", "channel")
            if text_key and not isinstance(value, str):
                raise ConfigError(f"must be a string, got {value!r}", where=f"trigger.{key}")
            if not text_key and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise ConfigError(f"must be a number, got {value!r}", where=f"trigger.{key}")
            values[key] = value
        try:
            return cls(**values)
        except ConfigError as exc:
            raise ConfigError(exc.message, where=f"trigger.{exc.where}") from None

    @classmethod
    def parse(
        cls, text: str, *, pre_s: float = 0.0, post_s: float = 0.0, channel: str = ""
    ) -> TriggerSpec:
        """A trigger written as on the command line (``--trigger``): ``range:LOW:HIGH``,
        ``rising:START[:STOP]`` or ``falling:START[:STOP]``, speeds in input rpm.

        Raises
        ------
        ConfigError
            In one line naming ``--trigger``.

        Examples
        --------
        >>> TriggerSpec.parse("falling:3000:1000").describe()
        'falling 3000 rpm, stop at 1000 rpm'
        >>> TriggerSpec.parse("range:3000:1200")
        Traceback (most recent call last):
        ...
        torsionlab.errors.ConfigError: range:3000:1200: rpm_low must be below ... (--trigger)
        """
        mode, *speeds = [part.strip() for part in text.split(":")]
        names = {"range": ("rpm_low", "rpm_high"), "rising": ("rpm_start", "rpm_stop")}
        keys = names.get("rising" if mode == "falling" else mode, ())
        required = 2 if mode == "range" else 1
        if not keys or not required <= len(speeds) <= len(keys):
            raise ConfigError(f"expected {_CLI_FORMS}, got {text!r}", where="--trigger")
        values: dict[str, float] = {}
        for key, speed in zip(keys, speeds, strict=False):
            try:
                values[key] = float(speed)
            except ValueError:
                raise ConfigError(
                    f"{speed!r} is not a speed in rpm (expected {_CLI_FORMS}, got {text!r})",
                    where="--trigger",
                ) from None
        try:
            return cls(mode, pre_s=pre_s, post_s=post_s, channel=channel, **values)
        except ConfigError as exc:  # the field's name first, unless the message has it
            message = exc.message
            if not message.startswith(f"{exc.where}="):
                message = f"{exc.where} {message}"
            raise ConfigError(f"{text}: {message}", where="--trigger") from None


def _seconds(key: str, value: object) -> float:
    """``value`` as a length of time in s: 0 ... :data:`MAX_DURATION_S`."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(f"must be a number of seconds, got {value!r}", where=key)
    if not (math.isfinite(value) and 0 <= value <= MAX_DURATION_S):
        raise ConfigError(f"must be 0 ... {MAX_DURATION_S:g} s, got {value!r}", where=key)
    return float(value)


def trigger_options(
    base: TriggerSpec | None,
    *,
    trigger: str | None = None,
    pre_s: float | None = None,
    post_s: float | None = None,
) -> TriggerSpec | None:
    """The trigger of a recording: the configuration's (``base``) with the command line's
    ``--trigger``, ``--pre-trigger`` and ``--post-trigger`` over it.

    ``trigger`` replaces the condition and keeps ``base``'s pre- and post-trigger times
    and channel; ``"off"`` records without a trigger.

    Raises
    ------
    ConfigError
        In one line naming the option: a spec that does not parse, a time out of its
        limits, a pre- or post-trigger time without a trigger.

    Examples
    --------
    >>> trigger_options(None, trigger="rising:1500", pre_s=2.0).pre_s
    2.0
    >>> trigger_options(None, post_s=1.0)
    Traceback (most recent call last):
    ...
    torsionlab.errors.ConfigError: needs a trigger (--trigger, or [trigger] ...) (--post-trigger)
    """
    spec = base
    if trigger is not None:
        if trigger.strip() == "off":
            spec = None
        else:
            kept = {} if base is None else {"pre_s": base.pre_s, "post_s": base.post_s}
            spec = TriggerSpec.parse(trigger, channel="" if base is None else base.channel, **kept)
    for option, key, value in (
        ("--pre-trigger", "pre_s", pre_s),
        ("--post-trigger", "post_s", post_s),
    ):
        if value is None:
            continue
        if spec is None:
            raise ConfigError(
                "needs a trigger (--trigger, or [trigger] in the bench configuration)",
                where=option,
            )
        change: dict[str, Any] = {key: value}
        try:
            spec = replace(spec, **change)
        except ConfigError as exc:
            raise ConfigError(exc.message, where=option) from None
    return spec


def trigger_encoder(spec: TriggerSpec, encoders: Mapping[str, EncoderChannel]) -> EncoderChannel:
    """The encoder whose speed a trigger follows: ``spec.channel``, else the one at the
    ``input`` station, else the first.

    Raises
    ------
    ConfigError
        If the channel is not an encoder or tacho, or there is none (``where`` is
        ``trigger.channel``, for the caller to prefix).
    """
    names = ", ".join(encoders) or "none"
    if spec.channel:
        if spec.channel not in encoders:
            raise ConfigError(
                f"{spec.channel!r} is not an encoder or tacho sensor (encoders: {names})",
                where="trigger.channel",
            )
        return encoders[spec.channel]
    if not encoders:
        raise ConfigError(
            "a speed trigger needs an encoder or tacho sensor (there is none)",
            where="trigger.channel",
        )
    at_input = [e for e in encoders.values() if e.station == "input"]
    return (at_input or list(encoders.values()))[0]


def speed_trigger(
    spec: TriggerSpec | None, encoders: Mapping[str, EncoderChannel]
) -> SpeedTrigger | None:
    """The gate of a recording with ``spec`` (None without a trigger).

    Raises
    ------
    ConfigError
        As :func:`trigger_encoder`.
    """
    return None if spec is None else SpeedTrigger(spec, trigger_encoder(spec, encoders))


# -- the gate -------------------------------------------------------------------------------

ARMED, OPEN, CLOSING, CLOSED = "armed", "open", "closing", "closed"


@dataclass(frozen=True)
class _Held:
    """A block waiting in the trigger, with the run time span of its values (s)."""

    block: Block
    last: float
    nbytes: int


def _span(block: Block) -> tuple[float, float] | None:
    """Run time (s) of the first and last value of a block; None for counter updates and
    blocks without values."""
    if isinstance(block, EventBlock):
        return block.t, block.t
    if isinstance(block, SampledBlock):
        n = block.samples.shape[0]
        return (block.t0, block.t0 + (n - 1) / block.fs) if n else None
    times = _times(block)
    return None if times is None or not times.size else (float(times[0]), float(times[-1]))


def _times(block: Block) -> np.ndarray | None:
    """Times (s) of the values of an edge, frame or signal block."""
    if isinstance(block, EdgeBlock):
        return block.timestamps()
    if isinstance(block, FrameBlock):
        return np.asarray(block.frames["timestamp"], dtype=np.float64)
    if isinstance(block, SignalBlock):
        return np.asarray(block.t, dtype=np.float64)
    return None


def _nbytes(block: Block) -> int:
    if isinstance(block, SampledBlock):
        return int(block.samples.nbytes)
    if isinstance(block, EdgeBlock):
        return int(np.asarray(block.edges).nbytes)
    if isinstance(block, FrameBlock):
        return int(block.frames.nbytes)
    if isinstance(block, SignalBlock):
        return int(np.asarray(block.t).nbytes + np.asarray(block.values).nbytes)
    return 0


def _cut(block: Block, low: float, high: float) -> Block | None:
    """The part of ``block`` in [low, high) s (None when nothing of it is)."""
    if isinstance(block, SampledBlock):
        n = block.samples.shape[0]
        first, stop = (
            min(n, max(0, math.ceil((t - block.t0) * block.fs - 1e-9))) if t < math.inf else n
            for t in (low, high)
        )
        if stop <= first:
            return None
        if (first, stop) == (0, n):
            return block
        return SampledBlock(
            block.channel, block.t0 + first / block.fs, block.fs, block.samples[first:stop]
        )
    if isinstance(block, EventBlock):
        return block if low <= block.t < high else None
    times = _times(block)
    if times is None:  # counter updates: kept with the data of their time
        return block
    keep = (times >= low) & (times < high)
    if keep.all():
        return block
    if not keep.any():
        return None
    if isinstance(block, EdgeBlock):
        return replace(block, edges=np.asarray(block.edges)[keep])
    if isinstance(block, FrameBlock):
        return replace(block, frames=block.frames[keep])
    assert isinstance(block, SignalBlock)
    return replace(block, t=np.asarray(block.t)[keep], values=np.asarray(block.values)[keep])


class _Confirmation:
    """Runs of speeds that meet a condition, confirmed once ``needed`` in a row met it."""

    def __init__(self, needed: int) -> None:
        self.needed = needed
        self.run = 0  # speeds in a row that met it, up to the last one seen
        self.first: tuple[float, float] | None = None  # (t, rpm) of the run's first speed

    def reset(self) -> None:
        self.run, self.first = 0, None

    def scan(self, times: np.ndarray, rpm: np.ndarray, met: np.ndarray) -> int | None:
        """Index of the speed that confirms a run (the run's first speed is then
        :attr:`first`), None when none does yet."""
        if not met.size:
            return None
        index = np.arange(met.size)
        last_miss = np.maximum.accumulate(np.where(met, -1, index))
        run = np.where(last_miss < 0, index + 1 + self.run, index - last_miss)
        run[~met] = 0
        hits = np.flatnonzero(run >= self.needed)
        end = int(hits[0]) if hits.size else met.size - 1
        if run[end] > 0:
            begin = end - int(run[end]) + 1
            if begin >= 0:
                self.first = (float(times[begin]), float(rpm[begin]))
        else:
            self.first = None
        self.run = int(run[end])
        return int(hits[0]) if hits.size else None


class SpeedTrigger:
    """The gate of a recording: blocks pass while the input speed opens it.

    Parameters
    ----------
    spec : TriggerSpec
        Condition, pre- and post-trigger times.
    encoder : EncoderChannel
        The encoder whose edges give the input speed.
    max_held_bytes : int
        Most bytes the pre-trigger buffer holds (:data:`MAX_HELD_BYTES`).

    Attributes
    ----------
    state : str
        ``"armed"`` (waiting, the pre-trigger buffer filling), ``"open"``, ``"closing"``
        (the stop condition met, ``post_s`` still to come) or ``"closed"`` (the run is
        complete: nothing more passes).
    input_rpm : float or None
        The latest input speed measured, rpm.
    opened_at, stopped_at : tuple of float or None
        Run time (s) and input speed (rpm) of the opening and of the stop condition.
    dropped : int
        Values the pre-trigger buffer dropped for lack of room (within the run's window:
        they are in the run file's drop counters).

    Examples
    --------
    A 1-ppr wheel at 600 rpm, then at 1200 rpm from 1 s:

    >>> import numpy as np
    >>> gate = SpeedTrigger(TriggerSpec.parse("rising:900"), EncoderChannel(name="enc", ppr=1))
    >>> edges = np.concatenate([np.arange(10) * 0.1, 1.0 + np.arange(10) * 0.05])
    >>> [b.label for b in gate.feed(EdgeBlock("enc", edges)) if isinstance(b, EventBlock)]
    ['trigger start at 1200 rpm']
    >>> gate.state, round(gate.start_time, 3)  # the middle of the first fast revolution
    ('open', 1.025)
    """

    def __init__(
        self, spec: TriggerSpec, encoder: EncoderChannel, *, max_held_bytes: int = MAX_HELD_BYTES
    ) -> None:
        self.spec = spec
        self.encoder = encoder
        self.max_held_bytes = max_held_bytes
        self.state = ARMED
        self.input_rpm: float | None = None
        self.opened_at: tuple[float, float] | None = None
        self.stopped_at: tuple[float, float] | None = None
        self.dropped = 0
        self._armed_span: tuple[float, float] | None = None  # speeds seen while armed, rpm
        self._held: deque[_Held] = deque()
        self._events: list[EventBlock] = []  # events waiting for their time to be decided
        self._held_bytes = 0
        self._drops: deque[tuple[float, str, str, int]] = deque()  # (last, channel, counter, n)
        self._tail = np.empty(0)
        self._previous_rpm = math.nan
        self._confirm = _Confirmation(encoder.pulses_per_rev)
        self._seen_other_side = False
        self._measured_until = -math.inf
        self._now = -math.inf
        self._latest: dict[str, float] = {}

    @property
    def opened(self) -> bool:
        """True once the trigger has opened."""
        return self.opened_at is not None

    @property
    def closed(self) -> bool:
        """True once the run is complete (stop condition and ``post_s`` seen)."""
        return self.state == CLOSED

    @property
    def start_time(self) -> float | None:
        """Run time (s) the run starts at: the opening less ``pre_s``."""
        return None if self.opened_at is None else self.opened_at[0] - self.spec.pre_s

    @property
    def end_time(self) -> float | None:
        """Run time (s) the run ends at: the stop condition plus ``post_s``."""
        return None if self.stopped_at is None else self.stopped_at[0] + self.spec.post_s

    @property
    def held_bytes(self) -> int:
        """Bytes of data the trigger holds now."""
        return self._held_bytes

    def never_opened(self) -> str:
        """Why the trigger never opened, in a few words (for the one-line error)."""
        if self._armed_span is None:
            return (
                f"the trigger never opened (no input speed measured: {self.encoder.name!r} "
                "gave less than one revolution of edges)"
            )
        low, high = self._armed_span
        return f"the trigger never opened (input stayed at {low:.0f}-{high:.0f} rpm)"

    # -- feeding --------------------------------------------------------------------------

    def feed(self, block: Block) -> list[Block]:
        """The blocks to write now, given one more block (in the order blocks arrive)."""
        if self.state == CLOSED:
            return []
        if isinstance(block, EventBlock):  # held apart: an event's time holds up no data
            self._events.append(block)
            return self._release()
        span = _span(block)
        if span is not None:
            self._now = max(self._now, span[1])
            name = block_channel(block)
            self._latest[name] = max(self._latest.get(name, -math.inf), span[1])
        out: list[Block] = []
        if isinstance(block, EdgeBlock) and block.channel == self.encoder.name:
            out += self._measure(block.timestamps())
        last = self._now if span is None else span[1]  # counter updates: with the newest data
        self._held.append(_Held(block, last, _nbytes(block)))
        self._held_bytes += self._held[-1].nbytes
        out += self._release()
        return out

    def finish(self) -> list[Block]:
        """What the trigger still holds, at the end of the recording: written when it is
        open (the run then ends where the recording did; events after its newest data are
        dropped), dropped when it never opened."""
        self._events = [e for e in self._events if e.t <= self._now]  # none after the data
        out = self._release(everything=self.state in (OPEN, CLOSING))
        self._held.clear()
        self._held_bytes = 0
        self._events.clear()
        if self.opened:
            self.state = CLOSED
        return out

    # -- the speed ------------------------------------------------------------------------

    def _measure(self, edges: np.ndarray) -> list[Block]:
        """Follow the input speed over new edges of the trigger encoder; the trigger's
        events of any opening or stop they show."""
        n = self.encoder.pulses_per_rev
        edges = np.concatenate([self._tail, edges])
        self._tail = edges[-n:]
        ends, shaft_rpm = self.encoder.revolution_rpm(edges)
        if not shaft_rpm.size:
            return []
        times = ends - 30.0 / shaft_rpm  # the middle of each revolution
        rpm = shaft_rpm / self.encoder.speed_ratio
        self.input_rpm = float(rpm[-1])
        self._measured_until = float(times[-1])
        events: list[Block] = []
        if self.state == ARMED:
            found = self._confirm.scan(times, rpm, self._opening(rpm))
            seen = rpm if found is None else rpm[: found + 1]
            low, high = float(seen.min()), float(seen.max())
            if self._armed_span is not None:
                low, high = min(low, self._armed_span[0]), max(high, self._armed_span[1])
            self._armed_span = (low, high)
            if found is None:
                return events
            assert self._confirm.first is not None
            self.opened_at = self._confirm.first
            self.state = OPEN
            t, at = self.opened_at
            events.append(EventBlock(t, f"trigger start at {at:.0f} rpm"))
            events += self._drop_counts(t - self.spec.pre_s)
            self._confirm.reset()
            times, rpm = times[found + 1 :], rpm[found + 1 :]
        if self.state == OPEN and self.spec.has_stop and rpm.size:
            found = self._confirm.scan(times, rpm, self._stopping(rpm))
            if found is not None:
                assert self._confirm.first is not None
                self.stopped_at = self._confirm.first
                self.state = CLOSING
                t, at = self.stopped_at
                events.append(EventBlock(t, f"trigger stop at {at:.0f} rpm"))
        return events

    def _opening(self, rpm: np.ndarray) -> np.ndarray:
        """Which speeds meet the opening condition."""
        spec = self.spec
        if spec.mode == "range":
            return (rpm >= spec.rpm_low) & (rpm <= spec.rpm_high)
        assert spec.rpm_start is not None
        before = rpm < spec.rpm_start if spec.mode == "rising" else rpm > spec.rpm_start
        # a crossing: past rpm_start after a speed on the other side of it
        seen = self._seen_other_side | np.logical_or.accumulate(before)
        self._seen_other_side = bool(seen[-1])
        return ~before & seen

    def _stopping(self, rpm: np.ndarray) -> np.ndarray:
        """Which speeds meet the stop condition."""
        spec = self.spec
        if spec.mode == "range":
            return (rpm < spec.rpm_low) | (rpm > spec.rpm_high)
        if spec.mode == "rising":
            return rpm >= spec.rpm_stop
        return rpm <= spec.rpm_stop

    @property
    def _horizon(self) -> float:
        """Run time (s) up to which the speed has decided the trigger's state: a run of
        speeds meeting a condition, not yet confirmed, may still date the change at its
        first speed."""
        first = self._confirm.first
        return self._measured_until if first is None else min(first[0], self._measured_until)

    # -- holding and releasing ------------------------------------------------------------

    def _pop(self) -> _Held:
        held = self._held.popleft()
        self._held_bytes -= held.nbytes
        return held

    def _release(self, *, everything: bool = False) -> list[Block]:
        """Blocks the trigger lets go of now, cut to the run's window."""
        if self.state == ARMED:
            self._trim(self._horizon - self.spec.pre_s)
            return []
        start = self.start_time
        assert start is not None
        end = math.inf if self.end_time is None else self.end_time
        # before this time (s) nothing can be past the end (while the stop is not known)
        decided = (
            math.inf
            if everything or self.state == CLOSING or not self.spec.has_stop
            else (self._horizon + self.spec.post_s)
        )
        out: list[Block] = []
        while self._held:
            front = self._held[0]
            if not (
                front.last < max(decided, self._now - HOLD_S)
                or self._held_bytes > self.max_held_bytes
            ):
                break
            cut = _cut(self._pop().block, start, end)
            if cut is not None:
                out.append(cut)
        events, self._events = self._events, []
        for event in events:  # each once its time is decided, if it is within the run
            if decided <= event.t < end:
                self._events.append(event)
            elif start <= event.t < end:
                out.append(event)
        if self.state == CLOSING and self._complete():
            self.state = CLOSED
        return out

    def _complete(self) -> bool:
        """Whether every channel has delivered its data up to the run's end (or the
        newest data are :data:`HOLD_S` past it)."""
        end = self.end_time
        assert end is not None
        return self._now >= end + HOLD_S or all(t >= end for t in self._latest.values())

    def _trim(self, before: float) -> None:
        """Forget held blocks wholly before ``before`` s, and the oldest beyond the room."""
        while self._held and self._held[0].last < before:
            self._pop()
        while self._held and self._held_bytes > self.max_held_bytes:
            held = self._pop()
            counter = drop_counter(held.block)
            if counter is not None:
                channel = block_channel(held.block)
                self._drops.append((held.last, channel, counter, block_size(held.block)))
        while self._drops and self._drops[0][0] < before:
            self._drops.popleft()
        self._events = [e for e in self._events if e.t >= before][-MAX_HELD_EVENTS:]

    def _drop_counts(self, start: float) -> list[Block]:
        """Counter updates for what the buffer dropped within the run (from ``start`` s)."""
        totals: dict[tuple[str, str], int] = {}
        for last, channel, counter, n in self._drops:
            if last >= start:
                totals[channel, counter] = totals.get((channel, counter), 0) + n
        self._drops.clear()
        self.dropped += sum(totals.values())
        return [CountBlock(channel, counter, n) for (channel, counter), n in totals.items()]
