"""`torsionlab process`: a run file in, a results file and a JSON summary out."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.synthetic import (
    SyntheticRunUp,
    vibration_amplitude,
    write_synthetic_run,
)
from torsionlab.cli import main


@pytest.fixture(scope="module")
def runup(tmp_path_factory):
    """10 s, 1000 -> 3500 rpm, one torsional mode at 60 Hz on the output shaft (2nd order)."""
    path = tmp_path_factory.mktemp("process") / "run.h5"
    return write_synthetic_run(path, params=SyntheticRunUp(duration=20.0, damping_ratio=0.03))


def test_process_finds_the_mode(runup, tmp_path, capsys):
    out = tmp_path / "results.h5"
    code = main(["process", str(runup), "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["reference"] == "enc_input"
    low, high = summary["rpm_range"]
    assert 1000 < low < 1100 and 3400 < high < 3500
    output = [p for p in summary["peaks"] if p["channel"] == "enc_output" and not p["at_edge"]]
    assert len(output) == 1
    (peak,) = output
    damping = 0.03
    expected_hz = 60.0 * np.sqrt(1 - 2 * damping**2)  # displacement peak of an SDOF mode
    assert peak["frequency_hz"] == pytest.approx(expected_hz, rel=0.005)
    assert peak["unit"] == "rad" and peak["damping_ratio"] == pytest.approx(damping, rel=0.2)
    with h5py.File(out, "r") as f:
        assert f.attrs["format"] == "torsionlab-results" and len(f.attrs["source_sha256"]) == 64
        rms = f["stations/enc_output/rms_vs_rpm"]
        assert rms["rms"].attrs["unit"] == "rad" and rms.attrs["bin_rpm"] == 25.0
        rpm, values = rms["rpm"][:], rms["rms"][:]
        params = SyntheticRunUp(duration=20.0, damping_ratio=0.03)
        # the output shaft's vibration, as seen at the output shaft (radians of that shaft)
        k = int(np.argmax(values))
        truth = vibration_amplitude(np.array([rpm[k]]), params)[0] / np.sqrt(2)
        assert values[k] == pytest.approx(truth, rel=0.03)


def test_process_refuses_bad_input(runup, tmp_path, capsys):
    out = tmp_path / "results.h5"
    out.write_bytes(b"old")
    assert main(["process", str(runup), "--out", str(out)]) == 2
    assert "output exists" in capsys.readouterr().err and out.read_bytes() == b"old"
    assert main(["process", str(runup), "--out", str(tmp_path / "r.h5"), "--order", "0"]) == 2
    assert "--order" in capsys.readouterr().err
    assert main(["process", str(out), "--out", str(tmp_path / "r2.h5")]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err
    results = tmp_path / "results2.h5"
    assert main(["process", str(runup), "--out", str(results)]) == 0
    capsys.readouterr()
    assert main(["inspect", str(results)]) == 2
    assert "results file, not a run file" in capsys.readouterr().err
