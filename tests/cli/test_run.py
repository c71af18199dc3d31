"""`torsionlab inspect` and `torsionlab import`'s own work: the summary as a table and as
JSON, files that are not run files in one line; the import options, and a starter
configuration never written over an existing file or into a place it cannot be."""

from __future__ import annotations

import json
import os

import h5py
import pytest

from support.cli import assert_one_line_error, run_cli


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


def test_the_starter_config_is_never_overwritten_without_force(capsys, tmp_path, three_files):
    out = tmp_path / "bench.toml"
    out.write_text("precious")
    args = ["import", str(three_files[3]), "--starter-config", str(out)]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "output exists; use --force", "bench.toml")
    assert out.read_text() == "precious"
    code, stdout, err = run_cli(capsys, *args, "--force")
    assert code == 0, err
    assert "[[sensor]]" in out.read_text() and "check the lines marked CHECK" in stdout
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".bench.toml")] == []


def test_a_failed_starter_config_leaves_nothing(capsys, tmp_path, three_files):
    out = tmp_path / "bench.toml"
    code, _, err = run_cli(capsys, "import", str(three_files[0]), "--starter-config", str(out))
    assert_one_line_error(code, err, "has no sample rate in the file", "--fs")
    assert list(tmp_path.glob("*bench.toml*")) == []


@pytest.mark.parametrize(
    ("extra", "fragments"),
    [
        ([], ("--config is required to import (or --list, --starter-config)",)),
        (["--config", "x.toml"], ("--out is required",)),
        (["--list", "--out", "r.h5"], ("only read the files",)),
        (["--list", "--fs", "-5"], ("must be a positive sample rate in Hz, got -5.0", "--fs")),
    ],
)
def test_option_errors_are_one_line(capsys, three_files, extra, fragments):
    code, _, err = run_cli(capsys, "import", str(three_files[3]), *extra)
    assert_one_line_error(code, err, *fragments)


def test_an_output_that_cannot_be_written_is_named(capsys, tmp_path, three_files):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where a folder should be")
    out = blocker / "bench.toml"
    args = ["import", str(three_files[3]), "--starter-config", str(out)]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(
        code, err, f"error: cannot write the output: {blocker} is a file, not a folder ({out})"
    )
    assert "Error" not in err.replace("error:", "")  # no exception class
    assert blocker.read_text() == "a file where a folder should be"


def test_an_output_in_a_read_only_file_system(capsys, three_files):
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc (Linux)")
    args = ["import", str(three_files[3]), "--starter-config", "/proc/x.toml"]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "error: cannot write the output: ", "(/proc/x.toml)")
