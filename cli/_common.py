"""What every command of the command line shares: the root options, the checks of option
values, the option types used by several commands, and the printing of summaries.

Checks of option values run while the command line is parsed, before any work. Each
refuses a value with a :class:`~torsionlab.errors.TorsionlabError` naming the option, so
that it prints as one line, ``error: must be in (0, 100) %, got 0.0 (--tolerance)``.

Examples
--------
>>> rpm_range("1000:3500")
RpmRange(low=1000.0, high=3500.0)
>>> rpm_grid("1000:1100:50").speeds()
array([1000., 1050., 1100.])
>>> rpm_range("1000:nan")
Traceback (most recent call last):
...
torsionlab.errors.TorsionlabError: must be LOW:HIGH ..., got '1000:nan': HIGH must be a ... (--rpm)
>>> order_list("1, 2,4").values
(1.0, 2.0, 4.0)
>>> print(shown("m/s^2[/] \\x1b[2J"), shown("line\\nbreak", markup=False))
m/s^2\\[/] \\x1b[2J line\\nbreak
"""

from __future__ import annotations

import copy
import json
import math
import re
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from typer.core import TyperGroup

from torsionlab.acquisition.channels import checked_tag
from torsionlab.acquisition.kinematics import MAX_RPM
from torsionlab.errors import TorsionlabError

if TYPE_CHECKING:
    from torsionlab.acquisition.benchconfig import BenchConfig
    from torsionlab.acquisition.runfile.inspection import RunSummary

__all__ = [
    "CommandGroup",
    "Force",
    "ModelName",
    "OrderList",
    "RpmGrid",
    "RpmRange",
    "RunNotes",
    "RunTags",
    "Settings",
    "Tolerance",
    "ask_notes_and_tags",
    "console",
    "fmt",
    "fraction",
    "naming_options",
    "order_list",
    "orders",
    "parse_rpm",
    "percent",
    "positive",
    "print_json",
    "print_line",
    "print_peaks",
    "print_run_summary",
    "rpm_grid",
    "rpm_range",
    "settings",
    "shown",
    "stdin_is_terminal",
    "tag_list",
    "terminal_only",
    "within",
]


# -- root options ---------------------------------------------------------------------


@dataclass
class Settings:
    """What the root options set for one invocation (the root context's ``obj``)."""

    debug: bool = False


def settings(ctx: typer.Context) -> Settings:
    """The invocation's :class:`Settings` (made on first use when the caller gave none)."""
    root = ctx.find_root()
    if not isinstance(root.obj, Settings):
        root.obj = Settings()
    return root.obj


def set_debug(ctx: typer.Context, value: bool) -> None:
    """Callback of ``--debug``, before or after the command: tracebacks instead of one line."""
    if value:
        settings(ctx).debug = True


class CommandGroup(TyperGroup):
    """The root group: its ``--debug`` option is accepted after every command too.

    Each command gets a copy of the root's option that feeds the same callback
    (:func:`set_debug`) and passes no value to the command's function.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        shared = [p for p in self.params if p.name == "debug"]
        for command in self.commands.values():
            for param in shared:
                after = copy.copy(param)
                after.expose_value = False
                command.params.append(after)


# -- checks of option values ----------------------------------------------------------

Check = Callable[[typer.CallbackParam, float | None], float | None]


def _option(param: typer.CallbackParam) -> str:
    """The long name of an option (``--out`` rather than ``-o``)."""
    return max(param.opts, key=len)


def positive(what: str, *, or_zero: bool = False) -> Check:
    """A callback refusing all but a positive finite number (or 0 with ``or_zero``).

    ``what`` names the quantity in the message: ``must be a positive {what}, got -1.0``.
    An option left out (None) passes.
    """

    def check(param: typer.CallbackParam, value: float | None) -> float | None:
        if value is not None and not (
            math.isfinite(value) and (value >= 0 if or_zero else value > 0)
        ):
            kind = "zero or a positive" if or_zero else "a positive"
            raise TorsionlabError(f"must be {kind} {what}, got {value}", where=_option(param))
        return value

    return check


def within(low: float, high: float, *, bounds: str = "()", unit: str = "") -> Check:
    """A callback refusing a number outside ``low``-``high``; ``bounds`` says which ends
    belong to the range (``"[]"``, ``"(]"``, ...), ``unit`` follows it in the message."""
    closed_low, closed_high = bounds[0] == "[", bounds[1] == "]"

    def check(param: typer.CallbackParam, value: float | None) -> float | None:
        if value is None:
            return None
        above = value >= low if closed_low else value > low
        below = value <= high if closed_high else value < high
        if not (above and below):
            raise TorsionlabError(
                f"must be in {bounds[0]}{low:g}, {high:g}{bounds[1]}{unit}, got {value}",
                where=_option(param),
            )
        return value

    return check


def one_of(
    choices: Sequence[str],
) -> Callable[[typer.CallbackParam, str | None], str | None]:
    """A callback refusing a text that is not one of ``choices``."""

    def check(param: typer.CallbackParam, value: str | None) -> str | None:
        if value is not None and value not in choices:
            raise TorsionlabError(
                f"must be one of {', '.join(choices)}, got {value!r}", where=_option(param)
            )
        return value

    return check


def tag_list(param: typer.CallbackParam, values: list[str] | None) -> list[str] | None:
    """A callback refusing a ``--tag`` that is no run tag
    (:func:`~torsionlab.acquisition.channels.checked_tag`), naming the option."""
    for value in values or ():
        try:
            checked_tag("tag", value)
        except ValueError as exc:
            raise TorsionlabError(str(exc), where=_option(param)) from None
    return values


def stdin_is_terminal() -> bool:
    """Whether the standard input is a terminal (someone can answer a question)."""
    return sys.stdin is not None and sys.stdin.isatty()


def terminal_only(param: typer.CallbackParam, value: bool) -> bool:
    """A callback refusing a flag that asks questions when no terminal can answer them."""
    if value and not stdin_is_terminal():
        raise TorsionlabError(
            "needs a terminal to answer its questions (give notes and tags with --note and "
            "--tag instead)",
            where=_option(param),
        )
    return value


#: A percentage strictly between 0 and 100 (tolerances).
percent = within(0.0, 100.0, unit=" %")
#: A fraction from 0 to 1, both included (MAC thresholds).
fraction = within(0.0, 1.0, bounds="[]")


@dataclass(frozen=True)
class RpmRange:
    """An input speed range ``LOW:HIGH``, rpm."""

    low: float
    high: float

    def __str__(self) -> str:
        return f"{self.low:g}:{self.high:g}"


@dataclass(frozen=True)
class RpmGrid:
    """Input speeds ``START:STOP:STEP``, rpm (``STOP`` included when the steps reach it)."""

    start: float
    stop: float
    step: float

    def __str__(self) -> str:
        return f"{self.start:g}:{self.stop:g}:{self.step:g}"

    def speeds(self) -> np.ndarray:
        """The speeds of the grid, rpm."""
        return np.arange(self.start, self.stop + self.step / 2, self.step)


def parse_rpm(text: str, fields: Sequence[str], *, option: str = "--rpm") -> tuple[float, ...]:
    """The one syntax of speeds on the command line: ``LOW:HIGH`` or ``START:STOP:STEP``.

    Every field a positive finite number of at most
    :data:`~torsionlab.acquisition.kinematics.MAX_RPM` (100 000 rpm), the first below the
    second (a grid's may equal it). Anything else is refused in one line naming ``option``
    and what is wrong.
    """
    form = ":".join(fields)

    def refused(why: str) -> TorsionlabError:
        return TorsionlabError(f"must be {form} in rpm, got {text!r}: {why}", where=option)

    parts = text.split(":")
    if len(parts) != len(fields):
        raise refused(f"{len(parts)} field{'s' if len(parts) > 1 else ''}, not {len(fields)}")
    values = []
    for name, part in zip(fields, parts, strict=True):
        try:
            value = float(part)
        except ValueError:
            raise refused(f"{name} {part.strip()!r} is not a number") from None
        if not 0 < value < math.inf:
            raise refused(f"{name} must be a positive finite number")
        if value > MAX_RPM:
            raise refused(f"{name} must be at most {MAX_RPM:g} rpm")
        values.append(value)
    first, second = values[0], values[1]
    if second < first or (second == first and len(fields) == 2):
        relation = "below" if len(fields) == 2 else "at most"
        raise refused(f"{fields[0]} must be {relation} {fields[1]}")
    return tuple(values)


@contextmanager
def naming_options(options: Mapping[str, str]) -> Iterator[None]:
    """Name the option behind a library error: an error whose ``where`` is an argument of
    ``options`` (``"bin_rpm"``) is raised again with the option instead (``--bin-rpm``)."""
    try:
        yield
    except TorsionlabError as exc:
        option = options.get(exc.where or "")
        if option is None:
            raise
        raise TorsionlabError(exc.message, where=option) from None


def rpm_range(text: str | RpmRange) -> RpmRange:
    """Parser of ``--rpm LOW:HIGH`` (see :func:`parse_rpm`)."""
    if isinstance(text, RpmRange):
        return text
    low, high = parse_rpm(text, ("LOW", "HIGH"))
    return RpmRange(low, high)


def rpm_grid(text: str | RpmGrid) -> RpmGrid:
    """Parser of ``--rpm START:STOP:STEP`` (see :func:`parse_rpm`)."""
    if isinstance(text, RpmGrid):
        return text
    from torsionlab.model.simulate import MAX_SWEEP_POINTS

    start, stop, step = parse_rpm(text, ("START", "STOP", "STEP"))
    points = math.floor((stop - start) / step + 0.5) + 1  # RpmGrid.speeds' count
    if points > MAX_SWEEP_POINTS:
        raise TorsionlabError(
            f"must be START:STOP:STEP in rpm, got {text!r}: {points:.3g} speeds, more than "
            f"{MAX_SWEEP_POINTS}",
            where="--rpm",
        )
    return RpmGrid(start, stop, step)


@dataclass(frozen=True)
class OrderList:
    """The orders of one ``--order`` value (``1,2,4``)."""

    values: tuple[float, ...]


def order_list(text: str | OrderList, *, option: str = "--order") -> OrderList:
    """Parser of ``--order 1,2,4``: positive finite orders."""
    if isinstance(text, OrderList):
        return text
    values = []
    for part in text.split(","):
        try:
            value = float(part)
        except ValueError:
            raise TorsionlabError(f"not a number: {part.strip()!r}", where=option) from None
        if not 0 < value < math.inf:
            raise TorsionlabError(f"must be positive, got {value:g}", where=option)
        values.append(value)
    return OrderList(tuple(values))


def orders(lists: Sequence[OrderList] | None) -> tuple[float, ...]:
    """The orders of a repeated ``--order`` in the order given, each once."""
    return tuple(dict.fromkeys(v for one in lists or () for v in one.values))


# -- options shared by several commands -----------------------------------------------

Force = Annotated[bool, typer.Option("-f", "--force", help="Overwrite existing outputs.")]


def _worker_count(param: typer.CallbackParam, value: int | None) -> int | None:
    if value is not None and value < 1:
        raise TorsionlabError(
            f"must be a positive integer of worker processes, got {value}", where=_option(param)
        )
    return value


#: ``--scheduler`` and ``--workers`` of the commands that run tasks on Dask (``process`` of a
#: campaign, ``study``): one of them at most (:func:`one_cluster`).
Scheduler = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        metavar="ADDR",
        help="Run the tasks on this Dask scheduler (tcp://HOST:PORT) instead of a local cluster.",
    ),
]
Workers = Annotated[
    int | None,
    typer.Option(
        "--workers",
        metavar="N",
        callback=_worker_count,
        help="Worker processes of the local cluster (default: one per core).",
    ),
]


def one_cluster(scheduler: str | None, workers: int | None) -> None:
    """Refuse ``--scheduler`` with ``--workers`` (before any cluster starts)."""
    if scheduler is not None and workers is not None:
        raise TorsionlabError("give --scheduler or --workers, not both", where="--workers")


ModelName = Annotated[
    str, typer.Option("--model", help="Built-in model name (paper-2020) or a model file.")
]
Tolerance = Annotated[
    float,
    typer.Option(
        "--tolerance", callback=percent, help="Largest frequency difference of a match, %."
    ),
]
RunNotes = Annotated[
    list[str] | None,
    typer.Option(
        "--note",
        metavar="TEXT",
        help="A note for the run file, after the bench configuration's run notes "
        "(repeatable: a line each).",
    ),
]
RunTags = Annotated[
    list[str] | None,
    typer.Option(
        "--tag",
        metavar="TAG",
        callback=tag_list,
        help="A tag for the run file (gear3, hot, torque=150Nm), after the bench "
        "configuration's run tags (repeatable).",
    ),
]
MeasuredResults = Annotated[
    Path, typer.Argument(metavar="MEASURED", help="Results file of a measurement (process).")
]
SimulatedResults = Annotated[
    Path, typer.Argument(metavar="SIMULATED", help="Results file of the model (simulate).")
]


# -- printing -------------------------------------------------------------------------

#: Characters that would act on a terminal rather than show, with what shows instead:
#: C0 and C1 controls and DEL as ``\\xNN`` (``\\n``, ``\\r``, ``\\t`` by their names), and
#: the bidirectional overrides and isolates that reorder what follows them as ``\\uNNNN``.
_VISIBLE = {
    **{c: f"\\x{c:02x}" for c in (*range(0x20), *range(0x7F, 0xA0))},
    **{ord(c): e for c, e in (("\n", "\\n"), ("\r", "\\r"), ("\t", "\\t"))},
    **{c: f"\\u{c:04x}" for c in (*range(0x202A, 0x202F), *range(0x2066, 0x206A))},
}


def shown(text: object, *, markup: bool = True) -> str:
    """Stored text (a name, unit, operator, note, path, message) as it may be printed:
    every control character as a visible escape (``\\x1b``, ``\\n``) so it cannot move
    the cursor, retitle or clear the terminal, or break a line; with ``markup`` (for a
    rich console) also escaped for rich, so ``[/bold]`` in a name shows as written.

    ``markup=False`` is for :func:`print`, which reads no markup.
    """
    visible = str(text).translate(_VISIBLE)
    return escape(visible) if markup else visible


def print_line(line: str, *, err: bool = False) -> None:
    """Print a line that holds stored text (names, units, notes, messages) with
    :func:`print`, on stderr with ``err``: control characters escaped (see :func:`shown`),
    so that it stays one line and cannot act on the terminal."""
    print(shown(line, markup=False), file=sys.stderr if err else sys.stdout)


def _answered_tags(text: str) -> tuple[str, ...]:
    """The tags of an answer (separated by spaces or commas), each checked."""
    tags = tuple(part for part in re.split(r"[\s,]+", text) if part)
    for tag in tags:
        try:
            checked_tag("tag", tag)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
    return tags


def ask_notes_and_tags(bench: BenchConfig) -> BenchConfig:
    """Ask on the terminal (stderr) for the notes and tags of the run ``bench`` makes, each
    time with what it has now: Enter keeps that, an answer replaces it. Tags are separated by
    spaces or commas; a tag that is none is refused and asked again."""
    info = bench.info
    notes = typer.prompt(
        f"notes [{shown(info.notes, markup=False)}]",
        default=info.notes,
        show_default=False,
        err=True,
    )
    tags = typer.prompt(
        f"tags [{' '.join(info.tags)}]",
        default=" ".join(info.tags),
        show_default=False,
        value_proc=_answered_tags,
        err=True,
    )
    return replace(bench, info=replace(info, notes=notes, tags=tags))


def console() -> Console:
    """A console that does not squeeze tables into 80 columns when output is piped."""
    shown = Console()
    return shown if shown.is_terminal else Console(width=200)


def print_json(document: object) -> None:
    """One JSON document on stdout."""
    print(json.dumps(document, indent=2))


def fmt(value: float | None, spec: str = ".6g") -> str:
    """A number for a table; ``-`` for none."""
    return "-" if value is None else format(value, spec)


def _span(low: float | None, high: float | None) -> str:
    return "-" if low is None or high is None else f"{low:.0f}-{high:.0f}"


def print_run_summary(summary: RunSummary, out: Console) -> None:
    """The table of :func:`~torsionlab.acquisition.runfile.inspection.inspect_run` (every
    stored text through :func:`shown`)."""
    meta = summary.metadata
    status = f"finished {meta.finished_utc}" if meta.finalized else "NOT FINALIZED"
    out.print(f"[bold]{shown(summary.path)}[/bold]  ({summary.size_bytes / 1e6:.3g} MB)")
    out.print(
        shown(
            f"torsionlab run format v{meta.format_version}, run {meta.run_id}, "
            f"created {meta.created_utc}, {status}, software {meta.software_version}"
        )
    )
    if meta.info.operator or meta.info.notes:
        out.print(
            f"operator: {shown(meta.info.operator or '-')}; notes: {shown(meta.info.notes or '-')}"
        )
    if meta.info.tags:
        out.print(f"tags: {shown(' '.join(meta.info.tags))}")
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
            shown(c.name),
            shown(c.kind),
            shown(c.station or "-"),
            shown(c.unit or "-"),
            str(c.count),
            fmt(c.rate_hz),
            fmt(c.t_start),
            fmt(c.duration),
            _span(c.rpm_min, c.rpm_max),
            _span(c.input_rpm_min, c.input_rpm_max),
            shown(c.detail),
        )
    out.print(table)
    out.print(f"events: {summary.n_events}")
    problems = summary.all_problems
    if problems:
        out.print(f"[bold red]integrity problems ({len(problems)}):[/bold red]")
        for problem in problems:
            out.print(f"  - {shown(problem)}")
    else:
        out.print("integrity: no problems found")


def print_peaks(summary: dict[str, Any], run: Path) -> None:
    """The resonances, sweeps, notes and steady stretches of a results summary
    (``RunResults.summary()``)."""
    low, high = summary["rpm_range"] or (float("nan"), float("nan"))
    order = summary["parameters"]["order"]
    print_line(
        f"{run}: input speed {low:.0f} - {high:.0f} rpm from {summary['reference']}; "
        f"order {order:g}"
    )
    for peak in summary["peaks"]:
        damping = "-" if peak["damping_ratio"] is None else f"{peak['damping_ratio']:.3f}"
        edge = " (sweep edge)" if peak["at_edge"] else ""
        print_line(
            f"  {peak['channel']:<28} {peak['rpm']:7.0f} rpm {peak['frequency_hz']:7.2f} Hz  "
            f"{peak['amplitude']:.4g} {peak['unit']}  zeta {damping}{edge}"
        )
    for sweep in summary.get("sweeps", []):
        print_line(
            f"  sweep {sweep['index'] + 1}: {sweep['direction']:<4} "
            f"{sweep['rpm_start']:.0f} -> {sweep['rpm_stop']:.0f} rpm "
            f"({sweep['t_start']:.1f} - {sweep['t_stop']:.1f} s, "
            f"{sweep['rate_rpm_per_s']:+.1f} rpm/s)"
        )
        for peak in sweep["resonances"]:
            if peak["curve"] != "order_cut" or peak["at_edge"]:
                continue
            print_line(
                f"    {peak['channel']:<26} order {peak['order']:<5g} {peak['rpm']:7.0f} rpm "
                f"{peak['frequency_hz']:7.2f} Hz  {peak['amplitude']:.4g} {peak['unit']}"
            )
    for note in summary.get("notes", []):
        print_line(f"  note: {note}")
    for steady in summary["steady"]:
        lines = ", ".join(
            f"{line['label']} {line['frequency_hz']:.2f} Hz" for line in steady["lines"]
        )
        print_line(
            f"  steady {steady['rpm']:.0f} rpm "
            f"({steady['t_start']:.1f} - {steady['t_stop']:.1f} s): lines {lines}"
        )
