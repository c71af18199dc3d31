"""Declarations and appends refuse bad arguments with messages naming them."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from torsionlab.acquisition.blocks import FRAME_DTYPE, EdgeBlock, SampledBlock, make_frames
from torsionlab.acquisition.channels import CanBus, CanSignal, EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter, partial_path
from torsionlab.errors import RunFileError


class TestDeclarations:
    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"fs": 0}, "fs=0 must be a positive finite number"),
            ({"fs": float("nan")}, "fs=nan"),
            ({"name": "a/b"}, "name='a/b'"),
            ({"name": ""}, "name=''"),
            ({"quantity": "speed"}, "quantity='speed' must be one of"),
            ({"dtype": "uint8"}, "dtype='uint8'"),
            ({"sensitivity": float("inf")}, "sensitivity=inf"),
        ],
    )
    def test_sampled_channel(self, kwargs, message):
        args = {"name": "acc", "fs": 1000.0, "unit": "g", **kwargs}
        with pytest.raises(ValueError, match=message):
            SampledChannel(**args)

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"ppr": 0}, "ppr=0 must be a positive integer"),
            ({"ppr": 60.0}, "ppr=60.0"),
            ({"speed_ratio": -1}, "speed_ratio=-1"),
            ({"missing_teeth": (60,)}, "below ppr=60"),
            ({"missing_teeth": (3, 3)}, "distinct"),
            ({"timebase_hz": 0}, "timebase_hz=0"),
            ({"edge": "up"}, "edge='up'"),
            ({"tick_offset": 1.5}, "tick_offset=1.5"),
        ],
    )
    def test_encoder_channel(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            EncoderChannel(**{"name": "enc", "ppr": 60, **kwargs})

    def test_pulses_per_rev(self):
        assert EncoderChannel(name="w", ppr=60, missing_teeth=(59, 58)).missing_teeth == (58, 59)
        assert EncoderChannel(name="w", ppr=36, missing_teeth=(34, 35)).pulses_per_rev == 34
        assert EncoderChannel(name="w", ppr=60, edge="both").pulses_per_rev == 120

    def test_can_bus(self):
        text = "BO_ 1 X: 8 Y\n"
        bus = CanBus(name="can0", database_text=text)
        assert bus.database_sha256 == hashlib.sha256(text.encode()).hexdigest()
        assert bus.data_width == 8 and CanBus(name="fd", fd=True).data_width == 64
        with pytest.raises(ValueError, match="more than once"):
            CanBus(name="c", signals=(CanSignal(name="A.b"), CanSignal(name="A.b")))
        with pytest.raises(ValueError, match="bitrate=0"):
            CanBus(name="c", bitrate=0)


class TestBlocks:
    def test_make_frames(self):
        frames = make_frames([0.0], [0x18FEF100], [bytes(range(64))], is_extended=True, is_fd=True)
        assert frames.dtype == FRAME_DTYPE and frames["dlc"][0] == 64 and frames["is_extended"][0]
        with pytest.raises(ValueError, match="at most 64"):
            make_frames([0.0], [1], [bytes(65)])
        with pytest.raises(ValueError, match="flag='dlc'"):
            make_frames([0.0], [1], [b""], dlc=True)

    def test_edge_block_seconds(self):
        block = EdgeBlock("e", np.array([80, 160]), timebase_hz=80.0, tick_offset=80)
        np.testing.assert_array_equal(block.timestamps(), [0.0, 1.0])
        assert SampledBlock("a", 1.0, 10.0, np.zeros(5)).times()[-1] == pytest.approx(1.4)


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
