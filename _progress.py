"""Progress of the long operations: what the library reports, never how it is shown.

Every long function of the library (``import_files``, ``process_run``, ``stepped_sweep``,
``runup``, ``simulate_sweep``, ``write_report``, ``run_demo``) takes an optional keyword
``progress``: a callable (:class:`Progress`) that receives a :class:`ProgressEvent` when one
of its tasks starts, moves on, or ends. The library prints nothing; the command line draws
the events as bars or log lines (``torsionlab.cli._progress``), a notebook may pass ``print``
or a callable of its own. Without ``progress`` nothing is reported and nothing is timed.

Inside the library a task is opened with :func:`track` and counted in meaningful units
(edges, samples, speeds, figures): :meth:`Task.advance` is cheap enough to call for every
piece of work; the callable is called at most every :data:`MIN_INTERVAL_S` per task, besides
a task's start, its end and each change of its ``detail`` (a stage). A callable that raises
is not called again for that task: progress never stops the work. Work inside a task
reports as its children through :meth:`Task.inner` (a demo's stage holds the processing
of a run, which holds a task per channel).

Examples
--------
>>> events = []
>>> with track(events.append, "process: enc_input", total=4, unit="pieces") as task:
...     for piece in range(4):
...         task.advance()
>>> [(e.name, e.done, e.total, e.finished) for e in events]  # the advances come too soon
[('process: enc_input', 0.0, 4.0, False), ('process: enc_input', 4.0, 4.0, True)]
>>> with track(None, "unseen", total=2) as task:  # no callable: nothing is reported
...     task.advance(2)
>>> task.done
2.0
"""

from __future__ import annotations

import dataclasses
import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Protocol

__all__ = ["MIN_INTERVAL_S", "Progress", "ProgressEvent", "Task", "track"]

#: Least time between two reports of one task's advances, s (its start, its end and a
#: change of its detail are reported at once).
MIN_INTERVAL_S = 0.1

#: Identifiers of tasks, unique within the process.
_IDS = itertools.count(1)


@dataclass(frozen=True)
class ProgressEvent:
    """The state of one task when it is reported.

    Attributes
    ----------
    task : int
        The task's identifier, unique within the process (two tasks may share a name).
    name : str
        What the task is: ``"process: enc_input"``, ``"simulate: 251 speeds"``.
    done : float
        Units of work done.
    total : float or None
        Units of work in all; None when not known beforehand.
    unit : str
        What is counted: ``"edges"``, ``"samples"``, ``"speeds"``, ``"files"``.
    detail : str
        What the task does now (a demo's stage), empty if nothing more is said.
    parent : int or None
        The identifier of the task this one is part of; None for a task of its own.
    depth : int
        How deep it is nested: 0 for a task of its own, 1 for its parts, ...
    elapsed : float
        Time since the task started, s.
    finished : bool
        True for the task's last event.
    failed : bool
        True when the task ended by an error or an interruption (``finished`` too).
    """

    task: int
    name: str
    done: float
    total: float | None
    unit: str = ""
    detail: str = ""
    parent: int | None = None
    depth: int = 0
    elapsed: float = 0.0
    finished: bool = False
    failed: bool = False

    @property
    def fraction(self) -> float | None:
        """``done / total`` within 0 ... 1, None for an unknown (or zero) total.

        >>> ProgressEvent(1, "x", 30.0, 120.0).fraction
        0.25
        """
        if not self.total:
            return None
        return min(max(self.done / self.total, 0.0), 1.0)


class Progress(Protocol):
    """What a long operation reports to: called with each :class:`ProgressEvent`, from the
    thread doing the work (several threads at once for ``process_run``'s channels)."""

    def __call__(self, event: ProgressEvent, /) -> None: ...


class _Nested:
    """The callable of a task's parts: their events, told they belong to ``parent``."""

    def __init__(self, report: Progress, parent: int, depth: int) -> None:
        self.report, self.parent, self.depth = report, parent, depth

    def __call__(self, event: ProgressEvent, /) -> None:
        parent = self.parent if event.parent is None else event.parent
        depth = event.depth + self.depth + 1
        self.report(dataclasses.replace(event, parent=parent, depth=depth))


class Task:
    """One task's count of work, reported to a :class:`Progress` callable (see :func:`track`).

    Use it as a context manager (started on entry, finished on exit: ``failed`` when an
    exception leaves it), or call :meth:`start` and :meth:`finish` where its work begins and
    ends in different places (threads). Its methods may be called from any thread.

    Parameters
    ----------
    report : Progress or None
        Receives the events; None: nothing is reported.
    name : str
    total : float, optional
        Units of work in all, when known.
    unit : str
    detail : str
    interval : float
        Least time between two reports of advances, s.
    clock : callable
        Monotonic time, s (tests pass a fake one).
    """

    def __init__(
        self,
        report: Progress | None,
        name: str,
        *,
        total: float | None = None,
        unit: str = "",
        detail: str = "",
        interval: float = MIN_INTERVAL_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.id = next(_IDS)
        self.name = name
        self.total = None if total is None else float(total)
        self.unit = unit
        self.detail = detail
        self.done = 0.0
        self._report = report
        self._interval = interval
        self._clock = clock
        self._lock = threading.Lock()
        self._started: float | None = None
        self._last = -float("inf")
        self._finished = False

    # -- the count --------------------------------------------------------------------

    def advance(self, amount: float = 1.0) -> None:
        """Count ``amount`` more units done."""
        if self._report is None:
            self.done += amount
            return
        with self._lock:
            self.done += amount
            self._emit(force=False)

    def update(
        self, *, done: float | None = None, total: float | None = None, detail: str | None = None
    ) -> None:
        """Set the units done, the total (when it becomes known) or the detail (reported at
        once: a new stage)."""
        with self._lock:
            if done is not None:
                self.done = float(done)
            if total is not None:
                self.total = float(total)
            changed = detail is not None and detail != self.detail
            if detail is not None:
                self.detail = detail
            if self._report is not None:
                self._emit(force=changed)

    def inner(self) -> Progress | None:
        """The callable for the work this task holds: its tasks report as this one's parts
        (None when this task reports nothing)."""
        if self._report is None:
            return None
        return _Nested(self._report, self.id, 0)

    # -- start and end ----------------------------------------------------------------

    def start(self) -> Task:
        """Start the task (reported at once); a second call does nothing."""
        with self._lock:
            if self._started is None:
                self._started = self._clock()
                if self._report is not None:
                    self._emit(force=True)
        return self

    def finish(self, *, failed: bool = False) -> None:
        """End the task (reported at once); later calls do nothing."""
        with self._lock:
            if self._finished:
                return
            if self._started is None:
                self._started = self._clock()
            self._finished = True
            if self._report is not None:
                self._emit(force=True, final=True, failed=failed)

    @property
    def elapsed(self) -> float:
        """Time since the start, s (0 before it)."""
        return 0.0 if self._started is None else self._clock() - self._started

    def __enter__(self) -> Task:
        return self.start()

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.finish(failed=exc is not None)

    # -- reporting --------------------------------------------------------------------

    def _emit(self, *, force: bool, final: bool = False, failed: bool = False) -> None:
        """Report the state (the lock held), unless the last report was too recent or the
        task has ended (``final``: its last report)."""
        report = self._report
        now = self._clock()
        if report is None or (self._finished and not final):
            return
        if not force and now - self._last < self._interval:
            return
        if self._started is None:  # advanced before it was started: it starts now
            self._started = now
        self._last = now
        event = ProgressEvent(
            task=self.id,
            name=self.name,
            done=self.done,
            total=self.total,
            unit=self.unit,
            detail=self.detail,
            elapsed=now - self._started,
            finished=self._finished,
            failed=failed,
        )
        try:
            report(event)
        except Exception:  # a display's failure must not stop the work: it is dropped
            self._report = None


def track(
    progress: Progress | None,
    name: str,
    *,
    total: float | None = None,
    unit: str = "",
    detail: str = "",
) -> Task:
    """A :class:`Task` reporting to ``progress`` (nothing when it is None), to be entered
    with ``with`` (or started with :meth:`Task.start`).

    Parameters
    ----------
    progress : Progress or None
        The callable the caller of a long function passed as ``progress``.
    name : str
        What the task is, as a display names it (``"process: enc_input"``).
    total : float, optional
        Units of work in all, when known.
    unit : str
        What is counted (plural: ``"edges"``, ``"speeds"``).
    detail : str
        What it does first.
    """
    return Task(progress, name, total=total, unit=unit, detail=detail)
