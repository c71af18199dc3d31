"""Live processing: what ``process`` computes, while a recording runs.

A :class:`LiveProcessor` takes the recorder's blocks (edges of encoders, samples of
sampled channels) and runs them through the same code as ``torsionlab process``:
encoder edges become pieces of the shaft's angle and torsional vibration
(:func:`~torsionlab.processing.pieces.shaft_pieces`,
:func:`~torsionlab.processing.pieces.torsional_pieces`), tracked per piece
(:func:`~torsionlab.processing.streams.track_piece`); sampled channels are resampled in
the input angle chunk by chunk (:class:`~torsionlab.processing.streams.SampledTrack`);
order cuts and the rpm-order map accumulate in
:class:`~torsionlab.processing.tracking.OrderTracks`. What differs from ``process`` is
only what cannot be known before the run ends:

* the speed reference grows as the run goes (:class:`LiveReference`: the input encoder's
  mean rotation, piece by piece, :func:`~torsionlab.processing.reference.profile_points`),
  so a sampled channel or another encoder waits until the reference reaches its data;
* there is no first pass over the whole run: a wheel's tooth errors are estimated from
  its first :data:`LEARN_REVOLUTIONS` revolutions (held back for it, then processed),
  compensated from then on and estimated again from all revolutions so far with every
  piece; and no sweeps are split: the RMS per rpm is given per pass
  through a speed bin (:class:`LiveBins`: a bin is done when the speed
  has left it by half a bin), and the map covers the speed range given for the session;
* pieces are short (:data:`~torsionlab.processing.pieces.MIN_PIECE_REVOLUTIONS`
  revolutions): what a revolution contributes is known about two pieces later (the
  smoothing of the mean rotation needs the revolutions after it).

Each encoder station and each sampled channel is processed in a thread of its own; the
recording thread only queues blocks (:meth:`LiveProcessor.add` never waits), so the
run file is written exactly as without live processing. A station whose queue is full
drops the block for the live view only, and counts it. :meth:`LiveProcessor.take`
gives what was computed since the last call (:class:`LiveUpdate`), with the lag from
the arrival of the newest data to its result, and the alarms of the limits
(:class:`Limit`) that were exceeded.

Times are s (run time), speeds rpm where named so, angles rad.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import queue
import threading
import time
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from torsionlab.acquisition.blocks import Block, EdgeBlock, SampledBlock
from torsionlab.acquisition.channels import ChannelSpec, EncoderChannel, SampledChannel
from torsionlab.acquisition.limits import Limit
from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import ShaftAngle, pitch_sizes, tooth_errors_from_sizes
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.pieces import (
    MIN_PIECE_REVOLUTIONS,
    TorsionalPiece,
    shaft_pieces,
    torsional_pieces,
)
from torsionlab.processing.plan import ANTI_ALIAS_MARGIN, pickup_notes
from torsionlab.processing.reference import (
    PROFILE_POINTS_PER_REV,
    SpeedReference,
    profile_points,
    reference_spec,
    samples_per_rev,
)
from torsionlab.processing.rpmbins import RpmMapResult, _SpeedBins, _time_weights
from torsionlab.processing.streams import (
    MARGIN_SAMPLES,
    SampledTrack,
    excluded_orders,
    survey_shaft,
    track_piece,
)
from torsionlab.processing.torsional import twist
from torsionlab.processing.tracking import OrderTracks

__all__ = [
    "KEEP_S",
    "Alarm",
    "LiveBins",
    "LiveProcessor",
    "LiveReference",
    "LiveUpdate",
]

#: Seconds of the speed reference (and of each station's vibration, for twist) kept.
KEEP_S = 30.0
#: Seconds of a sampled channel processed at a time (its margins come on top).
SAMPLED_CHUNK_S = 0.25
#: Blocks a station's queue holds before the live view drops some.
QUEUE_BLOCKS = 2048
#: Seconds a station waits for the speed reference at a time (then looks at its queue).
WAIT_S = 0.05
#: Revolutions of an encoder held at the start to estimate its tooth errors from (the
#: first pass of ``process`` takes the whole run): its live results begin after them.
LEARN_REVOLUTIONS = 40
#: Seconds a limit stays quiet after its alarm (one alarm per excursion, not per block).
ALARM_HOLD_S = 2.0


@dataclass(frozen=True)
class Alarm:
    """A limit exceeded: at run time ``t`` (s), input speed ``rpm``, by ``value``."""

    limit: Limit
    t: float
    rpm: float
    value: float

    @property
    def label(self) -> str:
        """The event's text: ``"alarm: enc_output order 2 above 0.001: 0.0013 at 2104 rpm"``."""
        return f"alarm: {self.limit.describe()}: {self.value:.4g} at {self.rpm:.0f} rpm"


@dataclass
class LiveUpdate:
    """What live processing computed since the last :meth:`LiveProcessor.take`.

    Attributes
    ----------
    rms : dict
        Per channel, ``(rpm, rms, t)`` of the speed bins done since (bin centre, RMS in the
        channel's unit, run time the pass ended).
    cuts : dict
        Per channel and input order, ``(t, rpm, magnitude)`` of the order blocks done.
    maps : dict
        Per channel whose rpm-order map changed, the map so far.
    alarms : list of Alarm
    notes : list of str
        What the live processing could not do (a station restarted, a queue dropped).
    lag_s : list of float
        Seconds from the arrival of each result's newest data to the result.
    """

    rms: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    cuts: dict[str, dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]] = field(
        default_factory=dict
    )
    maps: dict[str, RpmMapResult] = field(default_factory=dict)
    alarms: list[Alarm] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    lag_s: list[float] = field(default_factory=list)


class LiveReference:
    """The input speed profile as it grows: points appended by the reference encoder's
    thread, read by every other station (thread-safe; the last :data:`KEEP_S` s kept)."""

    def __init__(self, name: str) -> None:
        self.name = name
        self._t = np.empty(0)
        self._rpm = np.empty(0)
        self._angle = np.empty(0)
        self._changed = threading.Condition()
        self.closed = False

    def extend(self, t: np.ndarray, rpm: np.ndarray, angle: np.ndarray) -> None:
        """Append profile points later than those held (s, rpm, rad)."""
        with self._changed:
            later = t > (self._t[-1] if self._t.size else -np.inf)
            keep = self._t >= (t[-1] if t.size else 0.0) - KEEP_S
            self._t = np.concatenate([self._t[keep], t[later]])
            self._rpm = np.concatenate([self._rpm[keep], rpm[later]])
            self._angle = np.concatenate([self._angle[keep], angle[later]])
            self._changed.notify_all()

    def close(self) -> None:
        """No more points will come: waiting stations stop waiting."""
        with self._changed:
            self.closed = True
            self._changed.notify_all()

    @property
    def t_end(self) -> float:
        """Run time of the last point, s (-inf before the first)."""
        with self._changed:
            return float(self._t[-1]) if self._t.size else -np.inf

    def wait(self, t: float, timeout: float) -> bool:
        """Wait up to ``timeout`` s until the profile reaches run time ``t``; True if it does."""
        with self._changed:
            return self._changed.wait_for(
                lambda: self.closed or (self._t.size > 0 and self._t[-1] >= t), timeout
            ) and bool(self._t.size and self._t[-1] >= t)

    def snapshot(self) -> SpeedReference | None:
        """The profile held, as a :class:`~torsionlab.processing.reference.SpeedReference`
        (None before two points)."""
        with self._changed:
            if self._t.size < 2:
                return None
            return SpeedReference(self.name, self._t, self._rpm, self._angle)

    def rpm_at(self, t: np.ndarray) -> np.ndarray:
        """Input speed (rpm) at run times ``t`` (NaN outside what is held)."""
        with self._changed:
            if self._t.size < 2:
                return np.full(np.shape(t), np.nan)
            return np.interp(t, self._t, self._rpm, left=np.nan, right=np.nan)

    def time_at(self, angle: np.ndarray) -> np.ndarray:
        """Run time (s) at which the input shaft reaches ``angle`` (rad)."""
        with self._changed:
            return np.interp(angle, self._angle, self._t)


class LiveBins:
    """RMS per speed bin, one value per pass through a bin.

    Values go to the bin of their speed, as in ``process``; a bin's pass is done when
    the speed has moved more than half a bin width beyond it (a speed wavering at a
    bin's edge does not end it), and its RMS is then given by :meth:`done`. Takes values
    like :class:`~torsionlab.processing.tracking.SweepBins` (``add(x, t)``).

    Parameters
    ----------
    reference : LiveReference
        Gives each value's speed.
    bin_rpm : float
        Bin width, rpm.
    rpm_range : (float, float)
        Range of the bins, rpm.

    Examples
    --------
    >>> reference = LiveReference("ramp")
    >>> t = np.linspace(0.0, 10.0, 1001)
    >>> reference.extend(t, 1000.0 + 100.0 * t, np.cumsum(t))
    >>> bins = LiveBins(reference, bin_rpm=100.0, rpm_range=(0.0, 6000.0))
    >>> bins.add(np.full(t.size, 2.0), t)
    >>> rpm, rms, _ = bins.done()
    >>> rpm.tolist()[:3], rms.round(6).tolist()[:3]
    ([1050.0, 1150.0, 1250.0], [2.0, 2.0, 2.0])
    """

    def __init__(
        self, reference: LiveReference, *, bin_rpm: float, rpm_range: tuple[float, float]
    ) -> None:
        self.reference = reference
        self.bins = _SpeedBins(bin_rpm, *rpm_range)
        self._open: dict[int, list[float]] = {}  # bin -> [energy, duration, last time]
        self._done: list[tuple[float, float, float]] = []

    def add(self, x: np.ndarray, t: np.ndarray, *, samples_per_value: int = 1) -> None:
        """Add values ``x`` at run times ``t`` (s, increasing); ``samples_per_value`` is
        accepted for :class:`~torsionlab.processing.tracking.Bins` (each value counts for
        its time span)."""
        x = np.asarray(x, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64)
        if t.size < 2:
            return
        weights = _time_weights(t)
        rpm = self.reference.rpm_at(t)
        index = np.full(t.shape, -1, np.int64)
        known = np.isfinite(rpm)
        index[known] = self.bins.index(rpm[known])
        keep = (index >= 0) & (index < self.bins.n) & np.isfinite(x)
        if not keep.any():
            return
        occupied, which = np.unique(index[keep], return_inverse=True)
        energy = np.bincount(which, weights=weights[keep] * x[keep] ** 2)
        duration = np.bincount(which, weights=weights[keep])
        last = np.full(occupied.size, -np.inf)
        np.maximum.at(last, which, t[keep])
        for b, e, d, tl in zip(occupied.tolist(), energy, duration, last, strict=True):
            cell = self._open.setdefault(b, [0.0, 0.0, tl])
            cell[0] += e
            cell[1] += d
            cell[2] = max(cell[2], tl)
        now = rpm[known][-1] / self.bins.width - self.bins.first  # in bins
        self.close(lambda b: now < b - 0.5 or now >= b + 1.5)

    def close(self, which: Callable[[int], bool] = lambda b: True) -> None:
        """End the open passes of the bins ``which`` picks (all of them by default)."""
        for b in [b for b in self._open if which(b)]:
            energy, duration, t_end = self._open.pop(b)
            if duration > 0:
                centre = (b + self.bins.first + 0.5) * self.bins.width
                self._done.append((centre, math.sqrt(energy / duration), t_end))

    def done(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The passes done since the last call, in the order they ended: bin centres (rpm),
        RMS (the values' unit), the times of their last values (s)."""
        done, self._done = sorted(self._done, key=lambda d: d[2]), []
        if not done:
            empty = np.empty(0)
            return empty, empty, empty
        rpm, rms, t = (np.array(column) for column in zip(*done, strict=True))
        return rpm, rms, t


class _Station(ABC):
    """One channel's live processing: its queue, thread, bins and tracks."""

    def __init__(self, spec: ChannelSpec, processor: LiveProcessor) -> None:
        self.spec = spec
        self.processor = processor
        self.queue: queue.Queue[tuple[Block, float] | None] = queue.Queue(QUEUE_BLOCKS)
        self.dropped = 0
        self.bins = LiveBins(
            processor.reference, bin_rpm=processor.p.bin_rpm, rpm_range=processor.rpm_range
        )
        self.tracks: OrderTracks
        self.sent_parts = 0
        self.checked_parts = 0  # parts compared with the limits
        self.map_sent = 0
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._run, name=f"live {spec.name}", daemon=True)

    def _run(self) -> None:
        try:
            self.run()
        except Exception as exc:  # the live view goes on without this station
            self.processor.note(f"{self.spec.name}: live processing stopped ({exc})")

    @abstractmethod
    def run(self) -> None:
        """Process the queued blocks until the queue's end (None)."""

    def collect(self, update: LiveUpdate, band_hz: float | None = None) -> None:
        """Put what was done since the last call into ``update``."""
        with self.lock:
            rpm, rms, t = self.bins.done()
            parts = self.tracks.parts[self.sent_parts :]
            self.sent_parts += len(parts)
            changed = len(self.tracks.parts) != self.map_sent
            self.map_sent = len(self.tracks.parts)
            result = self.tracks.map.result() if changed and self.tracks.parts else None
        name = self.spec.name
        if rpm.size:
            update.rms[name] = (rpm, rms, t)
        if parts:
            times, speeds, magnitude, _ = (np.concatenate(a) for a in zip(*parts, strict=True))
            cuts = {}
            for k, order in enumerate(self.tracks.orders):
                values = magnitude[:, k].copy()
                if band_hz is not None:
                    values[order * speeds / 60.0 > band_hz] = np.nan
                cuts[order] = (times, speeds, values)
            update.cuts[name] = cuts
        if result is not None and result.rpm.size:
            update.maps[name] = result


class _EncoderStation(_Station):
    """An encoder station: edge times through the pieces of ``process``."""

    spec: EncoderChannel

    def __init__(
        self, spec: EncoderChannel, processor: LiveProcessor, *, reference: bool, torsional: bool
    ) -> None:
        super().__init__(spec, processor)
        self.is_reference = reference
        self.torsional = torsional  # False: the speed only (too few pulses for the orders)
        p = processor.p
        self.tracks = OrderTracks(
            samples_per_rev=spec.ppr, ratio=spec.speed_ratio, orders=p.orders,
            revolutions=p.revolutions, max_order=p.max_order, rpm_range=processor.rpm_range,
            bin_rpm=p.bin_rpm,
        )  # fmt: skip
        self.arrivals: deque[tuple[float, float]] = deque()  # (last edge time, wall time)
        self.vibration: deque[tuple[np.ndarray, np.ndarray]] = deque()  # (t, theta), KEEP_S

    def _edges(self) -> Iterator[np.ndarray]:
        while True:
            item = self.queue.get()
            if item is None:
                return
            block, arrived = item
            assert isinstance(block, EdgeBlock)
            edges = block.timestamps()
            if edges.size:
                self.arrivals.append((float(edges[-1]), arrived))
                yield edges

    def _arrival(self, t_last: float) -> float:
        """Wall time at which the edge at run time ``t_last`` (s) arrived."""
        while len(self.arrivals) > 1 and self.arrivals[0][0] < t_last:
            self.arrivals.popleft()
        return self.arrivals[0][1] if self.arrivals else time.monotonic()

    def run(self) -> None:
        spec, processor = self.spec, self.processor
        edges = self._edges()
        while True:  # a piece that fails (edges going back, too few) restarts the pieces
            held: list[np.ndarray] = []
            while sum(h.size for h in held) < LEARN_REVOLUTIONS * spec.ppr:
                more = next(edges, None)
                if more is None:
                    break
                held.append(more)
            if not held:
                return
            try:
                errors = self._tooth_errors(held)
                pieces = shaft_pieces(
                    itertools.chain(held, edges), ppr=spec.ppr,
                    missing_teeth=spec.missing_teeth,
                    piece_edges=MIN_PIECE_REVOLUTIONS * spec.ppr,
                )  # fmt: skip
                if errors is not None:
                    pieces = self._refining(pieces, errors)
                for piece in torsional_pieces(pieces, errors=errors):
                    if piece.t.size:
                        self._piece(piece)
                return
            except ProcessingError as exc:
                if processor.closing:
                    return
                processor.note(f"{spec.name}: live pieces restarted ({exc})")
                with self.lock:
                    self.tracks.reset()

    def _tooth_errors(self, held: list[np.ndarray]) -> np.ndarray | None:
        """The wheel's tooth errors from its first revolutions, as ``process`` estimates
        them over the whole run (zeros when these are too few; None for a wheel too
        coarse for the estimate)."""
        spec = self.spec
        if not self.processor.p.compensates(spec.ppr):
            return None
        errors = np.zeros(spec.ppr)
        pieces = shaft_pieces(held, ppr=spec.ppr, missing_teeth=spec.missing_teeth)
        with contextlib.suppress(ProcessingError):  # too short: the pieces refine it
            errors[:] = survey_shaft(pieces, spec, self.processor.p).errors
        return errors

    def _refining(self, pieces: Iterator[ShaftAngle], errors: np.ndarray) -> Iterator[ShaftAngle]:
        """The pieces, passing by: their pitch sizes summed and ``errors`` estimated again in
        place from all of them with every piece (as ``process`` estimates them from the
        whole run), for the pieces that follow."""
        exclude = excluded_orders(self.spec, self.processor.p)
        sizes = np.zeros(self.spec.ppr)
        counts = np.zeros(self.spec.ppr)
        for piece in pieces:
            s, c = pitch_sizes(piece)
            sizes += s
            counts += c
            with contextlib.suppress(ProcessingError):  # a tooth not seen yet
                errors[:] = tooth_errors_from_sizes(sizes, counts, exclude_orders=exclude)
            yield piece

    def _piece(self, piece: TorsionalPiece) -> None:
        spec, processor = self.spec, self.processor
        # every few pitches as ``process``'s profile, and the piece's last point: the
        # reference then reaches as far as the piece
        step = max(1, spec.ppr // PROFILE_POINTS_PER_REV)
        points = np.unique(np.r_[np.arange(0, piece.grid.size, step), piece.grid.size - 1])
        t, rpm, angle = profile_points(
            piece.grid[points], piece.smooth_t[points], speed_ratio=spec.speed_ratio
        )
        if self.is_reference:
            processor.reference.extend(t, rpm, angle)
        else:  # the reference must reach this piece's end before it is tracked
            end = float(piece.smooth_t[-1])
            while not processor.reference.wait(end, WAIT_S):
                if processor.reference.closed:
                    return
        reference = processor.reference.snapshot()
        if reference is None or not self.torsional:
            return
        with self.lock:
            track_piece(piece, self.bins, self.tracks, reference)
            self.vibration.append((piece.t, piece.theta))
            while self.vibration and self.vibration[0][0][-1] < piece.t[-1] - KEEP_S:
                self.vibration.popleft()
        processor.lagged(self._arrival(float(piece.t[-1])))
        processor.check_limits(self, piece.t, piece.theta)

    def recent_vibration(self, t_from: float) -> tuple[np.ndarray, np.ndarray]:
        """The torsional vibration held from run time ``t_from`` (s) on, ``(t, theta)``."""
        with self.lock:
            parts = [(t, x) for t, x in self.vibration if t[-1] >= t_from]
        if not parts:
            return np.empty(0), np.empty(0)
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def collect(self, update: LiveUpdate, band_hz: float | None = None) -> None:
        if self.torsional:  # a speed-only pickup gives the reference, no results
            super().collect(update)


class _SampledStation(_Station):
    """A sampled channel: resampled in the input angle, chunk by chunk, with margins."""

    spec: SampledChannel

    def __init__(self, spec: SampledChannel, processor: LiveProcessor) -> None:
        super().__init__(spec, processor)
        p = processor.p
        low, high = processor.rpm_range
        spr = samples_per_rev(p.max_order, max(low, high / 16.0), high)
        reference = processor.reference
        self.tracks = OrderTracks(
            samples_per_rev=spr, ratio=1.0, orders=p.orders, revolutions=p.revolutions,
            max_order=p.max_order, rpm_range=processor.rpm_range, bin_rpm=p.bin_rpm,
            angle_to_time=reference.time_at,
        )  # fmt: skip
        self.track = SampledTrack(
            self.bins, self.tracks, samples_per_rev=spr, max_order=p.max_order
        )
        self.margin = min(MARGIN_SAMPLES, max(64, round(spec.fs * 0.05)))
        self.chunk = max(self.margin, round(spec.fs * SAMPLED_CHUNK_S))

    def run(self) -> None:
        held = np.empty(0)  # samples from the back margin on
        t0 = 0.0  # time of held[0]
        own_start = 0  # index in held of the first own sample not yet processed
        arrived = time.monotonic()
        fs = self.spec.fs
        finished = False
        while not finished:
            item = self.queue.get()
            if item is None:
                finished = True
            else:
                block, arrived = item
                assert isinstance(block, SampledBlock)
                samples = np.asarray(block.samples, dtype=np.float64)
                expected = t0 + held.size / fs
                if held.size and abs(block.t0 - expected) > 0.5 / block.fs:  # a gap
                    self._process(held, t0, own_start, held.size, arrived, final=True)
                    held, own_start = np.empty(0), 0
                if held.size == 0:
                    t0 = block.t0
                held = np.concatenate([held, samples])
            # own samples to process: all but the forward margin (everything at the end)
            while held.size - own_start >= self.chunk + (0 if finished else self.margin):
                stop = own_start + self.chunk
                if not self._process(held, t0, own_start, stop, arrived, final=finished):
                    break
                own_start = stop
                cut = max(0, own_start - self.margin)
                held, t0, own_start = held[cut:], t0 + cut / fs, own_start - cut
            if finished and held.size > own_start:
                self._process(held, t0, own_start, held.size, arrived, final=True)

    def _process(
        self, held: np.ndarray, t0: float, start: int, stop: int, arrived: float, *, final: bool
    ) -> bool:
        """Track the own samples ``start:stop`` of ``held`` once the reference reaches past
        them; False when it has not (yet) and the chunk waits."""
        fs = self.spec.fs
        end = t0 + (min(stop + self.margin, held.size) - 1) / fs
        reference = self.processor.reference
        if not reference.wait(end, 0.0 if final else WAIT_S) and not final:
            return False
        snapshot = reference.snapshot()
        if snapshot is None:
            return True
        upto = min(stop + self.margin, held.size)
        with self.lock:
            self.track.add(held[:upto], t0, fs, slice(start, stop), snapshot)
        self.processor.lagged(arrived)
        self.processor.check_limits(self, None, None)
        return True

    def collect(self, update: LiveUpdate, band_hz: float | None = None) -> None:
        super().collect(update, band_hz=self.spec.fs / ANTI_ALIAS_MARGIN)


class LiveProcessor:
    """Live processing of a recording's encoders and sampled channels (see the module notes).

    Parameters
    ----------
    specs : sequence of ChannelSpec
        The run's channels (encoders and sampled ones are processed; CAN is not).
    p : ProcessingParameters, optional
        Orders, bin width, block length, highest order: as for ``process``.
    rpm_range : (float, float)
        Speed range of the session's bins and map, rpm.
    limits : sequence of Limit
        Limit alarms.

    Raises
    ------
    ValueError
        If a limit names a channel that is not processed, or the speed range is empty.
    """

    def __init__(
        self,
        specs: Sequence[ChannelSpec],
        *,
        p: ProcessingParameters | None = None,
        rpm_range: tuple[float, float] = (0.0, 6000.0),
        limits: Sequence[Limit] = (),
    ) -> None:
        p = p or ProcessingParameters()
        wanted = [limit.order for limit in limits if limit.order is not None]
        extra = tuple(o for o in dict.fromkeys(wanted) if o not in p.orders)
        self.p = replace(p, more_orders=p.more_orders + extra) if extra else p
        low, high = float(rpm_range[0]), float(rpm_range[1])
        if not (0 <= low < high and math.isfinite(high)):
            raise ValueError(f"rpm_range={rpm_range!r} must be increasing, from 0 rpm up")
        self.rpm_range = (low, high)
        encoders = [s for s in specs if isinstance(s, EncoderChannel)]
        chosen = reference_spec(encoders)
        self.reference = LiveReference(chosen.name if chosen else "")
        self.stations: dict[str, _Station] = {}
        self._notes: list[str] = []
        if chosen is not None:  # without an encoder there is no speed to process against
            for spec in specs:
                if isinstance(spec, EncoderChannel):
                    # a pickup too coarse for the orders gives the speed only (as in process)
                    notes, torsional = pickup_notes(spec, self.p)
                    if torsional or spec is chosen:
                        self.stations[spec.name] = _EncoderStation(
                            spec, self, reference=spec is chosen, torsional=torsional
                        )
                    if not torsional:
                        self._notes += [n for n in notes if "speed only" in n]
                elif isinstance(spec, SampledChannel):
                    self.stations[spec.name] = _SampledStation(spec, self)
        self.limits = list(limits)
        for limit in self.limits:
            for name in (limit.channel, limit.other):
                if name is not None and name not in self.channels:
                    why = (
                        "gives the speed only (too few pulses per revolution for the orders)"
                        if name in self.stations
                        else "is not processed"
                    )
                    raise ValueError(f"limit {limit.describe()!r}: {name!r} {why}")
            if limit.kind == "twist" and not all(
                isinstance(self.stations[n], _EncoderStation) for n in (limit.channel, limit.other)
                if n is not None
            ):  # fmt: skip
                raise ValueError(f"limit {limit.describe()!r}: twist is between two encoders")
        self.closing = False
        self._lock = threading.Lock()
        self._alarms: list[Alarm] = []
        self._lags: list[float] = []
        self._quiet_until: dict[Limit, float] = {}
        self._started = False

    @property
    def channels(self) -> list[str]:
        """The channels that give live results (RMS, cuts, maps), in the run's order."""
        return [
            name for name, station in self.stations.items() if getattr(station, "torsional", True)
        ]

    @property
    def active(self) -> bool:
        """True when there is anything to process (an encoder gives the speed)."""
        return bool(self.stations)

    def start(self) -> None:
        """Start the stations' threads."""
        if not self._started:
            self._started = True
            for station in self.stations.values():
                station.thread.start()

    def add(self, block: Block) -> None:
        """Queue a block for its station (never waits: a full queue drops it, counted)."""
        if not isinstance(block, EdgeBlock | SampledBlock):
            return
        station = self.stations.get(block.channel)
        if station is None:
            return
        try:
            station.queue.put_nowait((block, time.monotonic()))
        except queue.Full:
            station.dropped += 1

    def note(self, text: str) -> None:
        """Record what the live processing could not do (shown with the next update)."""
        with self._lock:
            self._notes.append(text)

    def lagged(self, arrived: float) -> None:
        """A result is done whose newest data arrived at monotonic time ``arrived``."""
        with self._lock:
            self._lags.append(time.monotonic() - arrived)

    def check_limits(
        self, station: _Station, t: np.ndarray | None, theta: np.ndarray | None
    ) -> None:
        """Compare a station's newest values with the limits on it; alarms are kept for
        :meth:`take` (one per excursion: a limit is quiet :data:`ALARM_HOLD_S` after)."""
        name = station.spec.name
        for limit in self.limits:
            found: tuple[float, float] | None = None  # (t, value)
            if limit.kind == "order" and limit.channel == name:
                with station.lock:
                    parts = station.tracks.parts[station.checked_parts :]
                    station.checked_parts += len(parts)
                k = station.tracks.orders.index(limit.order)
                for times, _, magnitude, _ in parts:
                    over = np.flatnonzero(magnitude[:, k] > limit.above)
                    if over.size:
                        found = (float(times[over[0]]), float(magnitude[over[0], k]))
                        break
            elif limit.kind == "twist" and name in (limit.channel, limit.other) and t is not None:
                assert theta is not None and limit.other is not None
                a = self.stations[limit.channel]
                b = self.stations[limit.other]
                assert isinstance(a, _EncoderStation) and isinstance(b, _EncoderStation)
                va = a.recent_vibration(float(t[0]))
                vb = b.recent_vibration(float(t[0]))
                if va[0].size < 2 or vb[0].size < 2:
                    continue
                times, values = twist(
                    va, vb, ratio_a=a.spec.speed_ratio, ratio_b=b.spec.speed_ratio
                )
                over = np.flatnonzero(np.abs(values) > limit.above)
                if over.size:
                    found = (float(times[over[0]]), float(np.abs(values).max()))
            if found is None:
                continue
            t_alarm, value = found
            with self._lock:
                if t_alarm < self._quiet_until.get(limit, -np.inf):
                    continue
                self._quiet_until[limit] = t_alarm + ALARM_HOLD_S
                rpm = float(self.reference.rpm_at(np.array([t_alarm]))[0])
                self._alarms.append(Alarm(limit, t_alarm, rpm, value))

    def take(self) -> LiveUpdate:
        """What was computed since the last call."""
        update = LiveUpdate()
        for station in self.stations.values():
            station.collect(update)
            if station.dropped:
                update.notes.append(
                    f"{station.spec.name}: {station.dropped} blocks dropped by the live view"
                )
                station.dropped = 0
        with self._lock:
            update.alarms, self._alarms = self._alarms, []
            update.notes[:0], self._notes = self._notes, []
            update.lag_s, self._lags = self._lags, []
        return update

    def close(self, timeout_s: float = 5.0) -> None:
        """Process what is queued (within ``timeout_s``) and stop the threads."""
        self.closing = True
        deadline = time.monotonic() + timeout_s
        for station in self.stations.values():
            with contextlib.suppress(queue.Full):
                station.queue.put(None, timeout=max(0.0, deadline - time.monotonic()))
        reference = next(
            (s for s in self.stations.values() if getattr(s, "is_reference", False)), None
        )
        if reference is not None:
            reference.thread.join(max(0.0, deadline - time.monotonic()))
        self.reference.close()
        for station in self.stations.values():
            station.thread.join(max(0.0, deadline - time.monotonic()))
            with station.lock:
                station.bins.close()  # the bins the speed was still in
