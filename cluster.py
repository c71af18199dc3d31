"""The Dask cluster that campaigns and studies run on, and the loop that feeds it tasks.

A campaign (:mod:`torsionlab.campaign`) and a parameter study (:mod:`torsionlab.study`) are
many independent tasks: one per run, one per model variant. :func:`cluster_client` gives a
Dask ``distributed`` client: by default on a :class:`~distributed.LocalCluster` of worker
*processes* on this machine, bound to 127.0.0.1 only; with ``scheduler`` on an
existing cluster of any size (``tcp://host:8786``: dask-jobqueue, Kubernetes, SSH; see
docs/scale-out.md). :func:`run_tasks` submits the tasks a few at a time and hands each
outcome to the caller the moment it arrives, so the client holds a bounded number of futures
and results stream to their output whatever the number of tasks.

What Dask gives and torsionlab relies on:

- a worker that dies (killed, out of memory, its machine lost) has its running task
  rescheduled on another worker; a task that kills :data:`ALLOWED_FAILURES` workers is
  reported failed, not retried for ever;
- tasks are functions of this package called by reference: every worker must have the same
  torsionlab installed (and see the same files: campaigns read runs by path).

A task reports a *user* error (a corrupt run, an invalid parameter) by returning a
:class:`TaskFailure`, not by raising: the error stays one line and the worker is not
suspected. Anything else it raises is reported as an internal error of that task.

Examples
--------
>>> with cluster_client(workers=1) as client:  # doctest: +SKIP
...     for outcome in run_tasks(client, abs, [("a", (-2,)), ("b", (3,))]):
...         print(outcome.key, outcome.value)
a 2
b 3
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from torsionlab.errors import ConfigError, TorsionlabError

__all__ = [
    "ALLOWED_FAILURES",
    "CONNECT_TIMEOUT_S",
    "TaskFailure",
    "TaskOutcome",
    "cluster_client",
    "default_workers",
    "failure_of",
    "run_tasks",
    "use_client",
]

#: Workers a task may take down with it before it is reported failed (Dask's
#: ``distributed.scheduler.allowed-failures``): a worker killed once is a lost machine, a
#: task that kills three is the cause.
ALLOWED_FAILURES = 3
#: How long a client waits for a named scheduler, s.
CONNECT_TIMEOUT_S = 10.0
#: Tasks kept in flight per worker thread: enough to keep every worker busy while the
#: client takes in the outcomes, few enough that the client's memory does not grow with the
#: number of tasks.
IN_FLIGHT_PER_THREAD = 2

#: Dask's loggers: quiet unless something is wrong with the cluster itself (a worker that
#: dies and is restarted is expected and reported by :func:`run_tasks`'s outcomes).
_DASK_LOGGERS = ("distributed", "dask")


@dataclass(frozen=True)
class TaskFailure:
    """What a task returns when its input is bad: ``message`` is one line naming the file,
    field or parameter (``str`` of a :class:`~torsionlab.errors.TorsionlabError`)."""

    message: str


@dataclass(frozen=True)
class TaskOutcome:
    """One task's end: ``value`` (what the function returned) or ``error`` (one line)."""

    key: str
    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def failure_of(function: Callable[..., Any], *args: Any) -> Any:
    """``function(*args)``, or a :class:`TaskFailure` with the message of the
    :class:`~torsionlab.errors.TorsionlabError` it raised (what a task calls)."""
    try:
        return function(*args)
    except TorsionlabError as exc:
        return TaskFailure(str(exc))


def default_workers() -> int:
    """Worker processes of a local cluster by default: one per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's client-side loggers at ERROR while the cluster runs."""
    loggers = [logging.getLogger(name) for name in _DASK_LOGGERS]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


@contextlib.contextmanager
def cluster_client(*, scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A Dask client: on the cluster at ``scheduler``, or on a local cluster of ``workers``
    processes (default: :func:`default_workers`) that it starts and stops.

    The local cluster listens on 127.0.0.1 only (every port, its HTTP endpoint on a free
    one: no dashboard unless bokeh is installed), has one thread per worker
    (the model's kernels and the processing are single-threaded numpy: processes, not
    threads, use the cores) and lets a task take down :data:`ALLOWED_FAILURES` workers.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running Dask scheduler, ``tcp://HOST:PORT`` (or ``tls://``).
    workers : int, optional
        Worker processes of the local cluster (not with ``scheduler``).

    Raises
    ------
    ConfigError
        Both given; ``workers`` not a positive integer (``where="workers"``); the scheduler
        not reachable within :data:`CONNECT_TIMEOUT_S` (``where`` its address).
    """
    import dask
    from distributed import Client, LocalCluster

    if scheduler is not None and workers is not None:
        raise ConfigError("give a scheduler or a number of local workers, not both")
    if workers is not None and (
        isinstance(workers, bool) or not isinstance(workers, int) or workers < 1
    ):
        raise ConfigError(f"must be a positive integer, got {workers!r}", where="workers")
    settings = {"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}
    with dask.config.set(settings), _quiet_dask():
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
            except (OSError, TimeoutError, ValueError) as exc:
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise ConfigError(
                    f"cannot reach the Dask scheduler: {reason}", where=scheduler
                ) from None
            with client:
                yield client
            return
        cluster = LocalCluster(
            n_workers=workers or default_workers(),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            # the scheduler's HTTP endpoint (health, metrics; the dashboard where bokeh is
            # installed) on a free loopback port: ``None`` would still take 8787, on every
            # address
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.CRITICAL,
        )
        with cluster, Client(cluster) as client:
            yield client


@contextlib.contextmanager
def use_client(
    client: Any = None, *, scheduler: str | None = None, workers: int | None = None
) -> Iterator[Any]:
    """``client`` when one is given (a notebook's, a benchmark's: left open), else a new
    :func:`cluster_client` on ``scheduler`` or a local cluster of ``workers``.

    Raises
    ------
    ConfigError
        A client together with a scheduler or a number of workers; see
        :func:`cluster_client`.
    """
    if client is None:
        with cluster_client(scheduler=scheduler, workers=workers) as made:
            yield made
        return
    if scheduler is not None or workers is not None:
        raise ConfigError("give a client, or a scheduler or a number of workers, not both")
    yield client


def _outcome(key: str, future: Any) -> TaskOutcome:
    """A finished future's :class:`TaskOutcome`."""
    from distributed import KilledWorker

    if future.status == "finished":
        value = future.result()
        if isinstance(value, TaskFailure):
            return TaskOutcome(key, error=value.message)
        return TaskOutcome(key, value=value)
    exc = future.exception()
    if isinstance(exc, KilledWorker):
        return TaskOutcome(
            key, error=f"{ALLOWED_FAILURES} workers died running it; it was not retried again"
        )
    first = str(exc).splitlines()[0] if str(exc) else ""
    return TaskOutcome(key, error=f"internal error: {type(exc).__name__}: {first}".rstrip(": "))


def run_tasks(
    client: Any,
    function: Callable[..., Any],
    tasks: Iterable[tuple[str, tuple[Any, ...]]],
    *,
    in_flight: int | None = None,
) -> Iterator[TaskOutcome]:
    """Run ``function(*args)`` for each ``(key, args)`` of ``tasks`` on the cluster and
    yield each :class:`TaskOutcome` as it finishes (in the order they finish).

    Tasks are submitted as earlier ones finish, at most ``in_flight`` at once (by default
    :data:`IN_FLIGHT_PER_THREAD` per worker thread of the cluster), so ``tasks`` may be a
    generator of any length and the client's memory stays flat. A finished task's future
    is released before its outcome is yielded.

    Parameters
    ----------
    client : distributed.Client
    function : callable
        An importable function (workers import it by reference); it should return a
        :class:`TaskFailure` for bad input rather than raise.
    tasks : iterable of (str, tuple)
        Unique keys (a run's name, a study point's index) and the arguments: paths and
        small parameters, not arrays.
    in_flight : int, optional
        Most tasks submitted and not yet taken in.
    """
    from distributed import as_completed

    if in_flight is None:
        threads = sum(client.nthreads().values()) or 1
        in_flight = max(2, IN_FLIGHT_PER_THREAD * threads)
    pending = iter(tasks)
    keys: dict[str, str] = {}

    def submit_next() -> Any | None:
        item = next(pending, None)
        if item is None:
            return None
        key, args = item
        future = client.submit(function, *args, key=f"torsionlab-{key}-{os.urandom(4).hex()}",
                               pure=False, retries=0)  # fmt: skip
        keys[future.key] = key
        return future

    with _quiet_dask():
        first = [f for f in (submit_next() for _ in range(in_flight)) if f is not None]
        if not first:
            return
        finished = as_completed(first)
        del first
        for future in finished:
            outcome = _outcome(keys.pop(future.key), future)
            future.release()
            following = submit_next()
            if following is not None:
                finished.add(following)
            yield outcome
