"""The ``study`` command: a parameter study of a driveline model on a Dask cluster."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import pandas as pd
import typer

from torsionlab._files import claim_output
from torsionlab.cli._common import Force, Scheduler, Workers, one_cluster, print_json, print_line
from torsionlab.cli._progress import shown_progress
from torsionlab.errors import ConfigError

if TYPE_CHECKING:
    from torsionlab.model.studyfile import Study
    from torsionlab.workflows.study import StudyResult

PANEL = "Model"
#: Points of a table printed in full; longer ones are shown by their first and last rows.
FULL_TABLE_ROWS = 40
#: Natural frequencies printed per point (the lowest elastic ones).
SHOWN_MODES = 6

app = typer.Typer()


def _print_table(frame: pd.DataFrame, number: str = ".6g") -> None:
    """A table, line by line: in full up to :data:`FULL_TABLE_ROWS` rows, else its ends."""
    rows = {} if len(frame) <= FULL_TABLE_ROWS else {"max_rows": FULL_TABLE_ROWS}
    text = frame.to_string(float_format=lambda v: format(v, number), **rows)
    for line in text.splitlines():
        print_line(line)


@app.command(rich_help_panel=PANEL)
def study(
    spec: Annotated[Path, typer.Argument(help="The study file (STUDY.toml).", metavar="STUDY")],
    out: Annotated[
        Path | None, typer.Option("-o", "--out", help="Study file to write (.h5).")
    ] = None,
    scheduler: Scheduler = None,
    workers: Workers = None,
    show_plan: Annotated[
        bool, typer.Option("--plan", help="Print the planned points and compute nothing.")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the outcome as JSON.")] = False,
    force: Force = False,
) -> None:
    """Parameter study of a driveline model: every point a task on a Dask cluster.

    Interrupted studies resume where they stopped (STUDY.h5.partial); exit code 2 when
    points failed.
    """
    from torsionlab.model.study import load_study_spec, plan
    from torsionlab.model.studyfile import read_study
    from torsionlab.workflows.study import run_study

    one_cluster(scheduler, workers)
    loaded = load_study_spec(spec)
    if show_plan:
        points = plan(loaded)
        if as_json:
            print_json(
                {
                    "title": loaded.title, "model": loaded.model_name, "points": len(points),
                    "units": loaded.units, "rpm": list(loaded.rpm_grid),
                    "plan": points.reset_index().to_dict(orient="records"),
                }
            )  # fmt: skip
            return
        print_line(f"{loaded.title or spec.name}: {loaded.model_name}, {loaded.method} sampling")
        _print_table(points.rename(columns=_labelled(loaded.units)))
        print(f"{len(points)} points x {loaded.rpm.size} speeds")
        return
    if out is None:
        raise ConfigError("give the study file to write, -o/--out STUDY.h5", where="--out")
    claim_output(out, force=force)
    with shown_progress() as progress:
        result = run_study(
            loaded, out, scheduler=scheduler, workers=workers, force=force, progress=progress
        )
    found = read_study(result.path)
    if as_json:
        print_json(
            result.summary()
            | {
                "title": found.title,
                "model": found.model,
                "units": found.units,
                "sensitivity": found.sensitivity.to_dict(orient="records"),
            }
        )
    else:
        _print_outcome(result, found)
    for point, error in sorted(result.errors.items()):
        print_line(f"error: point {point}: {error}", err=True)
    if result.failed:
        raise typer.Exit(2)


def _labelled(units: dict[str, str]) -> dict[str, str]:
    return {name: f"{name} [{unit}]" if unit else name for name, unit in units.items()}


def _print_outcome(result: StudyResult, found: Study) -> None:
    """The natural frequencies against the parameters, the sensitivity table, the path."""
    print_line(
        f"{found.title or found.model}: {result.points} points, {result.computed} computed, "
        f"{result.resumed} done before, {result.failed} failed ({result.wall_s:.1f} s)"
    )
    natural = found.natural_frequencies.values
    table = found.parameters.rename(columns=_labelled(found.units))
    for k, mode in enumerate(found.natural_frequencies["mode"].values[:SHOWN_MODES]):
        table[f"mode {mode} [Hz]"] = natural[:, k]
    print("natural frequencies against the parameters:")
    _print_table(table[found.done])
    if not found.sensitivity.empty:
        print("sensitivity (p/f) df/dp at the means (rows: tracked frequencies):")
        sensitivity = found.sensitivity.set_index("what").drop(columns=["station"])
        numbers = sensitivity.select_dtypes("number").columns
        sensitivity[numbers] = sensitivity[numbers].round(4) + 0.0  # + 0.0: no "-0"
        _print_table(sensitivity, ".4g")
    print(f"written: {result.path}")
