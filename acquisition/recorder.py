"""Live recording: sources in reader threads, blocks fanned out to sinks.

One reader thread per source puts blocks into a bounded queue (python-can's
Notifier is the model); the recording thread takes them out, passes them
through the :class:`~torsionlab.acquisition.pipeline.SensorPipeline` and hands
the results to every sink (the run writer, a live view, progress). A full queue
drops the block and counts the drop in the run file, so a slow sink shows as
counted drops, never as silent loss or unbounded memory.

The recording ends when its duration has passed, when every finite source
(a timed virtual run, a replay) is finished (live buses then get a short grace
period to deliver what is in flight), when :meth:`Recorder.stop` is called
(Ctrl-C in ``torsionlab acquire``), or when a sink refuses a block (the run
writer on a full disk): nothing more is handed to any sink, the sources are
stopped and the sink's error is raised.

With a speed trigger (:mod:`~torsionlab.acquisition.trigger`) the sinks get only what
the trigger lets through, and the recording also ends when the trigger has closed.

Events (:class:`~torsionlab.acquisition.blocks.EventBlock`) reach the sinks through
:meth:`Recorder.post`, from any thread or from a sink: the recording thread delivers them
in the order they were posted, after the block it is writing. A sink with a method
``bind(recorder)`` is given the recorder once, before the sources start, to post with.
"""

from __future__ import annotations

import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from torsionlab.acquisition.benchconfig import BenchConfig
from torsionlab.acquisition.blocks import (
    DROP_COUNTERS,
    Block,
    CountBlock,
    EdgeBlock,
    EventBlock,
    FrameBlock,
    SampledBlock,
    block_channel,
    block_size,
    drop_counter,
)
from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.acquisition.pipeline import SensorPipeline
from torsionlab.acquisition.sources import Source
from torsionlab.acquisition.trigger import SpeedTrigger
from torsionlab.errors import SourceError

__all__ = ["Recorder", "RecordingStats", "Sink"]

#: Seconds live sources may still deliver after the finite sources finished.
GRACE_S = 0.5


class Sink(Protocol):
    """What the recorder hands blocks to (the run writer is one).

    A sink may also have a method ``bind(recorder)``: the recorder calls it once, before
    the sources start, so that the sink can :meth:`Recorder.post` events; and a method
    ``finish()``, called once the data are in, before the last posted events are written
    (a live view posts the alarms of its last results then).
    """

    def write(self, block: Block) -> None:
        """Take one block."""
        ...


@dataclass
class RecordingStats:
    """Running totals of a recording, for progress displays and the closing summary."""

    started: float = field(default_factory=time.monotonic)
    samples: int = 0
    edges: int = 0
    frames: int = 0
    dropped: int = 0
    input_rpm: float | None = None
    #: The speed trigger's state (``"armed"``, ``"open"``, ...), ``""`` without a trigger.
    trigger: str = ""
    warnings: list[str] = field(default_factory=list)
    per_channel: dict[str, int] = field(default_factory=dict)

    @property
    def elapsed(self) -> float:
        """Wall time since the start, s."""
        return time.monotonic() - self.started

    def add(self, block: Block, specs: dict[str, EncoderChannel]) -> None:
        """Account for one block written to the sinks."""
        if isinstance(block, CountBlock) and block.counter in DROP_COUNTERS:  # queue, buffer
            self.dropped += block.n
        if not isinstance(block, SampledBlock | EdgeBlock | FrameBlock):
            return
        n = block_size(block)
        if isinstance(block, SampledBlock):
            self.samples += n
        elif isinstance(block, FrameBlock):
            self.frames += n
        else:
            self.edges += n
            spec = specs.get(block.channel)
            if spec is not None:
                _, rpm = spec.revolution_rpm(block.timestamps())
                if rpm.size:
                    self.input_rpm = float(rpm[-1]) / spec.speed_ratio
        name = block_channel(block)
        self.per_channel[name] = self.per_channel.get(name, 0) + n


class Recorder:
    """Record from live sources into sinks.

    Parameters
    ----------
    config : BenchConfig
        The bench configuration the sources were made from.
    sources : sequence of Source
        Started by :meth:`run`, stopped when it ends.
    sinks : sequence of Sink
        Every processed block goes to each sink, in order.
    origin_epoch : float, optional
        Run time 0 as POSIX time (s); now when omitted.
    queue_blocks : int
        Capacity of the queue between reader threads and the recording thread.
    trigger : SpeedTrigger, optional
        The gate between the pipeline and the sinks; everything passes without it.

    Attributes
    ----------
    late_events : int
        Events posted after the recording ended, dropped.
    """

    def __init__(
        self,
        config: BenchConfig,
        sources: Sequence[Source],
        sinks: Sequence[Sink],
        *,
        origin_epoch: float | None = None,
        queue_blocks: int = 4096,
        trigger: SpeedTrigger | None = None,
    ) -> None:
        self.config = config
        self.origin_epoch = time.time() if origin_epoch is None else origin_epoch
        self.sources = list(sources)
        self.sinks = list(sinks)
        self.pipeline = SensorPipeline(config)
        self.stats = RecordingStats()
        self._queue: queue.Queue[Block] = queue.Queue(maxsize=queue_blocks)
        self._stop = threading.Event()
        self._errors: list[BaseException] = []
        self._sink_error: Exception | None = None
        self._drops: dict[tuple[str, str], int] = {}
        self._drops_lock = threading.Lock()
        self._encoders = {
            s.name: s.spec for s in config.sensors if isinstance(s.spec, EncoderChannel)
        }
        self.trigger = trigger
        self.late_events = 0
        self._posted: deque[EventBlock] = deque()
        self._post_lock = threading.Lock()
        self._ended = False

    def stop(self) -> None:
        """Ask the recording to end (from any thread or a signal handler)."""
        self._stop.set()

    def post(self, block: EventBlock) -> None:
        """Hand an event to every sink, from any thread (a sink's own too).

        Never waits: the recording thread delivers posted events in order, after the
        block it is writing, through the trigger like data. An event posted once the
        recording has ended is dropped and counted (:attr:`late_events`).

        Raises
        ------
        TypeError
            If ``block`` is not an :class:`~torsionlab.acquisition.blocks.EventBlock`.
        """
        if not isinstance(block, EventBlock):
            raise TypeError(f"post takes an EventBlock, not {type(block).__name__}")
        with self._post_lock:
            if self._ended:
                self.late_events += 1
            else:
                self._posted.append(block)

    def _finish_sinks(self) -> None:
        """Call ``finish()`` of the sinks that have one: the data are in, what a sink still
        has to post (a live view's last alarms) is posted now."""
        for sink in self.sinks:
            finish = getattr(sink, "finish", None)
            if callable(finish):
                try:
                    finish()
                except Exception as exc:  # raised by run() once the sources have stopped
                    self._sink_error = self._sink_error or exc

    def _deliver_posted(self, *, last: bool = False) -> None:
        """Hand the events posted so far to the sinks; with ``last``, refuse later ones."""
        with self._post_lock:
            posted, self._posted = list(self._posted), deque()
            self._ended = self._ended or last
        if posted:
            self._deliver(self._gated(posted))

    def _read(self, source: Source) -> None:
        try:
            while not self._stop.is_set() and not source.finished:
                for block in source.read(timeout=0.1):
                    try:
                        self._queue.put_nowait(block)
                    except queue.Full:
                        self._count_drop(block)
        except BaseException as exc:  # reported by run() once the others have stopped
            self._errors.append(exc)
            self._stop.set()

    def _count_drop(self, block: Block) -> None:
        counter = drop_counter(block)
        if counter is None:
            return
        with self._drops_lock:
            key = (block_channel(block), counter)
            self._drops[key] = self._drops.get(key, 0) + block_size(block)

    def _dispatch(self, block: Block) -> None:
        if self._sink_error is None:
            self._deliver(self._gated(self.pipeline.process(block)))

    def _gated(self, blocks: Sequence[Block]) -> list[Block]:
        """What the trigger lets through of ``blocks`` (all of them without a trigger)."""
        trigger = self.trigger
        if trigger is None:
            return list(blocks)
        out = [passed for block in blocks for passed in trigger.feed(block)]
        self.stats.trigger = trigger.state
        if not trigger.opened:  # nothing reaches the statistics yet: the trigger's speed
            self.stats.input_rpm = trigger.input_rpm
        if trigger.closed:
            self._stop.set()  # the run is complete
        return out

    def _deliver(self, blocks: list[Block]) -> None:
        for out in blocks:
            if self._sink_error is not None:
                return
            try:
                for sink in self.sinks:
                    sink.write(out)
            except Exception as exc:  # raised by run() once the sources have stopped
                self._sink_error = exc
                self._stop.set()
                return
            self.stats.add(out, self._encoders)

    def _flush_drops(self) -> None:
        with self._drops_lock:
            drops, self._drops = self._drops, {}
        if drops:
            counts: list[Block] = [CountBlock(c, counter, n) for (c, counter), n in drops.items()]
            self._deliver(self._gated(counts))

    def run(
        self,
        *,
        duration: float | None = None,
        on_progress: Callable[[RecordingStats], None] | None = None,
        progress_interval: float = 0.5,
    ) -> RecordingStats:
        """Record until ``duration`` s have passed, every source is finished, or :meth:`stop`.

        Raises
        ------
        SourceError
            If a source failed; everything received until then has reached the sinks.
        Exception
            What a sink raised when it refused a block (the run writer's
            :class:`~torsionlab.acquisition.runfile.writer.DiskFullError`); nothing
            was handed to the sinks after it.
        """
        self.stats = RecordingStats()
        for sink in self.sinks:
            bind = getattr(sink, "bind", None)
            if callable(bind):
                bind(self)
        threads = []
        try:
            for source in self.sources:
                source.start(self.origin_epoch)
            # the duration counts from when every source is open (a DAQ may take a while)
            self.stats = RecordingStats()
            for source in self.sources:
                thread = threading.Thread(
                    target=self._read, args=(source,), name=f"source-{source.name}", daemon=True
                )
                thread.start()
                threads.append(thread)
            last_progress = 0.0
            finite = [s for s in self.sources if s.finite]
            finished_at: float | None = None
            while True:
                if duration is not None and self.stats.elapsed >= duration:
                    self._stop.set()
                if finite and finished_at is None and all(s.finished for s in finite):
                    finished_at = self.stats.elapsed
                if finished_at is not None and self.stats.elapsed - finished_at >= GRACE_S:
                    self._stop.set()
                done = self._stop.is_set() or not any(t.is_alive() for t in threads)
                try:
                    block = self._queue.get(timeout=0.05)
                except queue.Empty:
                    if done:
                        break
                else:
                    self._dispatch(block)
                    if done and self._queue.empty() and not any(t.is_alive() for t in threads):
                        break
                self._deliver_posted()
                self._flush_drops()
                if (
                    on_progress is not None
                    and self.stats.elapsed - last_progress >= progress_interval
                ):
                    on_progress(self.stats)
                    last_progress = self.stats.elapsed
        finally:
            self._stop.set()
            for thread in threads:
                thread.join(timeout=5.0)
            for source in self.sources:
                source.stop()
            while not self._queue.empty():  # what the readers delivered before they stopped
                self._dispatch(self._queue.get_nowait())
            if self._sink_error is None:
                self._deliver(self._gated(self.pipeline.flush()))  # edges a tacho held back
            self._flush_drops()
            self._finish_sinks()  # their last events still reach the run file
            self._deliver_posted(last=True)
            if self.trigger is not None and self._sink_error is None:
                self._deliver(self.trigger.finish())  # what an open trigger still holds
                self.stats.trigger = self.trigger.state
        if self._sink_error is not None:
            raise self._sink_error
        if self._errors:
            error = self._errors[0]
            if isinstance(error, SourceError):
                raise error
            raise SourceError(f"source failed: {type(error).__name__}: {error}") from error
        return self.stats
