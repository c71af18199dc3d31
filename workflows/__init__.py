"""Whole jobs of the library, for the command line, notebooks and batch tasks alike.

:func:`run_demo`
    The built-in default end to end: record the reference paper's bench from the virtual
    bench, process the run, sweep the ``paper-2020`` model, compare the two and write the
    validation report (``torsionlab demo``).
:func:`simulate_sweep`
    A driveline model through a speed sweep into a results file (stepped) or a processed
    run file (run-up) (``torsionlab simulate``).

Nothing here prints: each function reports its progress to an optional ``progress``
callable (:mod:`torsionlab._progress`: the demo's stages, each with the tasks of its work)
and returns an object holding the paths it wrote and what it found.

Examples
--------
>>> import tempfile, pathlib
>>> from torsionlab.model.description import load_driveline
>>> out = pathlib.Path(tempfile.mkdtemp()) / "sweep.h5"
>>> sim = simulate_sweep(load_driveline("paper-2020"), [1600.0, 1700.0], out, spectrum_rpm=None)
>>> sim.mode, sim.points, sim.path == out
('stepped', 2, True)
>>> sorted(sim.summary()["cost"])
['points', 'rhs_evaluations', 'settled', 'wall_s']
"""

from __future__ import annotations

import dataclasses
import os
import re
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import numpy as np

from torsionlab._files import claim_output
from torsionlab._progress import Progress, Task, track
from torsionlab._validate import one_of, positive_finite
from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import BenchConfig, load_bench_config, parse_bench_config
from torsionlab.acquisition.kinematics import MAX_DURATION_S, MAX_RPM, MAX_TORQUE_NM
from torsionlab.acquisition.recorder import RecordingStats
from torsionlab.acquisition.runfile.inspection import RunSummary, inspect_run
from torsionlab.errors import ConfigError, ModelError, ProcessingError, RunFileError
from torsionlab.model.description import Driveline, load_driveline
from torsionlab.model.equations import compile_equations
from torsionlab.model.output import write_runup, write_sweep
from torsionlab.model.simulate import MAX_SWEEP_POINTS, runup, steady_spectra, stepped_sweep
from torsionlab.processing.results import RunResults, read_results, write_results
from torsionlab.processing.rpmbins import bin_width
from torsionlab.processing.runprocess import process_run
from torsionlab.reports.compare import Comparison, compare, write_comparison
from torsionlab.reports.report import ReportOptions, write_report
from torsionlab.reports.static import find_browser

__all__ = [
    "DEMO_BENCH",
    "DEMO_MODEL",
    "DEMO_RPM",
    "DEMO_SPECTRUM_RPM",
    "DEMO_STAGES",
    "DemoResult",
    "SimulationResult",
    "run_demo",
    "simulate_sweep",
]

#: The bench configuration the demo records (in the package's examples).
DEMO_BENCH = "paper-2020-bench.toml"
#: The model the demo sweeps.
DEMO_MODEL = "paper-2020"
#: The speeds of the demo's model sweep, rpm (the bench's run-up).
DEMO_RPM = (1000.0, 3500.0)
#: The steady speed of the demo's simulated spectra, rpm.
DEMO_SPECTRUM_RPM = 1500.0

#: Torque fluctuations (N m) of the demo's further runs, beside the bench's 100 N m: the
#: report draws each station over the runs (the paper's Figs. 12-13 go from 25 to 200 N m).
DEMO_FAMILY_NM = (50.0, 150.0)

SweepMode = Literal["stepped", "runup"]


@dataclass(frozen=True)
class SimulationResult:
    """What :func:`simulate_sweep` wrote and found.

    Attributes
    ----------
    path : Path
        The results file (stepped) or the run file (runup).
    mode : {"stepped", "runup"}
    model : str
        The driveline's name.
    results : RunResults
        The resonances of the sweep (a run-up: its run file processed like a measurement).
    wall_s : float
        Wall time of the integration, s.
    rhs_evaluations : int
        Right-hand-side evaluations of the equations of motion.
    points, settled : int or None
        Stepped: the speeds swept and how many of them settled; None for a run-up.
    """

    path: Path
    mode: SweepMode
    model: str
    results: RunResults
    wall_s: float
    rhs_evaluations: int
    points: int | None = None
    settled: int | None = None

    def cost(self) -> dict[str, float | int]:
        """What the integration took: ``wall_s``, ``rhs_evaluations`` (and, stepped,
        ``points``, ``settled``)."""
        cost: dict[str, float | int] = {
            "wall_s": self.wall_s,
            "rhs_evaluations": self.rhs_evaluations,
        }
        if self.points is not None and self.settled is not None:
            cost |= {"points": self.points, "settled": self.settled}
        return cost

    def summary(self) -> dict[str, Any]:
        """The JSON summary: the results' (``RunResults.summary``) with ``cost``, ``mode``
        and ``model``."""
        return self.results.summary() | {
            "cost": self.cost(),
            "mode": self.mode,
            "model": self.model,
        }


def _with_torque_amplitude(driveline: Driveline, amplitude: float) -> Driveline:
    if not 0 <= amplitude <= MAX_TORQUE_NM:  # NaN fails too
        raise ModelError(
            f"torque_amplitude={amplitude!r} must be 0 ... {MAX_TORQUE_NM:g} N m",
            where="torque_amplitude",
        )
    if driveline.excitation is None:
        raise ModelError(
            "has no [excitation] whose torque amplitude could be set",
            where=driveline.source or driveline.name,
        )
    excitation = dataclasses.replace(driveline.excitation, torque_amplitude=amplitude)
    return dataclasses.replace(driveline, excitation=excitation)


def simulate_sweep(
    model: Driveline,
    rpm_grid: Sequence[float] | np.ndarray,
    out: str | os.PathLike[str],
    *,
    mode: SweepMode = "stepped",
    duration_s: float = 60.0,
    spectrum_rpm: float | None = DEMO_SPECTRUM_RPM,
    torque_amplitude: float | None = None,
    force: bool = False,
    progress: Progress | None = None,
) -> SimulationResult:
    """Sweep a driveline model through input speeds and write what it does.

    Parameters
    ----------
    model : Driveline
        The driveline (:func:`~torsionlab.model.description.load_driveline`).
    rpm_grid : array_like
        Input speeds, rpm, increasing. Stepped: steady state at each; runup: a ramp from
        the first to the last.
    out : str or os.PathLike
        File to write (.h5): a results file (stepped) or a run file (runup); never
        overwritten without ``force``.
    mode : {"stepped", "runup"}
    duration_s : float
        Length of a run-up, s.
    spectrum_rpm : float or None
        Stepped: also the stations' spectra at this steady speed, rpm.
    torque_amplitude : float, optional
        Replaces the amplitude of the model's input torque harmonic, N m.
    force : bool
        Overwrite an existing ``out``.
    progress : Progress, optional
        Receives the progress of the integration (stepped: the spectra's seconds simulated,
        then the speeds done; runup: its seconds simulated, then its processing).

    Returns
    -------
    SimulationResult

    Raises
    ------
    ModelError
        A bad argument, ``where`` naming it (``rpm_grid``, ``duration_s``,
        ``spectrum_rpm``, ``torque_amplitude``; a sweep too large for the limits of
        :mod:`~torsionlab.model.simulate`: ``rpm``); the model cannot be simulated; or a
        run-up cannot be processed (its file is then removed). All before anything is
        integrated or written, but the last.
    """
    one_of("mode", mode, ("stepped", "runup"))
    grid = _speed_grid(rpm_grid, stepped=mode == "stepped")
    if not 0 < duration_s <= MAX_DURATION_S:  # NaN fails too
        raise ModelError(
            f"duration_s={duration_s!r} must be in (0, {MAX_DURATION_S:g}] s", where="duration_s"
        )
    if spectrum_rpm is not None and not 0 < spectrum_rpm <= MAX_RPM:
        raise ModelError(
            f"spectrum_rpm={spectrum_rpm!r} must be in (0, {MAX_RPM:g}] rpm", where="spectrum_rpm"
        )
    claim_output(out, force=force)  # before the work, not after it
    if torque_amplitude is not None:
        model = _with_torque_amplitude(model, torque_amplitude)
    out = Path(out)
    if mode == "stepped":
        equations = compile_equations(model)  # once, for the spectra and the sweep
        spectra = None
        if spectrum_rpm is not None:  # first: the shorter job, refused before the sweep
            try:
                found, window = steady_spectra(
                    model, spectrum_rpm, equations=equations, progress=progress
                )
            except ModelError as exc:  # its limits: those of a run-up at that speed
                if exc.where in ("rpm", "duration_s"):
                    raise ModelError(exc.message, where="spectrum_rpm") from None
                raise
            spectra = (spectrum_rpm, window, found)
        sweep = stepped_sweep(model, grid, equations=equations, progress=progress)
        path, results = write_sweep(sweep, model, out, spectra=spectra, force=force)
        return SimulationResult(
            path, "stepped", model.name, results, sweep.wall_s, sweep.rhs_evaluations,
            points=int(grid.size), settled=int(sweep.settled.sum()),
        )  # fmt: skip
    simulated = runup(
        model, rpm_start=float(grid[0]), rpm_stop=float(grid[-1]), duration_s=duration_s,
        progress=progress,
    )  # fmt: skip
    path = write_runup(simulated, model, out, force=force)
    try:
        results = process_run(path, progress=progress)
    except BaseException:
        path.unlink(missing_ok=True)  # our own new file: nothing of the user's is lost
        raise
    return SimulationResult(
        path, "runup", model.name, results, simulated.wall_s, simulated.rhs_evaluations
    )


def _speed_grid(rpm_grid: Sequence[float] | np.ndarray, *, stepped: bool) -> np.ndarray:
    """The speeds of a sweep (rpm), checked: increasing, each within (0, MAX_RPM]; a
    stepped sweep's at most MAX_SWEEP_POINTS, their step a valid speed bin of its results."""
    grid = np.asarray(rpm_grid, dtype=float)
    if grid.ndim != 1 or grid.size == 0:
        raise ModelError(
            f"must be a non-empty list of speeds, got shape {grid.shape}", where="rpm_grid"
        )
    bad = grid[~(np.isfinite(grid) & (grid > 0) & (grid <= MAX_RPM))]
    if bad.size:
        raise ModelError(
            f"must hold speeds in (0, {MAX_RPM:g}] rpm, holds {bad[0]:g}", where="rpm_grid"
        )
    if np.any(np.diff(grid) < 0):
        raise ModelError("must increase", where="rpm_grid")
    if stepped and grid.size > MAX_SWEEP_POINTS:
        raise ModelError(
            f"holds {grid.size} speeds, more than {MAX_SWEEP_POINTS} for a stepped sweep",
            where="rpm_grid",
        )
    if stepped and grid.size > 1:  # the results' speed bins are the grid's step
        try:
            bin_width(float(np.median(np.diff(grid))))
        except ProcessingError as exc:
            raise ModelError(f"its step {exc.message}", where="rpm_grid") from None
    return grid


@dataclass(frozen=True)
class DemoResult:
    """What :func:`run_demo` wrote and found.

    Attributes
    ----------
    out : Path
        The folder of the demo's files.
    bench_title : str
        The title of the recorded bench configuration.
    run_path : Path
        The recorded run (``run.h5``).
    recording : RecordingStats
        The recording's totals.
    run_summary : RunSummary
        What ``torsionlab inspect`` shows of the run.
    results_path : Path
        The run's results (``results.h5``).
    results : RunResults
    simulation : SimulationResult
        The model sweep (``simulated.h5``).
    comparison_path : Path
        The folder of ``compare.json`` and the overlay CSVs (``comparison/``).
    comparison : Comparison
    report_path : Path
        The validation report (``report.html``).
    figures : list of Path
        Its static figures (PNG and SVG; none where no Chrome or Chromium can render them).
    family_paths : list of Path
        The results of the further runs at the torque fluctuations of :data:`DEMO_FAMILY_NM`
        (``results-<torque>Nm.h5``, their runs ``run-<torque>Nm.h5``).
    timings_s : dict of str to float
        Wall time of each step, s: ``record``, ``process``, ``family``, ``simulate``,
        ``compare``, ``report``.
    """

    out: Path
    bench_title: str
    run_path: Path
    recording: RecordingStats
    run_summary: RunSummary
    results_path: Path
    results: RunResults
    simulation: SimulationResult
    comparison_path: Path
    comparison: Comparison
    report_path: Path
    figures: list[Path]
    family_paths: list[Path] = field(default_factory=list)
    timings_s: dict[str, float] = field(default_factory=dict)


def _fast(bench: BenchConfig, **options: float) -> BenchConfig:
    """The demo's bench recorded as fast as it computes, its virtual source's ``options``
    changed (``torque_amplitude`` also in the run's notes): the configuration's own text
    edited, so that the run file stores what was recorded."""
    text = bench.text
    edits = {"realtime": "false", **{key: f"{value!r}" for key, value in options.items()}}
    if "torque_amplitude" in options:
        mean = bench.sources["bench"].options.get("torque_mean", 150.0)
        notes = f"mean input torque {mean:g} N m, 2nd-order fluctuation "
        edits["notes"] = f'"{notes}{options["torque_amplitude"]:g} N m"'
    for key, value in edits.items():
        text, found = re.subn(rf"(?m)^{key} = .*$", f"{key} = {value}", text, count=1)
        if not found:
            raise ConfigError(f"has no line {key} = ... for the demo to set", where=bench.path)
    return parse_bench_config(text, path=bench.path)


#: The demo's stages, in order.
DEMO_STAGES = ("record", "process", "family", "simulate", "compare", "report")


#: What the demo's first stage does (the detail its task starts with).
_RECORDING = f"recording {DEMO_BENCH} from the virtual bench"


class _Steps:
    """Announces each step as the detail of the demo's task, counts and times it."""

    def __init__(self, task: Task) -> None:
        self.task = task
        self.timings: dict[str, float] = {}
        self._current: tuple[str, float] | None = None

    def start(self, name: str, what: str) -> None:
        self._end()
        self.task.update(done=len(self.timings), detail=what)  # one report: the next stage
        self._current = (name, time.perf_counter())

    def stop(self) -> dict[str, float]:
        self._end()
        self.task.update(done=len(self.timings))
        return self.timings

    def _end(self) -> None:
        if self._current is not None:
            name, started = self._current
            self.timings[name] = time.perf_counter() - started
            self._current = None


def _record(
    bench: BenchConfig, path: Path, *, force: bool, progress: Progress | None
) -> tuple[Path, RecordingStats]:
    """A run of the demo recorded, the values it holds (samples, edges, frames) counted to
    ``progress`` (task ``record: <file>``)."""
    with track(progress, f"record: {path.name}", unit="values") as task:

        def counted(stats: RecordingStats) -> None:
            task.update(done=stats.samples + stats.edges + stats.frames)

        run_path, recording = acquire(bench, path, force=force, on_progress=counted)
        counted(recording)
    return run_path, recording


def run_demo(
    out: str | os.PathLike[str],
    *,
    force: bool = False,
    sweep_step: float = 10.0,
    progress: Progress | None = None,
) -> DemoResult:
    """Run the built-in default end to end into the folder ``out``.

    Records the paper's bench (``examples/paper-2020-bench.toml``) from the virtual bench
    as fast as it computes (``run.h5``), processes it (``results.h5``), does the same at the
    torque fluctuations of :data:`DEMO_FAMILY_NM` (``run-50Nm.h5``, ``results-50Nm.h5``,
    ...), sweeps the
    ``paper-2020`` model over the bench's speeds every ``sweep_step`` rpm
    (``simulated.h5``, with the spectra at 1500 rpm), compares the two
    (``comparison/``) and writes the validation report (``report.html``, with the further
    runs drawn per station).

    Parameters
    ----------
    out : str or os.PathLike
        Folder for the files (made when missing).
    force : bool
        Overwrite the files of an earlier demo.
    sweep_step : float
        Speed step of the model sweep, rpm; at most the sweep's span (2500).
    progress : Progress, optional
        Receives the demo's progress (:mod:`torsionlab._progress`): the task ``demo`` counts
        the stages of :data:`DEMO_STAGES`, its detail saying what the current one does; the
        work of each stage (recording, processing, the sweep, the report) reports as its
        parts.

    Returns
    -------
    DemoResult

    Examples
    --------
    >>> result = run_demo("demo-output", sweep_step=250)  # doctest: +SKIP
    >>> [round(m.error_pct, 1) for m in result.comparison.modes]  # doctest: +SKIP
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise RunFileError("must be a folder for the demo's files", where=out)
    low, high = DEMO_RPM
    sweep_step = positive_finite("sweep_step", sweep_step)
    if sweep_step > high - low:
        raise ValueError(f"sweep_step={sweep_step!r} must be at most {high - low:g} rpm")
    stages = len(DEMO_STAGES)
    with track(progress, "demo", total=stages, unit="stages", detail=_RECORDING) as demo:
        return _run_demo(out, force=force, sweep_step=sweep_step, demo=demo)


def _run_demo(out: Path, *, force: bool, sweep_step: float, demo: Task) -> DemoResult:
    """The stages of :func:`run_demo` (its arguments checked), counted to ``demo``."""
    low, high = DEMO_RPM
    steps, inner = _Steps(demo), demo.inner()
    steps.start("record", _RECORDING)
    with resources.as_file(resources.files("torsionlab") / "examples" / DEMO_BENCH) as path:
        bench = load_bench_config(path)  # and its variants, while the file (and DBC) exist
        others = {t: _fast(bench, torque_amplitude=t) for t in DEMO_FAMILY_NM}
        bench = _fast(bench)
    run_path, recording = _record(bench, out / "run.h5", force=force, progress=inner)
    run_summary = inspect_run(run_path)

    steps.start("process", f"processing {run_path}")
    results = process_run(run_path, progress=inner)
    results_path = write_results(results, out / "results.h5", force=force)

    torques = ", ".join(f"{t:g}" for t in DEMO_FAMILY_NM)
    steps.start("family", f"recording and processing the runs at {torques} N m")
    family_paths = []
    for torque, config in others.items():
        name = f"{torque:g}Nm"
        other, _ = _record(config, out / f"run-{name}.h5", force=force, progress=inner)
        processed = process_run(other, progress=inner)
        family_paths.append(write_results(processed, out / f"results-{name}.h5", force=force))

    grid = np.arange(low, high + sweep_step / 2, sweep_step)
    steps.start("simulate", f"sweeping the {DEMO_MODEL} model at {grid.size} speeds")
    model = load_driveline(DEMO_MODEL)
    simulation = simulate_sweep(
        model, grid, out / "simulated.h5", spectrum_rpm=DEMO_SPECTRUM_RPM, force=force,
        progress=inner,
    )  # fmt: skip

    steps.start("compare", "comparing the measurement with the model")
    measured, simulated = read_results(results_path), read_results(simulation.path)
    comparison = compare(measured, simulated)
    comparison_path = write_comparison(comparison, out / "comparison", force=force)

    steps.start("report", "writing the validation report")
    static = find_browser() is not None
    family = [read_results(p) for p in family_paths]
    report_path, figures = write_report(
        measured, simulated, comparison, model, out / "report.html", family=family,
        options=ReportOptions(static=static), force=force, progress=inner,
    )  # fmt: skip
    return DemoResult(
        out=out,
        bench_title=bench.title,
        run_path=run_path,
        recording=recording,
        run_summary=run_summary,
        results_path=results_path,
        results=results,
        simulation=simulation,
        comparison_path=comparison_path,
        comparison=comparison,
        report_path=report_path,
        figures=figures,
        family_paths=family_paths,
        timings_s=steps.stop(),
    )
