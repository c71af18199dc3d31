"""The live view of a recording with live processing: what ``acquire --live`` shows.

:class:`LiveView` is a recorder sink. Every block goes to the raw view
(:class:`~torsionlab.acquisition.rerun_sink.RerunSink`: channels, speeds, CAN signals,
counters and events on the ``time`` timeline) and to a
:class:`~torsionlab.processing.live.LiveProcessor`; a thread takes what the processing
computed about :data:`UPDATE_S` apart and sends it in the layout of
:mod:`~torsionlab.reports.rerun_layout` (sent first, as the recording's blueprint):

* RMS per speed bin and order cuts of every station on the ``rpm`` timeline (a bin as
  soon as the speed has left it, an order block as soon as its revolutions are in);
* each station's rpm-order map, growing, as a colour image with rpm and order labels;
* limit alarms in ``alarms`` (and as events in the run file: the recorder is asked to
  write them, :meth:`~torsionlab.acquisition.recorder.Recorder.post`), and what the
  processing could not do in ``events``;
* the processing's own lag (:attr:`LiveView.lags`: seconds from the arrival of a
  result's newest data to the result).

Nothing here holds up the recording: :meth:`write` queues, a full queue or a viewer that
cannot take more skips data of the view only (counted), never of the run file.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Sequence
from functools import partial
from typing import Any, Protocol

import numpy as np

from torsionlab.acquisition.benchconfig import BenchConfig
from torsionlab.acquisition.blocks import Block, EventBlock
from torsionlab.acquisition.channels import CanBus, ChannelSpec, EncoderChannel, SampledChannel
from torsionlab.acquisition.rerun_sink import RerunSink, log_at
from torsionlab.errors import ConfigError
from torsionlab.processing.live import LiveProcessor, LiveUpdate
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.reports.rerun_layout import (
    RPM,
    blueprint,
    blueprint_module,
    cut_path,
    map_archetypes,
    map_path,
    rms_path,
    send_series,
)

__all__ = ["UPDATE_S", "LiveView", "live_blueprint", "live_view"]

#: Seconds between the view's updates of the processed quantities.
UPDATE_S = 0.1
#: Seconds between two updates of one map (it is the largest thing sent).
MAP_UPDATE_S = 1.0


class _Poster(Protocol):
    def post(self, block: EventBlock) -> None: ...


def _unit(spec: ChannelSpec) -> str:
    """The unit of a processed channel's values: rad for an encoder's torsional angle."""
    return "rad" if isinstance(spec, EncoderChannel) else getattr(spec, "unit", "")


def live_blueprint(
    rrb: Any, specs: Sequence[ChannelSpec], processed: Sequence[str], *, can: bool = False
) -> Any:
    """The layout of a live session of these channels, the ``processed`` ones with results
    (see :func:`~torsionlab.reports.rerun_layout.blueprint`), on the rpm timeline."""
    with_results = [s for s in specs if s.name in set(processed)]
    units = list(dict.fromkeys(_unit(s) for s in with_results))
    sensor_units = list(dict.fromkeys(s.unit for s in specs if isinstance(s, SampledChannel)))
    return blueprint(
        rrb,
        units=units,
        maps=[s.name for s in with_results],
        can=can,
        sensor_units=sensor_units,
        counters=True,
        timeline=RPM,
    )


class LiveView:
    """A recorder sink: the raw live view and live processing in one Rerun stream.

    Parameters
    ----------
    sink : RerunSink
        The raw view, whose stream the processed quantities join.
    processor : LiveProcessor
        The live processing (started by the view).
    specs : sequence of ChannelSpec
        The run's channels (units, names for the layout).
    can : bool
        Whether the run has CAN signals (a view for them).
    update_s : float
        Seconds between updates.
    """

    def __init__(
        self,
        sink: RerunSink,
        processor: LiveProcessor,
        specs: Sequence[ChannelSpec],
        *,
        can: bool = False,
        update_s: float = UPDATE_S,
    ) -> None:
        self.sink = sink
        self.processor = processor
        self.rr = sink.rr
        self.units = {s.name: _unit(s) for s in specs}
        self.update_s = update_s
        self.lags: list[float] = []
        self.alarms: list[str] = []
        self.notes: list[str] = []
        self._poster: _Poster | None = None
        self._map_sent: dict[str, float] = {}
        self._pending_maps: dict[str, Any] = {}
        self._stop = threading.Event()
        layout = live_blueprint(blueprint_module(), specs, processor.channels, can=can)
        sink.stream.send(partial(self.rr.send_blueprint, layout))
        processor.start()
        self._thread = threading.Thread(target=self._run, name="live view", daemon=True)
        self._thread.start()

    def bind(self, recorder: _Poster) -> None:
        """The recorder, to write alarms into the run file with (called by the recorder)."""
        self._poster = recorder

    def write(self, block: Block) -> None:
        """Take one block: to the raw view, and queued for the processing."""
        self.sink.write(block)
        self.processor.add(block)

    def _run(self) -> None:
        while not self._stop.wait(self.update_s):
            self._send(self.processor.take(), final=False)

    def _send(self, update: LiveUpdate, *, final: bool) -> None:
        rr, stream = self.rr, self.sink.stream
        self.lags += update.lag_s
        for name, (rpm, rms, t) in update.rms.items():
            send_series(rr, stream, rms_path(self.units[name], name), rms, t=t, rpm=rpm, offer=True)
        for name, cuts in update.cuts.items():
            for order, (t, rpm, magnitude) in cuts.items():
                keep = np.isfinite(magnitude) & np.isfinite(rpm)
                send_series(
                    rr, stream, cut_path(self.units[name], name, order), magnitude[keep],
                    t=t[keep], rpm=rpm[keep], offer=True,
                )  # fmt: skip
        self._pending_maps.update(update.maps)
        now = time.monotonic()
        for name in list(self._pending_maps):
            if final or now - self._map_sent.get(name, -np.inf) >= MAP_UPDATE_S:
                self._send_map(name, self._pending_maps.pop(name))
                self._map_sent[name] = now
        for alarm in update.alarms:
            self.alarms.append(alarm.label)
            entry = rr.TextLog(alarm.label, level=rr.TextLogLevel.WARN)
            stream.offer(partial(log_at, rr, "alarms", entry, t=alarm.t, rpm=alarm.rpm))
            if self._poster is not None:
                self._poster.post(EventBlock(alarm.t, alarm.label))
        for note in update.notes:
            self.notes.append(note)
            entry = rr.TextLog(note, level=rr.TextLogLevel.WARN)
            stream.offer(partial(log_at, rr, "events", entry, t=self.sink.last_t))

    def _send_map(self, name: str, result: Any) -> None:
        rr, stream = self.rr, self.sink.stream
        root = map_path(name)
        for suffix, parts in map_archetypes(rr, result, unit=self.units[name]):
            for part in parts if isinstance(parts, list) else [parts]:
                stream.offer(partial(rr.log, f"{root}/{suffix}", part, static=True))

    def finish(self) -> None:
        """Finish the processing (what is queued, within seconds) and send the rest, its
        alarms posted to the recorder (which calls this once the data are in, so that they
        reach the run file); once."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.processor.close()
        self._send(self.processor.take(), final=True)

    def close(self) -> list[str]:
        """:meth:`finish` (if the recorder has not), then close the stream; what the view did
        not get, one line each."""
        self.finish()
        return self.sink.close()


def live_view(
    config: BenchConfig,
    *,
    spawn: bool = False,
    url: str | None = None,
    rrd: str | os.PathLike[str] | None = None,
    where: str | None = None,
    process: bool = True,
    rpm_range: tuple[float, float] = (0.0, 6000.0),
    p: ProcessingParameters | None = None,
) -> RerunSink | LiveView:
    """The live view of a recording from a bench configuration: the raw view, with live
    processing (and the configuration's limit alarms, ``[[limit]]`` and ``acquire
    --limit``: :meth:`~torsionlab.acquisition.benchconfig.BenchConfig.with_limits`) unless
    ``process`` is False or the bench has no encoder to give a speed.

    Raises
    ------
    ConfigError
        If a limit watches a channel live processing gives no results for (a pickup that
        gives the speed only).
    SourceError
        At once when no viewer can be reached, or rerun-sdk is missing.
    """
    specs = config.channel_specs()
    encoders = {s.name: s for s in specs if isinstance(s, EncoderChannel)}
    units = {s.name: s.unit for s in specs if isinstance(s, SampledChannel)}
    try:
        processor = (
            LiveProcessor(specs, p=p, rpm_range=rpm_range, limits=config.limits)
            if process
            else None
        )
    except ValueError as exc:  # a limit on a channel live processing gives no results for
        raise ConfigError(str(exc), where="--limit") from None
    sink = RerunSink(encoders, units=units, spawn=spawn, url=url, rrd=rrd, where=where)
    if processor is None or not processor.active:
        return sink
    can = any(isinstance(s, CanBus) for s in specs)
    return LiveView(sink, processor, specs, can=can)
