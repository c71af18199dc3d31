"""The command line: help, version, inspect, demo, root options, option checks, one-line errors."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

import torsionlab
from torsionlab.cli import main
from torsionlab.cli._common import parse_rpm

from support.cli import assert_one_line_error, run_cli


def test_help_lists_every_command(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0
    for name in ("inspect", "demo", "process", "modal", "simulate", "compare", "report", "view"):
        assert name in out


def test_no_arguments_shows_help(capsys):
    code, out, _ = run_cli(capsys)
    assert code == 0 and "inspect" in out


def test_version(capsys):
    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and out.strip() == f"torsionlab {torsionlab.__version__}"


def test_console_script_is_installed():
    exe = shutil.which("torsionlab", path=str(Path(sys.executable).parent))
    assert exe is not None
    result = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout.startswith("torsionlab ")


def test_inspect_table(capsys, synthetic_run):
    code, out, err = run_cli(capsys, "inspect", str(synthetic_run))
    assert code == 0, err
    for text in ("enc_input", "acc_gearbox", "can0/", ".InputSpeed", "no problems found", "v1"):
        assert text in out


def test_inspect_json(capsys, synthetic_run):
    code, out, _ = run_cli(capsys, "inspect", str(synthetic_run), "--json")
    assert code == 0
    summary = json.loads(out)
    channels = {c["name"]: c for c in summary["channels"]}
    assert channels["acc_gearbox"]["rate_hz"] == 12800.0
    assert channels["enc_input"]["input_rpm_max"] > 1990
    assert summary["metadata"]["finalized"] is True and summary["problems"] == []


def test_inspect_not_hdf5(capsys, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "not an HDF5 file", str(path))


def test_inspect_truncated(capsys, tmp_path, synthetic_run):
    path = tmp_path / "cut.h5"
    path.write_bytes(synthetic_run.read_bytes()[:5000])
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "truncated HDF5 file", str(path))


def test_inspect_foreign_hdf5(capsys, tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = [1, 2, 3]
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "another program", str(path))


def test_inspect_newer_version(capsys, tmp_path, synthetic_run):
    path = tmp_path / "new.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 7
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "version 7 is newer", str(path))


def test_inspect_missing_file_and_usage_errors(capsys, tmp_path):
    code, _, err = run_cli(capsys, "inspect", str(tmp_path / "none.h5"))
    assert_one_line_error(code, err, "file not found")
    code, _, err = run_cli(capsys, "inspect")
    assert_one_line_error(code, err, "Missing argument")
    code, _, err = run_cli(capsys, "inspect", "x.h5", "--colour")
    assert_one_line_error(code, err, "No such option")
    code, _, err = run_cli(capsys, "frobnicate")
    assert_one_line_error(code, err, "frobnicate")


def test_debug_shows_the_traceback(capsys, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    with pytest.raises(torsionlab.RunFileError):
        main(["--debug", "inspect", str(path)])


def test_demo_runs_the_whole_story(capsys, tmp_path):
    """Record, process, model sweep (coarse here), comparison; refuses to overwrite."""
    out_dir = tmp_path / "demo"
    code, out, err = run_cli(capsys, "demo", "--out", str(out_dir), "--sweep-step", "250")
    assert code == 0, err
    assert (out_dir / "run.h5").exists() and "no problems found" in out
    assert (out_dir / "simulated.h5").exists() and (out_dir / "comparison/compare.json").exists()
    assert "measured against model" in out and "Hz model:" in out
    assert (out_dir / "report.html").stat().st_size > 100_000 and "report:" in out
    code, _, err = run_cli(capsys, "demo", "--out", str(out_dir))
    assert_one_line_error(code, err, "output exists; use --force")
    code, _, err = run_cli(capsys, "demo", "-o", str(out_dir), "-f", "--sweep-step", "500")
    assert code == 0, err


def test_debug_after_the_command_shows_the_traceback(capsys, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    with pytest.raises(torsionlab.RunFileError):
        main(["inspect", str(path), "--debug"])
    with pytest.raises(torsionlab.RunFileError):
        main(["inspect", "--debug", str(path)])
    code, _, err = run_cli(capsys, "inspect", str(path))  # and nothing is left set
    assert_one_line_error(code, err, "not an HDF5 file")


def test_debug_after_the_command_shows_option_errors_too(tmp_path):
    with pytest.raises(torsionlab.TorsionlabError, match="--tolerance"):
        main(["compare", "a.h5", "b.h5", "--tolerance", "0", "--debug"])


def test_short_forms_of_out_and_force(capsys, tmp_path, synthetic_run):
    out = tmp_path / "results.h5"
    code, stdout, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out))
    assert code == 0, err
    assert out.exists() and f"results: {out}" in stdout
    code, _, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out))
    assert_one_line_error(code, err, "output exists; use --force", str(out))
    code, _, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out), "-f")
    assert code == 0, err


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1000", "1 field, not 2"),
        ("1000:2000:10", "3 fields, not 2"),
        ("1000:nan", "HIGH must be a positive finite number"),
        ("inf:3000", "LOW must be a positive finite number"),
        ("-1000:3000", "LOW must be a positive finite number"),
        ("0:3000", "LOW must be a positive finite number"),
        ("fast:3000", "LOW 'fast' is not a number"),
        ("3000:1000", "LOW must be below HIGH"),
        ("1000:1000", "LOW must be below HIGH"),
    ],
)
def test_rpm_range_errors_name_the_option_and_the_fault(capsys, text, fragment):
    code, _, err = run_cli(capsys, "modal", "--rpm", text)
    assert_one_line_error(code, err, f"must be LOW:HIGH in rpm, got {text!r}: {fragment} (--rpm)")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1000:3500", "2 fields, not 3"),
        ("1000:3500:10:1", "4 fields, not 3"),
        ("1000:3500:0", "STEP must be a positive finite number"),
        ("1000:3500:nan", "STEP must be a positive finite number"),
        ("1000:inf:10", "STOP must be a positive finite number"),
        ("3500:1000:10", "START must be at most STOP"),
    ],
)
def test_rpm_grid_errors_name_the_option_and_the_fault(capsys, tmp_path, text, fragment):
    out = tmp_path / "sim.h5"
    code, _, err = run_cli(capsys, "simulate", "-o", str(out), "--rpm", text)
    assert_one_line_error(
        code, err, f"must be START:STOP:STEP in rpm, got {text!r}: {fragment} (--rpm)"
    )
    assert not out.exists()


def test_one_rpm_syntax():
    assert parse_rpm("1000:3500", ("LOW", "HIGH")) == (1000.0, 3500.0)
    assert parse_rpm(" 1e3 :1500:50", ("START", "STOP", "STEP")) == (1000.0, 1500.0, 50.0)
    assert parse_rpm("1500:1500:10", ("START", "STOP", "STEP")) == (1500.0, 1500.0, 10.0)
    with pytest.raises(torsionlab.TorsionlabError, match=r"\(--speeds\)$"):
        parse_rpm("1:2:3", ("LOW", "HIGH"), option="--speeds")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["acquire", "--config", "b.toml", "-o", "r.h5", "--duration", "nan"],
            "must be a positive number of seconds, got nan (--duration)",
        ),
        (
            ["acquire", "--config", "b.toml", "-o", "r.h5", "--flush-interval", "0"],
            "must be a positive number of seconds, got 0.0 (--flush-interval)",
        ),
        (
            ["import", "x.csv", "--list", "--fs", "inf"],
            "must be a positive sample rate in Hz, got inf (--fs)",
        ),
        (
            ["process", "r.h5", "-o", "p.h5", "--bin-rpm", "-25"],
            "must be a positive speed in rpm, got -25.0 (--bin-rpm)",
        ),
        (["process", "r.h5", "-o", "p.h5", "--order", "2,x"], "not a number: 'x' (--order)"),
        (
            ["process", "r.h5", "-o", "p.h5", "--order", "0.01"],
            "is below the order resolution of 8-revolution blocks (0.125) (--order)",
        ),
        (
            ["compare", "a.h5", "b.h5", "--tolerance", "100"],
            "must be in (0, 100) %, got 100.0 (--tolerance)",
        ),
        (
            ["compare", "a.h5", "b.h5", "--order", "-2"],
            "must be a positive order, got -2.0 (--order)",
        ),
        (
            ["report", "a.h5", "b.h5", "-o", "r.html", "--tolerance", "nan"],
            "must be in (0, 100) %, got nan (--tolerance)",
        ),
        (
            ["calibrate", "m.h5", "--params", "k1", "-o", "c.toml", "--min-mac", "-0.1"],
            "must be in [0, 1], got -0.1 (--min-mac)",
        ),
        (
            ["calibrate", "m.h5", "--params", " , ", "-o", "c.toml"],
            "name at least one shaft (--params)",
        ),
        (["demo", "--sweep-step", "3000"], "must be in (0, 2500] rpm, got 3000.0 (--sweep-step)"),
        (
            ["simulate", "-o", "s.h5", "--spectrum-rpm", "0"],
            "must be a positive speed in rpm, got 0.0 (--spectrum-rpm)",
        ),
        (
            ["simulate", "-o", "s.h5", "--duration", "-6"],
            "must be a positive number of seconds, got -6.0 (--duration)",
        ),
    ],
)
def test_option_values_are_checked_before_any_work(capsys, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, message)
    assert list(tmp_path.iterdir()) == []


def test_calibrate_reads_its_input_as_an_argument(capsys, tmp_path):
    missing = tmp_path / "measured.h5"
    code, _, err = run_cli(
        capsys, "calibrate", str(missing), "--params", "k1", "-o", str(tmp_path / "c.toml")
    )
    assert_one_line_error(code, err, str(missing))
    code, _, err = run_cli(capsys, "calibrate", "--params", "k1", "-o", str(tmp_path / "c.toml"))
    assert_one_line_error(code, err, "Missing argument 'MEASURED'")


def test_help_shows_square_brackets(capsys):
    code, out, _ = run_cli(capsys, "process", "--help")
    assert code == 0 and "[[gear]]" in out


def test_every_writing_command_takes_out_and_force_short_forms(capsys):
    for command in (
        "acquire",
        "import",
        "process",
        "simulate",
        "compare",
        "report",
        "calibrate",
        "demo",
    ):
        code, out, _ = run_cli(capsys, command, "--help")
        assert code == 0
        for short, long in (("-o", "--out"), ("-f", "--force")):
            assert re.search(rf"{long}\s+{short}\s", out), (command, long)


def test_shell_completion(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert "--install-completion" in out and "--show-completion" in out
    code, out, _ = run_cli(capsys, "--show-completion", "bash")
    assert code == 0 and "_TORSIONLAB_COMPLETE" in out
