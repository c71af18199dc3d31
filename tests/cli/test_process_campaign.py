"""``process RUN... --out DIR``: a campaign's lines, JSON summary, exit codes and one-line errors."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from torsionlab import cluster
from torsionlab.acquisition.synthetic import SyntheticRunUp, write_synthetic_run
from torsionlab.cluster import cluster_client

from support.cli import assert_one_line_error, run_cli
from support.runfolders import write_run


@pytest.fixture(scope="module")
def scheduler() -> Iterator[str]:
    """The address of a running local cluster of 2 workers (what --scheduler takes)."""
    with cluster_client(workers=2) as client:
        yield client.scheduler.address


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("runs")
    return [
        write_synthetic_run(folder / f"run{k}.h5", params=SyntheticRunUp(duration=4.0, seed=k))
        for k in range(2)
    ]


def _lines(text: str) -> list[str]:
    """The lines of a command's output, its progress lines (``campaign ...``) left out."""
    return [line for line in text.splitlines() if not line.startswith("campaign")]


def test_a_campaign_prints_a_line_per_run_and_exits_2_after_every_failure(
    capsys, scheduler, runs, tmp_path
):
    broken = tmp_path / "broken.h5"
    broken.write_bytes(runs[0].read_bytes()[:4000])
    foreign = tmp_path / "notes.h5"
    foreign.write_text("not HDF5")
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(
        capsys, "process", str(runs[0]), str(broken), str(runs[1]), str(foreign), "-o", str(out),
        "--scheduler", scheduler,
    )  # fmt: skip
    assert code == 2, stderr
    lines = _lines(stdout)
    assert sorted(line.split(":")[0] for line in lines[:4]) == [
        "failed", "failed", "processed", "processed"
    ]  # fmt: skip
    assert any(line.startswith(f"processed: {runs[0]} -> {out / 'run0.h5'} (") for line in lines)
    assert [line for line in lines if line.startswith("summary: ")] == [
        f"summary: {out / name}"
        for name in (
            "campaign-runs.csv", "campaign-runs.parquet", "campaign-resonances.csv",
            "campaign-resonances.parquet",
        )
    ]  # fmt: skip
    assert lines[-1].startswith("4 runs: 2 processed, 0 skipped, 2 failed")
    errors = _lines(stderr)
    assert len(errors) == 2 and all(line.startswith("error: ") for line in errors)
    assert str(broken) in errors[0] + errors[1] and str(foreign) in errors[0] + errors[1]


def test_json_summary_of_a_resumed_campaign(capsys, scheduler, runs, tmp_path):
    out = tmp_path / "out"
    args = ("process", "--runs", str(runs[0].parent), "-o", str(out), "--scheduler", scheduler)
    assert run_cli(capsys, *args)[0] == 0
    code, stdout, stderr = run_cli(capsys, *args, "--json")
    assert code == 0, stderr
    summary = json.loads(stdout)
    assert [r["status"] for r in summary["runs"]] == ["skipped", "skipped"]
    assert (summary["processed"], summary["skipped"], summary["failed"]) == (0, 2, 0)
    assert summary["folder"] == str(out) and len(summary["tables"]) == 4
    assert _lines(stderr)[-1].startswith("2 runs: 0 processed, 2 skipped, 0 failed")


def test_tag_selects_the_runs_of_a_folder(capsys, scheduler, tmp_path):
    write_run(tmp_path / "runs" / "hot.h5", tags=("gear3", "torque=150Nm"), rpm=(1000.0, 3000.0),
              duration=4.0)  # fmt: skip
    write_run(tmp_path / "runs" / "cold.h5", tags=("gear2",), duration=4.0)
    code, stdout, stderr = run_cli(
        capsys, "process", "--runs", str(tmp_path / "runs"), "--tag", "torque", "-o",
        str(tmp_path / "out"), "--scheduler", scheduler,
    )  # fmt: skip
    assert code == 0, stderr
    assert [line.split(" ")[1] for line in _lines(stdout)[:1]] == [str(tmp_path / "runs/hot.h5")]
    assert _lines(stdout)[-1].startswith("1 run: 1 processed")
    code, _, stderr = run_cli(
        capsys, "process", "--runs", str(tmp_path / "runs"), "--tag", "gear9", "-o",
        str(tmp_path / "out"), "--workers", "1",
    )  # fmt: skip
    assert_one_line_error(code, stderr, "no run is tagged gear9", "--tag")


def test_an_unreachable_scheduler_is_one_line_within_seconds(capsys, runs, tmp_path,
                                                             monkeypatch):  # fmt: skip
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)  # 10 s as shipped
    started = time.monotonic()
    code, _, stderr = run_cli(
        capsys, "process", str(runs[0]), "-o", str(tmp_path / "out"), "--scheduler",
        "tcp://127.0.0.1:9",
    )  # fmt: skip
    assert_one_line_error(code, stderr, "cannot reach the Dask scheduler", "tcp://127.0.0.1:9")
    assert time.monotonic() - started < 20


@pytest.mark.parametrize(
    ("extra", "fragments"),
    [
        (("--scheduler", "tcp://127.0.0.1:9", "--workers", "2"), ("--scheduler or --workers",)),
        (("--workers", "0"), ("positive integer", "--workers")),
        (("--recursive",), ("--runs",)),
    ],
)
def test_cluster_options_are_checked_first(capsys, runs, tmp_path, extra, fragments):
    started = time.monotonic()
    code, _, stderr = run_cli(
        capsys, "process", str(runs[0]), str(runs[1]), "-o", str(tmp_path / "out"), *extra
    )
    assert_one_line_error(code, stderr, *fragments)
    assert time.monotonic() - started < 5  # no cluster was started


def test_a_missing_run_is_named_before_any_cluster_starts(capsys, runs, tmp_path):
    started = time.monotonic()
    missing = tmp_path / "missing.h5"
    code, _, stderr = run_cli(
        capsys, "process", str(runs[0]), str(missing), "-o", str(tmp_path / "out"), "--workers", "2"
    )
    assert_one_line_error(code, stderr, "run file not found", str(missing))
    assert time.monotonic() - started < 5


def test_a_campaign_writes_a_folder_not_a_results_file(capsys, runs, tmp_path):
    code, _, stderr = run_cli(
        capsys, "process", str(runs[0]), str(runs[1]), "-o", str(tmp_path / "r.h5")
    )
    assert_one_line_error(code, stderr, "give a folder", "--out")
    code, _, stderr = run_cli(capsys, "process", "-o", str(tmp_path / "out"))
    assert_one_line_error(code, stderr, "give run files (RUN...) or a folder of runs (--runs DIR)")
