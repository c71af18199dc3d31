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
from torsionlab.acquisition.rerun_sink import WEB_VIEWER_PORT
from torsionlab.cli._common import (
    Force,
    OrderList,
    RpmRange,
    RunNotes,
    RunTags,
    ask_notes_and_tags,
    console,
    fmt,
    order_list,
    orders,
    positive,
    print_json,
    print_run_summary,
    rpm_range,
    terminal_only,
    within,
)
from torsionlab.errors import TorsionlabError

if TYPE_CHECKING:
    from torsionlab.acquisition.limits import Limit
    from torsionlab.acquisition.recorder import Recorder, RecordingStats
    from torsionlab.acquisition.replay.starter import FileSurvey

PANEL = "Runs"

app = typer.Typer()

#: ``--web``: serve Rerun's web viewer and stream to it (``acquire`` and ``view``).
Web = Annotated[
    bool,
    typer.Option(
        "--web",
        help="Serve Rerun's web viewer on 127.0.0.1 and stream to it (no display needed; "
        "it stays up for the browser until killed).",
    ),
]
#: ``--web-port N``: the web viewer's page on N, its gRPC proxy on N + 1.
WebPort = Annotated[
    int,
    typer.Option(
        "--web-port",
        min=1,
        max=65534,
        help="Port of the web viewer's page; its gRPC proxy takes the next one.",
    ),
]


def _refuse_web_with(other: str | None) -> None:
    """Refuse ``--web`` beside another viewer option (``--live``, ``--viewer-url``)."""
    if other is not None:
        raise TorsionlabError(
            f"--web and {other} cannot go together: choose one viewer (--rrd goes with either)",
            where="--web",
        )


def _serve_web(web_port: int, where: str) -> str:
    """Serve the web viewer (:func:`~torsionlab.acquisition.rerun_sink.serve_web`), say
    where to open it on stderr, and return the URL to stream to."""
    from torsionlab.acquisition.rerun_sink import serve_web

    web = serve_web(web_port=web_port, where=where)
    running = "" if web.started else ", already running"
    stop = f"; stop it with kill {web.pid}" if web.pid is not None else ""
    print(
        f"web viewer: {web.browser_url} (serving on 127.0.0.1 only{running}{stop})",
        file=sys.stderr,
    )
    return web.grpc_url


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
    trigger: Annotated[
        str | None,
        typer.Option(
            "--trigger",
            metavar="SPEC",
            help="Speed trigger, over the configuration's trigger table: range:LOW:HIGH, "
            "rising:START[:STOP], falling:START[:STOP] (input rpm) or off. "
            "The recording ends when it closes.",
        ),
    ] = None,
    pre_trigger: Annotated[
        float | None,
        typer.Option("--pre-trigger", metavar="S", help="Seconds recorded before the trigger."),
    ] = None,
    post_trigger: Annotated[
        float | None,
        typer.Option("--post-trigger", metavar="S", help="Seconds recorded after its stop."),
    ] = None,
    run_notes: RunNotes = None,
    run_tags: RunTags = None,
    ask: Annotated[
        bool,
        typer.Option(
            "--ask",
            callback=terminal_only,
            help="Ask for the notes and tags before recording (Enter keeps those given).",
        ),
    ] = False,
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
    web: Web = False,
    web_port: WebPort = WEB_VIEWER_PORT,
    process: Annotated[
        bool,
        typer.Option(
            "--process/--no-process",
            help="Process live in the view: RMS and order cuts per rpm, rpm-order maps.",
        ),
    ] = True,
    live_rpm: Annotated[
        RpmRange | None,
        typer.Option(
            "--live-rpm",
            parser=rpm_range,
            metavar="LOW:HIGH",
            help="Speed range of the live bins and maps, rpm (default 0:6000).",
        ),
    ] = None,
    live_orders: Annotated[
        list[OrderList] | None,
        typer.Option(
            "--order",
            parser=order_list,
            metavar="ORDERS",
            help="Input orders to track live, the first the primary (default 2).",
        ),
    ] = None,
    limit: Annotated[
        list[str] | None,
        typer.Option(
            "--limit",
            metavar="SPEC",
            help="Limit alarm (repeatable): order:CHANNEL:ORDER:ABOVE or "
            "twist:ENCODER:ENCODER:ABOVE (channel's unit; rad).",
        ),
    ] = None,
) -> None:
    """Record a run from the bench configuration's live sources.

    Ctrl-C or SIGTERM finalizes the run file cleanly (a second Ctrl-C interrupts for good).
    """
    import signal

    if web:
        _refuse_web_with("--live" if live else "--viewer-url" if viewer_url else None)
    # what a viewer error names
    asked_by = "--viewer-url" if viewer_url else "--web" if web else "--live"
    if limit and not (live or viewer_url or web or rrd):
        raise TorsionlabError(
            "needs a live view: add --live, --web, --viewer-url URL or --rrd FILE",
            where="--limit",
        )
    if limit and not process:
        raise TorsionlabError("needs live processing: drop --no-process", where="--limit")
    limits = [_limit(text) for text in limit or ()]  # refused before any work
    if live or viewer_url or web:  # refused at once, before the slow imports and any work
        from torsionlab.acquisition.rerun_sink import check_viewer

        check_viewer(spawn=live, url=viewer_url, web=web, web_port=web_port, where=asked_by)
    from torsionlab.acquisition.acquire import acquire as record
    from torsionlab.acquisition.benchconfig import load_bench_config

    bench = load_bench_config(config).annotated(notes=run_notes or (), tags=run_tags or ())
    if ask:
        bench = ask_notes_and_tags(bench)
    from torsionlab.acquisition.trigger import trigger_options

    bench = bench.with_trigger(
        trigger_options(bench.trigger, trigger=trigger, pre_s=pre_trigger, post_s=post_trigger)
    ).with_limits(limits)
    viewed = live or viewer_url or web or rrd
    if bench.limits and not (viewed and process):
        print(
            "note: the configuration's [[limit]] alarms are watched by the live view's "
            "processing only (add --live, --web, --viewer-url or --rrd)",
            file=sys.stderr,
        )
    if rrd is not None:
        check_output(rrd, force=force)
    status_console = Console(stderr=True)
    sinks = []
    if live or viewer_url or rrd or web:
        from torsionlab.processing.parameters import ProcessingParameters
        from torsionlab.reports.live import live_view

        url = _serve_web(web_port, asked_by) if web else viewer_url
        chosen = orders(live_orders) or (2.0,)
        view_sink = live_view(
            bench, spawn=live, url=url, rrd=rrd, where=asked_by, process=process,
            rpm_range=(live_rpm.low, live_rpm.high) if live_rpm else (0.0, 6000.0),
            p=ProcessingParameters(order=chosen[0], more_orders=chosen[1:]),
        )  # fmt: skip
        sinks.append(view_sink)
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
        if stats.trigger == "armed":  # nothing recorded yet: the speed the trigger waits on
            speed = "-" if stats.input_rpm is None else f"{stats.input_rpm:.0f}"
            line = f"{stats.elapsed:.1f} s, armed (input {speed} rpm)"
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


def _limit(text: str) -> Limit:
    from torsionlab.acquisition.limits import parse_limit

    try:
        return parse_limit(text)
    except ValueError as exc:
        raise TorsionlabError(str(exc), where="--limit") from None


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
    run_notes: RunNotes = None,
    run_tags: RunTags = None,
    force: Force = False,
) -> None:
    """Bring replay files into one run file on one time axis.

    The bench configuration binds each sensor to a file's channel (see docs/bench-config.md);
    --list and --starter-config help with files from a rig you do not know.
    """
    from torsionlab.acquisition.benchconfig import load_bench_config
    from torsionlab.acquisition.importer import import_files
    from torsionlab.cli._progress import shown_progress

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
    bench = load_bench_config(config).annotated(notes=run_notes or (), tags=run_tags or ())
    with shown_progress() as progress:
        summary = import_files(sources, bench, out, force=force, progress=progress)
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
        typer.Option(
            "-o", "--rrd", help="Save the stream to this .rrd file (no viewer unless asked for)."
        ),
    ] = None,
    viewer_url: Annotated[
        str | None, typer.Option("--viewer-url", help="Stream to a running Rerun viewer.")
    ] = None,
    force: Force = False,
    web: Web = False,
    web_port: WebPort = WEB_VIEWER_PORT,
) -> None:
    """Send a run or its results to the Rerun viewer.

    A spawned viewer (it needs a display) unless --rrd, --viewer-url or --web is given.
    --web serves Rerun's web viewer on 127.0.0.1 (no display needed) and prints its page.
    """
    from functools import partial

    from torsionlab._files import atomic_output
    from torsionlab.acquisition.rerun_sink import check_viewer

    if web:
        _refuse_web_with("--viewer-url" if viewer_url else None)
    spawn = rrd is None and viewer_url is None and not web
    asked_by = "--viewer-url" if viewer_url else "--web" if web else None
    # at once, before the imports
    check_viewer(spawn=spawn, url=viewer_url, web=web, web_port=web_port, where=asked_by)
    from torsionlab.reports.view import view as send

    # served once the file is known to be a run or results file
    start_viewer = partial(_serve_web, web_port, "--web") if web else None
    if rrd is None:
        sent = send(file, spawn=spawn, url=viewer_url, start_viewer=start_viewer, where=asked_by)
    else:
        with atomic_output(rrd, force=force) as temporary:  # a failed view leaves no .rrd
            sent = send(
                file, url=viewer_url, rrd=temporary, start_viewer=start_viewer, where=asked_by
            )
    shown = [str(rrd) if rrd else None, viewer_url, "the web viewer" if web else None]
    where = ", ".join(x for x in shown if x) or "a spawned viewer"
    print(f"{file}: {sent:,} values sent to {where}")
