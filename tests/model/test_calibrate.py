"""Calibration recovers stiffness factors from a run simulated with them."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from torsionlab.cli import main
from torsionlab.model.calibrate import calibrate
from torsionlab.model.description import load_driveline
from torsionlab.model.output import write_sweep
from torsionlab.model.simulate import stepped_sweep
from torsionlab.processing.resultsfile import read_results

TRUE = {"k1": 1.2, "k11": 0.85}


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """A 'measurement': the full nonlinear stepped sweep of the paper's torsional model (gear
    bodies left out for speed) with k1 x 1.2 and k11 x 0.85, written as a results file."""
    paper = replace(load_driveline("paper-2020"), bodies=())
    truth = replace(
        paper,
        shafts=tuple(
            replace(s, stiffness=s.stiffness * TRUE.get(s.name, 1.0)) for s in paper.shafts
        ),
    )
    sweep = stepped_sweep(truth, np.arange(1000.0, 3500.0 + 1, 10.0))
    path = tmp_path_factory.mktemp("calibrate") / "measured.h5"
    write_sweep(sweep, truth, path)
    return paper, path


def test_two_stiffness_factors_are_recovered(measured):
    paper, path = measured
    result = calibrate(paper, read_results(path), ["k1", "k11"])
    for name, factor in TRUE.items():
        assert result.factors[name] == pytest.approx(factor, rel=0.02), name
    assert max(abs(e) for e in result.errors_after_pct) < 0.5
    assert max(abs(e) for e in result.errors_before_pct) > 3
    assert result.not_identifiable == []


def test_a_parameter_the_resonances_do_not_see_is_flagged(measured):
    """k5 (a 479e3 N m/rad transmission shaft between stiff neighbours) moves neither the
    58.9 nor the 110 Hz resonance: reported as not identifiable."""
    paper, path = measured
    result = calibrate(paper, read_results(path), ["k1", "k5"])
    assert "k5" in result.not_identifiable


def test_calibrate_command(measured, tmp_path, capsys):
    _, path = measured
    out = tmp_path / "calibrated.toml"
    code = main(["calibrate", "--measured", str(path), "--params", "k1,k11", "--out", str(out),
                 "--json"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert set(summary["factors"]) == {"k1", "k11"}
    text = out.read_text()
    assert text.startswith("# Calibrated by torsionlab calibrate")
    fitted = load_driveline(out)
    k1 = next(s for s in fitted.shafts if s.name == "k1").stiffness
    assert k1 == pytest.approx(10023.75 * summary["factors"]["k1"], rel=1e-6)
    assert main(["calibrate", "--measured", str(path), "--params", "k99", "--out",
                 str(tmp_path / "x.toml")]) == 2  # fmt: skip
    assert "no shaft called 'k99'" in capsys.readouterr().err
