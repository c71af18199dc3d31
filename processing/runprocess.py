"""Processing of a whole run file: speed, torsional vibration, RMS per rpm, order cuts, resonances.

:func:`process_run` reads a run file channel by channel and gives, for every encoder station,
the torsional displacement's RMS per rpm bin of input speed, its order cuts and rpm-order map
(in rad), and the same for every sampled channel (an accelerometer, in its unit), with the
resonances of each curve, per sweep (docs/processing.md). Its
:class:`~torsionlab.processing.results.RunResults` go to a results file with
:func:`~torsionlab.processing.results.write_results` (docs/results-format.md).

The input speed comes from the encoder on the input station (or, failing that, the encoder
with the speed ratio closest to 1, referred to the input); a run without encoders takes a CAN
speed signal (unit rpm). Other CAN signals in rpm are compared with it and a disagreement
above 1 % is reported. The channels are processed in parallel threads, each in pieces
(:mod:`~torsionlab.processing.streams`) against one plan (:mod:`~torsionlab.processing.plan`).

Its progress (``progress=``, :mod:`torsionlab._progress`): the task ``process: <run file>``
counts the channels done, each channel's task (``process: <channel>``) its edges or samples
read (an encoder's edges twice: its tooth errors first, then its vibration).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from functools import partial
from pathlib import Path
from typing import TypeVar

import numpy as np

from torsionlab._files import sha256_file
from torsionlab._progress import Progress, Task, track
from torsionlab.acquisition.benchconfig import parse_shaft_layout
from torsionlab.acquisition.runfile.reader import EncoderReader, RunReader, SampledReader, open_run
from torsionlab.acquisition.shaftlayout import ShaftLayout
from torsionlab.errors import ConfigError, ProcessingError
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.pieces import RecordSurvey
from torsionlab.processing.plan import RunPlan, band_notes, pickup_notes, plan_run
from torsionlab.processing.reference import (
    SpeedReference,
    can_reference,
    encoder_reference,
    reference_encoder,
)
from torsionlab.processing.results import RunResults, StationResult, SteadyResult
from torsionlab.processing.spectra import excitation_lines
from torsionlab.processing.streams import sampled_station, survey_encoder, torsional_station

__all__ = ["process_run"]

#: Other CAN speed signals may differ from the reference by this much (median).
SPEED_DISAGREEMENT = 0.01


def process_run(
    path: str | os.PathLike[str],
    parameters: ProcessingParameters | None = None,
    *,
    layout: ShaftLayout | None = None,
    progress: Progress | None = None,
    threads: int | None = None,
) -> RunResults:
    """Process a run file (see the module documentation).

    ``layout`` (meshes and U-joints, for the excitation lines of fixed-speed spectra)
    defaults to the shaft layout of the bench configuration stored in the run.
    ``progress`` receives the channels done and each channel's pieces
    (:mod:`torsionlab._progress`). ``threads`` is the size of the pool the channels are
    processed in (default: one per core, ``os.cpu_count()``); a campaign's task, one per
    worker process and core, runs with 1. The results do not depend on it.

    Raises
    ------
    RunFileError
        If the file cannot be read as a run file, or lacks or breaks part of the run
        format (a missing group, a dataset shorter than its rows: see
        :func:`~torsionlab.acquisition.runfile.reader.structure_problems`).
    ProcessingError
        If the run has no speed reference (no encoder, tacho or CAN speed), or too few
        revolutions to process; it names the run file (and the channel, where one is
        concerned); if ``threads`` is not a positive integer (``where="threads"``).
    """
    if threads is not None and (
        isinstance(threads, bool) or not isinstance(threads, int) or threads < 1
    ):
        raise ProcessingError(f"must be a positive integer, got {threads!r}", where="threads")
    pool_size = threads or os.cpu_count() or 1
    try:
        return _process(
            Path(path), parameters or ProcessingParameters(), layout, progress, pool_size
        )
    except ProcessingError as exc:
        run = os.fspath(path)
        if exc.where is not None and run in str(exc.where):
            raise
        where = run if exc.where is None else f"{run}: {exc.where}"
        raise ProcessingError(exc.message, where=where) from exc


def _process(
    source: Path,
    p: ProcessingParameters,
    layout: ShaftLayout | None,
    progress: Progress | None,
    threads: int,
) -> RunResults:
    """The work of :func:`process_run`."""
    with (
        open_run(source) as run,
        track(
            progress,
            f"process: {source.name}",
            total=len(run.encoders) + len(run.sampled),
            unit="channels",
        ) as channels,
        ThreadPoolExecutor(max_workers=threads) as pool,
    ):
        digest = pool.submit(sha256_file, source)
        # an encoder is read twice where its vibration resolves (its tooth errors first)
        resolving = {name: pickup_notes(e.spec, p)[1] for name, e in run.encoders.items()}
        sizes = {
            **{
                n: ((2 if resolving[n] else 1) * e.n_edges, "edges read")
                for n, e in run.encoders.items()
            },
            **{n: (c.n_samples, "samples") for n, c in run.sampled.items()},
        }
        tasks = {
            name: track(channels.inner(), f"process: {name}", total=total, unit=unit)
            for name, (total, unit) in sizes.items()
        }
        # every encoder's geometry at once (the reference's is needed first)
        surveys = {
            name: pool.submit(
                _channel_job,
                tasks[name],
                channels,
                partial(survey_encoder, e, p, task=tasks[name]),
                last=not resolving[name],
            )
            for name, e in run.encoders.items()
        }
        reference, warnings = _speed_reference(run, surveys)
        plan, notes, bin_warnings = plan_run(reference, p)
        warnings += bin_warnings
        torsional_encoders = []
        for e in run.encoders.values():
            found, resolves = pickup_notes(e.spec, p)
            notes += found
            survey = surveys[e.spec.name]
            if e.spec.name != reference.name and (failed := survey.exception()) is not None:
                notes.append(f"{e.spec.name}: skipped: {failed}")
                continue
            if missed := survey.result().dropouts:
                warnings.append(f"{e.spec.name}: {missed} missing pulses bridged")
            if resolves:
                torsional_encoders.append(e)
        notes += band_notes((c.spec for c in run.sampled.values()), reference, p)

        def torsional(e: EncoderReader) -> StationResult | None:
            errors = surveys[e.spec.name].result().errors if p.compensates(e.spec.ppr) else None
            return torsional_station(e, errors, plan, task=tasks[e.spec.name])

        # channels in parallel: filtering, interpolation, inflating and FFTs release the GIL;
        # the longest jobs first, so that neither thread is left with a long one at the end
        sampled = {
            name: pool.submit(
                _channel_job,
                tasks[name],
                channels,
                partial(sampled_station, c, plan, task=tasks[name]),
            )
            for name, c in run.sampled.items()
        }
        encoders = {
            e.spec.name: pool.submit(
                _channel_job, tasks[e.spec.name], channels, partial(torsional, e)
            )
            for e in torsional_encoders
        }
        stations = []
        for name, job in (encoders | sampled).items():
            result = _named(job, run, run.channels[name])
            if result is None:
                notes.append(f"{name}: no finite samples within the run's sweeps: no curves")
            else:
                stations.append(result)
        warnings += _speed_disagreements(run, reference)
        if layout is None:
            layout = _stored_layout(run, warnings)
        return RunResults(
            source=source,
            source_sha256=digest.result(),
            run_id=run.metadata.run_id,
            parameters=p,
            reference=reference.name,
            speed_t=reference.t,
            speed_rpm=reference.rpm,
            stations=stations,
            warnings=warnings,
            steady=_steady_results(plan, stations, layout),
            notes=notes,
            sweeps=plan.sweeps,
        )


def _speed_reference(
    run: RunReader, surveys: dict[str, Future[RecordSurvey]]
) -> tuple[SpeedReference, list[str]]:
    """The run's input speed: from its reference encoder, else a CAN speed signal (with a
    warning that says so)."""
    encoder = reference_encoder(run)
    if encoder is not None:
        return encoder_reference(encoder, _named(surveys[encoder.spec.name], run, encoder)), []
    can_speed = can_reference(run)
    if can_speed is None:
        raise ProcessingError(
            "the run has no encoder, tacho or CAN speed signal (rpm) to give the speed",
            where=run.path,
        )
    return can_speed, [f"no encoder: the speed reference is the CAN signal {can_speed.name}"]


_T = TypeVar("_T")


def _channel_job(task: Task, channels: Task, work: Callable[[], _T], *, last: bool = True) -> _T:
    """A channel's job, its task started and (after its ``last`` job, or an error) finished
    and counted as a channel done."""
    task.start()
    try:
        result = work()
    except BaseException:
        task.finish(failed=True)
        channels.advance()
        raise
    if last:
        task.finish()
        channels.advance()
    return result


def _named(job: Future[_T], run: RunReader, channel: EncoderReader | SampledReader) -> _T:
    """A channel's job's result; its processing error names the run and the channel."""
    try:
        return job.result()
    except ProcessingError as exc:
        if exc.where is not None:
            raise
        raise ProcessingError(
            exc.message, where=f"{run.path}: channel {channel.spec.name!r}"
        ) from None


def _speed_disagreements(run: RunReader, reference: SpeedReference) -> list[str]:
    """CAN speed signals (rpm) that differ from the reference by more than
    ``SPEED_DISAGREEMENT`` (median)."""
    found = []
    for bus in run.can.values():
        for signal in bus.spec.signals:
            name = f"{bus.spec.name}/{signal.name}"
            if signal.unit.strip().lower() != "rpm" or reference.name == name:
                continue
            t, values = bus.signal(signal.name)
            reference_rpm = reference.rpm_at(t)
            ok = np.isfinite(reference_rpm) & np.isfinite(values) & (reference_rpm > 0)
            if ok.sum() < 10:
                continue
            difference = float(np.median(np.abs(values[ok] / reference_rpm[ok] - 1)))
            if difference > SPEED_DISAGREEMENT:
                found.append(
                    f"speed sources disagree: {name} differs from {reference.name} by "
                    f"{100 * difference:.3g} % (median)"
                )
    return found


def _steady_results(
    plan: RunPlan, stations: list[StationResult], layout: ShaftLayout | None
) -> list[SteadyResult]:
    """Each steady stretch's spectra of every channel, with its excitation lines."""
    results = []
    for k, segment in enumerate(plan.segments):
        lines = excitation_lines(
            segment.rpm,
            orders={f"order {plan.p.order:g}": plan.p.order},
            shafts=layout.u_joint_shafts if layout else None,
            meshes=layout.meshes if layout else None,
            sidebands=True,
        )
        spectra = {s.name: s.steady_spectra[k] for s in stations if k in s.steady_spectra}
        if spectra:
            results.append(SteadyResult(segment, lines, spectra))
    return results


def _stored_layout(run: RunReader, warnings: list[str]) -> ShaftLayout | None:
    """The shaft layout of the bench configuration stored in the run, if any."""
    text = run.metadata.info.bench_config
    if not text:
        return None
    try:
        return parse_shaft_layout(text, path=f"{run.path} (stored bench configuration)")
    except ConfigError as exc:
        warnings.append(f"the stored bench configuration gives no shaft layout: {exc}")
        return None
