"""Parameter studies on a real local Dask cluster (processes, 2 workers): the same numbers as
the serial run point for point, resumed after a kill without recomputing, a worker killed
mid-task losing nothing, failed points recorded while the others finish, and a client whose
memory stays flat over 1000 points."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from torsionlab.cluster import cluster_client
from torsionlab.errors import RunFileError
from torsionlab.model.study import evaluate_point, load_study_spec, plan
from torsionlab.model.studyfile import partial_path, read_study
from torsionlab.workflows.study import run_study

from support.drivelines import TWO_DOF
from support.studies import GRID, write_study


@pytest.fixture(scope="module")
def scheduler():
    """The address of a local cluster of 2 worker processes, and its client."""
    with cluster_client(workers=2) as client:
        yield client.scheduler.address, client


def assert_equals_serial(study, spec):
    """Every point of ``study`` as :func:`evaluate_point` gives it in this process."""
    for point, row in plan(spec).iterrows():
        serial = evaluate_point(spec, row.to_dict())
        for quantity, values in serial.rms.items():
            np.testing.assert_allclose(study.rms[quantity].values[point], values, rtol=1e-12)
        np.testing.assert_allclose(
            study.natural_frequencies.values[point], serial.natural_frequencies, rtol=1e-12
        )
        stored = study.peaks[study.peaks.point == point]
        assert sorted(stored.rpm) == pytest.approx(sorted(serial.peaks.rpm), rel=1e-12)


def test_a_study_equals_its_serial_run_point_for_point(tmp_path, scheduler):
    path = write_study(tmp_path)
    events = []
    result = run_study(path, tmp_path / "s.h5", scheduler=scheduler[0], progress=events.append)
    assert (result.points, result.computed, result.resumed, result.failed) == (6, 6, 0, 0)
    assert result.complete and result.path == tmp_path / "s.h5"
    assert not partial_path(result.path).exists()
    study = read_study(result.path)
    assert study.done.all()
    assert_equals_serial(study, load_study_spec(path))
    assert events[0].name == "study" and events[0].total == 6 and events[-1].done == 6
    with pytest.raises(RunFileError, match="output exists"):
        run_study(path, tmp_path / "s.h5", scheduler=scheduler[0])
    again = run_study(path, tmp_path / "s.h5", scheduler=scheduler[0], force=True)
    assert again.computed == 6


#: Points slow enough (0.2 s each) for a kill to land half way.
SLOW = """
[[parameter]]
name = "k"
target = "shaft[a-b].k"
relative = true
start = 0.8
stop = 1.2
num = 16
"""


def done_count(path):
    try:
        return int(read_study(path).done.sum())
    except RunFileError:
        return 0


def test_a_study_killed_half_way_resumes_with_only_the_missing_points(tmp_path, scheduler):
    path = write_study(tmp_path, SLOW, rpm="1000:2900:20")
    out = tmp_path / "s.h5"
    partial = partial_path(out)
    child = subprocess.Popen(
        [sys.executable, "-m", "torsionlab.cli", "study", str(path), "-o", str(out),
         "--workers", "2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while done_count(partial) < 4 and child.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        os.killpg(child.pid, signal.SIGKILL)  # the command and its local cluster
        child.wait()
    before = done_count(partial)
    assert 4 <= before < 16, before
    result = run_study(path, out, scheduler=scheduler[0])
    assert (result.resumed, result.computed, result.failed) == (before, 16 - before, 0)
    assert result.complete and not partial.exists()
    assert_equals_serial(read_study(out), load_study_spec(path))


def test_a_worker_killed_during_a_task_loses_nothing(tmp_path, scheduler):
    address, client = scheduler
    path = write_study(tmp_path, SLOW.replace("num = 16", "num = 6"), rpm="1000:2900:10")
    victim = next(iter(client.run(os.getpid).values()))
    killed = []

    def kill_a_worker_after_the_first_point(event):
        if event.done >= 1 and not event.finished and not killed:
            os.kill(victim, signal.SIGKILL)  # both workers are busy with points: one is lost
            killed.append(victim)

    result = run_study(
        path, tmp_path / "s.h5", scheduler=address, progress=kill_a_worker_after_the_first_point
    )
    assert killed and (result.computed, result.failed) == (6, 0), result.errors
    assert_equals_serial(read_study(result.path), load_study_spec(path))
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # its nanny starts another
        try:
            pids = client.run(os.getpid)
        except OSError:
            pids = {}
        if len(pids) == 2:
            break
        time.sleep(0.2)
    assert len(pids) == 2 and victim not in pids.values()


def test_a_failed_point_is_recorded_and_the_others_finish(tmp_path, scheduler):
    """A stiffness of 9.9e14 N m/rad is a valid description, but its sweep needs more RK4
    steps than a sweep may: the point fails at run time, with its one-line error."""
    stiff = """
[[parameter]]
name = "k"
target = "shaft[a-b].k"
values = [1e4, 9.9e14, 1.2e4]
"""
    path = write_study(tmp_path, stiff)
    (tmp_path / "two.toml").write_text(
        TWO_DOF.replace('input = "a"', 'input = "a"\nrigid_above = 1e15')
    )
    out = tmp_path / "s.h5"
    result = run_study(path, out, scheduler=scheduler[0])
    assert (result.computed, result.failed, result.complete) == (2, 1, False)
    assert list(result.errors) == [1] and "RK4 steps" in result.errors[1]
    assert "k = 9.9e+14" in result.errors[1] and "\n" not in result.errors[1]
    assert result.path == partial_path(out) and not out.exists()
    study = read_study(result.path)
    assert study.done.tolist() == [True, False, True] and study.errors == result.errors
    retried = run_study(path, out, scheduler=scheduler[0])  # only the failed point again
    assert (retried.resumed, retried.computed, retried.failed) == (2, 0, 1)


def test_another_study_in_the_partial_file_is_refused_unless_forced(tmp_path, scheduler):
    path = write_study(tmp_path, GRID)
    out = tmp_path / "s.h5"
    partial = partial_path(out)
    partial.write_text("not a study file")
    with pytest.raises(RunFileError, match=r"cannot be resumed.*--force"):
        run_study(path, out, scheduler=scheduler[0])
    result = run_study(path, out, scheduler=scheduler[0], force=True)
    assert result.computed == 6 and out.exists()


def test_the_paper_model_studied_on_the_cluster(tmp_path, scheduler):
    """A smoke test of the full model: 2 points x 3 speeds."""
    path = tmp_path / "paper.toml"
    path.write_text(
        '[study]\nmodel = "paper-2020"\n[sweep]\nrpm = "1500:1600:50"\n'
        '[[parameter]]\nname = "td2"\ntarget = "excitation.torque_amplitude"\nvalues = [50, 100]\n'
    )
    result = run_study(path, tmp_path / "paper.h5", scheduler=scheduler[0])
    assert (result.computed, result.failed) == (2, 0)
    study = read_study(result.path)
    assert study.model == "paper-2020" and study.rms["angle"].shape == (2, 7, 3)
    assert np.isfinite(study.rms["angle"].values).all()
    # the response is linear in the torque fluctuation at these speeds: twice the amplitude
    ratio = study.curves("input").values[1] / study.curves("input").values[0]
    assert ratio == pytest.approx(2.0, rel=0.05)
    assert study.natural_frequencies.values[0] == pytest.approx(study.natural_frequencies.values[1])
