"""open_run tells every kind of wrong file apart, with one clear message each."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import RunFileError


def test_missing_file(tmp_path):
    with pytest.raises(RunFileError, match="file not found") as info:
        open_run(tmp_path / "absent.h5")
    assert info.value.where == str(tmp_path / "absent.h5")


def test_directory(tmp_path):
    with pytest.raises(RunFileError, match="is a directory"):
        open_run(tmp_path)


@pytest.mark.parametrize("content", [b"", b"time,value\n0,1\n", b"\x89PNG\r\n\x1a\n" + bytes(100)])
def test_not_hdf5(tmp_path, content):
    path = tmp_path / "run.h5"
    path.write_bytes(content)
    with pytest.raises(RunFileError, match=r"^not an HDF5 file"):
        open_run(path)


def test_truncated(tmp_path, synthetic_run):
    path = tmp_path / "cut.h5"
    data = synthetic_run.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFileError, match=r"^truncated HDF5 file: \d+ of \d+ bytes present"):
        open_run(path)


def test_corrupt_superblock(tmp_path, synthetic_run):
    path = tmp_path / "corrupt.h5"
    data = bytearray(synthetic_run.read_bytes())
    data[8:48] = bytes(40)
    path.write_bytes(bytes(data))
    with pytest.raises(RunFileError, match=r"^(corrupt|truncated) HDF5 file"):
        open_run(path)


def test_foreign_hdf5(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
    with pytest.raises(RunFileError, match="another program"):
        open_run(path)


def test_other_format_name(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "vendor-x"
    with pytest.raises(RunFileError, match="format 'vendor-x', not a torsionlab run file"):
        open_run(path)


def test_results_file(tmp_path):
    path = tmp_path / "results.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "torsionlab-results"
        f.attrs["format_version"] = 1
    with pytest.raises(RunFileError, match="results file, not a run file"):
        open_run(path)


@pytest.mark.parametrize(
    ("version", "message"), [(2, "newer than this torsionlab"), (0, "invalid"), ("1", "invalid")]
)
def test_format_versions(tmp_path, synthetic_run, version, message):
    path = tmp_path / "run.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = version
    with pytest.raises(RunFileError, match=message):
        open_run(path)


def test_missing_structure_is_reported_as_corrupt(tmp_path, synthetic_run):
    path = tmp_path / "run.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        del f["channels/acc_gearbox"].attrs["kind"]
    with pytest.raises(RunFileError, match="corrupt run file"):
        open_run(path)
