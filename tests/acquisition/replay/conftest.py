"""Fixtures of the replay tests."""

from __future__ import annotations

import numpy as np
import pytest

from support.replay import F_ROT, FS, PHASE


@pytest.fixture
def headerless_runup(tmp_path):
    """Vibration in column 1, a once-per-revolution sine in column 2, 2 s at 1302 Hz."""
    t = np.arange(int(2 * FS)) / FS
    vibration = 0.0245430765714399 * np.sin(2 * np.pi * 3 * F_ROT * t)
    tacho = np.sin(2 * np.pi * F_ROT * t - PHASE)
    path = tmp_path / "runup.txt"
    np.savetxt(path, np.column_stack([vibration, tacho]), delimiter="\t", fmt="%.17g")
    return path, vibration, tacho
