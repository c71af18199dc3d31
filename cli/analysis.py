"""Commands on results: ``process``, ``compare``, ``report``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape

from torsionlab._files import claim_output
from torsionlab.cli._common import (
    Force,
    MeasuredResults,
    ModelName,
    OrderList,
    Scheduler,
    SimulatedResults,
    Tolerance,
    Workers,
    naming_options,
    one_cluster,
    one_of,
    order_list,
    orders,
    percent,
    positive,
    print_json,
    print_line,
    print_peaks,
    tag_list,
)
from torsionlab.cli._progress import shown_progress
from torsionlab.errors import ConfigError, RunFileError
from torsionlab.reports.compare import ACCEPT_PCT
from torsionlab.reports.figures.style import SCALES, Scale

if TYPE_CHECKING:
    from torsionlab.processing.parameters import ProcessingParameters
    from torsionlab.workflows.campaign import RunOutcome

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
    out: Annotated[
        Path,
        typer.Option(
            "-o",
            "--out",
            help="Results file to write (.h5); for a campaign (several runs, --runs, "
            "--scheduler or --workers) the folder of the results files and summary tables.",
        ),
    ],
    run: Annotated[
        list[Path] | None,
        typer.Argument(metavar="RUN...", help="Run files (.h5).", show_default=False),
    ] = None,
    runs_folder: Annotated[
        Path | None,
        typer.Option("--runs", metavar="DIR", help="Process every run file of this folder."),
    ] = None,
    recursive: Annotated[
        bool, typer.Option("-r", "--recursive", help="With --runs: its sub-folders too.")
    ] = False,
    tag: Annotated[
        list[str] | None,
        typer.Option(
            "--tag",
            metavar="TAG",
            callback=tag_list,
            help="Only runs with this tag (repeatable: all must match; as runs --tag).",
        ),
    ] = None,
    scheduler: Scheduler = None,
    workers: Workers = None,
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

    Several runs (or --runs DIR) are a campaign: one task per run on a Dask cluster, the
    results files and the summary tables in the --out folder; runs already processed with
    the same input and parameters are skipped.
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
    given = list(run or [])
    campaign = CampaignOptions(runs_folder, recursive, tag or [], scheduler, workers)
    if campaign.asked or len(given) != 1 or out.suffix.lower() != ".h5":
        _process_campaign(given, out, parameters, campaign, config, as_json, force)
        return
    single = given[0]
    claim_output(out, force=force)  # before the work, not after it
    layout = load_bench_config(config).shaft_layout if config is not None else None
    with shown_progress() as progress:
        results = process_run(single, parameters, layout=layout, progress=progress)
    path = write_results(results, out, force=force)
    for warning in results.warnings:
        print_line(f"warning: {warning}", err=True)
    summary = results.summary()
    if as_json:
        print_json(summary)
        return
    print_peaks(summary, single)
    print_line(f"results: {path}")


@dataclass(frozen=True)
class CampaignOptions:
    """The options of ``process`` that only a campaign has."""

    runs_folder: Path | None
    recursive: bool
    tags: list[str]
    scheduler: str | None
    workers: int | None

    @property
    def asked(self) -> bool:
        """Whether one of them makes a campaign of even one run."""
        given = (self.runs_folder, self.scheduler, self.workers)
        return any(v is not None for v in given) or bool(self.tags)


def _process_campaign(
    given: list[Path],
    out: Path,
    parameters: ProcessingParameters,
    options: CampaignOptions,
    config: Path | None,
    as_json: bool,
    force: bool,
) -> None:
    """``process`` of several runs: a campaign (:func:`torsionlab.workflows.campaign`)."""
    from torsionlab.workflows.campaign import campaign_runs, process_campaign, tagged_runs

    one_cluster(options.scheduler, options.workers)
    if options.recursive and options.runs_folder is None:
        raise ConfigError("--recursive looks in the sub-folders of --runs DIR; give --runs")
    if out.suffix.lower() == ".h5":
        raise ConfigError(
            "a campaign writes a folder of results files; give a folder, not a .h5 file",
            where="--out",
        )
    for path in given:  # each named before any cluster starts
        if not path.exists():
            raise RunFileError("run file not found", where=path)
    runs = list(given)
    if options.runs_folder is not None:
        runs += campaign_runs(options.runs_folder, recursive=options.recursive)
    if not runs:
        raise ConfigError("give run files (RUN...) or a folder of runs (--runs DIR)")
    runs = tagged_runs(runs, options.tags)
    if not runs:
        raise ConfigError(f"no run is tagged {' and '.join(options.tags)}", where="--tag")

    def ended(outcome: RunOutcome) -> None:
        print_line(outcome.line(), err=as_json)

    with shown_progress() as progress:
        result = process_campaign(
            runs, out, parameters, config=config, scheduler=options.scheduler,
            workers=options.workers, force=force, progress=progress, on_run=ended,
        )  # fmt: skip
    if as_json:
        print_json(result.summary())
    else:
        for table in result.tables:
            print_line(f"summary: {table}")
    for failed in result.failed:
        print_line(f"error: {failed.error}", err=True)
    print_line(result.count_line(), err=as_json)
    if result.failed:
        raise typer.Exit(2)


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
    out: Annotated[Path, typer.Option("-o", "--out", help="The report to write (.html).")],
    measured: Annotated[
        Path | None,
        typer.Argument(
            metavar="MEASURED",
            help="Results file of a measurement (process): the validation report's.",
            show_default=False,
        ),
    ] = None,
    simulated: Annotated[
        Path | None,
        typer.Argument(
            metavar="SIMULATED",
            help="Results file of the model (simulate): the validation report's.",
            show_default=False,
        ),
    ] = None,
    campaign: Annotated[
        Path | None,
        typer.Option(
            "--campaign",
            metavar="RESULTS_DIR",
            help="A campaign's report: the folder `process --out` wrote (its runs' curves by "
            "tag family, the spread of each resonance).",
        ),
    ] = None,
    group_by: Annotated[
        str | None,
        typer.Option(
            "--group-by",
            metavar="PREFIX",
            help="With --campaign: a run's family is its first tag starting with PREFIX "
            "(e.g. torque=, or a whole tag); default its first tag.",
        ),
    ] = None,
    study: Annotated[
        Path | None,
        typer.Option(
            "--study",
            metavar="STUDY.h5",
            help="A parameter study's report: the file `study --out` wrote (or its partial).",
        ),
    ] = None,
    colour_by: Annotated[
        str | None,
        typer.Option(
            "--colour-by",
            metavar="PARAM",
            help="With --study: the parameter colouring the RMS curves (default the first).",
        ),
    ] = None,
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
    """Self-contained HTML report (opens offline), with PNG/SVG figures beside it.

    Validation (MEASURED SIMULATED), a campaign's (--campaign) or a study's (--study).
    """
    from torsionlab.model.description import load_driveline
    from torsionlab.processing.results import read_results
    from torsionlab.reports.compare import compare as compare_results
    from torsionlab.reports.report import ReportOptions, write_report

    kind = _report_kind(measured, simulated, campaign, study, group_by=group_by,
                        colour_by=colour_by, family=family)  # fmt: skip
    options = ReportOptions(Scale(scale, db_reference), accept_pct=accept, static=static)
    if kind != "validation":
        _scaleout_report(out, campaign, study, group_by, colour_by, options.scale,
                         static=static, force=force)  # fmt: skip
        return
    assert measured is not None and simulated is not None  # _report_kind's check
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


#: The report kinds and what asks for each.
REPORT_KINDS = {
    "validation": "MEASURED SIMULATED",
    "campaign": "--campaign RESULTS_DIR",
    "study": "--study STUDY.h5",
}


def _report_kind(
    measured: Path | None,
    simulated: Path | None,
    campaign: Path | None,
    study: Path | None,
    *,
    group_by: str | None,
    colour_by: str | None,
    family: list[Path] | None,
) -> str:
    """Which report ``report`` is asked for; a one-line error naming the options when it is
    not exactly one, or an option is given to a kind it does not belong to."""
    given = {
        "validation": measured is not None or simulated is not None,
        "campaign": campaign is not None,
        "study": study is not None,
    }
    kinds = [kind for kind, asked in given.items() if asked]
    if len(kinds) != 1:
        told = f", not {' and '.join(REPORT_KINDS[k] for k in kinds)}" if kinds else ""
        raise ConfigError(
            f"give one kind of report: {REPORT_KINDS['validation']} (validation), "
            f"{REPORT_KINDS['campaign']} or {REPORT_KINDS['study']}{told}"
        )
    kind = kinds[0]
    if kind == "validation" and simulated is None:
        raise ConfigError("the validation report needs SIMULATED after MEASURED")
    for option, value, belongs in (
        ("--group-by", group_by, "campaign"),
        ("--colour-by", colour_by, "study"),
        ("--family", family, "validation"),
    ):
        if value and kind != belongs:
            raise ConfigError(
                f"belongs to the {belongs} report ({REPORT_KINDS[belongs]}), not the {kind} one",
                where=option,
            )
    return kind


def _scaleout_report(
    out: Path,
    campaign: Path | None,
    study: Path | None,
    group_by: str | None,
    colour_by: str | None,
    scale: Scale,
    *,
    static: bool,
    force: bool,
) -> None:
    """The campaign's or the study's report: read, drawn, written, its path printed."""
    from torsionlab.reports.page import figures_folder
    from torsionlab.reports.report import ReportOptions

    options = ReportOptions(scale, static=static)
    claim_output(out, force=force)
    with shown_progress() as progress:
        if campaign is not None:
            from torsionlab.processing.results.campaign import read_campaign
            from torsionlab.reports.campaign import write_campaign_report

            found = read_campaign(campaign)
            path = write_campaign_report(
                found, out, group_by=group_by, options=options, force=force, progress=progress
            )
        else:
            from torsionlab.model.studyfile import read_study
            from torsionlab.reports.study import write_study_report

            assert study is not None  # _report_kind's check
            points = read_study(study)
            with naming_options({"colour_by": "--colour-by"}):
                path = write_study_report(
                    points, out, colour_by=colour_by, options=options, force=force,
                    progress=progress,
                )  # fmt: skip
    beside = f", static figures in {figures_folder(path)}" if static else ""
    print_line(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB{beside})")
