"""The progress of a long command on stderr: bars on a terminal, plain lines in a log.

The library reports its tasks as :class:`~torsionlab._progress.ProgressEvent` objects
(:mod:`torsionlab._progress`); :func:`shown_progress` gives a command the callable that draws
them, and closes what it drew when the command ends, however it ends (an error, Ctrl-C):

* stderr a terminal: rich bars, one per task (what it is, the bar, done/total, rate, time
  left), a task's parts indented under it and removed when they end;
* otherwise (a log, a pipe, a CI job): :class:`PlainLines`, one line when a task starts, a
  line at most every :data:`PLAIN_INTERVAL_S` and only after another :data:`PLAIN_STEP` of
  it (a task of unknown size: every :data:`PLAIN_UNKNOWN_INTERVAL_S`), a line when it moves
  to a new stage and one at its end: ``process: enc_input 40 % (2.1 s, about 3 s left)``
  (the time left from the rate since its first line: a resumed task's earlier work aside).

Nothing goes to stdout: a command's results and JSON stay as they were.

Examples
--------
>>> from torsionlab._progress import ProgressEvent
>>> show = PlainLines(print)
>>> def sweep(done, elapsed, **end):
...     return ProgressEvent(1, "simulate: stepped sweep", done, 251, "speeds", elapsed=elapsed,
...                          **end)
>>> show(sweep(0, 0.0))
simulate: stepped sweep started (251 speeds)
>>> show(sweep(100, 2.5))
simulate: stepped sweep 40 % (2.5 s, about 4 s left)
>>> show(sweep(110, 5.0))  # 2 s on, but not 10 % more: no line
>>> show(sweep(251, 9.0, finished=True))
simulate: stepped sweep done (251 speeds, 9.0 s)
>>> amount(0.5), amount(251), amount(123456), amount(2.4e6)
('0.5', '251', '123k', '2.4M')
>>> show(ProgressEvent(2, "import: r.h5", 0, 1, "sensors"))
import: r.h5 started (1 sensor)
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from rich.console import Console
from rich.progress import (
    BarColumn,
    ProgressColumn,
    TaskID,
    TextColumn,
    TimeRemainingColumn,
)
from rich.progress import Progress as Bars
from rich.progress import Task as BarTask
from rich.text import Text

from torsionlab._progress import Progress, ProgressEvent
from torsionlab.cli._common import print_line, shown

__all__ = [
    "PLAIN_INTERVAL_S",
    "PLAIN_STEP",
    "PLAIN_UNKNOWN_INTERVAL_S",
    "PlainLines",
    "RichBars",
    "amount",
    "shown_progress",
    "stderr_console",
]

#: Least time between two lines of one task in a log, s.
PLAIN_INTERVAL_S = 2.0
#: Least share of a task done between two of its lines in a log.
PLAIN_STEP = 0.1
#: Least time between two lines of a task whose size is not known, s.
PLAIN_UNKNOWN_INTERVAL_S = 10.0


def amount(value: float) -> str:
    """A count as a display shows it: 4 significant digits below 10 000, else 3 with
    ``k``, ``M`` or ``G``."""
    for factor, prefix in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if abs(value) >= max(factor, 1e4):
            return f"{value / factor:.3g}{prefix}"
    return f"{value:.4g}"


def _of(count: float, unit: str) -> str:
    """`` speeds`` after a count (`` speed`` after 1; `` s simulated`` stays), or nothing."""
    if not unit:
        return ""
    word, _, rest = unit.partition(" ")
    if count == 1 and len(word) > 2 and word.endswith("s"):
        unit = " ".join(filter(None, (word[:-1], rest)))
    return f" {unit}"


def _done(event: ProgressEvent) -> str:
    """``251 speeds``: what is done."""
    return f"{amount(event.done)}{_of(event.done, event.unit)}"


def _count(event: ProgressEvent) -> str:
    """``110/251 speeds``: what is done, of how much (where that is known)."""
    if event.total is None:
        return _done(event)
    return f"{amount(event.done)}/{amount(event.total)}{_of(event.total, event.unit)}"


def _size(event: ProgressEvent) -> str:
    """`` (251 speeds)``: a task's size where it is known."""
    if not event.total:
        return ""
    return f" ({amount(event.total)}{_of(event.total, event.unit)})"


def _left(event: ProgressEvent, first: tuple[float, float]) -> str:
    """``, about 12 s left`` at the rate since the task was first seen (nothing before a
    rate is known)."""
    done, elapsed = event.done - first[0], event.elapsed - first[1]
    if event.total is None or done <= 0 or elapsed <= 0:
        return ""
    return f", about {(event.total - event.done) * elapsed / done:.0f} s left"


@dataclass
class _Shown:
    """What a log last showed of a task."""

    elapsed: float
    fraction: float
    detail: str


class PlainLines:
    """The events of tasks as lines, few enough for a log (see the module documentation).

    Parameters
    ----------
    write : callable
        Takes one line (by default: printed on stderr, control characters escaped).
    """

    def __init__(self, write: Callable[[str], None] | None = None) -> None:
        self.write = write or (lambda line: print_line(line, err=True))
        self._shown: dict[int, _Shown] = {}
        self._first: dict[int, tuple[float, float]] = {}  # task -> (done, elapsed) first seen
        self._lock = threading.Lock()

    def __call__(self, event: ProgressEvent, /) -> None:
        with self._lock:
            line = self._line(event)
            if line is not None:
                self.write("  " * event.depth + line)

    def _line(self, event: ProgressEvent) -> str | None:
        """The line an event gives, or None when it is too soon for one."""
        fraction = event.fraction
        last = self._shown.get(event.task)
        stage = f": {event.detail}" if event.detail else ""
        first = self._first.setdefault(event.task, (event.done, event.elapsed))
        if event.finished:
            self._shown.pop(event.task, None)
            self._first.pop(event.task, None)
            if event.failed:
                where = f"{100 * fraction:.0f} %" if fraction is not None else _count(event)
                return f"{event.name} stopped at {where} ({event.elapsed:.1f} s)"
            return f"{event.name} done ({_done(event)}, {event.elapsed:.1f} s)"
        if last is None:
            line = f"{event.name} started{_size(event)}{stage}"
        elif event.detail != last.detail:
            line = f"{event.name} {_count(event)}{stage} ({event.elapsed:.1f} s)"
        elif fraction is None:
            if event.elapsed - last.elapsed < PLAIN_UNKNOWN_INTERVAL_S:
                return None
            line = f"{event.name} {_count(event)} ({event.elapsed:.1f} s)"
        elif (
            event.elapsed - last.elapsed < PLAIN_INTERVAL_S
            or fraction < last.fraction + PLAIN_STEP
            or fraction >= 1.0  # all read: its end line follows
        ):
            return None
        else:
            line = (
                f"{event.name} {100 * fraction:.0f} % ({event.elapsed:.1f} s{_left(event, first)})"
            )
        self._shown[event.task] = _Shown(event.elapsed, fraction or 0.0, event.detail)
        return line


class _CountColumn(ProgressColumn):
    """``110/251 speeds``."""

    def render(self, task: BarTask) -> Text:
        unit = task.fields.get("unit", "")
        done = amount(task.completed)
        if task.total is None:
            return Text(f"{done}{_of(task.completed, unit)}", style="progress.download")
        count = f"{done}/{amount(task.total)}{_of(task.total, unit)}"
        return Text(count, style="progress.download")


class _RateColumn(ProgressColumn):
    """``12.3 speeds/s`` (nothing before the rate is known)."""

    def render(self, task: BarTask) -> Text:
        speed = task.finished_speed or task.speed
        if speed is None:
            return Text("")
        unit = task.fields.get("unit", "") or "units"
        rate = amount(speed) if speed >= 1e4 else f"{speed:.3g}"
        return Text(f"{rate} {unit}/s", style="progress.data.speed")


class RichBars:
    """The events of tasks as rich bars on a terminal: a task's parts indented under it and
    removed when they end; the tasks of their own stay, full, when the command ends."""

    def __init__(self, console: Console) -> None:
        self.bars = Bars(
            TextColumn("{task.description}"),
            BarColumn(),
            _CountColumn(),
            _RateColumn(),
            TimeRemainingColumn(),
            console=console,
            redirect_stdout=False,  # stdout keeps the command's output, untouched
            redirect_stderr=True,  # warnings print above the bars
        )
        self._ids: dict[int, TaskID] = {}
        self._lock = threading.Lock()

    def __call__(self, event: ProgressEvent, /) -> None:
        name = "  " * event.depth + shown(event.name)
        description = f"{name}: {shown(event.detail)}" if event.detail else name
        if event.failed:
            description += " (stopped)"
        with self._lock:
            task = self._ids.get(event.task)
            if task is None:
                if event.finished and event.depth:
                    return  # a part that ended before it was drawn
                task = self.bars.add_task(description, total=event.total, unit=event.unit)
                self._ids[event.task] = task
            if event.finished and event.depth:
                self.bars.remove_task(task)
                del self._ids[event.task]
                return
            total = event.total
            if event.finished and not event.failed and total is None:
                total = event.done  # the size is known at the end: a full bar
            self.bars.update(
                task,
                description=description,
                total=total,
                completed=event.done,
            )

    def start(self) -> None:
        self.bars.start()

    def stop(self) -> None:
        """Draw the last state and give the terminal back (the cursor shown again)."""
        self.bars.stop()


def stderr_console() -> Console:
    """The console of the progress display: stderr (tests replace it by a terminal's)."""
    return Console(stderr=True)


@contextmanager
def shown_progress(console: Console | None = None) -> Iterator[Progress]:
    """The callable a command passes as ``progress``: bars when ``console`` (stderr by
    default) is a terminal, else plain lines on stderr; the bars are closed on the way out,
    however the command ends."""
    console = console or stderr_console()
    if not console.is_terminal:
        yield PlainLines()
        return
    bars = RichBars(console)
    bars.start()
    try:
        yield bars
    finally:
        bars.stop()
