"""Commands on results: ``process``, ``compare``, ``report``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from torsionlab._files import claim_output
from torsionlab.cli._common import (
    Force,
    MeasuredResults,
    ModelName,
    OrderList,
    SimulatedResults,
    Tolerance,
    naming_options,
    one_of,
    order_list,
    orders,
    percent,
    positive,
    print_json,
    print_line,
    print_peaks,
)
from torsionlab.cli._progress import shown_progress
from torsionlab.reports.compare import ACCEPT_PCT
from torsionlab.reports.figures.style import SCALES, Scale

PANEL = "Analysis"

#: The options of ``process`` that give each field of the processing parameters.
PROCESS_OPTIONS = {
    "order": "--order",
    "more_orders": "--order",
    "bin_rpm": "--bin-rpm",
    "sweep_min_rpm": "--sweep-min-rpm",
}

app = typer.Typer()


@app.command(rich_help_panel=PANEL)
def process(
    run: Annotated[Path, typer.Argument(metavar="RUN", help="Run file (.h5).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Results file to write (.h5).")],
    order: Annotated[
        list[OrderList] | None,
        typer.Option(
            "--order",
            parser=order_list,
            metavar="ORDERS",
            help="Orders of the input shaft to cut, e.g. 1,2,4 (or repeated); the first is "
            "the primary one (the RMS curves' resonance frequencies). Default 2.",
        ),
    ] = None,
    bin_rpm: Annotated[
        float,
        typer.Option(
            "--bin-rpm", callback=positive("speed in rpm"), help="Width of the speed bins, rpm."
        ),
    ] = 25.0,
    sweep_min_rpm: Annotated[
        float | None,
        typer.Option(
            "--sweep-min-rpm",
            callback=positive("speed in rpm"),
            help="Smallest speed span of a sweep, rpm (default: a quarter of the run's range).",
        ),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help=f"Bench configuration whose {escape('[[gear]]')} stages (teeth, U-joints) "
            "label the excitation lines; by default the one stored in the run.",
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the peaks as JSON.")] = False,
    force: Force = False,
) -> None:
    """Speed, torsional vibration, RMS per rpm, order cuts, maps and resonances of a run.

    Also the fixed-speed spectra of its steady stretches, with the excitation lines labelled.
    """
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.processing.parameters import ProcessingParameters
    from torsionlab.processing.results import write_results
    from torsionlab.processing.runprocess import process_run

    cut = orders(order) or (2.0,)
    # the parameters' own checks (limits, the order resolution of the blocks)
    with naming_options(PROCESS_OPTIONS):
        parameters = ProcessingParameters(
            order=cut[0], more_orders=cut[1:], bin_rpm=bin_rpm, sweep_min_rpm=sweep_min_rpm
        )
    claim_output(out, force=force)  # before the work, not after it
    layout = load_bench_config(config).shaft_layout if config is not None else None
    with shown_progress() as progress:
        results = process_run(run, parameters, layout=layout, progress=progress)
    path = write_results(results, out, force=force)
    for warning in results.warnings:
        print_line(f"warning: {warning}", err=True)
    summary = results.summary()
    if as_json:
        print_json(summary)
        return
    print_peaks(summary, run)
    print_line(f"results: {path}")


@app.command(rich_help_panel=PANEL)
def compare(
    measured: MeasuredResults,
    simulated: SimulatedResults,
    station: Annotated[
        list[str] | None, typer.Option("--station", help="Compare only this station (repeatable).")
    ] = None,
    order: Annotated[
        float | None,
        typer.Option(
            "--order",
            callback=positive("order"),
            help="Order of the input the peaks refer to.",
        ),
    ] = None,
    tolerance: Tolerance = 15.0,
    out: Annotated[
        Path | None,
        typer.Option("-o", "--out", help="Folder for compare.json and the overlay CSVs."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the comparison as JSON.")] = False,
    force: Force = False,
) -> None:
    """Match measured and simulated resonances and report the frequency errors."""
    from torsionlab.processing.results import read_results
    from torsionlab.reports.compare import compare as compare_results
    from torsionlab.reports.compare import write_comparison

    result = compare_results(
        read_results(measured), read_results(simulated), stations=station, order=order,
        tolerance=tolerance / 100,
    )  # fmt: skip
    if out is not None:
        write_comparison(result, out, force=force)
    if as_json:
        print_json(result.summary())
        return
    print_line(f"{measured} against {simulated} (like quantities; matches within {tolerance:g} %):")
    for pair in result.pairs:
        shown = "-" if pair.correlation is None else f"{pair.correlation:.3f}"
        print_line(
            f"  compared {pair.measured.name} with {pair.simulated.name}: {pair.quantity} "
            f"({pair.unit}), curve correlation {shown}"
        )
    for lone_curve in result.not_comparable:
        m = lone_curve.measured
        print_line(f"  not comparable: {m.name} ({m.quantity}, {m.unit}): {lone_curve.reason}")
    print_line(
        f"  {'channel':<28} {'measured':>12} {'simulated':>12} {'error':>8} {'amplitude':>10}"
    )
    for mode in result.modes:
        print_line(
            f"  {mode.channel:<28} {mode.measured.frequency_hz:9.2f} Hz "
            f"{mode.simulated.frequency_hz:9.2f} Hz {mode.error_pct:+7.2f} % "
            f"{mode.amplitude_ratio:9.3g}x"
        )
    for lone in result.unmatched:
        print_line(f"  unmatched {lone['side']}: {lone['channel']} {lone['frequency_hz']:.2f} Hz")


@app.command(rich_help_panel=PANEL)
def report(
    measured: MeasuredResults,
    simulated: SimulatedResults,
    out: Annotated[Path, typer.Option("-o", "--out", help="The report to write (.html).")],
    model: ModelName = "paper-2020",
    tolerance: Tolerance = 15.0,
    accept: Annotated[
        float,
        typer.Option(
            "--accept",
            callback=percent,
            help="Acceptance tolerance of a matched resonance's frequency error, %: the "
            "summary's verdict per resonance.",
        ),
    ] = ACCEPT_PCT,
    scale: Annotated[
        str,
        typer.Option(
            "--scale",
            callback=one_of(SCALES),
            help="Amplitude axes and colour maps: log, linear, or db (20 log10(x / ref)).",
        ),
    ] = "log",
    db_reference: Annotated[
        float,
        typer.Option(
            "--db-reference",
            callback=positive("reference value"),
            help="Reference of the dB scale, in each curve's own unit.",
        ),
    ] = 1.0,
    static: Annotated[
        bool,
        typer.Option(
            "--static/--no-static",
            help="Write the figures as PNG and SVG beside the report (needs Chrome or Chromium).",
        ),
    ] = True,
    family: Annotated[
        list[Path] | None,
        typer.Option(
            "--family", help="Results of a further run (e.g. another torque fluctuation)."
        ),
    ] = None,
    force: Force = False,
) -> None:
    """Self-contained HTML validation report (opens offline), with PNG/SVG figures beside it."""
    from torsionlab.model.description import load_driveline
    from torsionlab.processing.results import read_results
    from torsionlab.reports.compare import compare as compare_results
    from torsionlab.reports.report import ReportOptions, write_report

    options = ReportOptions(Scale(scale, db_reference), accept_pct=accept, static=static)
    claim_output(out, force=force)
    m, s = read_results(measured), read_results(simulated)
    driveline = load_driveline(model)
    comparison = compare_results(m, s, tolerance=tolerance / 100)
    others = [read_results(f) for f in family or []]
    with shown_progress() as progress:
        path, figures = write_report(
            m, s, comparison, driveline, out, family=others, options=options, force=force,
            progress=progress,
        )  # fmt: skip
    print_line(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB, {len(figures)} static "
               f"figures in {figures[0].parent if figures else '-'})")  # fmt: skip
