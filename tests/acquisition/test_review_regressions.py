"""Regression tests for problems found in review of the run file foundation."""

from __future__ import annotations

import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import torsionlab.acquisition.runfile.inspection as inspection
from torsionlab.acquisition.blocks import EdgeBlock
from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.appendtable import AppendTable, Column, _encode_chunk
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter, partial_path
from torsionlab.errors import RunFileError


def test_incompressible_chunks_are_stored_raw_with_their_mask():
    chunk = np.random.default_rng(0).standard_normal(64)
    data, mask = _encode_chunk(chunk, 1, skip_mask=3)
    assert (data, mask) == (chunk.tobytes(), 3)
    smooth = np.zeros(64)
    data, mask = _encode_chunk(smooth, 1, skip_mask=3)
    assert mask == 0 and len(data) < smooth.nbytes


@pytest.mark.parametrize("level", [1, 9, None])
def test_rewritten_chunks_read_back_for_any_data(tmp_path, level):
    """Open chunks written raw, then rewritten compressed (or raw), read back identically."""
    rng = np.random.default_rng(42)
    path = tmp_path / "t.h5"
    written = {}
    with h5py.File(path, "w", libver="latest") as f:
        tables = {}
        for k in range(60):
            columns = {"x": Column(np.dtype("f8"), "1"), "b": Column(np.dtype("u1"), "1", (5,))}
            tables[k] = AppendTable(
                f.create_group(str(k)), columns, rate_hint=1.0, compression_level=level
            )
            written[k] = ([], [])
        f.swmr_mode = True
        for _ in range(4):
            for k, table in tables.items():
                n = int(rng.integers(1, 50))
                x = rng.standard_normal(n) if k % 2 else np.round(rng.standard_normal(n), 1)
                b = rng.integers(0, 256, (n, 5), dtype=np.uint8)
                table.append({"x": x, "b": b})
                written[k][0].append(x)
                written[k][1].append(b)
                table.flush()
        for table in tables.values():
            table.flush(final=True)
    with h5py.File(path, "r") as f:
        for k, (xs, bs) in written.items():
            np.testing.assert_array_equal(f[str(k)]["x"][:], np.concatenate(xs))
            np.testing.assert_array_equal(f[str(k)]["b"][:], np.concatenate(bs))


def test_a_rejected_block_leaves_no_segment(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, [SampledChannel(name="acc", fs=1000.0, unit="g", dtype="int16")]) as w:
        w.append_samples("acc", 0.0, np.zeros(1000, np.int16))
        with pytest.raises(ValueError, match="cannot be stored"):
            w.append_samples("acc", 5.0, np.zeros(1000, complex))
        w.append_samples("acc", 1.0, np.ones(1000, np.int16))
    with open_run(path) as run:
        assert run.sampled["acc"].segment_table()[0].tolist() == [0]
    assert inspect_run(path).all_problems == []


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


def test_close_publishes_while_a_reader_holds_the_file(tmp_path):
    path = tmp_path / "run.h5"
    writer = RunWriter(path, [SampledChannel(name="acc", fs=100.0, unit="g")])
    writer.append_samples("acc", 0.0, np.arange(50.0))
    writer.flush()
    script = (
        "import sys, time; from torsionlab.acquisition.runfile.reader import open_run\n"
        "run = open_run(sys.argv[1]); print('open', flush=True); time.sleep(3); run.close()\n"
    )
    reader = subprocess.Popen(
        [sys.executable, "-c", script, str(partial_path(path))], stdout=subprocess.PIPE, text=True
    )
    try:
        assert reader.stdout is not None and reader.stdout.readline().strip() == "open"
        writer.close()
        assert reader.poll() is None  # the reader still holds the file
    finally:
        reader.wait(timeout=30)
    with open_run(path) as run:
        assert run.metadata.finalized and run.sampled["acc"].n_samples == 50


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


def test_a_gap_near_a_chunk_boundary_is_counted_once(tmp_path, monkeypatch):
    monkeypatch.setattr(inspection, "_CHUNK", 64)
    edges = np.arange(1000) * 1e-3
    edges[60:] += 1.0  # a 1 s dropout 4 edges before the first chunk boundary
    path = tmp_path / "run.h5"
    with RunWriter(path, [EncoderChannel(name="enc", ppr=20)]) as w:
        w.append_edges("enc", edges)
    (problem,) = inspect_run(path).channel("enc").problems
    assert problem.startswith("1 gaps in the edge stream")


def test_edge_blocks_must_share_the_encoder_clock(tmp_path):
    with RunWriter(tmp_path / "r.h5", [EncoderChannel(name="e", ppr=1, timebase_hz=1e6)]) as w:
        with pytest.raises(ValueError, match="differs from encoder e"):
            w.write(EdgeBlock("e", np.array([1, 2]), timebase_hz=1e6, tick_offset=5))
        with pytest.raises(ValueError, match="differs from encoder e"):
            w.write(EdgeBlock("e", np.array([1.0])))
        w.write(EdgeBlock("e", np.array([1, 2]), timebase_hz=1e6))


def test_scalars_are_refused(tmp_path):
    writer = RunWriter(tmp_path / "r.h5", [EncoderChannel(name="e", ppr=1)])
    with writer, pytest.raises(ValueError, match="must be 1-D"):
        writer.append_edges("e", np.float64(1.0))


def test_a_failing_background_flush_is_reported(tmp_path, monkeypatch):
    writer = RunWriter(tmp_path / "r.h5", [EncoderChannel(name="e", ppr=1)], flush_interval=0.05)
    table = writer._edges["e"]

    def broken(**_: object) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(table, "flush", broken)
    writer.append_edges("e", np.array([0.1]))
    deadline = time.monotonic() + 10
    while writer._flush_error is None and time.monotonic() < deadline:
        time.sleep(0.01)
    with pytest.raises(RunFileError, match="writing to disk failed: disk full"):
        writer.append_edges("e", np.array([0.2]))
    with pytest.raises(RunFileError, match="disk full"):
        writer.close()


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
