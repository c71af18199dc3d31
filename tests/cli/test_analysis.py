"""`torsionlab process`, `compare` and `report`: a run file in, a results file and a JSON
summary out; the comparison's summary, files and listing; -o/-f and --help of process."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from torsionlab.acquisition.synthetic import (
    SyntheticRunUp,
    vibration_amplitude,
    write_synthetic_run,
)
from torsionlab.cli import app, main

from support.cli import assert_one_line_error, run_cli
from support.paths import DBC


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


def test_a_run_without_encoders_takes_the_can_speed(tmp_path, capsys):
    """The virtual bench's CAN speed (100 Hz, 0.25 rpm resolution) is the reference of a run with
    an accelerometer and no encoder; the 2nd-order resonances are still found."""
    config = tmp_path / "bench.toml"
    config.write_text(
        f"""
[[source]]
name = "bench"
type = "virtual"
duration = 30.0
realtime = false
modes = [{{ frequency_hz = 45.0, damping_ratio = 0.03 }}, {{ frequency_hz = 90.0, damping_ratio = 0.03 }}]
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "input"
fs = 10240.0
live = {{ source = "bench" }}
[[sensor]]
name = "can0"
kind = "can"
database = "{DBC.as_posix()}"
live = {{ source = "bench" }}
"""
    )
    run = tmp_path / "run.h5"
    assert main(["acquire", "--config", str(config), "--out", str(run)]) == 0, (
        capsys.readouterr().err
    )
    capsys.readouterr()
    code = main(["process", str(run), "--out", str(tmp_path / "results.h5"), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["reference"] == "can0/BENCH_SPEED.InputSpeed"
    assert any("CAN signal can0/BENCH_SPEED.InputSpeed" in w for w in summary["warnings"])
    found = sorted(p["frequency_hz"] for p in summary["peaks"] if not p["at_edge"])
    assert len(found) == 2
    # the acceleration response peaks a little above each mode (at f / sqrt(1 - 2 zeta^2))
    for f, mode in zip(found, (45.0, 90.0), strict=True):
        assert f == pytest.approx(mode, rel=0.02)
    with h5py.File(tmp_path / "results.h5") as f:
        order_map = f["stations/acc/rpm_order_map"]
        magnitude = order_map["magnitude"][:]
        orders = order_map["order"][:]
        assert magnitude.shape == (order_map["rpm"].shape[0], orders.size)
        # the 2nd order stands out of the map
        assert orders[np.argmax(magnitude.max(axis=0))] == pytest.approx(2.0)


def test_steady_speed_spectra_with_the_driveline_lines(tmp_path, capsys):
    """A steady 1500 rpm run through the paper's layout (1.35 gearbox, drive shaft with U-joints,
    10-tooth pinion): the fixed-speed spectrum of Fig. 6 with its lines at 50, 37.04 and
    185.19 Hz, and the 2nd order (50 Hz) as the strongest line of the torsional response."""
    config = tmp_path / "bench.toml"
    config.write_text(
        """
[[gear]]
input = "input"
output = "transmission_output"
ratio = 1.35
[[gear]]
input = "transmission_output"
output = "drive_shaft"
ratio = 1.0
u_joints = 3
[[gear]]
input = "drive_shaft"
output = "half_shaft"
ratio = 4.1
teeth = 10
[[source]]
name = "bench"
type = "virtual"
profile = "steady"
rpm = 1500
duration = 12.0
realtime = false
tooth_error_deg = 0.05
[[sensor]]
name = "enc"
kind = "encoder"
station = "transmission_output"
ppr = 60
timebase_hz = 80e6
live = { source = "bench" }
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "transmission_output"
fs = 5120.0
live = { source = "bench" }
"""
    )
    run = tmp_path / "run.h5"
    assert main(["acquire", "--config", str(config), "--out", str(run)]) == 0
    capsys.readouterr()
    out = tmp_path / "results.h5"
    assert main(["process", str(run), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    (steady,) = summary["steady"]
    assert steady["rpm"] == pytest.approx(1500.0, rel=1e-3)
    assert steady["t_stop"] - steady["t_start"] > 8.0
    lines = {line["label"]: line["frequency_hz"] for line in steady["lines"]}
    assert lines["order 2"] == pytest.approx(50.0, rel=1e-3)
    assert lines["U-joint 2x drive_shaft"] == pytest.approx(37.04, abs=0.01)
    assert lines["drive_shaft mesh"] == pytest.approx(185.19, abs=0.01)
    assert lines["drive_shaft mesh - U-joint 2x drive_shaft"] == pytest.approx(148.15, abs=0.01)
    assert steady["strongest_hz"]["enc"] == pytest.approx(50.0, abs=0.5)
    assert steady["strongest_hz"]["acc"] == pytest.approx(50.0, abs=0.5)
    with h5py.File(out) as f:
        group = f["steady/0"]
        assert group.attrs["scaling"] == "peak" and group["line_hz"].attrs["unit"] == "Hz"
        assert json.loads(group.attrs["line_labels"])[0] == "U-joint 2x drive_shaft"
        spectrum = group["enc"]
        assert spectrum["amplitude"].attrs["unit"] == "rad"
        f_hz, amplitude = spectrum["f_hz"][:], spectrum["amplitude"][:]
        assert f_hz[1] - f_hz[0] == pytest.approx(0.5, rel=1e-3)
        # the station's 2nd-order amplitude: far below resonance, the static amplitude seen at the
        # transmission output (the virtual bench's stand-in modes); finite and positive
        line = amplitude[np.argmin(np.abs(f_hz - 50.0))]
        assert line > 10 * np.median(amplitude)
        # the wheel's spacing errors (0.05 degree) compensated: nothing left at the shaft's own
        # orders (a misaligned compensation doubled them instead; review finding)
        shaft_hz = 1500 / 60 / 1.35
        for k in (1, 3, 5):
            near = np.abs(f_hz - k * shaft_hz) < 0.6
            assert amplitude[near].max() < 0.02 * line


def test_short_forms_of_out_and_force(capsys, tmp_path, synthetic_run):
    out = tmp_path / "results.h5"
    code, stdout, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out))
    assert code == 0, err
    assert out.exists() and f"results: {out}" in stdout
    code, _, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out))
    assert_one_line_error(code, err, "output exists; use --force", str(out))
    code, _, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out), "-f")
    assert code == 0, err


def test_help_shows_square_brackets(capsys):
    code, out, _ = run_cli(capsys, "process", "--help")
    assert code == 0 and "[[gear]]" in out


def test_compare_command(pair, tmp_path, capsys):
    measured, simulated = pair
    out = tmp_path / "cmp"
    assert main(["compare", str(measured), str(simulated), "--json", "--out", str(out),
                 "--tolerance", "10"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["modes"]) == 3 and len(summary["unmatched"]) == 1
    assert set(summary["modes"][0]) >= {"measured_hz", "simulated_hz", "error_pct",
                                        "measured_rpm", "simulated_rpm", "amplitude_ratio"}  # fmt: skip
    assert summary["correlation"] == pytest.approx(summary["pairs"][0]["correlation"])
    assert summary["not_comparable"] == []
    assert json.loads((out / "compare.json").read_text())["modes"] == summary["modes"]
    text = (out / "overlay_enc_rear_axle_input.csv").read_text()
    assert text.startswith("rpm,measured_rad,simulated_rad\n")
    # outputs are not overwritten without --force
    assert main(["compare", str(measured), str(simulated), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["compare", str(measured), str(simulated), "--station", "nowhere"]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert main(["compare", str(measured), str(tmp_path / "missing.h5")]) == 2
    assert "not found" in capsys.readouterr().err


def test_compare_command_says_not_comparable(mixed):
    result = CliRunner().invoke(app, ["compare", *map(str, mixed), "--tolerance", "10"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    (support,) = [line for line in lines if "acc_support" in line]
    assert support.strip().startswith("not comparable: acc_support (acceleration, m/s^2):")
    assert "without radius" in support
    assert any(line.strip().startswith("compared acc_gearbox with") for line in lines)
    assert sum("not comparable" in line for line in lines) == 4
    # the --station filter keeps the listing for that station
    result = CliRunner().invoke(app, ["compare", *map(str, mixed), "--station", "drive_shaft"])
    assert result.exit_code == 0 and "not comparable: acc_support" in result.output


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--bin-rpm", "1e-9", "must be 0.1 ... 10000 rpm, got 1e-09 (--bin-rpm)"),
        ("--bin-rpm", "1e9", "must be 0.1 ... 10000 rpm, got 1e+09 (--bin-rpm)"),
        ("--order", "1e9", "must be in (0, 1000], got 1e+09 (--order)"),
        ("--order", "2,5000", "must be in (0, 1000], got 5000 (--order)"),
        ("--sweep-min-rpm", "1e9", "must be in (0, 100000], got 1e+09 (--sweep-min-rpm)"),
    ],
)
def test_process_refuses_options_beyond_the_limits(capsys, tmp_path, option, value, message):
    """docs/cli.md, "Limits": before the run is read (1e-9 rpm bins: 17 TiB of them)."""
    out = tmp_path / "results.h5"
    code, _, err = run_cli(
        capsys, "process", str(tmp_path / "run.h5"), "-o", str(out), option, value
    )
    assert_one_line_error(code, err, message)
    assert list(tmp_path.iterdir()) == []
