"""Campaign processing: many run files processed on a Dask cluster, one task per run.

:func:`process_campaign` processes each run into ``OUT/<run>.h5`` (the results format of
``process``, docs/results-format.md) and writes, over every run of the campaign, the summary
tables of :mod:`torsionlab.processing.results.campaign` (``campaign-runs`` and
``campaign-resonances``, CSV and Parquet) beside them. ``torsionlab process RUN... --out
DIR`` calls it (docs/cli.md, docs/scale-out.md).

- **One task per run** (:func:`campaign_task`): it is sent the run's path, its results path,
  the processing parameters as a JSON-able dict and the bench configuration's path, never
  arrays; it reads the run, processes it with one thread (a worker process is one core) and
  writes the results file itself, atomically. The client takes in each outcome as it comes
  (:func:`torsionlab.cluster.run_tasks`): its memory does not grow with the runs' sizes.
- **Resume**: a results file already holding this run's results (the same input SHA-256,
  the same parameters and bench configuration) is not recomputed: the run is ``skipped``.
  Any other results file under the run's name (other parameters or configuration, another
  input: another run of the same name, or the run changed since) is never replaced unless
  ``force``: the run fails with a line naming the file and why.
- **Failures**: a run that cannot be processed (a truncated file, no run file, no speed
  signal) is ``failed`` with its one-line error; the others go on. A worker that dies (killed,
  out of memory) has its task run again on another worker (Dask, up to
  :data:`torsionlab.cluster.ALLOWED_FAILURES` workers per task).
- **Paths**: every path is made absolute on the client and the workers open them as they
  are: the workers must see the runs and the output folder at the same paths (a shared
  filesystem: NFS, Lustre, SMB); see docs/scale-out.md for what to do without one.

Examples
--------
>>> import tempfile, pathlib
>>> from torsionlab.acquisition.synthetic import write_synthetic_run
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> run = write_synthetic_run(folder / "runs" / "r1.h5", duration=3.0)
>>> [p.name for p in campaign_runs(folder / "runs")]
['r1.h5']
>>> result = process_campaign([run], folder / "out", workers=1)  # doctest: +SKIP
>>> [(o.run, o.status) for o in result.runs]  # doctest: +SKIP
[('r1', 'processed')]
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from torsionlab._files import output_lock, sha256_file
from torsionlab._progress import Progress, track
from torsionlab.acquisition.runfile.catalog import catalog_entry, run_file_candidates
from torsionlab.cluster import TaskFailure, TaskOutcome, failure_of, run_tasks, use_client
from torsionlab.errors import ConfigError, RunFileError
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.results import ResultsFile
from torsionlab.processing.results.campaign import (
    RUN_COLUMNS,
    TAG_SEPARATOR,
    empty_resonances,
    finite_range,
    resonance_rows,
    write_campaign_tables,
)

__all__ = [
    "CONFIG_SHA256",
    "CampaignResult",
    "PlannedRun",
    "RunOutcome",
    "campaign_runs",
    "campaign_task",
    "plan_campaign",
    "process_campaign",
    "tagged_runs",
]

#: Root attribute of a campaign's results file processed with a bench configuration
#: (``--config``): the SHA-256 of that file (part of the resume rule).
CONFIG_SHA256 = "bench_config_sha256"
#: Lock file of a campaign's output folder, inside it: one campaign per folder at a time.
_FOLDER_LOCK = "campaign"


@dataclass(frozen=True)
class PlannedRun:
    """A run of a campaign: its unique ``name`` (the results file's stem), the run file and
    the results file (absolute paths)."""

    name: str
    run_path: Path
    results_path: Path


@dataclass(frozen=True)
class RunOutcome:
    """What became of one run: ``status`` ``"processed"``, ``"skipped"`` (its results were
    already there) or ``"failed"`` (``error``: one line naming the file).

    ``rpm_min`` and ``rpm_max`` are the input speed's range (rpm, NaN if failed),
    ``resonances`` the rows of the campaign's resonances table it gave, ``wall_s`` its
    task's time (s).
    """

    run: str
    run_path: Path
    results_path: Path | None
    status: str
    error: str = ""
    tags: tuple[str, ...] = ()
    input_sha256: str = ""
    rpm_min: float = math.nan
    rpm_max: float = math.nan
    resonances: int = 0
    wall_s: float = 0.0

    @property
    def failed(self) -> bool:
        return self.status == "failed"

    def line(self) -> str:
        """``processed: RUN -> RESULTS (3 resonances)`` or ``failed: RUN (error)``."""
        if self.failed:
            return f"failed: {self.run_path} ({self.error})"
        found = f"{self.resonances} resonance{'' if self.resonances == 1 else 's'}"
        return f"{self.status}: {self.run_path} -> {self.results_path} ({found})"

    def row(self) -> dict[str, Any]:
        """Its row of the campaign's runs table (:data:`RUN_COLUMNS`)."""
        return {
            "run": self.run,
            "run_path": str(self.run_path),
            "results_path": "" if self.results_path is None else str(self.results_path),
            "status": self.status,
            "error": self.error,
            "tags": TAG_SEPARATOR.join(self.tags),
            "input_sha256": self.input_sha256,
            "rpm_min": self.rpm_min,
            "rpm_max": self.rpm_max,
            "wall_s": self.wall_s,
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the row with the tags as a list, NaN as None, and the resonances."""
        row = self.row() | {"tags": list(self.tags), "resonances": self.resonances}
        return {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}


@dataclass(frozen=True)
class CampaignResult:
    """A campaign's outcome: every run's (in the order given), the summary tables written."""

    folder: Path
    runs: tuple[RunOutcome, ...]
    tables: tuple[Path, ...]
    wall_s: float
    workers: int = 0

    @property
    def failed(self) -> tuple[RunOutcome, ...]:
        return tuple(r for r in self.runs if r.failed)

    def count(self, status: str) -> int:
        """How many runs have ``status``."""
        return sum(r.status == status for r in self.runs)

    def count_line(self) -> str:
        """``6 runs: 4 processed, 1 skipped, 1 failed (12.3 s)``."""
        n = len(self.runs)
        parts = ", ".join(f"{self.count(s)} {s}" for s in ("processed", "skipped", "failed"))
        return f"{n} run{'' if n == 1 else 's'}: {parts} ({self.wall_s:.1f} s)"

    def summary(self) -> dict[str, Any]:
        """The JSON summary (``process ... --json``)."""
        return {
            "folder": str(self.folder),
            "runs": [r.to_dict() for r in self.runs],
            "processed": self.count("processed"),
            "skipped": self.count("skipped"),
            "failed": self.count("failed"),
            "tables": [str(p) for p in self.tables],
            "workers": self.workers,
            "wall_s": self.wall_s,
        }


# -- the runs of a campaign ------------------------------------------------------------------


def campaign_runs(folder: str | os.PathLike[str], *, recursive: bool = False) -> list[Path]:
    """The run files of a folder (and of its sub-folders with ``recursive``): every ``*.h5``
    file (:func:`~torsionlab.acquisition.runfile.catalog.run_file_candidates`) but
    torsionlab results files (those of an earlier campaign kept beside its runs), sorted by
    path. Damaged files stay in: their run fails with its error.

    Raises
    ------
    RunFileError
        If ``folder`` is not a folder, or holds no run file (naming it).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFileError("folder not found" if not folder.exists() else "not a folder",
                           where=folder)  # fmt: skip
    found = [p for p in run_file_candidates(folder, recursive=recursive) if not _is_results(p)]
    if not found:
        below = " (or its sub-folders)" if recursive else " (--recursive looks in sub-folders)"
        raise RunFileError(f"no run files (*.h5) in the folder{below}", where=folder)
    return found


def _is_results(path: Path) -> bool:
    """Whether a file is a torsionlab results file (False if it cannot be read)."""
    import h5py

    from torsionlab.processing.results import is_results_file

    try:
        with h5py.File(path, "r") as file:
            return is_results_file(file)
    except (OSError, ValueError):
        return False


def tagged_runs(paths: Sequence[Path], tags: Sequence[str]) -> list[Path]:
    """The runs of ``paths`` having every tag of ``tags``
    (:func:`~torsionlab.acquisition.runfile.catalog.tag_matches`; a file that cannot be
    read has no tags)."""
    if not tags:
        return list(paths)
    return [p for p in paths if catalog_entry(p, p.parent).matches(tags)]


def _absolute(path: str | os.PathLike[str]) -> Path:
    """An absolute path as the workers will open it (symbolic links kept: a shared
    filesystem is mounted at the same path, not necessarily resolved alike)."""
    return Path(os.path.abspath(os.fspath(path)))


def _names(runs: Sequence[Path]) -> list[str]:
    """A unique results name per run: its stem, or, where stems collide (ignoring case:
    Windows and macOS filesystems), its parent folders' names before it (``day2-run``)."""
    depth = [0] * len(runs)

    def name(k: int) -> str:
        parents = runs[k].parent.parts[1:]  # the root left out
        kept = parents[len(parents) - depth[k] :] if depth[k] else ()
        return "-".join((*kept, runs[k].stem))

    while True:
        names = [name(k) for k in range(len(runs))]
        seen: dict[str, list[int]] = {}
        for k, n in enumerate(names):
            seen.setdefault(n.lower(), []).append(k)
        clashes = [ks for ks in seen.values() if len(ks) > 1]
        if not clashes:
            return names
        for ks in clashes:
            for k in ks:
                if depth[k] >= len(runs[k].parent.parts) - 1:
                    others = ", ".join(str(runs[j]) for j in ks if j != k)
                    raise ConfigError(
                        f"its results would have the same name as those of {others}; "
                        "rename one of the runs",
                        where=runs[k],
                    )
                depth[k] += 1


def plan_campaign(
    runs: Sequence[str | os.PathLike[str]], out: str | os.PathLike[str]
) -> list[PlannedRun]:
    """The campaign's runs, checked on the client before any task: absolute paths, each
    run once (a run given twice, by any path, is processed once), each with a results
    name of its own (:func:`_names`).

    Raises
    ------
    RunFileError
        If a run file does not exist or is a folder (naming it), or no run is given.
    ConfigError
        If two runs' results names cannot be told apart.
    """
    unique: list[Path] = []
    identities: set[tuple[int, int]] = set()
    for given in runs:
        path = _absolute(given)
        if not path.exists():
            raise RunFileError("run file not found", where=path)
        if path.is_dir():
            raise RunFileError("is a folder; give its runs with --runs DIR", where=path)
        status = path.stat()
        identity = (status.st_dev, status.st_ino)
        if identity in identities:
            continue
        identities.add(identity)
        unique.append(path)
    if not unique:
        raise RunFileError("no runs to process", where=_absolute(out))
    folder = _absolute(out)
    return [
        PlannedRun(name, path, folder / f"{name}.h5")
        for name, path in zip(_names(unique), unique, strict=True)
    ]


def _prepared_folder(out: str | os.PathLike[str]) -> Path:
    """The output folder, made if missing and checked writable (before any task)."""
    folder = _absolute(out)
    if folder.exists() and not folder.is_dir():
        raise RunFileError("the output of a campaign is a folder; this is a file", where=folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        handle, probe = tempfile.mkstemp(prefix=".torsionlab-write-check.", dir=folder)
        os.close(handle)
        os.unlink(probe)
    except OSError as exc:
        raise RunFileError(f"cannot write the output folder: {exc.strerror or exc}",
                           where=folder) from None  # fmt: skip
    return folder


# -- the task --------------------------------------------------------------------------------


def parameters_of(payload: dict[str, Any]) -> ProcessingParameters:
    """Processing parameters from their JSON-able dict (as a results file stores them)."""
    fields = dict(payload)
    if "more_orders" in fields:
        fields["more_orders"] = tuple(fields["more_orders"])
    return ProcessingParameters(**fields)


def _payload(parameters: ProcessingParameters) -> dict[str, Any]:
    """The parameters as the JSON-able dict a results file stores."""
    loaded: dict[str, Any] = json.loads(json.dumps(asdict(parameters)))
    return loaded


def campaign_task(
    run: str, results: str, parameters: dict[str, Any], config: str | None, force: bool
) -> dict[str, Any] | TaskFailure:
    """One run of a campaign, on a worker: its summary (``status``, ``input_sha256``,
    ``tags``, ``rpm_range``, ``resonances`` rows, ``wall_s``), or the
    :class:`~torsionlab.cluster.TaskFailure` of a user error (see the module documentation).

    Parameters
    ----------
    run, results : str
        The run file and its results file (absolute paths the worker sees).
    parameters : dict
        The processing parameters (:func:`dataclasses.asdict`, JSON-able).
    config : str or None
        A bench configuration whose shaft layout labels the excitation lines.
    force : bool
        Replace a results file of another input.
    """
    result: dict[str, Any] | TaskFailure = failure_of(
        _process_one, Path(run), Path(results), parameters, config, force
    )
    return result


def _existing(
    results: Path, digest: str, parameters: dict[str, Any], config_sha: str
) -> tuple[str, ResultsFile | None]:
    """What ``results`` holds: ``"none"``, ``"same"`` (this input, these parameters and
    configuration: with the results read) or ``"other: <why>"`` (another input, other
    parameters or configuration, no results file)."""
    from torsionlab.processing.results import read_results

    if not results.exists():
        return "none", None
    try:
        held = read_results(results)
    except RunFileError:
        return "other: it is no results file", None
    if str(held.attributes.get("source_sha256", "")) != digest:
        source = held.attributes.get("source_file", "?")
        return f"other: they are the results of another input ({source})", None
    same_config = str(held.attributes.get(CONFIG_SHA256, "")) == config_sha
    if held.parameters == parameters and same_config:
        return "same", held
    return "other: they were processed with other parameters or configuration", None


def _process_one(
    run: Path, results: Path, parameters: dict[str, Any], config: str | None, force: bool
) -> dict[str, Any]:
    """The body of :func:`campaign_task` (raises user errors)."""
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.acquisition.runfile.reader import open_run
    from torsionlab.processing.results import read_results, write_results
    from torsionlab.processing.runprocess import process_run

    started = time.perf_counter()
    p = parameters_of(parameters)
    try:
        digest = sha256_file(run)
        config_sha = sha256_file(config) if config is not None else ""
    except OSError as exc:
        raise RunFileError(
            f"cannot read: {exc.strerror or exc}", where=exc.filename or run
        ) from None
    with open_run(run) as reader:
        tags = tuple(reader.metadata.info.tags)
    held, written = _existing(results, digest, _payload(p), config_sha)
    if held.startswith("other") and not force:
        reason = held.removeprefix("other: ")
        raise RunFileError(f"results exist and {reason}; use --force to replace them",
                           where=results)  # fmt: skip
    status = "skipped"
    if written is None:
        layout = load_bench_config(config).shaft_layout if config is not None else None
        found = process_run(run, p, layout=layout, threads=1)
        if config is not None:
            found.provenance[CONFIG_SHA256] = config_sha
        write_results(found, results, force=True)
        status = "processed"
        written = read_results(results)  # the rows of the file as written
    rows = resonance_rows(written, results.stem, TAG_SEPARATOR.join(tags))
    return {
        "status": status,
        "input_sha256": digest,
        "tags": list(tags),
        "rpm_range": list(finite_range(written.speed_rpm)),
        "resonances": rows,
        "wall_s": time.perf_counter() - started,
    }


# -- the client ------------------------------------------------------------------------------


def _outcome(planned: PlannedRun, outcome: TaskOutcome) -> tuple[RunOutcome, list[dict[str, Any]]]:
    """A task's outcome as a :class:`RunOutcome`, with its resonance rows."""
    if not outcome.ok:
        error = outcome.error or "failed"
        if str(planned.run_path) not in error and str(planned.results_path) not in error:
            error = f"{error} ({planned.run_path})"
        return RunOutcome(planned.name, planned.run_path, None, "failed", error=error), []
    value = outcome.value
    low, high = value["rpm_range"]
    rows: list[dict[str, Any]] = value["resonances"]
    return (
        RunOutcome(
            planned.name,
            planned.run_path,
            planned.results_path,
            value["status"],
            tags=tuple(value["tags"]),
            input_sha256=value["input_sha256"],
            rpm_min=low,
            rpm_max=high,
            resonances=len(rows),
            wall_s=value["wall_s"],
        ),
        rows,
    )


def _check_workers_see(client: Any, folder: Path) -> None:
    """Every worker sees the output folder at the client's path (a shared filesystem)."""
    seen = client.run(os.path.isdir, str(folder))
    blind = sorted(address for address, ok in seen.items() if not ok)
    if blind:
        raise ConfigError(
            f"{len(blind)} of {len(seen)} workers ({blind[0]}, ...) do not see the output "
            "folder: the workers must see the runs and the output at the same paths as this "
            "machine (a shared filesystem; docs/scale-out.md)",
            where=folder,
        )


def process_campaign(
    runs: Sequence[str | os.PathLike[str]],
    out: str | os.PathLike[str],
    parameters: ProcessingParameters | None = None,
    *,
    config: str | os.PathLike[str] | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    client: Any = None,
    force: bool = False,
    progress: Progress | None = None,
    on_run: Callable[[RunOutcome], None] | None = None,
) -> CampaignResult:
    """Process every run into ``out/<run>.h5`` on a Dask cluster, one task per run, and
    write the campaign's summary tables (see the module documentation).

    Parameters
    ----------
    runs : sequence of path
        The run files (:func:`campaign_runs` lists a folder's).
    out : path
        The output folder (made if missing).
    parameters : ProcessingParameters, optional
        As ``process`` takes them (default: the defaults).
    config : path, optional
        A bench configuration whose ``[[gear]]`` stages label the excitation lines (as
        ``process --config``); by default each run's stored one.
    scheduler : str, optional
        A running Dask scheduler's address (``tcp://HOST:PORT``).
    workers : int, optional
        Worker processes of the local cluster started otherwise (default: one per core).
    client : distributed.Client, optional
        An existing client to use instead (a notebook's, a test's).
    force : bool
        Replace results files of other inputs found in ``out``.
    progress : Progress, optional
        Receives the task ``campaign`` (runs done of all; detail: the run that ended last).
    on_run : callable, optional
        Called with each :class:`RunOutcome` as its task ends.

    Raises
    ------
    RunFileError
        A run file missing, the output folder not writable (before any task).
    ConfigError
        The configuration invalid, two runs' results names alike, the cluster unreachable
        or its workers not seeing the output folder.
    """
    started = time.perf_counter()
    plan = plan_campaign(runs, out)
    folder = _prepared_folder(out)
    config_path = None
    if config is not None:
        from torsionlab.acquisition.benchconfig import load_bench_config

        config_path = _absolute(config)
        load_bench_config(config_path)  # its errors before any task
    payload = _payload(parameters or ProcessingParameters())
    planned = {p.name: p for p in plan}
    order = {p.name: k for k, p in enumerate(plan)}
    outcomes: list[RunOutcome] = []
    resonances: list[dict[str, Any]] = []
    tasks = (
        (p.name, (str(p.run_path), str(p.results_path), payload,
                  None if config_path is None else str(config_path), force))
        for p in plan
    )  # fmt: skip
    with (
        output_lock(folder / _FOLDER_LOCK),
        use_client(client, scheduler=scheduler, workers=workers) as c,
    ):
        _check_workers_see(c, folder)
        n_workers = len(c.nthreads())
        with track(progress, "campaign", total=len(plan), unit="runs") as task:
            for outcome in run_tasks(c, campaign_task, tasks):
                run, rows = _outcome(planned[outcome.key], outcome)
                outcomes.append(run)
                resonances += rows
                task.update(done=task.done + 1, detail=f"{run.status}: {run.run}")
                if on_run is not None:
                    on_run(run)
        outcomes.sort(key=lambda r: order[r.run])
        tables = _write_tables(outcomes, resonances, folder)
    return CampaignResult(
        folder=folder,
        runs=tuple(outcomes),
        tables=tuple(tables),
        wall_s=time.perf_counter() - started,
        workers=n_workers,
    )


def _write_tables(
    outcomes: list[RunOutcome], resonances: list[dict[str, Any]], folder: Path
) -> list[Path]:
    """The summary tables over every run of the campaign (the campaign's own: replaced)."""
    import pandas as pd

    runs = pd.DataFrame([o.row() for o in outcomes], columns=list(RUN_COLUMNS))
    rank = {o.run: k for k, o in enumerate(outcomes)}
    rows = sorted(resonances, key=lambda r: rank[r["run"]])  # stable: each run's in its order
    table = pd.DataFrame(rows) if rows else empty_resonances()
    return write_campaign_tables(runs, table, folder, force=True)
