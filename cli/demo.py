"""The ``demo`` command: :func:`torsionlab.workflows.run_demo`, its findings printed."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from torsionlab.cli._common import Force, console, print_peaks, print_run_summary, within
from torsionlab.cli._progress import shown_progress

if TYPE_CHECKING:
    from torsionlab.workflows import DemoResult

app = typer.Typer()


@app.command()
def demo(
    out: Annotated[Path, typer.Option("-o", "--out", help="Folder for the demo's files.")] = Path(
        "demo-output"
    ),
    force: Force = False,
    sweep_step: Annotated[
        float,
        typer.Option(
            "--sweep-step",
            callback=within(0.0, 2500.0, bounds="(]", unit=" rpm"),
            help="Speed step of the model sweep, rpm.",
        ),
    ] = 10.0,
) -> None:
    """Run the built-in default end to end.

    Records the paper's bench from the virtual bench (as fast as it computes), processes it
    to resonances, sweeps the paper-2020 model, compares the two and writes the validation
    report.
    """
    from torsionlab.workflows import run_demo

    with shown_progress() as progress:
        result = run_demo(out, force=force, sweep_step=sweep_step, progress=progress)
    _print_demo(result)


def _print_demo(result: DemoResult) -> None:
    print_run_summary(result.run_summary, console())
    seconds = result.timings_s
    print(f"run file: {result.run_path} ({seconds['record']:.1f} s to record {result.bench_title})")
    print_peaks(result.results.summary(), result.run_path)
    print(f"results file: {result.results_path}")
    print(f"further runs (other torque fluctuations): "
          f"{', '.join(str(p) for p in result.family_paths)}")  # fmt: skip
    sim = result.simulation
    print(
        f"model sweep: {sim.path} ({sim.points} speeds in {sim.wall_s:.1f} s, "
        f"{sim.rhs_evaluations:,} RHS evaluations)"
    )
    comparison = result.comparison
    print("measured against model (2nd order; error = (model - measured) / measured):")
    for mode in comparison.modes:
        print(
            f"  {mode.station:<22} {mode.measured.frequency_hz:7.2f} Hz measured, "
            f"{mode.simulated.frequency_hz:7.2f} Hz model: {mode.error_pct:+6.2f} %"
        )
    lone = sorted({round(float(u["frequency_hz"]), 1) for u in comparison.unmatched})
    print(f"  resonances without a partner (Hz): {', '.join(f'{f:g}' for f in lone) or 'none'}")
    for lone_curve in comparison.not_comparable:
        print(f"  not comparable: {lone_curve.measured.name}: {lone_curve.reason}")
    print(f"comparison: {result.comparison_path}")
    print(f"report: {result.report_path} (open it in a browser; it needs no network)")
    if result.figures:
        print(f"figures: {len(result.figures)} PNG/SVG files in {result.figures[0].parent}")
    else:
        print("figures: no PNG/SVG written (they need Chrome or Chromium: install one, or set "
              "BROWSER_PATH)")  # fmt: skip
    steps = ", ".join(f"{name} {s:.1f} s" for name, s in seconds.items())
    print(f"took {sum(seconds.values()):.1f} s: {steps}")
