"""Commands on run files: ``acquire``, ``import``, ``inspect``, ``view``."""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from torsionlab._files import check_output
from torsionlab.acquisition.kinematics import MAX_DURATION_S
from torsionlab.cli._common import (
    Force,
    console,
    fmt,
    positive,
    print_json,
    print_run_summary,
    within,
)
from torsionlab.errors import TorsionlabError

if TYPE_CHECKING:
    from torsionlab.acquisition.recorder import Recorder, RecordingStats
    from torsionlab.acquisition.replay.starter import FileSurvey

PANEL = "Runs"

app = typer.Typer()


@app.command(rich_help_panel=PANEL)
def acquire(
    config: Annotated[Path, typer.Option("--config", help="Bench configuration (TOML).")],
    out: Annotated[Path, typer.Option("-o", "--out", help="Run file to write (.h5).")],
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration",
            callback=within(0.0, MAX_DURATION_S, bounds="(]", unit=" s"),
            help="Seconds to record (default: until Ctrl-C).",
        ),
    ] = None,
    flush_interval: Annotated[
        float,
        typer.Option(
            "--flush-interval",
            callback=within(0.0, MAX_DURATION_S, bounds="(]", unit=" s"),
            help="Seconds between flushes to disk.",
        ),
    ] = 1.0,
    force: Force = False,
    live: Annotated[
        bool,
        typer.Option("--live", help="Stream to a spawned Rerun viewer (needs a display)."),
    ] = False,
    viewer_url: Annotated[
        str | None,
        typer.Option("--viewer-url", help="Stream to a running Rerun viewer at this URL instead."),
    ] = None,
    rrd: Annotated[
        Path | None, typer.Option("--rrd", help="Save the Rerun stream to this file.")
    ] = None,
) -> None:
    """Record a run from the bench configuration's live sources.

    Ctrl-C or SIGTERM finalizes the run file cleanly (a second Ctrl-C interrupts for good).
    """
    import signal

    asked_by = "--viewer-url" if viewer_url else "--live"  # what a viewer error names
    if live or viewer_url:  # refused at once, before the slow imports and any work
        from torsionlab.acquisition.rerun_sink import check_viewer

        check_viewer(spawn=live, url=viewer_url, where=asked_by)
    from torsionlab.acquisition.acquire import acquire as record
    from torsionlab.acquisition.benchconfig import load_bench_config

    bench = load_bench_config(config)
    if rrd is not None:
        check_output(rrd, force=force)
    status_console = Console(stderr=True)
    sinks = []
    if live or viewer_url or rrd:
        from torsionlab.acquisition.channels import EncoderChannel
        from torsionlab.acquisition.rerun_sink import RerunSink

        encoders = {s.name: s.spec for s in bench.sensors if isinstance(s.spec, EncoderChannel)}
        sinks.append(RerunSink(encoders, spawn=live, url=viewer_url, rrd=rrd, where=asked_by))
    view_problems: list[str] = []
    previous: dict[int, object] = {}

    def stop_on_signals(recorder: Recorder) -> None:
        def handler(signum: int, _frame: object) -> None:
            recorder.stop()  # finalize cleanly; a second Ctrl-C interrupts for good
            signal.signal(signum, signal.default_int_handler)

        for signum in (signal.SIGINT, signal.SIGTERM):
            previous[signum] = signal.signal(signum, handler)

    status = status_console.status("starting") if status_console.is_terminal else None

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
            status_console.print(line, highlight=False)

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
        for sink in sinks:  # within seconds; a Ctrl-C meanwhile still only stops the recorder
            view_problems += sink.close()
        for signum, handler in previous.items():
            signal.signal(signum, handler)  # type: ignore[arg-type]
        if status is not None:
            status.stop()
    for warning in [*stats.warnings, *view_problems]:
        print(f"warning: {warning}", file=sys.stderr)
    per_channel = ", ".join(f"{k} {v}" for k, v in stats.per_channel.items())
    print(f"recorded {stats.elapsed:.1f} s to {path}: {per_channel}; drops {stats.dropped}")


def _print_survey(surveys: Sequence[FileSurvey], shown: Console) -> None:
    """One table per replay file: its channels, how to bind them, rate, unit, length."""
    for survey in surveys:  # escaped: names such as "Beschl. [m/s²]" are text, not markup
        shown.print(
            f"[bold]{escape(str(survey.path))}[/bold]  {escape(survey.description)}",
            highlight=False,
        )
        if survey.has_frames:
            shown.print('  CAN frames: bind a kind = "can" sensor (replay.channel: the bus)')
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
                fmt(info.fs),
                escape(info.unit or "-"),
                "-" if info.length is None else str(info.length),
                escape(info.values_text),
            )
        shown.print(table)


@app.command("import", rich_help_panel=PANEL)
def import_(
    sources: Annotated[
        list[Path],
        typer.Argument(
            metavar="SOURCE",
            help="Replay files: CAN logs, MDF4, TDMS, UFF58, text, MAT, WAV.",
        ),
    ],
    config: Annotated[
        Path | None, typer.Option("--config", help="Bench configuration (TOML).")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("-o", "--out", help="Run file to write (.h5).")
    ] = None,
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
        typer.Option(
            "--fs",
            callback=positive("sample rate in Hz"),
            help="Sample rate (Hz) for --starter-config of files with none.",
        ),
    ] = None,
    force: Force = False,
) -> None:
    """Bring replay files into one run file on one time axis.

    The bench configuration binds each sensor to a file's channel (see docs/bench-config.md);
    --list and --starter-config help with files from a rig you do not know.
    """
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.acquisition.importer import import_files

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
            _print_survey(survey(sources), console())
        if starter is not None:
            check_output(starter, force=force)  # before reading the files
            write_text_atomic(starter, starter_config(sources, fs=fs), force=force)
            print(f"starter configuration: {starter} (check the lines marked CHECK)")
        return
    if config is None or out is None:
        missing = "--config" if config is None else "--out"
        raise TorsionlabError(
            f"{missing} is required to import (or --list, --starter-config)", where="import"
        )
    summary = import_files(sources, load_bench_config(config), out, force=force)
    if summary.removed_leftover is not None:
        print(
            f"note: removed {summary.removed_leftover}, left by an import that did not finish",
            file=sys.stderr,
        )
    for sensor, files in summary.sources.items():
        names = ", ".join(Path(f).name for f in files)
        print(f"{sensor}: {summary.counts[sensor]} from {names}")
    for note in summary.notes:
        print(f"note: {note}")
    origin = f" (time 0 = {summary.time_origin_utc})" if summary.time_origin_utc else ""
    print(f"run file: {summary.path}{origin}")


@app.command(rich_help_panel=PANEL)
def inspect(
    run: Annotated[
        Path, typer.Argument(metavar="RUN", help="Run file (.h5), finished or not (.partial.h5).")
    ],
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
) -> None:
    """Channels, rates, durations, rpm ranges, drop counters and integrity problems of a run."""
    from torsionlab.acquisition.runfile.inspection import inspect_run

    summary = inspect_run(run)
    if as_json:
        print_json(summary.to_dict())
    else:
        print_run_summary(summary, console())


@app.command(rich_help_panel=PANEL)
def view(
    file: Annotated[
        Path, typer.Argument(metavar="FILE", help="A run file or a results file (.h5).")
    ],
    rrd: Annotated[
        Path | None,
        typer.Option("-o", "--rrd", help="Save the stream to this .rrd file (no viewer)."),
    ] = None,
    viewer_url: Annotated[
        str | None, typer.Option("--viewer-url", help="Stream to a running Rerun viewer.")
    ] = None,
    force: Force = False,
) -> None:
    """Send a run or its results to the Rerun viewer.

    A spawned viewer (it needs a display) unless --rrd or --viewer-url is given.
    """
    from torsionlab._files import atomic_output
    from torsionlab.acquisition.rerun_sink import check_viewer

    spawn = rrd is None and viewer_url is None
    asked_by = "--viewer-url" if viewer_url else None
    check_viewer(spawn=spawn, url=viewer_url, where=asked_by)  # at once, before the imports
    from torsionlab.reports.view import view as send

    if rrd is None:
        sent = send(file, spawn=spawn, url=viewer_url, where=asked_by)
    else:
        with atomic_output(rrd, force=force) as temporary:  # a failed view leaves no .rrd
            sent = send(file, url=viewer_url, rrd=temporary, where=asked_by)
    where = ", ".join(str(x) for x in (rrd, viewer_url) if x) or "a spawned viewer"
    print(f"{file}: {sent:,} values sent to {where}")
