"""A parameter study on a Dask cluster: every point a task, the results streamed to one file.

:func:`run_study` plans the points of a study (:mod:`torsionlab.model.study`), sends each
point not done yet to the cluster as a task of a few kB (the base description's text, the
sweep, the targets and the point's values: no arrays, no shared filesystem needed) and
writes each outcome into the study file (:mod:`torsionlab.model.studyfile`) the moment it
arrives: the client holds a bounded number of tasks and one point's results at a time,
whatever the number of points.

**Resume.** The file in progress is ``STUDY.h5.partial`` beside the output. A rerun of the
same study (same :attr:`~torsionlab.model.study.StudySpec.sha256`: the study's content and
the base description's text) continues it, submitting only the points not done; another
study there is refused unless ``force`` (then it starts over). When every point is done the
partial file is renamed onto the output; an existing output is never replaced without
``force``. A failed point keeps its one-line error in the file and the file stays partial:
a rerun tries the failed points again.

Examples
--------
>>> result = run_study("examples/study-torque.toml", "torque.h5", workers=2)  # doctest: +SKIP
>>> result.computed, result.failed  # doctest: +SKIP
(8, 0)
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from torsionlab._files import check_output, output_lock
from torsionlab._progress import Progress, track
from torsionlab.cluster import failure_of, run_tasks, use_client
from torsionlab.errors import RunFileError
from torsionlab.model.study import (
    PointResult,
    StudySpec,
    base_point,
    evaluate_point,
    load_study_spec,
    natural_frequencies,
    plan,
)
from torsionlab.model.studyfile import StudyWriter, partial_path, read_spec_sha256

__all__ = ["StudyResult", "run_study", "study_task"]


@dataclass(frozen=True)
class StudyResult:
    """What :func:`run_study` did.

    Attributes
    ----------
    path : Path
        The study file: the output when every point is done, else its ``.partial`` file.
    points : int
        Points of the study.
    computed : int
        Points computed by this run.
    resumed : int
        Points already done by an earlier run.
    failed : int
        Points that failed in this run (their errors in ``errors``).
    errors : dict of int to str
        One-line error of each failed point.
    wall_s : float
        Wall time of the run, s.
    """

    path: Path
    points: int
    computed: int
    resumed: int
    failed: int
    errors: dict[int, str] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def complete(self) -> bool:
        """Every point is done (the output is written)."""
        return self.computed + self.resumed == self.points

    def summary(self) -> dict[str, Any]:
        """The counts, the path and the errors (JSON-ready)."""
        return {
            "path": str(self.path),
            "complete": self.complete,
            "points": self.points,
            "computed": self.computed,
            "resumed": self.resumed,
            "failed": self.failed,
            "errors": {str(point): error for point, error in sorted(self.errors.items())},
            "wall_s": round(self.wall_s, 3),
        }


def study_task(task_text: str, values: dict[str, float]) -> PointResult | Any:
    """One point's task (run on a worker): its :class:`~torsionlab.model.study.PointResult`,
    or a :class:`~torsionlab.cluster.TaskFailure` with the one-line error of a point the
    model or the sweep refuses."""
    return failure_of(evaluate_point, task_text, values)


def _writer(spec: StudySpec, partial: Path, *, force: bool) -> StudyWriter:
    """The study file in progress: the one there when it holds this study, else a new one
    (another study or a damaged file there: refused unless ``force``)."""
    if partial.exists():
        try:
            same = read_spec_sha256(partial) == spec.sha256
            why = "holds another study (the study file or its model changed)"
        except RunFileError as exc:
            same, why = False, f"cannot be resumed: {exc.message}"
        if same:
            return StudyWriter.open(partial)
        if not force:
            raise RunFileError(f"{why}; use --force to start over", where=partial)
    points = plan(spec)
    base = base_point(spec)
    stations = sorted(n.station for n in base.inertias if n.station)
    modes = natural_frequencies(base).size
    return StudyWriter.create(partial, spec, points, stations=stations, modes=modes)


def run_study(
    spec: StudySpec | str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    force: bool = False,
    progress: Progress | None = None,
) -> StudyResult:
    """Compute a study's points on a cluster into the study file ``out``.

    Parameters
    ----------
    spec : StudySpec or path
        The study, or its file (:func:`~torsionlab.model.study.load_study_spec`).
    out : str or os.PathLike
        The study file to write (``STUDY.h5``); its ``.partial`` file while in progress.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:PORT``).
    workers : int, optional
        Worker processes of the local cluster started otherwise (default: one per core).
    client : distributed.Client, optional
        An existing client to use instead (a notebook's, a benchmark's).
    force : bool
        Replace an existing ``out``; start over from a partial file of another study.
    progress : Progress, optional
        Receives the task ``study``: its points done of all (those done before included).

    Returns
    -------
    StudyResult

    Raises
    ------
    ConfigError
        An invalid study; a bad scheduler address or number of workers.
    RunFileError
        ``out`` exists (without ``force``); a partial file of another study is there.
    """
    start = time.perf_counter()
    if not isinstance(spec, StudySpec):
        spec = load_study_spec(spec)
    target = check_output(out, force=force)
    partial = partial_path(target)
    with output_lock(target):
        with _writer(spec, partial, force=force) as writer:
            done = writer.done
            resumed = int(done.sum())
            missing = [int(point) for point in (~done).nonzero()[0]]
            task = track(progress, "study", total=done.size, unit="points")
            task.update(done=resumed)  # the first report: the ETA counts this run's points
            computed, errors = 0, {}
            with task:
                if missing:
                    with use_client(client, scheduler=scheduler, workers=workers) as c:
                        for outcome in run_tasks(c, study_task, _tasks(spec, missing)):
                            point = int(outcome.key)
                            if outcome.ok:
                                writer.write_point(point, outcome.value)
                                computed += 1
                            else:
                                assert outcome.error is not None
                                writer.write_error(point, outcome.error)
                                errors[point] = outcome.error
                            task.advance()
        complete = resumed + computed == done.size
        if complete:
            os.replace(partial, target)
    return StudyResult(
        path=target if complete else partial,
        points=int(done.size),
        computed=computed,
        resumed=resumed,
        failed=len(errors),
        errors=errors,
        wall_s=time.perf_counter() - start,
    )


def _tasks(spec: StudySpec, missing: list[int]) -> Iterator[tuple[str, tuple[Any, ...]]]:
    """The tasks of the points not done, made as they are submitted."""
    points = plan(spec)
    text = spec.task_text
    names = list(points.columns)
    values = points.to_numpy(dtype=float)
    for point in missing:
        yield str(point), (text, dict(zip(names, map(float, values[point]), strict=True)))
