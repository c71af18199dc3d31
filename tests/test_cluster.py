"""The Dask client and the task loop of campaigns and studies, on a real local cluster."""

from __future__ import annotations

import os
import signal
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from torsionlab import cluster
from torsionlab.cluster import (
    TaskFailure,
    TaskOutcome,
    cluster_client,
    default_workers,
    failure_of,
    run_tasks,
)
from torsionlab.errors import ConfigError, ProcessingError


def _refused(value: str) -> int:
    """A task whose bad input is a user error (one line, no traceback)."""
    raise ProcessingError("not a number", where=value)


def _slow_square(x: int, seconds: float) -> tuple[int, int]:
    """x squared and the worker process that computed it, after ``seconds``."""
    time.sleep(seconds)
    return x * x, os.getpid()


def _active_at(marker: str, seconds: float) -> int:
    """Leaves a marker file while it runs (the test kills the worker meanwhile)."""
    Path(marker).write_text(str(os.getpid()))
    time.sleep(seconds)
    return os.getpid()


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with cluster_client(workers=2) as c:
        yield c


class TestClusterClient:
    def test_local_cluster_of_processes_on_loopback(self, client: Any) -> None:
        workers = client.scheduler_info()["workers"]
        assert len(workers) == 2
        assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
        assert all(nthreads == 1 for nthreads in client.nthreads().values())
        pids = set(client.run(os.getpid).values())
        assert os.getpid() not in pids and len(pids) == 2

    def test_an_unreachable_scheduler_is_one_line_naming_it(self, monkeypatch) -> None:
        monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
        started = time.perf_counter()
        with (
            pytest.raises(ConfigError, match="cannot reach the Dask scheduler") as caught,
            cluster_client(scheduler="tcp://127.0.0.1:9"),
        ):
            pass
        assert caught.value.where == "tcp://127.0.0.1:9"
        assert "\n" not in str(caught.value)
        assert time.perf_counter() - started < 30

    @pytest.mark.parametrize("workers", [0, -1, True, 1.5])
    def test_workers_must_be_a_positive_integer(self, workers: Any) -> None:
        with pytest.raises(ConfigError, match="positive integer"), cluster_client(workers=workers):
            pass

    def test_a_scheduler_and_workers_together_are_refused(self) -> None:
        with (
            pytest.raises(ConfigError, match="not both"),
            cluster_client(scheduler="tcp://127.0.0.1:9", workers=2),
        ):
            pass

    def test_default_workers_is_the_usable_cores(self) -> None:
        assert 1 <= default_workers() <= (os.cpu_count() or 1)


class TestRunTasks:
    def test_every_task_once_with_its_value(self, client: Any) -> None:
        tasks = ((f"p{i}", (i, 0.0)) for i in range(12))  # a generator: submitted as needed
        outcomes = {o.key: o for o in run_tasks(client, _slow_square, tasks, in_flight=3)}
        assert sorted(outcomes) == sorted(f"p{i}" for i in range(12))
        assert all(o.ok for o in outcomes.values())
        assert [outcomes[f"p{i}"].value[0] for i in range(12)] == [i * i for i in range(12)]

    def test_no_more_tasks_in_flight_than_asked_whatever_their_number(self, client: Any) -> None:
        taken = 0
        most = 0

        def tasks() -> Iterator[tuple[str, tuple[int, float]]]:
            nonlocal most
            for i in range(200):
                most = max(most, i - taken)  # submitted and not yet taken in
                yield str(i), (i, 0.0)

        for _ in run_tasks(client, _slow_square, tasks(), in_flight=4):
            taken += 1
        assert taken == 200 and most <= 4

    def test_both_workers_are_used(self, client: Any) -> None:
        tasks = [(str(i), (i, 0.3)) for i in range(6)]
        pids = {o.value[1] for o in run_tasks(client, _slow_square, tasks)}
        assert len(pids) == 2

    def test_user_errors_stay_one_line_and_the_others_finish(self, client: Any) -> None:
        tasks = [("bad", (_refused, "x")), ("good", (abs, -3))]
        outcomes = {o.key: o for o in run_tasks(client, failure_of, tasks)}
        assert outcomes["bad"].error == "not a number (x)"
        assert outcomes["good"].value == 3

    def test_an_unexpected_exception_is_an_internal_error_line(self, client: Any) -> None:
        (outcome,) = run_tasks(client, int, [("x", ("zz",))])
        assert outcome.error is not None and outcome.error.startswith("internal error: ValueError")
        assert "\n" not in outcome.error

    def test_a_task_failure_value_is_an_error(self, client: Any) -> None:
        (outcome,) = run_tasks(client, TaskFailure, [("f", ("broken run (r.h5)",))])
        assert not outcome.ok and outcome.error == "broken run (r.h5)"

    def test_a_worker_killed_during_a_task_does_not_lose_it(
        self, client: Any, tmp_path: Path
    ) -> None:
        marker = tmp_path / "running"
        outcomes: list[TaskOutcome] = []
        tasks = [("long", (str(marker), 3.0))]
        taking = threading.Thread(
            target=lambda: outcomes.extend(run_tasks(client, _active_at, tasks))
        )
        taking.start()
        deadline = time.monotonic() + 30
        while not marker.exists():  # the task has started on a worker
            assert time.monotonic() < deadline
            time.sleep(0.05)
        victim = int(marker.read_text())
        os.kill(victim, signal.SIGKILL)
        marker.unlink()
        taking.join(timeout=120)
        (outcome,) = outcomes
        assert outcome.ok and outcome.value != victim  # computed again, by another process
        deadline = time.monotonic() + 60  # the nanny starts a new worker in its place
        while len(client.scheduler_info()["workers"]) < 2:
            assert time.monotonic() < deadline
            time.sleep(0.2)
