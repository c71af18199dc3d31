"""Progress of long operations (_progress.py): tasks, their totals, throttling, nesting, and a
callable that fails or is slow to come never stopping the work."""

from __future__ import annotations

import itertools
import threading

import pytest

from torsionlab._progress import MIN_INTERVAL_S, ProgressEvent, Task, track


class Clock:
    """A monotonic clock the test moves by hand, s."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def task(events: list[ProgressEvent], clock: Clock, **kwargs) -> Task:
    return Task(events.append, "process: enc_input", clock=clock, **kwargs)


def test_a_task_reports_its_start_its_end_and_its_totals():
    events: list[ProgressEvent] = []
    clock = Clock()
    with task(events, clock, total=200, unit="edges") as counted:
        clock.now += 1.0
        counted.advance(50)
        clock.now += 1.0
        counted.advance(150)
    first, middle, _, last = events  # the second advance too: a second after the first
    assert (first.name, first.done, first.total) == ("process: enc_input", 0, 200)
    assert first.unit == "edges"
    assert not first.finished and first.elapsed == 0 and first.fraction == 0
    assert (middle.done, middle.fraction, middle.elapsed) == (50, 0.25, 1.0)
    assert last.finished and not last.failed and last.done == 200 and last.elapsed == 2.0
    assert {e.task for e in events} == {counted.id} and counted.done == 200


def test_advances_are_reported_at_most_every_interval():
    events: list[ProgressEvent] = []
    clock = Clock()
    with task(events, clock, total=1000) as counted:
        for _ in range(1000):  # 10 s of work in steps of 10 ms
            clock.now += 0.01
            counted.advance()
    between = events[1:-1]
    assert len(between) == pytest.approx(10.0 / MIN_INTERVAL_S, abs=1)
    times = [e.elapsed for e in between]
    assert all(b - a >= MIN_INTERVAL_S - 1e-9 for a, b in itertools.pairwise(times))
    assert [e.done for e in between] == sorted(e.done for e in between)
    assert events[-1].finished and events[-1].done == 1000


def test_a_new_detail_is_reported_at_once_and_a_total_may_come_later():
    events: list[ProgressEvent] = []
    clock = Clock()
    with task(events, clock, unit="stages", detail="recording") as stages:
        assert events[-1].total is None and events[-1].fraction is None
        stages.update(done=1, detail="processing")  # at once, however soon
        stages.update(done=1, detail="processing")  # the same stage: too soon to report
        stages.update(total=2)  # too soon as well: the end reports it
    assert [(e.done, e.detail) for e in events] == [
        (0, "recording"), (1, "processing"), (1, "processing")
    ]  # fmt: skip
    assert events[-1].finished and events[-1].total == 2 and events[-1].fraction == 0.5


def test_no_callable_reports_nothing_and_still_counts():
    counted = track(None, "unseen", total=3)
    with counted:
        counted.advance(2)
        counted.update(detail="still nothing")
    assert counted.done == 2 and counted.inner() is None


def test_parts_report_with_their_parent_and_depth():
    events: list[ProgressEvent] = []
    with track(events.append, "demo", total=2, unit="stages") as demo:
        with track(demo.inner(), "process: run.h5", total=1, unit="channels") as run:
            with track(run.inner(), "process: enc_input", total=10) as channel:
                channel.advance(10)
            run.advance()
        demo.advance()
    by_name = {e.name: e for e in events}
    assert (by_name["demo"].parent, by_name["demo"].depth) == (None, 0)
    assert (by_name["process: run.h5"].parent, by_name["process: run.h5"].depth) == (demo.id, 1)
    channel_event = by_name["process: enc_input"]
    assert (channel_event.parent, channel_event.depth) == (run.id, 2)
    ends = [e.name for e in events if e.finished]
    assert ends == ["process: enc_input", "process: run.h5", "demo"]


def test_an_error_ends_the_task_as_failed_and_is_not_swallowed():
    events: list[ProgressEvent] = []
    with pytest.raises(ZeroDivisionError), track(events.append, "simulate", total=4) as counted:
        counted.advance()
        1 / 0  # noqa: B018
    assert events[-1].finished and events[-1].failed and events[-1].done == 1


def test_start_and_finish_count_once_and_nothing_follows_the_end():
    events: list[ProgressEvent] = []
    clock = Clock()
    counted = task(events, clock, total=2)
    counted.start()
    counted.start()
    counted.finish()
    clock.now += 10.0
    counted.advance()
    counted.update(detail="late")
    counted.finish(failed=True)
    assert [(e.finished, e.failed) for e in events] == [(False, False), (True, False)]


def test_a_failing_callable_is_dropped_and_the_work_goes_on():
    calls: list[ProgressEvent] = []

    def broken(event: ProgressEvent) -> None:
        calls.append(event)
        raise OSError("stderr closed")

    clock = Clock()
    with Task(broken, "import: acc", total=5, clock=clock) as counted:
        for _ in range(5):
            clock.now += 1.0
            counted.advance()
    assert len(calls) == 1 and counted.done == 5  # the start only; no error came out


def test_an_interruption_in_the_callable_still_stops_the_work():
    """Ctrl-C while a display draws is not taken for a display's failure."""

    def interrupted(event: ProgressEvent) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        track(interrupted, "process: run.h5").start()


def test_threads_may_advance_one_task():
    events: list[ProgressEvent] = []
    counted = track(events.append, "process: run.h5", total=8000)

    def work() -> None:
        for _ in range(1000):
            counted.advance()

    with counted:
        threads = [threading.Thread(target=work) for _ in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    assert counted.done == 8000 and events[-1].done == 8000 and events[-1].fraction == 1.0


def test_a_task_advanced_before_its_start_starts_then():
    events: list[ProgressEvent] = []
    clock = Clock()
    counted = task(events, clock, total=4)
    counted.advance(1)
    clock.now += 1.0
    counted.finish()
    assert events[0].done == 1 and events[0].elapsed == 0 and events[-1].elapsed == 1.0
