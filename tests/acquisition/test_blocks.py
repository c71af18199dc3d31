"""Typed blocks: CAN frames made from their fields, edge and sample times in seconds."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.blocks import FRAME_DTYPE, EdgeBlock, SampledBlock, make_frames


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
