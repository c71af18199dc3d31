"""RunWriter: everything written reads back identical (values, dtypes, units, attributes);
appends refuse bad arguments with messages naming them; existing outputs are kept; a
reader may hold the file at close; a failing background flush is reported; a full disk
stops the writer at a flush with everything until it kept; an output another writer is
writing is refused, an import's leftover removed, a recording's kept."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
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
from torsionlab.acquisition.channels import CanBus, CanSignal, EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile import writer as writer_module
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import (
    METADATA_BYTES,
    DiskFullError,
    RunWriter,
    partial_path,
)
from torsionlab.errors import RunFileError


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


@pytest.fixture
def writer(tmp_path):
    specs = [
        SampledChannel(name="acc", fs=1000.0, unit="g"),
        EncoderChannel(name="ticks", ppr=60, timebase_hz=1e6),
        EncoderChannel(name="secs", ppr=60),
        CanBus(name="can", signals=(CanSignal(name="M.s", unit="rpm"),)),
    ]
    with RunWriter(tmp_path / "run.h5", specs) as w:
        yield w


class TestWriterValidation:
    def test_unknown_channel(self, writer):
        with pytest.raises(ValueError, match="'nope' is not declared"):
            writer.append_samples("nope", 0.0, np.zeros(3))

    def test_wrong_kind(self, writer):
        with pytest.raises(ValueError, match="'ticks' is a encoder channel, not SampledChannel"):
            writer.append_samples("ticks", 0.0, np.zeros(3))

    def test_samples_shape_and_type(self, writer):
        with pytest.raises(ValueError, match="must be 1-D"):
            writer.append_samples("acc", 0.0, np.zeros((3, 2)))
        with pytest.raises(ValueError, match="cannot be stored as float32"):
            writer.append_samples("acc", 0.0, np.array(["a"]))
        with pytest.raises(ValueError, match="t0=nan"):
            writer.append_samples("acc", float("nan"), np.zeros(3))

    def test_block_rate_must_match(self, writer):
        with pytest.raises(ValueError, match=r"fs=999\.0 differs"):
            writer.write(SampledBlock("acc", 0.0, 999.0, np.zeros(3)))

    def test_edge_types(self, writer):
        with pytest.raises(ValueError, match="integer counter ticks"):
            writer.append_edges("ticks", np.array([0.5]))
        with pytest.raises(ValueError, match="float seconds"):
            writer.append_edges("secs", np.array([1]))

    def test_frames(self, writer):
        with pytest.raises(ValueError, match="dlc=12; classic CAN allows 8"):
            writer.append_frames("can", make_frames([0.0], [1], [bytes(12)]))
        with pytest.raises(ValueError, match="FRAME_DTYPE"):
            writer.append_frames("can", np.zeros(3))

    def test_signals_events_counters(self, writer):
        with pytest.raises(ValueError, match=r"signal='M\.x' is not declared"):
            writer.append_signal("can", "M.x", np.zeros(1), np.zeros(1))
        with pytest.raises(ValueError, match="equal lengths"):
            writer.append_signal("can", "M.s", np.zeros(2), np.zeros(1))
        with pytest.raises(ValueError, match="exceeds 256"):
            writer.add_event(0.0, "x" * 257)
        with pytest.raises(ValueError, match="counter='lost' is not a counter of acc"):
            writer.count("acc", "lost")

    def test_closed_writer(self, writer):
        writer.close()
        with pytest.raises(RunFileError, match="closed"):
            writer.append_samples("acc", 0.0, np.zeros(3))
        writer.close()  # closing twice is harmless

    def test_duplicate_names(self, tmp_path):
        with pytest.raises(ValueError, match=r"\['x'\] are used more than once"):
            RunWriter(tmp_path / "r.h5", [EncoderChannel(name="x", ppr=1), CanBus(name="x")])
        assert not partial_path(tmp_path / "r.h5").exists()


class TestOutputSafety:
    def test_existing_output_is_kept_without_force(self, tmp_path):
        path = tmp_path / "run.h5"
        path.write_bytes(b"precious")
        with pytest.raises(RunFileError, match="output exists; use --force") as info:
            RunWriter(path, [])
        assert info.value.where == str(path)
        assert path.read_bytes() == b"precious"

    def test_force_replaces_only_at_clean_close(self, tmp_path):
        path = tmp_path / "run.h5"
        path.write_bytes(b"precious")
        writer = RunWriter(path, [SampledChannel(name="a", fs=10.0, unit="V")], force=True)
        writer.append_samples("a", 0.0, np.ones(5))
        assert path.read_bytes() == b"precious"  # the old file stands until the new one is done
        writer.close()
        with open_run(path) as run:
            assert run.sampled["a"].n_samples == 5

    def test_unfinished_recording_blocks_a_new_one(self, tmp_path):
        path = tmp_path / "run.h5"
        partial_path(path).write_bytes(b"crashed run")
        with pytest.raises(RunFileError, match="unfinished recording"):
            RunWriter(path, [])

    def test_error_inside_with_keeps_data_under_partial_name(self, tmp_path):
        path = tmp_path / "run.h5"
        with (
            pytest.raises(KeyboardInterrupt),
            RunWriter(path, [SampledChannel(name="a", fs=10.0, unit="V")]) as w,
        ):
            w.append_samples("a", 0.0, np.arange(7.0))
            raise KeyboardInterrupt
        assert not path.exists()
        with open_run(partial_path(path)) as run:
            assert not run.metadata.finalized and not run.recovered
            np.testing.assert_array_equal(run.sampled["a"].read().samples, np.arange(7.0))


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


# -- disk full ---------------------------------------------------------------------------------


class FakeDisk:
    """The free space ``shutil.disk_usage`` reports for every folder, set by the test."""

    def __init__(self, monkeypatch, free: int) -> None:
        self.free = free
        real = shutil.disk_usage
        monkeypatch.setattr(
            writer_module.shutil, "disk_usage", lambda folder: real(folder)._replace(free=self.free)
        )


def shrinking_disk_blocks(writer: RunWriter, disk: FakeDisk, *, shrink: int) -> int:
    """Blocks of 0.02 s (200 samples of 10 kHz, block k all k), each flushed, the disk
    shrinking by ``shrink`` bytes after each, until the writer stops; how many were appended."""
    for k in range(1000):
        writer.append_samples("acc", k * 0.02, np.full(200, float(k)))
        try:
            writer.flush()
        except DiskFullError:
            return k + 1
        disk.free -= shrink
    raise AssertionError("the writer never stopped")


ACC = SampledChannel(name="acc", fs=10_000.0, unit="g", dtype="float64")


class TestDiskFull:
    def test_the_writer_stops_at_a_flush_and_publishes_everything_until_it(
        self, tmp_path, monkeypatch
    ):
        disk = FakeDisk(monkeypatch, 3_000_000)
        path = tmp_path / "run.h5"
        writer = RunWriter(path, [ACC], margin_s=1.0, background_flush=False)
        n = shrinking_disk_blocks(writer, disk, shrink=50_000)
        assert 10 < n < 200
        full = writer.out_of_room
        assert full is not None and full.intact and full.limit == "disk"
        assert full.where == str(partial_path(path))
        assert full.kept == pytest.approx((0.0, n * 0.02)) and full.stopped_at == full.kept[1]
        assert "less than" in full.message and "1 s of data" in full.message
        # the margin: one second of data (80 kB at 10 kHz float64) and the room to close
        assert full.room < 80_000 + 2 * METADATA_BYTES + 200_000
        with pytest.raises(DiskFullError, match=r"disk full: .* left \(disk\)") as info:
            writer.append_samples("acc", n * 0.02, np.zeros(200))
        assert info.value.where == str(partial_path(path))
        assert writer.close() == path and not partial_path(path).exists()
        with open_run(path) as run:
            assert run.metadata.finalized
            samples = run.sampled["acc"].read().samples
            np.testing.assert_array_equal(samples, np.repeat(np.arange(n, dtype=float), 200))
            _, labels = run.events()
            assert labels == ["disk full (disk): recording stopped"]
        assert inspect_run(path).all_problems == []

    def test_a_flush_that_does_not_fit_is_not_made(self, tmp_path, monkeypatch):
        disk = FakeDisk(monkeypatch, 10_000_000)
        path = tmp_path / "run.h5"
        writer = RunWriter(path, [ACC], background_flush=False)
        writer.append_samples("acc", 0.0, np.ones(1000))
        writer.flush()
        writer.append_samples("acc", 0.1, np.ones(1000))
        disk.free = 400_000  # less than the flush and the close need
        with pytest.raises(DiskFullError, match="the data since the last flush need") as info:
            writer.flush()
        assert info.value.kept == (0.0, 0.1) and info.value.stopped_at == pytest.approx(0.2)
        assert 390_000 < info.value.room <= 400_000 and info.value.intact
        assert info.value.where == str(partial_path(path))
        assert writer.close() == path
        with open_run(path) as run:
            assert run.sampled["acc"].n_samples == 1000  # the first flush, not the second block

    def test_the_file_size_limit_counts_as_room(self, tmp_path, monkeypatch):
        FakeDisk(monkeypatch, 10**12)
        path = tmp_path / "run.h5"
        writer = RunWriter(path, [ACC], background_flush=False)
        limit = partial_path(path).stat().st_size + 200_000
        monkeypatch.setattr(writer_module.resource, "getrlimit", lambda _: (limit, limit))
        writer.append_samples("acc", 0.0, np.ones(1000))
        with pytest.raises(DiskFullError, match=r"left \(file size limit\)") as info:
            writer.flush()
        assert info.value.limit == "file size limit" and info.value.room <= 200_000
        assert info.value.where == str(partial_path(path))
        writer.discard()
        assert not partial_path(path).exists()

    def test_a_recording_is_refused_when_the_disk_cannot_hold_its_minimum(
        self, tmp_path, monkeypatch
    ):
        FakeDisk(monkeypatch, 1_000_000)
        path = tmp_path / "run.h5"
        with pytest.raises(DiskFullError, match="not enough room to record") as info:
            RunWriter(path, [ACC], min_record_s=10.0, margin_s=4.0)
        assert info.value.where == str(path)
        assert "10 s of this run's data (0.0803 MB/s) need" in info.value.message
        assert "0.98" in info.value.message and "MB left (disk)" in info.value.message
        assert not path.exists() and not partial_path(path).exists()

    def test_the_data_rate_is_what_the_declarations_imply(self, tmp_path):
        specs = [ACC, EncoderChannel(name="enc", ppr=60, timebase_hz=1e6)]
        with RunWriter(tmp_path / "run.h5", specs) as writer:
            # samples, segments (start, t0 once a second), edges at 6000 rpm, events
            assert writer.data_rate == 10_000 * 8 + 16 + 6000 * 8 + (8 + fmt.EVENT_LABEL_BYTES)

    @pytest.mark.skipif(sys.platform == "win32", reason="needs the POSIX file size limit")
    def test_a_write_that_fails_anyway_leaves_what_the_last_flush_wrote(self, tmp_path):
        """The room check fooled, the file size limit (a real one) hits a write: the file is
        let go as a kill leaves it, under its partial name, with every flushed block."""
        script = (
            "import json, resource, sys, numpy as np\n"
            "from torsionlab.acquisition.channels import SampledChannel\n"
            "from torsionlab.acquisition.runfile import writer as w\n"
            "w._room_left = lambda *a, **k: (10**12, 'disk')\n"
            "n = 2_000_000\n"
            "resource.setrlimit(resource.RLIMIT_FSIZE, (n, n))\n"
            "acc = SampledChannel(name='acc', fs=51200.0, unit='g', dtype='float64')\n"
            "writer = w.RunWriter(sys.argv[1], [acc], background_flush=False)\n"
            "rng = np.random.default_rng(0)\n"
            "k = 0\n"
            "try:\n"
            "    while True:\n"
            "        writer.append_samples('acc', k * 0.1, rng.normal(size=5120))\n"
            "        writer.flush()\n"
            "        k += 1\n"
            "except w.DiskFullError as e:\n"
            "    print(json.dumps([k, e.kept, e.intact, e.message, str(writer.close())]))\n"
        )
        path = tmp_path / "run.h5"
        done = subprocess.run(
            [sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 0, done.stderr
        flushed, kept, intact, message, closed = json.loads(done.stdout)
        assert flushed > 10 and not intact and "a write failed" in message
        assert kept == pytest.approx([0.0, flushed * 0.1])
        assert closed == str(partial_path(path)) and not path.exists()
        with open_run(partial_path(path)) as run:
            assert run.recovered and not run.metadata.finalized
            assert run.sampled["acc"].n_samples == flushed * 5120
            samples = run.sampled["acc"].read().samples
            expected = np.random.default_rng(0).normal(size=(flushed, 5120)).reshape(-1)
            np.testing.assert_array_equal(samples, expected)


# -- leftovers and concurrent writers ----------------------------------------------------------

HOLDER = (
    "import sys, time, numpy as np\n"
    "from torsionlab.acquisition.channels import SampledChannel\n"
    "from torsionlab.acquisition.runfile.writer import RunWriter\n"
    "w = RunWriter(sys.argv[1], [SampledChannel(name='a', fs=10.0, unit='V')], origin=sys.argv[2])\n"
    "w.append_samples('a', 0.0, np.arange(5.0))\n"
    "w.flush()\n"
    "print('ready', flush=True)\n"
    "time.sleep(60)\n"
)


@pytest.fixture
def holder(tmp_path):
    """Start a process writing ``run.h5`` (as ``origin``); its partial file while it runs."""
    children = []

    def start(origin: str) -> subprocess.Popen:
        child = subprocess.Popen(
            [sys.executable, "-c", HOLDER, str(tmp_path / "run.h5"), origin],
            stdout=subprocess.PIPE,
            text=True,
        )
        children.append(child)
        assert child.stdout is not None and child.stdout.readline().strip() == "ready"
        return child

    yield start
    for child in children:
        child.kill()
        child.wait(timeout=30)


class TestLeftovers:
    @pytest.mark.parametrize("origin", ["import", "recording"])
    def test_an_output_another_process_writes_is_refused_even_with_force(
        self, tmp_path, holder, origin
    ):
        holder(origin)
        for force in (False, True):
            with pytest.raises(
                RunFileError, match="another process is writing this output"
            ) as info:
                RunWriter(tmp_path / "run.h5", [], force=force)
            assert info.value.where == str(tmp_path / "run.h5")
        with open_run(partial_path(tmp_path / "run.h5")) as run:  # untouched
            assert run.sampled["a"].n_samples == 5

    def test_a_killed_imports_leftover_is_removed(self, tmp_path, holder):
        child = holder("import")
        child.kill()
        child.wait(timeout=30)
        with RunWriter(tmp_path / "run.h5", [], origin="import") as writer:
            assert writer.removed_leftover == partial_path(tmp_path / "run.h5")
        with open_run(tmp_path / "run.h5") as run:
            assert run.sampled == {}

    def test_a_killed_recordings_leftover_is_kept(self, tmp_path, holder):
        child = holder("recording")
        child.kill()
        child.wait(timeout=30)
        with pytest.raises(RunFileError, match="unfinished recording is in the way") as info:
            RunWriter(tmp_path / "run.h5", [], origin="import")
        assert info.value.where == str(partial_path(tmp_path / "run.h5"))
        with open_run(partial_path(tmp_path / "run.h5")) as run:
            assert run.sampled["a"].n_samples == 5

    def test_a_second_writer_in_the_same_process_is_refused(self, tmp_path):
        with RunWriter(tmp_path / "run.h5", [], origin="import") as first:
            with pytest.raises(RunFileError, match="another writer is writing this output") as info:
                RunWriter(tmp_path / "run.h5", [], origin="import", force=True)
            assert info.value.where == str(tmp_path / "run.h5")
            first.add_event(0.0, "still mine")
        with open_run(tmp_path / "run.h5") as run:
            assert run.events()[1] == ["still mine"]

    def test_the_origin_is_stored_and_checked(self, tmp_path):
        with RunWriter(tmp_path / "run.h5", [], origin="import"):
            pass
        with h5py.File(tmp_path / "run.h5", "r") as f:
            assert f.attrs["origin"] == "import"
        with pytest.raises(ValueError, match="origin='replay' must be one of recording, import"):
            RunWriter(tmp_path / "other.h5", [], origin="replay")

    def test_a_folder_is_never_replaced(self, tmp_path):
        (tmp_path / "run.h5").mkdir()
        with pytest.raises(RunFileError, match="the output is a folder") as info:
            RunWriter(tmp_path / "run.h5", [], force=True)
        assert info.value.where == str(tmp_path / "run.h5")
        partial_path(tmp_path / "out.h5").mkdir()
        with pytest.raises(RunFileError, match="the output is a folder") as info:
            RunWriter(tmp_path / "out.h5", [], force=True)
        assert info.value.where == str(partial_path(tmp_path / "out.h5"))
