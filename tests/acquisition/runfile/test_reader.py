"""open_run: files that are not run files, or damaged ones, are one error naming the file;
time slices and chunk iteration; channels without data; segments past the committed
samples; older files without an accelerometer's radius and axis."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter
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


def test_time_slices_and_chunk_iteration(synthetic_run):
    with open_run(synthetic_run) as run:
        acc = run.sampled["acc_gearbox"]
        whole = acc.read().samples
        block = acc.read(1.0, 2.5)
        fs = acc.spec.fs
        assert block.t0 == pytest.approx(1.0)
        np.testing.assert_array_equal(block.samples, whole[int(1.0 * fs) : int(2.5 * fs)])
        chunks = list(acc.iter_chunks(10_000))
        assert max(c.samples.size for c in chunks) == 10_000
        np.testing.assert_array_equal(np.concatenate([c.samples for c in chunks]), whole)
        np.testing.assert_allclose([c.t0 for c in chunks], np.arange(len(chunks)) * 10_000 / fs)

        enc = run.encoders["enc_input"]
        edges = enc.read()
        piece = enc.read(1.234, 3.21)
        np.testing.assert_array_equal(piece, edges[(edges >= 1.234) & (edges < 3.21)])
        np.testing.assert_array_equal(np.concatenate(list(enc.iter_chunks(1000))), edges)

        bus = run.can["can0"]
        frames = bus.frames()
        window = bus.read_frames(0.5, 0.75)
        mask = (frames["timestamp"] >= 0.5) & (frames["timestamp"] < 0.75)
        np.testing.assert_array_equal(window, frames[mask])
        np.testing.assert_array_equal(np.concatenate(list(bus.iter_chunks(33))), frames)


def test_the_run_file_keeps_them_and_older_files_open(tmp_path):
    specs = [
        SampledChannel(
            name="acc_t",
            fs=100.0,
            unit="m/s^2",
            quantity="acceleration",
            station="gearbox",
            radius=0.05,
        ),
        SampledChannel(name="acc_z", fs=100.0, unit="m/s^2", quantity="acceleration", axis="z"),
    ]
    path = tmp_path / "run.h5"
    with RunWriter(path, specs) as writer:
        for spec in specs:
            writer.append_samples(spec.name, 0.0, np.zeros(100))
    with open_run(path) as run:
        assert run.sampled["acc_t"].spec == specs[0]
        assert (run.sampled["acc_z"].spec.radius, run.sampled["acc_z"].spec.axis) == (None, "z")
    with h5py.File(path, "r+") as f:  # as a writer without the keys left it
        for name in ("acc_t", "acc_z"):
            attrs = f[f"channels/{name}"].attrs
            for key in ("radius", "axis"):
                if key in attrs:
                    del attrs[key]
    with open_run(path) as run:
        old = run.sampled["acc_t"].spec
        assert (old.radius, old.axis, old.quantity) == (None, "", "acceleration")


def test_segments_past_the_committed_samples_are_ignored(tmp_path):
    """As after a writer killed between committing a segment and its samples."""
    path = tmp_path / "run.h5"
    with RunWriter(path, [SampledChannel(name="acc", fs=100.0, unit="g")]) as w:
        w.append_samples("acc", 0.0, np.arange(100.0))
        w.append_samples("acc", 10.0, np.arange(100.0))
    with h5py.File(path, "r+") as f:
        f["channels/acc/rows"][()] = 100
    with open_run(path) as run:
        acc = run.sampled["acc"]
        assert [b.samples.size for b in acc.segments()] == [100]
        assert acc.read().t0 == 0.0 and len(list(acc.iter_chunks(30))) == 4
    summary = inspect_run(path).channel("acc")
    assert summary.problems == [] and summary.t_end == pytest.approx(1.0)


def test_a_channel_without_data(tmp_path):
    path = tmp_path / "run.h5"
    specs = [SampledChannel(name="acc", fs=100.0, unit="g"), EncoderChannel(name="enc", ppr=60)]
    RunWriter(path, specs).close()
    with open_run(path) as run:
        assert run.sampled["acc"].segments() == [] and list(run.sampled["acc"].iter_chunks()) == []
        assert run.sampled["acc"].read().samples.size == 0
        assert run.encoders["enc"].read(0.0, 1.0).size == 0
    summary = inspect_run(path)
    assert summary.channel("acc").count == 0 and summary.channel("acc").t_start is None
    assert summary.all_problems == []


@pytest.mark.parametrize(
    ("t0", "fs"), [(0.0, 51200.0), (1234.5678, 44100.0), (-3.3, 3.0), (1e5, 25600.0)]
)
def test_time_slices_on_exact_sample_times(tmp_path, t0, fs):
    path = tmp_path / "run.h5"
    n = 20000
    with RunWriter(path, [SampledChannel(name="x", fs=fs, unit="V", dtype="float64")]) as w:
        w.append_samples("x", t0, np.arange(float(n)))
    with open_run(path) as run:
        x = run.sampled["x"]
        for k in range(0, n - 10, 997):
            block = x.read(t0 + k / fs, t0 + (k + 10) / fs)
            assert block.samples[0] == k and block.samples.size == 10, k


@pytest.mark.parametrize(
    "member",
    [
        "channels/acc/rows",
        "channels/acc/segments",
        "channels/acc/counters",
        "events",
        "finished_utc",
    ],
)
def test_damaged_structure_is_a_corrupt_run_file(tmp_path, member):
    path = tmp_path / "run.h5"
    with RunWriter(path, [SampledChannel(name="acc", fs=100.0, unit="g")]) as w:
        w.append_samples("acc", 0.0, np.arange(10.0))
    with h5py.File(path, "r+") as f:
        del f[member]
    with pytest.raises(RunFileError, match="corrupt run file"):
        inspect_run(path)


def test_labels_that_are_not_utf8_are_still_read(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, []) as w:
        w.add_event(1.0, "ok")
    with h5py.File(path, "r+") as f:
        f["events/label"][0] = b"\xff\xfe"
    with open_run(path) as run:
        assert run.events()[1] == ["\ufffd\ufffd"]
