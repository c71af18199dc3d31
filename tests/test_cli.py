"""The command line: help, version, inspect, demo, reserved commands, and one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

import torsionlab
from torsionlab.cli import main


def run_cli(capsys, *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code: int, err: str, *fragments: str) -> None:
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ")
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in lines[0]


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
    for text in ("enc_input", "acc_gearbox", "can0/SPEED.InputSpeed", "no problems found", "v1"):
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
    code, _, err = run_cli(capsys, "demo", "--out", str(out_dir), "--force", "--sweep-step", "500")
    assert code == 0, err
