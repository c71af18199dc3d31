"""Campaign processing on a real local cluster (processes, 2 workers): the results of the
serial processing, resume after a kill, a worker killed mid-task, corrupt runs, parameters."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd
import psutil
import pytest

from torsionlab.acquisition.synthetic import SyntheticRunUp, write_synthetic_run
from torsionlab.cluster import cluster_client
from torsionlab.errors import ConfigError, RunFileError
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.results import read_campaign, read_results, write_results
from torsionlab.processing.results.campaign import resonance_rows
from torsionlab.processing.runprocess import process_run
from torsionlab.workflows.campaign import (
    campaign_runs,
    plan_campaign,
    process_campaign,
    tagged_runs,
)

from support.paths import REPO
from support.rigs import Rig, peak_frequency
from support.runfolders import write_run

#: Root attributes that differ between two writings of the same results.
WRITTEN_AT = {"created_utc"}


@pytest.fixture(scope="module")
def client() -> Iterator[Any]:
    with cluster_client(workers=2) as c:
        yield c


def _runs(folder: Path, n: int, **params: Any) -> list[Path]:
    return [
        write_synthetic_run(folder / f"run{k}.h5", params=SyntheticRunUp(seed=k, **params))
        for k in range(n)
    ]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> list[Path]:
    """Three short runs (a fraction of a second each to process)."""
    return _runs(tmp_path_factory.mktemp("small"), 3, duration=4.0)


def _datasets(path: Path) -> dict[str, Any]:
    """Every dataset of an HDF5 file and every attribute (those of WRITTEN_AT left out)."""
    found: dict[str, Any] = {}

    def visit(name: str, item: Any) -> None:
        found.update({f"{name}@{k}": v for k, v in item.attrs.items() if k not in WRITTEN_AT})
        if isinstance(item, h5py.Dataset):
            found[name] = item[()]

    with h5py.File(path, "r") as f:
        found.update({f"@{k}": v for k, v in f.attrs.items() if k not in WRITTEN_AT})
        f.visititems(visit)
    return found


def _assert_same_file(a: Path, b: Path) -> None:
    first, second = _datasets(a), _datasets(b)
    assert first.keys() == second.keys()
    for key, value in first.items():
        other = second[key]
        if isinstance(value, np.ndarray) and value.dtype.kind == "f":
            np.testing.assert_array_equal(value, other, err_msg=key)
        else:
            assert np.array_equal(np.asarray(value), np.asarray(other)), key


def _statuses(result: Any) -> dict[str, str]:
    return {r.run: r.status for r in result.runs}


def test_results_equal_the_serial_processing_task_for_task(client, small, tmp_path):
    parameters = ProcessingParameters(more_orders=(4.0,))
    result = process_campaign(small, tmp_path / "out", parameters, client=client)
    assert _statuses(result) == {"run0": "processed", "run1": "processed", "run2": "processed"}
    campaign = read_campaign(tmp_path / "out")
    for run in small:
        serial = write_results(process_run(run, parameters), tmp_path / "serial" / run.name)
        _assert_same_file(tmp_path / "out" / run.name, serial)
        rows = pd.DataFrame(resonance_rows(read_results(serial), run.stem, ""))
        mine = campaign.resonances[campaign.resonances["run"] == run.stem].reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, rows.astype(mine.dtypes.to_dict()))
    runs = campaign.runs.set_index("run")
    assert (runs["rpm_min"] > 1000).all() and (runs["rpm_max"] < 3500).all()
    assert (runs["error"] == "").all() and (runs["input_sha256"].str.len() == 64).all()
    again = process_campaign(small, tmp_path / "out", parameters, client=client)
    assert set(_statuses(again).values()) == {"skipped"}
    pd.testing.assert_frame_equal(read_campaign(tmp_path / "out").resonances, campaign.resonances)


def test_other_rigs_recordings_as_a_campaign(client, tmp_path):
    """A keyphasor rig at 2 kHz (run-up then coast-down), the same rig coasting down only,
    and a 4-pulse tacho: each as ``process`` gives it, the order-1 resonance of the 30 Hz
    mode found in each sweep of the campaign's table."""
    rigs = {
        "keyphasor-up-down": (Rig(), 1),
        "keyphasor-coast-down": (Rig(knots=((0.0, 3600.0), (40.0, 600.0))), 1),
        "four-pulse-up": (Rig(knots=((0.0, 600.0), (40.0, 3600.0))), 4),
    }
    runs = [rig.write(tmp_path / f"{name}.h5", ppr=ppr) for name, (rig, ppr) in rigs.items()]
    parameters = ProcessingParameters(order=1.0)
    result = process_campaign(runs, tmp_path / "out", parameters, client=client)
    assert {r.status for r in result.runs} == {"processed"}, [r.line() for r in result.runs]
    for run in runs:
        serial = write_results(process_run(run, parameters), tmp_path / "serial" / run.name)
        _assert_same_file(tmp_path / "out" / run.name, serial)
    table = read_campaign(tmp_path / "out").resonances
    found = table[(table["curve"] == "rms") & ~table["at_edge"]]
    first_mode = peak_frequency(30.0, 0.03)
    for name, directions in (("keyphasor-up-down", {"up", "down"}),
                             ("keyphasor-coast-down", {"down"}), ("four-pulse-up", {"up"})):  # fmt: skip
        near = found[(found["run"] == name) & (abs(found["frequency_hz"] - first_mode) < 1.5)]
        assert set(near["direction"]) == directions, (name, found[found["run"] == name])


def _campaign_command(runs: list[Path], out: Path, *extra: str) -> list[str]:
    names = [str(r) for r in runs]
    return [sys.executable, "-m", "torsionlab.cli", "process", *names, "-o", str(out), *extra]


def test_a_campaign_killed_half_way_computes_only_what_is_missing(tmp_path):
    runs = _runs(tmp_path / "runs", 6, duration=12.0, ppr=1000, fs=1000.0)
    out = tmp_path / "out"
    first = subprocess.Popen(
        _campaign_command(runs, out, "--workers", "2"),
        cwd=REPO.parent, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    children: list[psutil.Process] = []
    deadline = time.monotonic() + 60
    while len(list(out.glob("run*.h5"))) < 2:
        assert first.poll() is None and time.monotonic() < deadline, "no results appeared"
        children = psutil.Process(first.pid).children(recursive=True) or children
        time.sleep(0.01)
    first.send_signal(signal.SIGKILL)
    first.wait(timeout=10)
    _, alive = psutil.wait_procs(children, timeout=20)  # the workers go with their client
    assert not alive
    done = {p.stem: (p.stat().st_ino, p.stat().st_mtime_ns) for p in out.glob("run*.h5")}
    assert 2 <= len(done) < 6

    second = subprocess.run(
        [*_campaign_command(runs, out, "--workers", "2"), "--json"],
        cwd=REPO.parent, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert second.returncode == 0, second.stderr
    summary = pd.read_json(pd.io.common.StringIO(second.stdout), typ="series")
    statuses = {r["run"]: r["status"] for r in summary["runs"]}
    assert statuses == {r.stem: "skipped" if r.stem in done else "processed" for r in runs}
    for stem, stamp in done.items():
        path = out / f"{stem}.h5"
        assert (path.stat().st_ino, path.stat().st_mtime_ns) == stamp
    assert not [p.name for p in out.iterdir() if p.name.startswith(".") and "tmp" in p.name]
    assert len(read_campaign(out).runs) == 6


def test_a_worker_killed_during_a_task_does_not_lose_it(client, tmp_path):
    runs = _runs(tmp_path / "runs", 2, duration=30.0, ppr=2000, fs=1000.0)
    out = tmp_path / "out"
    client.wait_for_workers(2)
    finished: list[Any] = []
    campaign = threading.Thread(
        target=lambda: finished.append(process_campaign(runs, out, client=client))
    )
    campaign.start()
    killed = None
    deadline = time.monotonic() + 60
    while killed is None and time.monotonic() < deadline and campaign.is_alive():
        busy = {addr: keys for addr, keys in client.processing().items() if keys}
        if busy:
            time.sleep(1.0)  # well into the task (about 3 s)
            address, keys = next(iter(client.processing().items()))
            if keys:
                (pid,) = client.run(os.getpid, workers=[address]).values()
                name = str(keys[0]).split("-")[1]
                os.kill(pid, signal.SIGKILL)
                killed = (address, name, (out / f"{name}.h5").exists())
        time.sleep(0.01)
    campaign.join(timeout=120)
    assert killed is not None, "no task was seen running"
    address, name, had_results = killed
    assert not had_results, "the kill landed after the task had written its results"
    (result,) = finished
    assert _statuses(result) == {"run0": "processed", "run1": "processed"}
    assert all(r.resonances > 0 for r in result.runs)
    assert read_results(out / f"{name}.h5").attributes["source_sha256"] == next(
        r.input_sha256 for r in result.runs if r.run == name
    )
    client.wait_for_workers(2, timeout=60)
    assert len(client.scheduler_info()["workers"]) == 2


def test_corrupt_runs_give_their_error_line_and_the_others_finish(client, small, tmp_path):
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(small[0].read_bytes()[:5000])
    text = tmp_path / "notes.h5"
    text.write_text("not HDF5 at all")
    lines: list[str] = []
    result = process_campaign(
        [small[0], truncated, text, small[1]], tmp_path / "out", client=client,
        on_run=lambda r: lines.append(r.line()),
    )  # fmt: skip
    statuses = _statuses(result)
    assert statuses == {"run0": "processed", "truncated": "failed", "notes": "failed",
                        "run1": "processed"}  # fmt: skip
    assert len(lines) == 4
    errors = {r.run: r.error for r in result.failed}
    assert "truncated" in errors["truncated"] and str(truncated) in errors["truncated"]
    assert str(text) in errors["notes"]
    assert all("\n" not in e and "Traceback" not in e for e in errors.values())
    runs = read_campaign(tmp_path / "out").runs.set_index("run")
    assert runs.loc["truncated", "status"] == "failed" and runs.loc["truncated", "error"]
    assert runs.loc["notes", "results_path"] == "" and np.isnan(runs.loc["notes", "rpm_min"])


def test_results_of_other_parameters_or_another_input_are_replaced_only_with_force(
    client, small, tmp_path
):
    out = tmp_path / "out"
    process_campaign(small[:2], out, ProcessingParameters(bin_rpm=25.0), client=client)
    stamp = (out / "run0.h5").stat().st_mtime_ns
    kept = process_campaign(small[:2], out, ProcessingParameters(bin_rpm=50.0), client=client)
    assert set(_statuses(kept).values()) == {"failed"}
    assert all("other parameters" in r.error and "--force" in r.error for r in kept.runs)
    assert (out / "run0.h5").stat().st_mtime_ns == stamp  # untouched
    changed = process_campaign(
        small[:2], out, ProcessingParameters(bin_rpm=50.0), client=client, force=True
    )
    assert set(_statuses(changed).values()) == {"processed"}
    assert read_results(out / "run0.h5").parameters["bin_rpm"] == 50.0
    assert (out / "run0.h5").stat().st_mtime_ns != stamp
    # run1's results where run0's belong: another input, refused without force
    (out / "run0.h5").write_bytes((out / "run1.h5").read_bytes())
    parameters = ProcessingParameters(bin_rpm=50.0)
    refused = process_campaign(small[:2], out, parameters, client=client)
    assert _statuses(refused) == {"run0": "failed", "run1": "skipped"}
    (error,) = [r.error for r in refused.failed]
    assert "another input" in error and str(out / "run0.h5") in error and "--force" in error
    forced = process_campaign(small[:2], out, parameters, client=client, force=True)
    assert _statuses(forced) == {"run0": "processed", "run1": "skipped"}


def test_a_folders_runs_leave_out_results_files(small, tmp_path):
    folder = small[0].parent
    assert campaign_runs(folder) == sorted(small)
    results = tmp_path / "runs"
    results.mkdir()
    write_results(process_run(small[0]), results / "processed.h5")
    with pytest.raises(RunFileError, match="no run files") as caught:
        campaign_runs(results)
    assert str(results) in str(caught.value)


def test_tags_select_runs(tmp_path):
    hot = write_run(tmp_path / "hot.h5", tags=("gear3", "torque=150Nm"))
    cold = write_run(tmp_path / "cold.h5", tags=("gear2",))
    assert tagged_runs([hot, cold], ["torque"]) == [hot]
    assert tagged_runs([hot, cold], []) == [hot, cold]


def test_a_run_given_twice_is_one_and_names_alike_are_told_apart(small, tmp_path):
    other = tmp_path / "day2"
    other.mkdir()
    twin = other / small[0].name
    twin.write_bytes(small[0].read_bytes())
    relative = os.path.relpath(small[0], Path.cwd())
    plan = plan_campaign([small[0], relative, twin, small[1]], tmp_path / "out")
    assert [p.name for p in plan] == [f"{small[0].parent.name}-run0", "day2-run0", "run1"]
    assert all(p.run_path.is_absolute() and p.results_path.parent == tmp_path / "out"
               for p in plan)  # fmt: skip


def test_inputs_are_checked_before_any_cluster_starts(small, tmp_path):
    with pytest.raises(RunFileError, match="not found") as caught:
        process_campaign([small[0], tmp_path / "nope.h5"], tmp_path / "out", workers=1)
    assert str(tmp_path / "nope.h5") in str(caught.value)
    (tmp_path / "file").write_text("")
    with pytest.raises(RunFileError, match="is a file"):
        process_campaign(small, tmp_path / "file", workers=1)
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    if os.geteuid() != 0:  # root writes anywhere
        with pytest.raises(RunFileError, match="cannot write the output folder"):
            process_campaign(small, locked / "out", workers=1)
    with pytest.raises(ConfigError, match="not both"):
        process_campaign(small, tmp_path / "out", workers=1, client=object())
