"""docs/tutorial.py runs as a script on the demo's files and prints the right facts."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import torsionlab

from support.paths import REPO

TUTORIAL = REPO / "docs" / "tutorial.py"
DEMO_FILES = ("run.h5", "results.h5", "results-50Nm.h5", "simulated.h5")
FIGURES = ("map.html", "overlay.html", "family.html")
#: The torsional resonances the virtual bench stands in for (the paper's bench), Hz.
PAPER_HZ = (35.0, 55.7, 88.3)


def run_tutorial(folder: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, str(TUTORIAL), str(folder)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )


@pytest.fixture(scope="module")
def tutorial_run(demo, tmp_path_factory):
    """The tutorial run twice on a copy of the session demo's files (never in its folder):
    the folder and both runs' outcomes."""
    folder = tmp_path_factory.mktemp("tutorial") / "demo"
    folder.mkdir()
    for name in DEMO_FILES:
        shutil.copy2(demo.out / name, folder / name)
    first = run_tutorial(folder, folder.parent)
    second = run_tutorial(folder, folder.parent)  # replaces what the first wrote
    return folder, first, second


def test_runs_cleanly_and_again_over_its_outputs(tutorial_run):
    _, first, second = tutorial_run
    for done in (first, second):
        assert done.returncode == 0, done.stderr
        assert "Warning" not in done.stderr
        assert done.stderr == ""
    # the bench is seeded: a rerun prints the same, over the files of the first
    assert second.stdout == first.stdout


def test_writes_self_contained_figures_only_in_its_folder(tutorial_run):
    folder, _, _ = tutorial_run
    out = folder / "tutorial"
    for name in FIGURES:
        html = (out / name).read_text(encoding="utf-8")
        assert "plotly" in html.lower()
        assert "Plotly.newPlot" in html
        assert 'src="https://' not in html  # plotly.js inline: opens without a network
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURES)
    assert sorted(p.name for p in folder.iterdir()) == sorted([*DEMO_FILES, "tutorial"])


def test_prints_the_demo_runs_resonances(tutorial_run, demo):
    _, first, _ = tutorial_run
    peaks = torsionlab.read_results(demo.results_path).peaks()
    expected = peaks.query("channel == 'enc_rear_axle_input' and curve == 'rms' and sweep == -1")
    printed = _line(first.stdout, "resonances of enc_rear_axle_input (Hz): ")
    assert printed.split(", ") == [f"{f:.1f}" for f in expected["frequency_hz"]]
    # the virtual bench stands in for the paper's bench
    assert expected["frequency_hz"].to_numpy() == pytest.approx(PAPER_HZ, abs=1.5)


def test_prints_the_comparison_with_the_model(tutorial_run, demo):
    _, first, _ = tutorial_run
    measured = torsionlab.read_results(demo.results_path)
    simulated = torsionlab.read_results(demo.simulation.path)
    assert repr(torsionlab.compare(measured, simulated)) in first.stdout.splitlines()


def test_halving_the_torque_fluctuation_halves_the_resonances(tutorial_run):
    _, first, _ = tutorial_run
    line = _line(first.stdout, "amplitude ratio 50 N m / 100 N m at rear_axle_input: ")
    found = [(float(hz), float(ratio)) for hz, ratio in re.findall(r"([\d.]+) Hz ([\d.]+)", line)]
    assert [hz for hz, _ in found] == pytest.approx(PAPER_HZ[1:], abs=1.5)  # not the edge one
    assert [ratio for _, ratio in found] == pytest.approx([0.5, 0.5], abs=0.05)


@pytest.mark.parametrize("present", [(), ("run.h5",)])
def test_a_folder_without_the_demo_files_gives_one_line_and_exit_2(tmp_path, present):
    for name in present:
        (tmp_path / name).write_bytes(b"")
    done = run_tutorial(tmp_path, tmp_path)
    assert done.returncode == 2
    assert done.stdout == ""
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"error: {tmp_path} lacks the demo's ")
    listed = line.split(" lacks the demo's ")[1].split(" (")[0]
    assert listed.split(", ") == [name for name in DEMO_FILES if name not in present]
    assert "torsionlab demo --out" in line
    assert not (tmp_path / "tutorial").exists()


def _line(stdout: str, start: str) -> str:
    """The rest of the printed line that begins with ``start``."""
    (found,) = [line[len(start) :] for line in stdout.splitlines() if line.startswith(start)]
    return found
