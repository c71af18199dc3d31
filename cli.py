"""The ``torsionlab`` command line: parse, call the library, print.

Bad input ends with one line ``error: <what> (<file/field>)`` on stderr and exit
code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

import torsionlab
from torsionlab.acquisition.runfile.inspection import RunSummary, inspect_run
from torsionlab.errors import TorsionlabError, refuse_existing

app = typer.Typer(
    name="torsionlab",
    help="Torsional vibration of test benches: acquire, process, model, compare, report.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

#: The bench configuration the demo records (in the package's examples).
DEMO_BENCH = "paper-2020-bench.toml"

#: Commands of later stages: name -> (what it will do, the issue that builds it).


def _print_version(value: bool) -> None:
    if value:
        print(f"torsionlab {torsionlab.__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks of errors.")] = False,
) -> None:
    """Torsional vibration of powertrain test benches."""


def _fmt(value: float | None, spec: str = ".6g") -> str:
    return "-" if value is None else format(value, spec)


def _range(low: float | None, high: float | None) -> str:
    return "-" if low is None or high is None else f"{low:.0f}-{high:.0f}"


def _console() -> Console:
    """A console that does not squeeze tables into 80 columns when output is piped."""
    console = Console()
    return console if console.is_terminal else Console(width=200)


def _print_summary(summary: RunSummary, console: Console) -> None:
    meta = summary.metadata
    status = f"finished {meta.finished_utc}" if meta.finalized else "NOT FINALIZED"
    console.print(f"[bold]{summary.path}[/bold]  ({summary.size_bytes / 1e6:.3g} MB)")
    console.print(
        f"torsionlab run format v{meta.format_version}, run {meta.run_id}, "
        f"created {meta.created_utc}, {status}, software {meta.software_version}"
    )
    if meta.info.operator or meta.info.notes:
        console.print(f"operator: {meta.info.operator or '-'}; notes: {meta.info.notes or '-'}")
    table = Table(show_header=True, header_style="bold")
    for column in (
        "channel",
        "kind",
        "station",
        "unit",
        "count",
        "rate Hz",
        "t0 s",
        "duration s",
        "rpm",
        "input rpm",
        "detail",
    ):
        table.add_column(column)
    for c in summary.channels:
        table.add_row(
            c.name,
            c.kind,
            c.station or "-",
            c.unit or "-",
            str(c.count),
            _fmt(c.rate_hz),
            _fmt(c.t_start),
            _fmt(c.duration),
            _range(c.rpm_min, c.rpm_max),
            _range(c.input_rpm_min, c.input_rpm_max),
            c.detail,
        )
    console.print(table)
    console.print(f"events: {summary.n_events}")
    problems = summary.all_problems
    if problems:
        console.print(f"[bold red]integrity problems ({len(problems)}):[/bold red]")
        for problem in problems:
            console.print(f"  - {problem}", markup=False)
    else:
        console.print("integrity: no problems found")


@app.command()
def inspect(
    run: Annotated[Path, typer.Argument(help="Run file (.h5), finished or not (.partial.h5).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Channels, rates, durations, rpm ranges, drop counters and integrity problems of a run."""
    summary = inspect_run(run)
    if as_json:
        print(json.dumps(summary.to_dict(), indent=2))
    else:
        _print_summary(summary, _console())


@app.command()
def demo(
    out: Annotated[Path, typer.Option("--out", help="Directory for the demo's files.")] = Path(
        "demo-output"
    ),
    force: Annotated[bool, typer.Option("--force", help="Overwrite earlier demo files.")] = False,
    sweep_step: Annotated[
        float, typer.Option("--sweep-step", help="Speed step of the model sweep, rpm.")
    ] = 10.0,
) -> None:
    """Run the built-in default end to end: record the paper's bench from the virtual bench
    (as fast as it computes), process it to resonances, sweep the paper-2020 model, compare
    the two and write the validation report."""
    import dataclasses
    from importlib import resources

    from torsionlab.acquisition.acquire import acquire as record
    from torsionlab.acquisition.benchconfig import load_bench_config

    if out.exists() and not out.is_dir():
        raise TorsionlabError("--out must be a directory", where=out)
    if not 0 < sweep_step <= 2500:
        raise TorsionlabError(f"must be in (0, 2500] rpm, got {sweep_step}", where="--sweep-step")
    with resources.as_file(resources.files("torsionlab") / "examples" / DEMO_BENCH) as path:
        bench = load_bench_config(path)
        source = bench.sources["bench"]
        fast = dataclasses.replace(source, options={**source.options, "realtime": False})
        bench = dataclasses.replace(bench, sources={**bench.sources, "bench": fast})
        run_path, stats = record(bench, out / "run.h5", force=force)
    _print_summary(inspect_run(run_path), _console())
    print(f"run file: {run_path} ({stats.elapsed:.1f} s to record {bench.title})")
    from torsionlab.processing.runprocess import process_run, write_results

    results = process_run(run_path)
    results_path = write_results(results, out / "results.h5", force=force)
    _print_peaks(results.summary(), run_path)
    print(f"results file: {results_path}")

    from torsionlab.model.description import load_driveline
    from torsionlab.model.output import write_sweep
    from torsionlab.model.simulate import steady_spectra, stepped_sweep
    from torsionlab.processing.resultsfile import read_results
    from torsionlab.reports.compare import compare as compare_results
    from torsionlab.reports.compare import write_comparison

    model = load_driveline("paper-2020")
    sweep = stepped_sweep(model, np.arange(1000.0, 3500.0 + sweep_step / 2, sweep_step))
    found, window = steady_spectra(model, 1500.0)
    simulated_path, _ = write_sweep(
        sweep, model, out / "simulated.h5", spectra=(1500.0, window, found), force=force
    )
    print(
        f"model sweep: {simulated_path} ({sweep.rpm.size} speeds in {sweep.wall_s:.1f} s, "
        f"{sweep.rhs_evaluations:,} RHS evaluations)"
    )
    comparison = compare_results(read_results(results_path), read_results(simulated_path))
    write_comparison(comparison, out / "comparison", force=force)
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
    print(f"comparison: {out / 'comparison'}")
    from torsionlab.reports.report import write_report

    report_path, _ = write_report(
        read_results(results_path), read_results(simulated_path), comparison, model,
        out / "report.html", force=force,
    )  # fmt: skip
    print(f"report: {report_path} (open it in a browser; it needs no network)")


@app.command()
def acquire(
    config: Annotated[Path, typer.Option("--config", help="Bench configuration (TOML).")],
    out: Annotated[Path, typer.Option("--out", help="Run file to write (.h5).")],
    duration: Annotated[
        float | None, typer.Option("--duration", help="Seconds to record (default: until Ctrl-C).")
    ] = None,
    flush_interval: Annotated[
        float, typer.Option("--flush-interval", help="Seconds between flushes to disk.")
    ] = 1.0,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing run file.")] = False,
    live: Annotated[bool, typer.Option("--live", help="Stream to a spawned Rerun viewer.")] = False,
    viewer_url: Annotated[
        str | None,
        typer.Option("--viewer-url", help="Stream to a running Rerun viewer at this URL instead."),
    ] = None,
    rrd: Annotated[
        Path | None, typer.Option("--rrd", help="Save the Rerun stream to this file.")
    ] = None,
) -> None:
    """Record a run from the bench configuration's live sources; Ctrl-C finalizes cleanly."""
    import signal

    from torsionlab.acquisition.acquire import acquire as record
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.acquisition.recorder import Recorder, RecordingStats

    if duration is not None and not duration > 0:
        raise TorsionlabError(f"must be positive, got {duration}", where="--duration")
    if not flush_interval > 0:
        raise TorsionlabError(f"must be positive, got {flush_interval}", where="--flush-interval")
    bench = load_bench_config(config)
    if rrd is not None:
        refuse_existing(rrd, force=force)
    console = Console(stderr=True)
    sinks = []
    if live or viewer_url or rrd:
        from torsionlab.acquisition.channels import EncoderChannel
        from torsionlab.acquisition.rerun_sink import RerunSink

        encoders = {s.name: s.spec for s in bench.sensors if isinstance(s.spec, EncoderChannel)}
        sinks.append(RerunSink(encoders, spawn=live, url=viewer_url, rrd=rrd))
    previous: dict[int, object] = {}

    def stop_on_signals(recorder: Recorder) -> None:
        def handler(signum: int, _frame: object) -> None:
            recorder.stop()  # finalize cleanly; a second Ctrl-C interrupts for good
            signal.signal(signum, signal.default_int_handler)

        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, handler)

    status = console.status("starting") if console.is_terminal else None

    def progress(stats: RecordingStats) -> None:
        rpm = "-" if stats.input_rpm is None else f"{stats.input_rpm:.1f}"
        elapsed = max(stats.elapsed, 1e-9)
        line = (
            f"{stats.elapsed:.1f} s, input {rpm} rpm, {stats.frames / elapsed:.0f} frames/s, "
            f"{stats.samples / elapsed:.0f} samples/s, {stats.edges / elapsed:.0f} edges/s, "
            f"drops {stats.dropped}"
        )
        if status is not None:
            status.update(line)  # one line, updated in place
        else:
            console.print(line, highlight=False)

    if status is not None:
        status.start()
    try:
        path, stats = record(
            bench,
            out,
            duration=duration,
            force=force,
            flush_interval=flush_interval,
            on_progress=progress,
            on_start=stop_on_signals,
            extra_sinks=sinks,
        )
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
        for sink in sinks:
            sink.close()
        if status is not None:
            status.stop()
    for warning in stats.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    per_channel = ", ".join(f"{k} {v}" for k, v in stats.per_channel.items())
    print(f"recorded {stats.elapsed:.1f} s to {path}: {per_channel}; drops {stats.dropped}")


def _print_survey(surveys: Sequence[Any], console: Console) -> None:
    """One table per replay file: its channels, how to bind them, rate, unit, length."""
    for survey in surveys:  # escaped: names such as "Beschl. [m/s²]" are text, not markup
        console.print(
            f"[bold]{escape(str(survey.path))}[/bold]  {escape(survey.description)}",
            highlight=False,
        )
        if survey.has_frames:
            console.print('  CAN frames: bind a kind = "can" sensor (replay.channel: the bus)')
        if not survey.channels:
            continue
        table = Table(show_header=True, header_style="bold")
        for column in ("channel", "replay binding", "rate Hz", "unit", "length", "values"):
            table.add_column(column)
        for info in survey.channels:
            channel, index = info.binding
            binding = ", ".join(
                ([f"channel = {json.dumps(channel, ensure_ascii=False)}"] if channel else [])
                + ([f"column = {index}"] if index is not None else [])
            )
            table.add_row(
                escape(info.label),
                escape(binding),
                _fmt(info.fs),
                escape(info.unit or "-"),
                "-" if info.length is None else str(info.length),
                escape(info.values_text),
            )
        console.print(table)


@app.command("import")
def import_(
    sources: Annotated[
        list[Path],
        typer.Argument(help="Replay files: CAN logs, MDF4, TDMS, UFF58, text, MAT, WAV."),
    ],
    config: Annotated[
        Path | None, typer.Option("--config", help="Bench configuration (TOML).")
    ] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Run file to write (.h5).")] = None,
    list_: Annotated[
        bool, typer.Option("--list", help="Print the channels each file holds; no config needed.")
    ] = False,
    starter: Annotated[
        Path | None,
        typer.Option(
            "--starter-config", help="Write a bench configuration binding every channel (TOML)."
        ),
    ] = None,
    fs: Annotated[
        float | None,
        typer.Option("--fs", help="Sample rate (Hz) for --starter-config of files with none."),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing output.")] = False,
) -> None:
    """Bring replay files into one run file on one time axis (see docs/bench-config.md)."""
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.acquisition.importer import import_files

    if fs is not None and not 0 < fs < float("inf"):
        raise TorsionlabError(f"must be a positive sample rate in Hz, got {fs}", where="--fs")
    if list_ or starter is not None:
        if config is not None or out is not None:
            raise TorsionlabError(
                "--list and --starter-config only read the files: import with --config and "
                "--out in a second call",
                where="import",
            )
        from torsionlab._files import write_text_atomic
        from torsionlab.acquisition.replay.starter import starter_config, survey

        if list_:
            _print_survey(survey(sources), _console())
        if starter is not None:
            refuse_existing(starter, force=force)  # before reading the files
            write_text_atomic(starter, starter_config(sources, fs=fs), force=force)
            print(f"starter configuration: {starter} (check the lines marked CHECK)")
        return
    if config is None or out is None:
        missing = "--config" if config is None else "--out"
        raise TorsionlabError(
            f"{missing} is required to import (or --list, --starter-config)", where="import"
        )
    summary = import_files(sources, load_bench_config(config), out, force=force)
    for sensor, files in summary.sources.items():
        names = ", ".join(Path(f).name for f in files)
        print(f"{sensor}: {summary.counts[sensor]} from {names}")
    for note in summary.notes:
        print(f"note: {note}")
    origin = f" (time 0 = {summary.time_origin_utc})" if summary.time_origin_utc else ""
    print(f"run file: {summary.path}{origin}")


@app.command()
def process(
    run: Annotated[Path, typer.Argument(help="Run file (.h5).")],
    out: Annotated[Path, typer.Option("--out", help="Results file to write (.h5).")],
    order: Annotated[
        list[str] | None,
        typer.Option(
            "--order",
            help="Orders of the input shaft to cut, e.g. 1,2,4 (or repeated); the first is "
            "the primary one (the RMS curves' resonance frequencies). Default 2.",
        ),
    ] = None,
    bin_rpm: Annotated[
        float, typer.Option("--bin-rpm", help="Width of the speed bins, rpm.")
    ] = 25.0,
    sweep_min_rpm: Annotated[
        float | None,
        typer.Option(
            "--sweep-min-rpm",
            help="Smallest speed span of a sweep, rpm (default: a quarter of the run's range).",
        ),
    ] = None,
    config: Annotated[
        Path | None,
        typer.Option(
            "--config",
            help="Bench configuration whose [[gear]] stages (teeth, U-joints) label the "
            "excitation lines; by default the one stored in the run.",
        ),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the peaks as JSON.")] = False,
    force: Annotated[
        bool, typer.Option("--force", help="Overwrite an existing results file.")
    ] = False,
) -> None:
    """Speed, torsional vibration, RMS per rpm, order cuts, maps, resonances and steady-speed
    spectra of a run."""
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.processing.runprocess import ProcessingParameters, process_run, write_results

    orders = _orders(order or ["2"])
    if not bin_rpm > 0:
        raise TorsionlabError(f"must be positive, got {bin_rpm}", where="--bin-rpm")
    if sweep_min_rpm is not None and not 0 < sweep_min_rpm < float("inf"):
        raise TorsionlabError(f"must be positive, got {sweep_min_rpm}", where="--sweep-min-rpm")
    refuse_existing(out, force=force)  # before the work, not after it
    driveline = load_bench_config(config).driveline if config is not None else None
    parameters = ProcessingParameters(
        order=orders[0], more_orders=orders[1:], bin_rpm=bin_rpm, sweep_min_rpm=sweep_min_rpm
    )
    results = process_run(run, parameters, driveline=driveline)
    path = write_results(results, out, force=force)
    summary = results.summary()
    for warning in results.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    if as_json:
        print(json.dumps(summary, indent=2))
        return
    _print_peaks(summary, run)
    print(f"results: {path}")


def _orders(texts: list[str]) -> tuple[float, ...]:
    """``--order 1,2,4`` or ``--order 1 --order 2``: positive finite orders, each once."""
    from torsionlab.processing.runprocess import ProcessingParameters

    orders: list[float] = []
    for text in texts:
        for part in text.split(","):
            try:
                value = float(part)
            except ValueError:
                raise TorsionlabError(f"not a number: {part.strip()!r}", where="--order") from None
            if not 0 < value < float("inf"):
                raise TorsionlabError(f"must be positive, got {value:g}", where="--order")
            if value not in orders:
                orders.append(value)
    try:  # the parameters' own checks (the order resolution of the blocks)
        ProcessingParameters(order=orders[0], more_orders=tuple(orders[1:]))
    except ValueError as exc:
        raise TorsionlabError(str(exc), where="--order") from None
    return tuple(orders)


def _rpm_range(text: str) -> tuple[float, float]:
    try:
        low, high = (float(v) for v in text.split(":")[:2])
    except ValueError:
        raise TorsionlabError(f"must be LOW:HIGH in rpm, got {text!r}", where="--rpm") from None
    if not 0 < low < high:
        raise TorsionlabError(f"must be 0 < LOW < HIGH, got {text!r}", where="--rpm")
    return low, high


@app.command()
def modal(
    model: Annotated[
        str, typer.Option("--model", help="Built-in model name (paper-2020) or a model file.")
    ] = "paper-2020",
    rigid_mesh: Annotated[
        bool, typer.Option("--rigid-mesh", help="Gear meshes rigid (the paper's chain checks).")
    ] = False,
    fix: Annotated[
        list[str] | None, typer.Option("--fix", help="Hold a node at rest (repeatable).")
    ] = None,
    rpm: Annotated[
        str, typer.Option("--rpm", help="Input speed range of the Campbell crossings, LOW:HIGH.")
    ] = "1000:3500",
    as_json: Annotated[bool, typer.Option("--json", help="Print the modes as JSON.")] = False,
) -> None:
    """Natural frequencies, damping ratios and mode shapes of a driveline model, with the
    speeds where the excitation lines cross them (Campbell diagram)."""
    from torsionlab.model.description import load_driveline
    from torsionlab.model.modal import campbell, modes

    rpm_range = _rpm_range(rpm)
    driveline = load_driveline(model)
    found = modes(driveline, rigid_meshes=rigid_mesh, fixed=fix or ())
    crossings = campbell(driveline, found, rpm_range=rpm_range)
    if as_json:
        summary = {
            "model": driveline.name,
            "modes": [
                {
                    "frequency_hz": m.frequency_hz,
                    "damping_ratio": m.damping_ratio,
                    "dominant_stations": m.dominant_stations,
                }
                for m in found
            ],
            "crossings": [
                {"line": c.line, "order": c.order, "frequency_hz": c.frequency_hz, "rpm": c.rpm}
                for c in crossings
            ],
        }
        print(json.dumps(summary, indent=2))
        return
    print(f"{driveline.name}: {len(found)} modes (linearized; U-joints at ratio 1)")
    for m in found:
        print(
            f"  {m.frequency_hz:9.2f} Hz  zeta {m.damping_ratio:.4f}  "
            f"{', '.join(m.dominant_stations)}"
        )
    low, high = rpm_range
    print(f"excitation lines crossing them, {low:g} - {high:g} rpm:")
    for c in crossings:
        print(f"  {c.line:<32} x{c.order:<8.4g} {c.frequency_hz:8.2f} Hz at {c.rpm:6.0f} rpm")


def _rpm_grid(text: str) -> np.ndarray:
    parts = text.split(":")
    try:
        low, high, step = (float(v) for v in parts) if len(parts) == 3 else (0.0, 0.0, 0.0)
    except ValueError:
        low = high = step = 0.0
    if len(parts) != 3 or not (0 < low <= high and step > 0):
        raise TorsionlabError(f"must be START:STOP:STEP in rpm, got {text!r}", where="--rpm")
    return np.arange(low, high + step / 2, step)


@app.command()
def simulate(
    out: Annotated[Path, typer.Option("--out", help="File to write (.h5).")],
    model: Annotated[
        str, typer.Option("--model", help="Built-in model name (paper-2020) or a model file.")
    ] = "paper-2020",
    rpm: Annotated[
        str, typer.Option("--rpm", help="Input speeds START:STOP:STEP, rpm.")
    ] = "1000:3500:10",
    td2: Annotated[
        float | None,
        typer.Option("--td2", help="Amplitude of the input torque's harmonic, N m (the model's)."),
    ] = None,
    mode: Annotated[
        str, typer.Option("--mode", help="stepped (steady state per speed) or runup (a ramp).")
    ] = "stepped",
    duration: Annotated[float, typer.Option("--duration", help="Length of a run-up, s.")] = 60.0,
    spectrum_rpm: Annotated[
        float | None,
        typer.Option(
            "--spectrum-rpm", help="Also the stations' spectra at this speed (stepped), rpm."
        ),
    ] = 1500.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print peaks and cost as JSON.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Simulated sweep of a driveline model: a results file (stepped) or a run file (runup)."""
    from dataclasses import replace

    from torsionlab.model.description import load_driveline
    from torsionlab.model.output import write_runup, write_sweep
    from torsionlab.model.simulate import runup, steady_spectra, stepped_sweep
    from torsionlab.processing.runprocess import process_run

    if mode not in ("stepped", "runup"):
        raise TorsionlabError(f"must be stepped or runup, got {mode!r}", where="--mode")
    grid = _rpm_grid(rpm)
    if not duration > 0:
        raise TorsionlabError(f"must be positive, got {duration}", where="--duration")
    refuse_existing(out, force=force)
    driveline = load_driveline(model)
    if td2 is not None:
        if driveline.excitation is None or td2 < 0:
            raise TorsionlabError("needs a model with an [excitation] and td2 >= 0", where="--td2")
        driveline = replace(
            driveline, excitation=replace(driveline.excitation, torque_amplitude=td2)
        )
    if spectrum_rpm is not None and not spectrum_rpm > 0:
        raise TorsionlabError(f"must be positive, got {spectrum_rpm}", where="--spectrum-rpm")
    if mode == "stepped":
        sweep = stepped_sweep(driveline, grid)
        spectra = None
        if spectrum_rpm is not None:
            found, window = steady_spectra(driveline, spectrum_rpm)
            spectra = (spectrum_rpm, window, found)
        _, results = write_sweep(sweep, driveline, out, spectra=spectra, force=force)
        cost = {"wall_s": sweep.wall_s, "rhs_evaluations": sweep.rhs_evaluations,
                "points": int(grid.size), "settled": int(sweep.settled.sum())}  # fmt: skip
    else:
        simulated = runup(
            driveline, rpm_start=float(grid[0]), rpm_stop=float(grid[-1]), duration_s=duration
        )
        write_runup(simulated, driveline, out, force=force)
        try:
            results = process_run(out)
        except BaseException:
            out.unlink(missing_ok=True)  # our own new file: nothing of the user's is lost
            raise
        cost = {"wall_s": simulated.wall_s, "rhs_evaluations": simulated.rhs_evaluations}
    summary = results.summary() | {"cost": cost, "mode": mode, "model": driveline.name}
    if as_json:
        print(json.dumps(summary, indent=2))
        return
    _print_peaks(summary, out)
    print(f"cost: {cost['wall_s']:.1f} s, {cost['rhs_evaluations']:,} RHS evaluations")
    print(f"written: {out}")


@app.command()
def compare(
    measured: Annotated[Path, typer.Argument(help="Results file of a measurement (process).")],
    simulated: Annotated[Path, typer.Argument(help="Results file of the model (simulate).")],
    station: Annotated[
        list[str] | None, typer.Option("--station", help="Compare only this station (repeatable).")
    ] = None,
    order: Annotated[
        float | None, typer.Option("--order", help="Order of the input the peaks refer to.")
    ] = None,
    tolerance: Annotated[
        float, typer.Option("--tolerance", help="Largest frequency difference of a match, %.")
    ] = 15.0,
    out: Annotated[
        Path | None, typer.Option("--out", help="Folder for compare.json and the overlay CSVs.")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the comparison as JSON.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs.")] = False,
) -> None:
    """Match measured and simulated resonances and report the frequency errors."""
    from torsionlab.processing.resultsfile import read_results
    from torsionlab.reports.compare import compare as compare_results
    from torsionlab.reports.compare import write_comparison

    if order is not None and not order > 0:
        raise TorsionlabError(f"must be positive, got {order}", where="--order")
    if not 0 < tolerance < 100:
        raise TorsionlabError(f"must be in (0, 100) %, got {tolerance}", where="--tolerance")
    result = compare_results(
        read_results(measured), read_results(simulated), stations=station, order=order,
        tolerance=tolerance / 100,
    )  # fmt: skip
    if out is not None:
        write_comparison(result, out, force=force)
    summary = result.summary()
    if as_json:
        print(json.dumps(summary, indent=2))
        return
    print(f"{measured} against {simulated} (like quantities; matches within {tolerance:g} %):")
    for pair in result.pairs:
        shown = "-" if pair.correlation is None else f"{pair.correlation:.3f}"
        print(
            f"  compared {pair.measured.name} with {pair.simulated.name}: {pair.quantity} "
            f"({pair.unit}), curve correlation {shown}"
        )
    for lone_curve in result.not_comparable:
        m = lone_curve.measured
        print(f"  not comparable: {m.name} ({m.quantity}, {m.unit}): {lone_curve.reason}")
    print(f"  {'channel':<28} {'measured':>12} {'simulated':>12} {'error':>8} {'amplitude':>10}")
    for mode in result.modes:
        print(
            f"  {mode.channel:<28} {mode.measured.frequency_hz:9.2f} Hz "
            f"{mode.simulated.frequency_hz:9.2f} Hz {mode.error_pct:+7.2f} % "
            f"{mode.amplitude_ratio:9.3g}x"
        )
    for lone in result.unmatched:
        print(f"  unmatched {lone['side']}: {lone['channel']} {lone['frequency_hz']:.2f} Hz")


@app.command()
def report(
    measured: Annotated[Path, typer.Argument(help="Results file of a measurement (process).")],
    simulated: Annotated[Path, typer.Argument(help="Results file of the model (simulate).")],
    out: Annotated[Path, typer.Option("--out", help="The report to write (.html).")],
    model: Annotated[
        str, typer.Option("--model", help="Built-in model name (paper-2020) or a model file.")
    ] = "paper-2020",
    tolerance: Annotated[
        float, typer.Option("--tolerance", help="Largest frequency difference of a match, %.")
    ] = 15.0,
    family: Annotated[
        list[Path] | None,
        typer.Option(
            "--family", help="Results of a further run (e.g. another torque fluctuation)."
        ),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing report.")] = False,
) -> None:
    """Self-contained HTML validation report (opens offline), with PNG/SVG figures beside it."""
    from torsionlab.model.description import load_driveline
    from torsionlab.processing.resultsfile import read_results
    from torsionlab.reports.compare import compare as compare_results
    from torsionlab.reports.report import write_report

    if not 0 < tolerance < 100:
        raise TorsionlabError(f"must be in (0, 100) %, got {tolerance}", where="--tolerance")
    refuse_existing(out, force=force)
    m, s = read_results(measured), read_results(simulated)
    driveline = load_driveline(model)
    comparison = compare_results(m, s, tolerance=tolerance / 100)
    others = [read_results(f) for f in family or []]
    path, figures = write_report(m, s, comparison, driveline, out, family=others, force=force)
    print(f"report: {path} ({path.stat().st_size / 1e6:.1f} MB, {len(figures)} static figures in "
          f"{figures[0].parent if figures else '-'})")  # fmt: skip


@app.command()
def view(
    file: Annotated[Path, typer.Argument(help="A run file or a results file (.h5).")],
    rrd: Annotated[Path | None, typer.Option("--rrd", help="Save the stream to this file.")] = None,
    viewer_url: Annotated[
        str | None, typer.Option("--viewer-url", help="Stream to a running Rerun viewer.")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing .rrd.")] = False,
) -> None:
    """Send a run or its results to the Rerun viewer (spawned unless --rrd or --viewer-url)."""
    from torsionlab.reports.view import view as send

    if rrd is not None:
        refuse_existing(rrd, force=force)
    sent = send(file, spawn=rrd is None and viewer_url is None, url=viewer_url, rrd=rrd)
    where = ", ".join(str(x) for x in (rrd, viewer_url) if x) or "a spawned viewer"
    print(f"{file}: {sent:,} values sent to {where}")


@app.command()
def calibrate(
    measured: Annotated[Path, typer.Option("--measured", help="Results file of a measurement.")],
    params: Annotated[str, typer.Option("--params", help="Shafts to fit, e.g. k1,k11.")],
    out: Annotated[Path, typer.Option("--out", help="Calibrated model description (.toml).")],
    model: Annotated[
        str, typer.Option("--model", help="Built-in model name (paper-2020) or a model file.")
    ] = "paper-2020",
    tolerance: Annotated[
        float, typer.Option("--tolerance", help="Largest frequency difference of a pair, %.")
    ] = 15.0,
    min_mac: Annotated[
        float,
        typer.Option(
            "--min-mac", help="Least shape MAC of a pair, 0-1 (0: pair by frequency alone)."
        ),
    ] = 0.8,
    as_json: Annotated[bool, typer.Option("--json", help="Print the fit as JSON.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Fit the shaft stiffnesses the measured resonances determine; the others stay fixed."""
    from torsionlab.model.calibrate import calibrate as fit
    from torsionlab.model.calibrate import report_lines, write_calibrated
    from torsionlab.model.description import load_driveline
    from torsionlab.processing.resultsfile import read_results

    names = [p.strip() for p in params.split(",") if p.strip()]
    if not names:
        raise TorsionlabError("name at least one shaft", where="--params")
    if not 0 < tolerance < 100:
        raise TorsionlabError(f"must be in (0, 100) %, got {tolerance}", where="--tolerance")
    if not 0 <= min_mac <= 1:
        raise TorsionlabError(f"must be in [0, 1], got {min_mac}", where="--min-mac")
    refuse_existing(out, force=force)
    driveline = load_driveline(model)
    result = fit(
        driveline, read_results(measured), names, tolerance=tolerance / 100, min_mac=min_mac
    )
    write_calibrated(result, out, force=force)
    for name in result.at_bound:
        print(f"warning: {name} ended on a bound (x{result.factors[name]:.4f})", file=sys.stderr)
    if as_json:
        print(json.dumps({**result.summary(), "out": str(out)}, indent=2))
        return
    print("factors: " + ", ".join(f"{n} x{f:.4f}" for n, f in result.factors.items()))
    for line in report_lines(result):
        print(line)
    print(f"written: {out}")


def _print_peaks(summary: dict[str, Any], run: Path) -> None:
    low, high = summary["rpm_range"] or (float("nan"), float("nan"))
    order = summary["parameters"]["order"]
    print(
        f"{run}: input speed {low:.0f} - {high:.0f} rpm from {summary['reference']}; "
        f"order {order:g}"
    )
    for peak in summary["peaks"]:
        damping = "-" if peak["damping_ratio"] is None else f"{peak['damping_ratio']:.3f}"
        edge = " (sweep edge)" if peak["at_edge"] else ""
        print(
            f"  {peak['channel']:<28} {peak['rpm']:7.0f} rpm {peak['frequency_hz']:7.2f} Hz  "
            f"{peak['amplitude']:.4g} {peak['unit']}  zeta {damping}{edge}"
        )
    for sweep in summary.get("sweeps", []):
        print(
            f"  sweep {sweep['index'] + 1}: {sweep['direction']:<4} "
            f"{sweep['rpm_start']:.0f} -> {sweep['rpm_stop']:.0f} rpm "
            f"({sweep['t_start']:.1f} - {sweep['t_stop']:.1f} s, "
            f"{sweep['rate_rpm_per_s']:+.1f} rpm/s)"
        )
        for peak in sweep["resonances"]:
            if peak["curve"] != "order_cut" or peak["at_edge"]:
                continue
            print(
                f"    {peak['channel']:<26} order {peak['order']:<5g} {peak['rpm']:7.0f} rpm "
                f"{peak['frequency_hz']:7.2f} Hz  {peak['amplitude']:.4g} {peak['unit']}"
            )
    for note in summary.get("notes", []):
        print(f"  note: {note}")
    for steady in summary["steady"]:
        lines = ", ".join(
            f"{line['label']} {line['frequency_hz']:.2f} Hz" for line in steady["lines"]
        )
        print(
            f"  steady {steady['rpm']:.0f} rpm "
            f"({steady['t_start']:.1f} - {steady['t_stop']:.1f} s): lines {lines}"
        )


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def _usage_message(exc: Exception) -> str | None:
    """The one-line message of a command-line usage error, or None for other errors.

    Typer raises its (click-derived) usage errors with ``format_message`` and exit
    code 2; they are recognised by that shape, whichever click Typer bundles.
    """
    if getattr(exc, "exit_code", None) != 2 or not hasattr(exc, "format_message"):
        return None
    ctx = getattr(exc, "ctx", None)
    hint = f" (see 'torsionlab {ctx.info_name} --help')" if ctx is not None and ctx.parent else ""
    return f"{exc.format_message()}{hint}"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``torsionlab`` console script; returns the exit code."""
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args
    command = typer.main.get_command(app)
    try:
        result = command.main(args=args, prog_name="torsionlab", standalone_mode=False)
    except typer.Exit as exit_:
        return int(exit_.exit_code)
    except typer.Abort:
        _error("aborted")
        return 130
    except (TorsionlabError, ValueError, OSError) as exc:
        if debug:
            raise
        _error(str(exc) if isinstance(exc, TorsionlabError) else f"{type(exc).__name__}: {exc}")
        return 2
    except Exception as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            return 0  # Typer has printed the help
        usage = _usage_message(exc)
        if usage is not None:
            _error(usage)
            return 2
        if debug:
            raise
        _error(
            f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)"
        )
        return 1
    return int(result) if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())
