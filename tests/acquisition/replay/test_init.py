"""open_replay: the reader chosen by the file's suffix."""

from __future__ import annotations

import pytest

from torsionlab.acquisition.replay import open_replay
from torsionlab.errors import SourceError


def test_a_missing_file(tmp_path):
    with pytest.raises(SourceError, match="replay file not found"):
        open_replay(tmp_path / "absent.txt")
