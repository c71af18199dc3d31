"""Everything written through RunWriter reads back identical: values, dtypes, units, attributes."""

from __future__ import annotations

import uuid

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import torsionlab
from torsionlab.acquisition.blocks import (
    FRAME_DTYPE,
    EdgeBlock,
    FrameBlock,
    SampledBlock,
    SignalBlock,
    make_frames,
)
from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter, partial_path


def fd_frames(t0: float, n: int) -> np.ndarray:
    """CAN FD frames with 64-byte payloads and every flag combination."""
    rng = np.random.default_rng(int(t0 * 1000))
    payloads = [rng.integers(0, 256, 64, dtype=np.uint8).tobytes() for _ in range(n)]
    payloads[0] = bytes(range(64))
    frames = make_frames(t0 + np.arange(n) * 1e-3, rng.integers(0, 2**29, n), payloads)
    for bit, flag in enumerate(fmt.FRAME_FLAG_BITS):
        frames[flag] = (np.arange(n) >> bit) & 1
    return frames


def write_every_kind(path, specs, info, *, level=1, n_blocks=12):
    """Write blocks of every kind; return what was written, per dataset."""
    written = {"acc_f32": [], "mic_f64": [], "tacho_i16": [], "enc_ticks": [], "enc_seconds": []}
    frames, classic, speed, torque = [], [], [], []
    with RunWriter(
        path, specs, info=info, compression_level=level, background_flush=False
    ) as writer:
        for b in range(n_blocks):
            t0 = b * 0.1
            acc = np.sin(np.arange(5120) + b).astype("float32")
            mic = np.cos(np.arange(4800) * 1e-3 + b)
            tacho = ((np.arange(10000) + b) % 7 * 1000).astype("int16")
            writer.write(SampledBlock("acc_f32", t0, 51200.0, acc))
            writer.append_samples("mic_f64", t0, mic)
            writer.append_samples("tacho_i16", t0, tacho)
            ticks = (np.arange(600) + 600 * b) * 13_333 + 2**40
            writer.write(EdgeBlock("enc_ticks", ticks, timebase_hz=80e6, tick_offset=-123))
            seconds = t0 + np.sort(np.random.default_rng(b).uniform(0, 0.1, 700))
            writer.append_edges("enc_seconds", seconds)
            block_frames = fd_frames(t0, 50)
            writer.write(FrameBlock("canfd", block_frames))
            classic_frames = make_frames(
                [t0, t0 + 0.05], [0x7FF, 0x100], [b"\x01" * 8, b""], is_rx=True
            )
            writer.append_frames("can_classic", classic_frames)
            t = t0 + np.arange(10) * 0.01
            writer.write(SignalBlock("canfd", "SPEED.InputSpeed", t, 1000.0 + t))
            writer.append_signal("canfd", "SPEED.Torque", t[:3], -np.arange(3.0))
            written["acc_f32"].append(acc)
            written["mic_f64"].append(mic)
            written["tacho_i16"].append(tacho)
            written["enc_ticks"].append(ticks)
            written["enc_seconds"].append(seconds)
            frames.append(block_frames)
            classic.append(classic_frames)
            speed.append((t, 1000.0 + t))
            torque.append((t[:3], -np.arange(3.0)))
            if b % 4 == 3:
                writer.flush()
        writer.add_event(0.25, "gear 3 ✓")
        writer.add_event(1.0, "")
        writer.count("canfd", "unknown_frames", 7)
        writer.count("enc_ticks", "dropped_edges")
        writer.count("enc_ticks", "dropped_edges", 2)
    expected = {k: np.concatenate(v) for k, v in written.items()}
    expected["canfd"] = np.concatenate(frames)
    expected["can_classic"] = np.concatenate(classic)
    expected["SPEED.InputSpeed"] = tuple(np.concatenate(x) for x in zip(*speed, strict=True))
    expected["SPEED.Torque"] = tuple(np.concatenate(x) for x in zip(*torque, strict=True))
    return expected


@pytest.mark.parametrize("level", [1, 9, None])
def test_every_kind_round_trips(tmp_path, every_kind, run_info, level):
    path = tmp_path / "run.h5"
    expected = write_every_kind(path, every_kind, run_info, level=level)
    assert not partial_path(path).exists()
    with open_run(path) as run:
        meta = run.metadata
        assert meta.finalized and not run.recovered
        assert meta.info == run_info
        assert meta.format_version == fmt.FORMAT_VERSION
        assert meta.software_version == torsionlab.__version__
        assert uuid.UUID(meta.run_id).version == 4
        assert meta.created_utc.endswith("Z") and meta.created_utc <= meta.finished_utc
        assert run.specs == every_kind

        for name in ("acc_f32", "mic_f64", "tacho_i16"):
            block = run.sampled[name].read()
            assert block.samples.dtype == np.dtype(run.sampled[name].spec.dtype)
            np.testing.assert_array_equal(block.samples, expected[name])
            assert block.t0 == 0.0 and block.fs == run.sampled[name].spec.fs
            assert run.sampled[name].samples.attrs["unit"] == run.sampled[name].spec.unit

        ticks = run.encoders["enc_ticks"]
        raw = ticks.raw()
        assert raw.dtype == np.int64 and ticks.edges.attrs["unit"] == "tick"
        np.testing.assert_array_equal(raw, expected["enc_ticks"])
        np.testing.assert_array_equal(ticks.read(), (expected["enc_ticks"] + 123) / 80e6)
        seconds = run.encoders["enc_seconds"]
        assert seconds.raw().dtype == np.float64 and seconds.edges.attrs["unit"] == "s"
        np.testing.assert_array_equal(seconds.read(), expected["enc_seconds"])

        fd = run.can["canfd"].frames()
        assert fd.dtype == FRAME_DTYPE
        np.testing.assert_array_equal(fd, expected["canfd"])
        assert bytes(fd["data"][0]) == bytes(range(64)) and fd["dlc"][0] == 64
        np.testing.assert_array_equal(run.can["can_classic"].frames(), expected["can_classic"])
        for signal in ("SPEED.InputSpeed", "SPEED.Torque"):
            t, values = run.can["canfd"].signal(signal)
            np.testing.assert_array_equal(t, expected[signal][0])
            np.testing.assert_array_equal(values, expected[signal][1])

        t, labels = run.events()
        np.testing.assert_array_equal(t, [0.25, 1.0])
        assert labels == ["gear 3 ✓", ""]
        counters = run.counters()
        assert counters["canfd"]["unknown_frames"] == 7
        assert counters["enc_ticks"] == {"dropped_edges": 3, "rejected_edges": 0}
        assert sum(counters["acc_f32"].values()) == 0


def test_every_dataset_has_a_unit_and_growing_ones_are_chunked_and_compressed(
    tmp_path, every_kind, run_info
):
    path = tmp_path / "run.h5"
    write_every_kind(path, every_kind, run_info, n_blocks=2)
    seen = []

    def check(name, item):
        if isinstance(item, h5py.Dataset):
            seen.append(name)
            assert "unit" in item.attrs, name
            if item.ndim and item.maxshape[0] is None:
                assert item.chunks is not None and item.compression == "gzip", name

    with h5py.File(path, "r") as f:
        f.visititems(check)
    assert "channels/acc_f32/samples" in seen and "can/canfd/frames/data" in seen


def test_file_attributes_follow_the_documented_layout(tmp_path, every_kind, run_info):
    path = tmp_path / "run.h5"
    write_every_kind(path, every_kind, run_info, n_blocks=1)
    with h5py.File(path, "r") as f:
        assert f.attrs["format"] == "torsionlab-run" and f.attrs["format_version"] == 1
        assert f["channels/enc_ticks"].attrs["kind"] == "encoder"
        assert f["channels/enc_ticks/edges"].attrs["timebase_hz"] == 80e6
        assert list(f["channels/enc_ticks"].attrs["missing_teeth"]) == [58, 59]
        assert f["can/canfd/frames/data"].shape[1] == 64
        assert f["can/can_classic/frames/data"].shape[1] == 8
        assert list(f["can/canfd/frames/flags"].attrs["bits"]) == [
            "is_extended", "is_remote", "is_error", "is_fd", "bitrate_switch",
            "error_state_indicator", "is_rx",
        ]  # fmt: skip


def test_gaps_and_overlaps_become_segments(tmp_path):
    spec = SampledChannel(name="acc", fs=1000.0, unit="g", dtype="float64")
    path = tmp_path / "run.h5"
    with RunWriter(path, [spec]) as writer:
        writer.append_samples("acc", 1.0, np.arange(100.0))
        writer.append_samples("acc", 1.1 + 0.0004, np.arange(100.0, 200.0))  # jitter: continues
        writer.append_samples("acc", 1.5, np.arange(200.0, 300.0))  # gap of 0.3 s
        writer.append_samples("acc", 1.55, np.arange(300.0, 400.0))  # overlap of 0.05 s
    with open_run(path) as run:
        reader = run.sampled["acc"]
        starts, t0s = reader.segment_table()
        np.testing.assert_array_equal(starts, [0, 200, 300])
        np.testing.assert_allclose(t0s, [1.0, 1.5, 1.55])
        blocks = reader.segments()
        assert [b.samples.size for b in blocks] == [200, 100, 100]
        np.testing.assert_array_equal(np.concatenate([b.samples for b in blocks]), np.arange(400.0))
        within = reader.read(1.05, 1.15)
        assert within.t0 == pytest.approx(1.05) and within.samples[0] == 50.0
        assert within.samples.size == 100
        with pytest.raises(torsionlab.RunFileError, match="gap"):
            reader.read(1.1, 1.6)
        assert [b.samples.size for b in reader.segments(1.1, 1.6)] == [100, 100, 50]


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


@settings(max_examples=25, deadline=None)
@given(
    sizes=st.lists(st.integers(0, 3000), min_size=1, max_size=15),
    flush_after=st.sets(st.integers(0, 14)),
)
def test_any_sequence_of_blocks_round_trips(tmp_path_factory, sizes, flush_after):
    path = tmp_path_factory.mktemp("prop") / "run.h5"
    spec = SampledChannel(name="x", fs=1000.0, unit="V", dtype="int32")
    enc = EncoderChannel(name="e", ppr=1)
    written, n = [], 0
    with RunWriter(path, [spec, enc], background_flush=False) as writer:
        for i, size in enumerate(sizes):
            block = np.arange(n, n + size, dtype=np.int32)
            writer.append_samples("x", n / 1000.0, block)
            writer.append_edges("e", block.astype(np.float64))
            written.append(block)
            n += size
            if i in flush_after:
                writer.flush()
    with open_run(path) as run:
        expected = np.concatenate(written)
        assert run.sampled["x"].n_samples == n
        if n:
            np.testing.assert_array_equal(run.sampled["x"].read().samples, expected)
            assert run.sampled["x"].segment_table()[0].tolist() == [0]
        np.testing.assert_array_equal(run.encoders["e"].read(), expected.astype(np.float64))
