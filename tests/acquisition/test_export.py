"""export_run and the writer registries: the writer chosen by extension, plug-in writers, errors
that name the file and list the extensions, atomic output and --force for every writer."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from torsionlab._files import atomic_output
from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.export import export_mdf, export_run
from torsionlab.acquisition.replay import CAN_LOG_WRITERS, CHANNEL_WRITERS, open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError, RunFileError

from support.paths import DBC


@pytest.fixture(scope="module")
def run_path(tmp_path_factory) -> Path:
    """A 1 s virtual-bench run: a sampled channel, an encoder and a CAN bus."""
    tmp = tmp_path_factory.mktemp("run")
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 1.0\nrealtime = false\n'
        '[[gear]]\ninput = "input"\noutput = "out"\nratio = 1.35\n'
        '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nstation = "out"\nfs = 5120.0\n'
        'live = { source = "bench" }\n'
        '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 60\nlive = { source = "bench" }\n'
        f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{DBC}"\n'
        'live = { source = "bench" }\n'
    )
    path, _ = acquire(parse_bench_config(text, path=tmp / "bench.toml"), tmp / "run.h5")
    return path


@pytest.fixture
def run(run_path):
    with open_run(run_path) as reader:
        yield reader


def folder_listing(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


class TestChoice:
    def test_an_unknown_extension_names_the_file_and_lists_the_registered_ones(self, tmp_path, run):
        target = tmp_path / "run.xyz"
        with pytest.raises(ConfigError) as info:
            export_run(run, target)
        message = str(info.value)
        assert "'.xyz'" in message and str(target) in message and "\n" not in message
        for suffix in [*CHANNEL_WRITERS.suffixes(), *CAN_LOG_WRITERS.suffixes()]:
            assert suffix in message
        assert folder_listing(tmp_path) == []

    def test_the_list_comes_from_the_registry(self, tmp_path, run):
        CHANNEL_WRITERS.register(".zzl", lambda *a, **k: Path())
        try:
            with pytest.raises(ConfigError, match=r"\.zzl"):
                export_run(run, tmp_path / "run.xyz")
        finally:
            CHANNEL_WRITERS.unregister(".zzl")

    def test_no_extension(self, tmp_path, run):
        with pytest.raises(ConfigError, match="cannot write channels as a file without extension"):
            export_run(run, tmp_path / "run")

    def test_a_bus_to_a_channel_format(self, tmp_path, run):
        with pytest.raises(ConfigError, match=r"cannot write a CAN log as '\.tdms'"):
            export_run(run, tmp_path / "bus.tdms", bus="can0")

    def test_channels_to_a_can_log_format(self, tmp_path, run):
        with pytest.raises(ConfigError, match=r"cannot write channels as '\.blf'"):
            export_run(run, tmp_path / "run.blf")

    def test_the_extension_in_any_case(self, tmp_path, run):
        path = export_run(run, tmp_path / "RUN.CSV", channels=["acc"])
        assert path.read_text().splitlines()[0] == "time,acc"

    def test_channels_and_bus_together(self, tmp_path, run):
        with pytest.raises(ValueError, match=r"channels=.*bus="):
            export_run(run, tmp_path / "run.csv", channels=["acc"], bus="can0")

    def test_a_channel_not_in_the_run(self, tmp_path, run):
        with pytest.raises(
            RunFileError, match=r"no sampled channel 'x' in the run \(it holds: acc\)"
        ):
            export_run(run, tmp_path / "run.csv", channels=["x"])
        assert folder_listing(tmp_path) == []

    def test_a_bus_not_in_the_run(self, tmp_path, run):
        with pytest.raises(RunFileError, match=r"no CAN bus 'can9'.*it holds: can0") as info:
            export_run(run, tmp_path / "bus.blf", bus="can9")
        assert str(run.path) in str(info.value)

    def test_the_mdf_writer_takes_encoders_by_name(self, tmp_path, run):
        file = open_replay(export_run(run, tmp_path / "enc.mf4", channels=["enc"]))
        try:
            assert file.channels() == ["enc"]
        finally:
            file.close()

    def test_mdf_to_an_mdf_name_writes_that_file(self, tmp_path, run):
        """asammdf renames a path it is given to .mf4; the writer hands it an open file."""
        path = export_mdf(run, tmp_path / "run.mdf", channels=["acc"])
        assert folder_listing(tmp_path) == ["run.mdf"]
        file = open_replay(path)
        try:
            assert file.channels() == ["acc"]
        finally:
            file.close()


def _every_writer() -> list[tuple[str, str | None]]:
    channels = [(suffix, None) for suffix in CHANNEL_WRITERS.suffixes()]
    return channels + [(suffix, "can0") for suffix in CAN_LOG_WRITERS.suffixes()]


@pytest.mark.parametrize(("suffix", "bus"), _every_writer())
class TestEveryWriter:
    def test_writes_the_file_and_nothing_else(self, tmp_path, run, suffix, bus):
        path = export_run(run, tmp_path / f"out{suffix}", bus=bus)
        assert path == tmp_path / f"out{suffix}" and path.stat().st_size > 0
        assert folder_listing(tmp_path) == [f"out{suffix}"]

    def test_keeps_an_existing_file_without_force(self, tmp_path, run, suffix, bus):
        target = tmp_path / f"out{suffix}"
        target.write_bytes(b"precious")
        with pytest.raises(RunFileError, match="output exists"):
            export_run(run, target, bus=bus)
        assert target.read_bytes() == b"precious"
        assert folder_listing(tmp_path) == [target.name]

    def test_replaces_it_with_force(self, tmp_path, run, suffix, bus):
        target = tmp_path / f"out{suffix}"
        target.write_bytes(b"precious")
        export_run(run, target, bus=bus, force=True)
        assert target.read_bytes() != b"precious"
        assert folder_listing(tmp_path) == [target.name]


class TestPlugins:
    def test_a_channel_writer_registered_at_runtime_is_used(self, tmp_path, run):
        calls = []

        def write_zzw(run, path, *, channels=None, force=False):
            calls.append((run.path, channels, force))
            with atomic_output(path, force=force) as file:
                file.write_text("zzw")
            return Path(path)

        CHANNEL_WRITERS.register(".zzw", write_zzw)
        try:
            path = export_run(run, tmp_path / "run.zzw", channels=["acc"], force=True)
        finally:
            CHANNEL_WRITERS.unregister(".zzw")
        assert path.read_text() == "zzw"
        assert calls == [(run.path, ["acc"], True)]

    def test_a_can_log_writer_registered_at_runtime_is_used(self, tmp_path, run):
        calls = []

        def write_zzc(run, bus, path, *, force=False):
            calls.append(bus)
            Path(path).write_text(bus)
            return Path(path)

        CAN_LOG_WRITERS.register(".zzc", write_zzc)
        try:
            assert export_run(run, tmp_path / "bus.zzc", bus="can0").read_text() == "can0"
        finally:
            CAN_LOG_WRITERS.unregister(".zzc")
        assert calls == ["can0"]

    def test_a_failing_writer_leaves_neither_target_nor_temporary(self, tmp_path, run):
        def write_half(run, path, *, channels=None, force=False):
            with atomic_output(path, force=force) as file:
                file.write_text("half")
                raise RuntimeError("disk pulled")

        CHANNEL_WRITERS.register(".zzf", write_half)
        try:
            with pytest.raises(RuntimeError, match="disk pulled"):
                export_run(run, tmp_path / "run.zzf")
            assert folder_listing(tmp_path) == []
            old = tmp_path / "old.zzf"
            old.write_text("good")
            with pytest.raises(RuntimeError, match="disk pulled"):
                export_run(run, old, force=True)
            assert old.read_text() == "good" and folder_listing(tmp_path) == ["old.zzf"]
        finally:
            CHANNEL_WRITERS.unregister(".zzf")

    def test_a_writer_whose_package_is_missing(self, tmp_path, run):
        def write_needing(run, path, *, channels=None, force=False):
            raise ModuleNotFoundError("No module named 'zzpkg'", name="zzpkg")

        CHANNEL_WRITERS.register(".zzm", write_needing)
        try:
            with pytest.raises(ConfigError, match=r"writing \.zzm files needs the package 'zzpkg'"):
                export_run(run, tmp_path / "run.zzm")
        finally:
            CHANNEL_WRITERS.unregister(".zzm")
