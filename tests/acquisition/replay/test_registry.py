"""Registries by file suffix: plug-ins from entry points, readers registered at runtime,
suffixes that must start with a dot."""

from __future__ import annotations

import os
from importlib.metadata import EntryPoint

import pytest

from torsionlab.acquisition.replay import READERS, ReplayFile, open_replay
from torsionlab.acquisition.replay import registry as registry_module
from torsionlab.acquisition.replay.registry import SuffixRegistry
from torsionlab.errors import ConfigError

from support.replay import write


class TestSuffixRegistry:
    def test_entry_points_of_its_group_are_plug_ins(self, monkeypatch):
        points = [
            EntryPoint("zzp", "os.path:basename", "torsionlab.test"),
            EntryPoint(".ZZQ", "os.path:dirname", "torsionlab.test"),
            EntryPoint("txt", "os.path:join", "torsionlab.test"),  # a built-in wins
        ]
        asked = []

        def entry_points(*, group):
            asked.append(group)
            return points

        monkeypatch.setattr(registry_module, "entry_points", entry_points)
        registry = SuffixRegistry("torsionlab.test", {".txt": "os.path:exists"})
        assert registry.get(".txt") is os.path.exists and asked == []
        assert registry.get(".zzp") is os.path.basename
        assert registry.get(".zzq") is os.path.dirname
        assert registry.suffixes() == [".txt", ".zzp", ".zzq"]
        assert asked == ["torsionlab.test"]  # looked up once

    def test_a_suffix_must_start_with_a_dot(self):
        with pytest.raises(ValueError, match="suffix"):
            SuffixRegistry("torsionlab.test", {"txt": "os.path:exists"})


def test_the_formats_registry_takes_new_readers(tmp_path):
    class Fixed(ReplayFile):
        has_channels = True

        def channels(self):
            return ["x"]

        def describe(self):
            return "fixed"

    path = write(tmp_path / "data.zzq", "anything")
    with pytest.raises(ConfigError, match=r"unknown replay format '\.zzq'"):
        open_replay(path)
    READERS.register(".zzq", Fixed)
    try:
        assert open_replay(path).channels() == ["x"]
    finally:
        READERS.unregister(".zzq")
    with pytest.raises(ValueError, match="suffix"):
        READERS.register("zzq", Fixed)
