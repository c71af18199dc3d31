"""Import: replay files brought into one run file, on one time axis.

Each sensor of the bench configuration is matched to its data in the given
files: CAN sensors take the frames of the CAN logs (and MDF bus logging) among
them, other sensors the channel or column their ``replay`` binding names
(``replay.file`` picks among several files by a glob on the file name).
Files that record an absolute clock are aligned by it: run time 0 is the
earliest start among them; files without one start at run time 0.

Sampled channels must have the sample rate the configuration declares; tacho
pulse trains become edges, CAN frames are decoded with the bus's database, all
through the same pipeline as live recording. Any error removes the unfinished
output: an import can always be repeated, and no half-written run file is left. A disk
that fills up (or the file size limit, ``ulimit -f``) is one such error. The run file is
marked as an import's (root attribute ``origin = "import"``), so the ``.partial.h5`` of
an import that was killed is removed by the next one (unless a process still writes it).

A binding names a channel (``replay.channel``), a 1-based column (``replay.column``:
text columns, WAV channels, UFF records), or both (a column of a MATLAB matrix). Files
without a time base take the sensor's ``fs``. Encoder sensors read from a data channel
take its values as edge times in s (a one-column edge list, a time vector), which must
increase. Every sample must fit the sensor's ``dtype`` (1e308 does not fit float32; an
integer type takes whole numbers in its range). What the readers note about a file
without refusing it (a truncated WAV read as far as it goes, a time column with a gap)
is in :attr:`ImportSummary.notes`.

What files hold, and a bench configuration binding all of it (``torsionlab import
--list`` and ``--starter-config``), are in :mod:`torsionlab.acquisition.replay.starter`.

Its progress (``progress=``, :mod:`torsionlab._progress`): the task ``import: <run file>``
counts the sensors done, each sensor's task (``import: <sensor>``) the samples, edges or
frames read for it (how many there are is known only at the end).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from torsionlab._attrs import utc_text
from torsionlab._progress import Progress, Task, track
from torsionlab.acquisition.benchconfig import BenchConfig, Binding, SensorConfig
from torsionlab.acquisition.blocks import (
    Block,
    CountBlock,
    EdgeBlock,
    FrameBlock,
    SampledBlock,
    SignalBlock,
    block_size,
)
from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.pipeline import SensorPipeline
from torsionlab.acquisition.replay import ReplayFile, edge_problem, open_replay
from torsionlab.acquisition.runfile.appendtable import first_unfit
from torsionlab.acquisition.runfile.writer import DiskFullError, RunWriter
from torsionlab.errors import ConfigError, RunFileError, SourceError

__all__ = ["ImportSummary", "import_files"]


@dataclass
class ImportSummary:
    """What an import did: the run file, for every sensor its file(s) and count, the
    readers' notes (what was imported although it is not as it should be, file named), and
    the unfinished file of an earlier import it removed, if any."""

    path: Path
    sources: dict[str, list[str]] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    time_origin_utc: str = ""
    notes: list[str] = field(default_factory=list)
    removed_leftover: Path | None = None


def _candidates(sensor: SensorConfig, files: list[ReplayFile], *, frames: bool) -> list[ReplayFile]:
    pattern = sensor.replay.file if sensor.replay else ""
    chosen = [f for f in files if (f.has_frames if frames else f.has_channels)]
    if pattern:
        chosen = [f for f in chosen if fnmatch.fnmatch(f.path.name, pattern)]
    return chosen


def _binding_text(binding: Binding) -> str:
    """A replay binding as errors name it: ``channel 'acc'``, ``column 2``, or both."""
    parts = [f"channel {binding.channel!r}"] if binding.channel else []
    if binding.column is not None:
        parts.append(f"column {binding.column}")
    return " ".join(parts)


def _assign(config: BenchConfig, files: list[ReplayFile]) -> dict[str, list[ReplayFile]]:
    """The file(s) each sensor's data come from."""
    where = str(config.path or "bench config")
    assignment: dict[str, list[ReplayFile]] = {}
    for sensor in config.sensors:
        if sensor.kind == "can":
            logs = _candidates(sensor, files, frames=True)
            if not logs:
                raise SourceError(
                    f"no CAN log among the sources for sensor {sensor.name!r}", where=where
                )
            assignment[sensor.name] = logs
            continue
        if sensor.replay is None or not (sensor.replay.channel or sensor.replay.column):
            raise ConfigError(
                'has no replay channel (add replay = { channel = "..." } or { column = N })',
                where=f"{where}: sensor {sensor.name!r}",
            )
        channel, column = sensor.replay.channel, sensor.replay.column
        what = _binding_text(sensor.replay)
        data_files = _candidates(sensor, files, frames=False)
        holding = [f for f in data_files if f.holds(channel, column)]
        if len(holding) > 1:
            names = ", ".join(f.path.name for f in holding)
            raise ConfigError(
                f"{what} is in several sources ({names}); pick one with replay.file",
                where=f"{where}: sensor {sensor.name!r}",
            )
        if not holding:
            if len(data_files) == 1:
                raise data_files[0].missing(channel, sensor.name, column)
            names = ", ".join(f.path.name for f in data_files) or "none"
            raise SourceError(
                f"{what} of sensor {sensor.name!r} is in none of the sources ({names})",
                where=where,
            )
        assignment[sensor.name] = holding
    return assignment


def _sensor_blocks(sensor: SensorConfig, file: ReplayFile, offset: float) -> Iterator[Block]:
    """Blocks of one sensor's data in one file, times shifted by ``offset`` s."""
    spec = sensor.spec
    if sensor.kind == "can":
        bus_channel = sensor.replay.channel if sensor.replay else ""
        for frames in file.frames(bus_channel):
            frames["timestamp"] += offset
            yield FrameBlock(sensor.name, frames)
        return
    assert sensor.replay is not None
    channel, column = sensor.replay.channel, sensor.replay.column
    what = f"{_binding_text(sensor.replay)} of sensor {sensor.name!r}"
    finite = done = 0
    if isinstance(spec, EncoderChannel) and sensor.kind == "encoder":
        last: float | None = None
        for values in file.read_values(channel, sensor=sensor.name, column=column):
            bad = edge_problem(values, before=last)
            if bad is not None:
                before = values[:bad][np.isfinite(values[:bad])]
                previous = float(before[-1]) if before.size else last
                place = file.sample_place(channel, column, done + bad)
                raise SourceError(
                    f"edge times do not increase at {place}: {values[bad]:.9g} s after "
                    f"{previous:.9g} s ({what})",
                    where=file.path,
                )
            done += values.size
            usable = np.isfinite(values)
            if usable.any():
                last = float(values[usable][-1])
            finite += int(np.count_nonzero(usable))
            if not usable.all():
                yield CountBlock(sensor.name, "rejected_edges", int(np.count_nonzero(~usable)))
            edges = values[usable] + offset
            if spec.timebase_hz is None:
                yield EdgeBlock(sensor.name, edges)
            else:
                ticks = np.round(edges * spec.timebase_hz).astype(np.int64) + spec.tick_offset
                yield EdgeBlock(
                    sensor.name, ticks, timebase_hz=spec.timebase_hz, tick_offset=spec.tick_offset
                )
    else:
        declared = spec.fs if isinstance(spec, SampledChannel) else sensor.fs
        pieces = file.read_channel(channel, sensor=sensor.name, column=column, fs=declared)
        for piece in pieces:
            finite += int(np.count_nonzero(np.isfinite(piece.samples)))
            if declared is not None and not np.isclose(piece.fs, declared, rtol=1e-6):
                raise SourceError(
                    f"{_binding_text(sensor.replay)} is sampled at {piece.fs:.9g} Hz, "
                    f"sensor {sensor.name!r} declares fs={declared:.9g} Hz",
                    where=file.path,
                )
            samples = piece.samples
            if isinstance(spec, SampledChannel):
                samples = _stored(samples, spec, sensor, file, done)
            done += samples.size
            yield SampledBlock(sensor.name, piece.t0 + offset, declared or piece.fs, samples)
    if finite == 0:
        raise SourceError(
            f"{_binding_text(sensor.replay)} of sensor {sensor.name!r} holds no finite value",
            where=file.path,
        )


def _unit(sensor: SensorConfig) -> str:
    """What is read for a sensor (as :func:`_sensor_blocks` reads it)."""
    if sensor.kind == "can":
        return "frames"
    if isinstance(sensor.spec, EncoderChannel) and sensor.kind == "encoder":
        return "edges"
    return "samples"


def _stored(
    samples: np.ndarray, spec: SampledChannel, sensor: SensorConfig, file: ReplayFile, done: int
) -> np.ndarray:
    """Samples as the channel's ``dtype`` stores them (integer types: cast here); ``done``
    samples of the channel came before.

    Raises
    ------
    SourceError
        If a sample does not fit the type, naming its line or sample.
    """
    dtype = spec.dtype
    bad = first_unfit(samples, dtype)
    if bad is not None:
        assert sensor.replay is not None
        binding = sensor.replay
        place = file.sample_place(binding.channel, binding.column, done + bad)
        what = f"{_binding_text(binding)} of sensor {sensor.name!r}"
        kind = np.dtype(dtype)
        fits = (
            f"largest magnitude {np.finfo(kind).max:.3g}"
            if kind.kind == "f"
            else f"whole numbers {np.iinfo(kind).min} ... {np.iinfo(kind).max}"
        )
        raise SourceError(
            f"value {samples[bad]:.9g} at {place} ({what}) does not fit its dtype {dtype} "
            f'({fits}): set dtype = "float64" in its [[sensor]] entry, or correct the value',
            where=file.path,
        )
    return samples.astype(dtype) if np.dtype(dtype).kind in "iu" else samples


def _import_sensor(
    sensor: SensorConfig,
    files: list[ReplayFile],
    origin: float | None,
    pipeline: SensorPipeline,
    writer: RunWriter,
    read: Task,
) -> int:
    """One sensor's data from its files (times shifted onto the run's, which starts at the
    POSIX time ``origin`` where files record one) through the pipeline to the writer, the
    values read counted to ``read``; returns the values (edges, frames) written."""
    count = 0
    for file in files:
        offset = 0.0 if origin is None or file.start_epoch is None else file.start_epoch - origin
        for block in _sensor_blocks(sensor, file, offset):
            read.advance(block_size(block))
            for processed in pipeline.process(block):
                writer.write(processed)
                if not isinstance(processed, SignalBlock):  # frames, not values
                    count += block_size(processed)
    for processed in pipeline.flush(sensor.name):  # edges a tacho held back
        writer.write(processed)
        count += block_size(processed)
    return count


def _too_little_room(exc: DiskFullError, out: str | os.PathLike[str]) -> DiskFullError:
    """The one line of an import the disk cannot hold."""
    return exc.restated(
        f"disk full: {exc.left}, too little for this import; no run file is written", where=out
    )


def import_files(
    sources: Sequence[str | os.PathLike[str]],
    config: BenchConfig,
    out: str | os.PathLike[str],
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> ImportSummary:
    """Import replay files into one run file.

    Parameters
    ----------
    sources : sequence of path
        Replay files (see :mod:`torsionlab.acquisition.replay` for the formats).
    config : BenchConfig
        Sensors and their replay bindings.
    out : path
        Run file to write (never overwritten without ``force``).
    progress : Progress, optional
        Receives the sensors done and the values read for each (see the module
        documentation).

    Raises
    ------
    SourceError, ConfigError, RunFileError
        With the file and sensor named; no output file is left behind.
    DiskFullError
        If the run file does not fit in the room left (the disk, or the file size limit);
        no output file is left behind.
    """
    if not sources:
        raise ConfigError("no source files given")
    files: list[ReplayFile] = []
    try:
        for source in sources:
            files.append(open_replay(source))
        assignment = _assign(config, files)
        starts = [f.start_epoch for f in files if f.start_epoch is not None]
        origin = min(starts) if starts else None
        summary = ImportSummary(Path(out))
        info = config.info
        if origin is not None:
            summary.time_origin_utc = utc_text(origin)
            info = dataclasses.replace(info, time_origin_utc=summary.time_origin_utc)
        try:
            writer = RunWriter(out, config.channel_specs(), info=info, force=force, origin="import")
        except DiskFullError as exc:
            raise _too_little_room(exc, out) from None
        summary.removed_leftover = writer.removed_leftover
        try:
            pipeline = SensorPipeline(config)
            sensors = track(
                progress, f"import: {summary.path.name}", total=len(config.sensors), unit="sensors"
            )
            with sensors:
                for sensor in config.sensors:
                    summary.sources[sensor.name] = [str(f.path) for f in assignment[sensor.name]]
                    name, unit = f"import: {sensor.name}", _unit(sensor)
                    with track(sensors.inner(), name, unit=unit) as read:
                        summary.counts[sensor.name] = _import_sensor(
                            sensor, assignment[sensor.name], origin, pipeline, writer, read
                        )
                    sensors.advance()
            pipeline.finish()
            summary.notes = [note for file in files for note in file.notes]
            writer.flush()  # raises DiskFullError if the rest does not fit with the close
            if writer.close() != summary.path:  # let go after a failed write: not whole
                raise writer.out_of_room or RunFileError("the run file was not closed", where=out)
        except DiskFullError as exc:
            writer.discard()
            raise _too_little_room(exc, out) from None
        except BaseException:
            writer.discard()
            raise
        return summary
    finally:
        for file in files:
            file.close()
