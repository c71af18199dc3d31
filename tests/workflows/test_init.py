"""Workflows: the demo end to end as a library call, and the model sweep's checks."""

from __future__ import annotations

import json

import numpy as np
import pytest

from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ModelError, RunFileError
from torsionlab.model.description import load_driveline
from torsionlab.processing.results import read_results
from torsionlab.workflows import run_demo, simulate_sweep


def test_run_demo_writes_every_file_and_compares(demo_run):
    """The whole pipeline (the model sweep coarse): files, comparison, steps, refusal."""
    result, steps = demo_run
    out = result.out
    assert result.out == out
    assert result.run_path == out / "run.h5" and result.results_path == out / "results.h5"
    assert result.simulation.path == out / "simulated.h5"
    assert (
        result.comparison_path == out / "comparison" and result.report_path == out / "report.html"
    )
    for path in (result.run_path, result.results_path, result.simulation.path):
        assert path.stat().st_size > 0

    # the further runs: the bench at 50 and 150 N m of torque fluctuation, stored as recorded
    assert [p.name for p in result.family_paths] == ["results-50Nm.h5", "results-150Nm.h5"]
    with open_run(out / "run-50Nm.h5") as run:
        assert "torque_amplitude = 50.0" in run.metadata.info.bench_config
        assert "realtime = false" in run.metadata.info.bench_config
        assert "fluctuation 50 N m" in run.metadata.info.notes
    amplitude = {}
    for path in (result.results_path, *result.family_paths):
        curve = read_results(path).stations["acc_rear_axle"]
        amplitude[path.name] = max(p.amplitude for p in curve.peaks)
    assert amplitude["results-50Nm.h5"] / amplitude["results.h5"] == pytest.approx(0.5, rel=0.05)
    assert amplitude["results-150Nm.h5"] / amplitude["results.h5"] == pytest.approx(1.5, rel=0.05)
    assert result.report_path.stat().st_size > 100_000 and result.figures
    assert result.run_summary.metadata.finalized and result.run_summary.all_problems == []
    assert result.simulation.mode == "stepped" and result.simulation.points == 11

    # the comparison: the encoders' angles against the model's, errors as written
    assert result.comparison.modes, "no resonance matched"
    written = json.loads((out / "comparison" / "compare.json").read_text())
    assert written == json.loads(json.dumps(result.comparison.summary()))
    for mode in result.comparison.modes:
        assert mode.quantity == "angle" and abs(mode.error_pct) < 15
    assert len(result.comparison.not_comparable) == 5  # the accelerometers: no radius or axis
    assert read_results(result.results_path).stations  # the results file reads back

    assert list(result.timings_s) == ["record", "process", "family", "simulate", "compare",
                                      "report"]  # fmt: skip
    assert all(s > 0 for s in result.timings_s.values())
    # its progress: six stages, each saying what it does, with their work as parts
    stages = list(dict.fromkeys(e.detail for e in steps if e.name == "demo"))
    assert len(stages) == 6 and stages[0].startswith("recording")
    assert steps[-1].name == "demo" and steps[-1].finished and steps[-1].done == 6
    parts = {e.name for e in steps if e.depth == 1}
    assert {"record: run.h5", "process: run.h5", "simulate: stepped sweep"} <= parts
    assert "report: sections" in parts

    with pytest.raises(RunFileError, match="output exists; use --force"):
        run_demo(out, sweep_step=250)


def test_run_demo_refuses_bad_arguments(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(RunFileError, match="must be a folder"):
        run_demo(blocker)
    for step in (0.0, float("nan"), 3000.0):
        with pytest.raises(ValueError, match="sweep_step"):
            run_demo(tmp_path / "demo", sweep_step=step)
    assert not (tmp_path / "demo").exists()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"rpm_grid": []}, "rpm_grid"),
        ({"rpm_grid": [1000.0, np.nan]}, "rpm_grid"),
        ({"rpm_grid": [2000.0, 1000.0]}, "rpm_grid"),
        ({"mode": "sideways"}, "mode"),
        ({"duration_s": 0.0}, "duration_s"),
        ({"spectrum_rpm": -1.0}, "spectrum_rpm"),
        ({"torque_amplitude": -1.0}, "torque_amplitude"),
        ({"rpm_grid": [1000.0, 1e9]}, "rpm_grid"),
        ({"rpm_grid": np.linspace(1000, 3500, 100_001)}, "rpm_grid"),
        ({"rpm_grid": [1000.0, 1000.01]}, "rpm_grid"),
        ({"duration_s": 1e7}, "duration_s"),
        ({"spectrum_rpm": 1e6}, "spectrum_rpm"),
        ({"torque_amplitude": 1e300}, "torque_amplitude"),
    ],
)
def test_simulate_sweep_refuses_bad_arguments(tmp_path, kwargs, message):
    """Each before anything is integrated or written, ``where`` naming the argument."""
    arguments = {"rpm_grid": [1600.0, 1700.0], **kwargs}
    out = tmp_path / "sim.h5"
    with pytest.raises(ValueError) as info:
        simulate_sweep(load_driveline("paper-2020"), out=out, **arguments)
    if message != "mode":
        assert isinstance(info.value, ModelError) and info.value.where == message
    assert message in str(info.value)
    assert not out.exists()


def test_simulate_sweep_torque_amplitude_needs_an_excitation(tmp_path):
    import dataclasses

    quiet = dataclasses.replace(load_driveline("paper-2020"), excitation=None)
    with pytest.raises(ModelError, match="no \\[excitation\\]"):
        simulate_sweep(quiet, [1600.0], tmp_path / "sim.h5", torque_amplitude=10.0)
