"""Live acquisition: a bench configuration's sources recorded into one run file.

:func:`acquire` opens every ``[[source]]`` the sensors use, records through a
:class:`~torsionlab.acquisition.recorder.Recorder` into a crash-safe
:class:`~torsionlab.acquisition.runfile.writer.RunWriter` and finalizes the file when
the duration ends, every source is finished, or the recording is stopped.

On a full disk (or at the file size limit, ``ulimit -f``) the recording stops while
:data:`MARGIN_FLUSHES` flush intervals of data still fit, the run file is finalized
with everything up to that flush and a
:class:`~torsionlab.acquisition.runfile.writer.DiskFullError` says what it keeps:
``disk full: recording stopped at 3.5 s; the run keeps 0.0-3.5 s (c.h5)``. A recording
is refused at the start when the room left cannot hold :data:`MIN_RECORD_S` of its data.

With a speed trigger (the configuration's ``[trigger]``,
:mod:`~torsionlab.acquisition.trigger`) the run file holds what the trigger let through,
from ``pre_s`` before its opening to ``post_s`` after its stop condition, and the recording
ends when the trigger has closed: one trigger, one run. A trigger that never opened leaves
no file: ``the trigger never opened (input stayed at 800-950 rpm); no run file is written``.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from torsionlab._attrs import utc_text
from torsionlab.acquisition.benchconfig import BenchConfig
from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.acquisition.recorder import Recorder, RecordingStats, Sink
from torsionlab.acquisition.runfile.writer import DiskFullError, RunWriter
from torsionlab.acquisition.sources import Source, open_source
from torsionlab.acquisition.trigger import speed_trigger
from torsionlab.errors import ConfigError, TorsionlabError

__all__ = ["MARGIN_FLUSHES", "MIN_RECORD_S", "acquire", "live_sources"]

#: Flush intervals of data kept free on the disk: the recording stops before less is left.
MARGIN_FLUSHES = 4
#: Seconds of data the disk must hold for a recording to start.
MIN_RECORD_S = 10.0


def live_sources(config: BenchConfig) -> list[Source]:
    """The sources the configuration's sensors record from, each with its sensors.

    Raises
    ------
    ConfigError
        If a sensor names no live source.
    """
    for sensor in config.sensors:
        if sensor.live is None or not sensor.live.source:
            raise ConfigError(
                'has no live source (add live = { source = "..." })',
                where=f"{config.path or 'bench config'}: sensor {sensor.name!r}",
            )
    sources = []
    for name, source_config in config.sources.items():
        fed = [s for s in config.sensors if s.live is not None and s.live.source == name]
        if fed:
            sources.append(open_source(source_config, fed))
    return sources


def acquire(
    config: BenchConfig,
    out: str | os.PathLike[str],
    *,
    duration: float | None = None,
    force: bool = False,
    flush_interval: float = 1.0,
    extra_sinks: Sequence[Sink] = (),
    on_progress: Callable[[RecordingStats], None] | None = None,
    on_start: Callable[[Recorder], None] | None = None,
) -> tuple[Path, RecordingStats]:
    """Record a run from the configuration's live sources.

    Parameters
    ----------
    config : BenchConfig
        Sensors and sources; its ``trigger`` (``[trigger]``) gates the recording.
    out : str or os.PathLike
        Run file to write (never overwritten without ``force``).
    duration : float, optional
        Seconds of wall time to record; until every source is finished or the
        recorder is stopped when omitted.
    force : bool
        Overwrite an existing run file.
    flush_interval : float
        Seconds between flushes of the run file (what a crash can lose at most).
    extra_sinks : list, optional
        More sinks (live views) beside the run writer.
    on_progress : callable, optional
        Called with the running statistics about twice a second.
    on_start : callable, optional
        Called with the recorder once it exists (to stop it from a signal handler).

    Returns
    -------
    (Path, RecordingStats)
        The finished run file and the recording's totals.

    Raises
    ------
    DiskFullError
        If the room left cannot hold :data:`MIN_RECORD_S` of data (nothing is written), or
        the disk filled up during the recording: the message says when it stopped and what
        the run file (named) keeps.
    ConfigError
        If the trigger names no encoder of the configuration (before anything is opened).
    TorsionlabError
        If the trigger never opened (no run file is left).
    """
    encoders = {s.name: s.spec for s in config.sensors if isinstance(s.spec, EncoderChannel)}
    trigger = speed_trigger(config.trigger, encoders)
    sources = live_sources(config)
    origin = time.time()
    info = dataclasses.replace(config.info, time_origin_utc=utc_text(origin))
    specs = config.channel_specs()
    writer = RunWriter(
        out,
        specs,
        info=info,
        force=force,
        flush_interval=flush_interval,
        margin_s=MARGIN_FLUSHES * flush_interval,
        min_record_s=MIN_RECORD_S,
    )
    recorder = Recorder(
        config, sources, [writer, *extra_sinks], origin_epoch=origin, trigger=trigger
    )
    if on_start is not None:
        on_start(recorder)
    try:
        stats = recorder.run(duration=duration, on_progress=on_progress)
    except DiskFullError:
        stats = recorder.stats
    except BaseException:
        if recorder.stats.samples + recorder.stats.edges + recorder.stats.frames == 0:
            writer.discard()  # nothing was recorded (a source did not open): leave nothing behind
        else:
            writer.close(publish=False)  # flushed and closed, kept as .partial.h5
        raise
    full = writer.out_of_room
    if full is not None and full.kept is None:  # nothing reached the disk: leave nothing
        writer.discard()
        raise _stopped(full, Path(out))
    if trigger is not None and not trigger.opened:  # an empty run is not published
        writer.discard()
        raise TorsionlabError(f"{trigger.never_opened()}; no run file is written", where=out)
    path = writer.close()
    if writer.removed_leftover is not None:
        stats.warnings.append(
            f"removed {writer.removed_leftover}, left by an import that did not finish"
        )
    full = writer.out_of_room
    if full is not None:
        raise _stopped(full, path)
    try:  # checks that need the whole recording; the run file stands either way
        recorder.pipeline.finish()
    except ConfigError as exc:
        stats.warnings.append(str(exc))
    return path, stats


def _stopped(full: DiskFullError, path: Path) -> DiskFullError:
    """The one line of a recording the disk stopped: when, and what the file keeps."""
    if full.kept is None:  # not one flush made it to the disk
        path.unlink(missing_ok=True)
        return full.restated(
            "disk full: recording stopped before anything was written; no run file is left",
            where=path,
        )
    start, end = full.kept
    stopped = end if full.stopped_at is None else full.stopped_at
    return full.restated(
        f"disk full: recording stopped at {stopped:.1f} s; the run keeps {start:.1f}-{end:.1f} s",
        where=path,
    )
