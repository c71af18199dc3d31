"""list_runs: a bench folder's runs in start order with their figures, files that are no
run file told apart, damaged and unfinished files listed with their problem, tag filters,
CSV text; and the quick summary it reads never touches the samples (nor the edges of
encoders other than the speed channel) and agrees with the full inspection."""

from __future__ import annotations

import csv
import io

import h5py
import pytest

from torsionlab.acquisition.runfile import catalog as catalog_module
from torsionlab.acquisition.runfile.catalog import (
    CatalogEntry,
    catalog_csv,
    catalog_entry,
    list_runs,
    tag_matches,
)
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import CanBusReader, EncoderReader, SampledReader
from torsionlab.errors import RunFileError

from support.runfolders import write_killed_recording, write_run, write_run_folder


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("runs") / "bench"
    write_run_folder(path)
    return path


def _names(entries: list[CatalogEntry]) -> list[str]:
    return [e.name for e in entries]


def test_runs_in_start_order_then_those_of_unknown_start_by_name(folder):
    assert _names(list_runs(folder)) == [
        "z_early.h5",
        "b_late.h5",
        "c_unfinished.partial.h5",
        "d_can.h5",
        "e_no_speed.h5",
        "g_damaged.h5",
        "a_no_start.h5",
        "f_truncated.h5",
        "notes.h5",
    ]


def test_the_figures_of_a_run(folder):
    entry = {e.name: e for e in list_runs(folder)}["b_late.h5"]
    assert entry.is_run and entry.integrity == "ok" and entry.problems == []
    assert entry.start_utc == "2026-03-02T10:00:00.000000Z"
    assert entry.duration_s == pytest.approx(2.0, abs=0.01)
    assert entry.speed_channel == "enc_input" and entry.n_channels == 2
    # per-revolution averages of a 1000 -> 2000 rpm ramp: within a revolution of its ends
    assert 1000 < entry.input_rpm_min < 1020 and 1980 < entry.input_rpm_max < 2000
    assert (entry.title, entry.operator) == ("bench A", "A. Tester")
    assert entry.tags == ("gear3", "hot", "torque=150Nm") and "oil at 90 C" in entry.notes
    assert entry.finalized is True and entry.size_bytes > 0 and len(entry.run_id) == 36


def test_the_speeds_are_those_inspect_gives(folder):
    entry = catalog_entry(folder / "z_early.h5", folder)
    full = inspect_run(folder / "z_early.h5")
    assert (entry.input_rpm_min, entry.input_rpm_max) == full.input_rpm_range
    assert full.speed_channel == "enc_input"


def test_a_run_without_encoders_takes_its_speed_from_can_or_has_none(folder):
    entries = {e.name: e for e in list_runs(folder)}
    can = entries["d_can.h5"]
    assert can.speed_channel == "can0/BENCH.Speed" and can.n_channels == 2
    assert can.input_rpm_min == pytest.approx(1200.0) and 2380 < can.input_rpm_max < 2400
    none = entries["e_no_speed.h5"]
    assert none.speed_channel is None and none.input_rpm_min is None and none.integrity == "ok"


def test_an_unfinished_recording_is_listed_as_such(folder):
    entry = {e.name: e for e in list_runs(folder)}["c_unfinished.partial.h5"]
    assert entry.is_run and entry.finalized is False and entry.integrity == "unfinished"
    assert entry.duration_s == pytest.approx(2.0, abs=0.01)


def test_a_killed_recording_is_listed_with_what_it_holds(tmp_path):
    partial = write_killed_recording(tmp_path / "run.h5")
    (entry,) = list_runs(tmp_path)
    assert entry.name == "run.partial.h5" and entry.path == partial
    assert entry.integrity == "unfinished" and entry.tags == ("killed",)
    assert entry.duration_s == pytest.approx(0.5)  # 500 samples of 1 ms


def test_damaged_files_are_listed_with_their_problem(folder):
    entries = {e.name: e for e in list_runs(folder)}
    truncated = entries["f_truncated.h5"]
    assert truncated.is_run and truncated.integrity.startswith("truncated HDF5 file: 5000 of")
    assert truncated.finalized is None and truncated.tags == ()
    assert entries["notes.h5"].integrity == "not an HDF5 file"
    damaged = entries["g_damaged.h5"]
    assert damaged.integrity == "/channels/enc_input: attribute 'ppr' is missing"
    assert damaged.n_channels == 1 and damaged.speed_channel is None


def test_an_unfinished_damaged_run_says_both(tmp_path):
    path = write_run(tmp_path / "run.h5", publish=False)
    with h5py.File(path, "r+") as f:
        del f["channels/enc_input"].attrs["ppr"]
    (entry,) = list_runs(tmp_path)
    assert entry.integrity == "unfinished; /channels/enc_input: attribute 'ppr' is missing"


def test_files_that_are_no_run_file_are_left_out_unless_asked_for(folder):
    everything = {e.name: e for e in list_runs(folder, include_other=True)}
    assert everything["results.h5"].integrity == "not a run file (torsionlab results file)"
    assert everything["scope.h5"].integrity == "not a run file (HDF5 file of another program)"
    assert not everything["results.h5"].is_run and everything["results.h5"].tags == ()
    assert set(everything) - set(_names(list_runs(folder))) == {"results.h5", "scope.h5"}
    # hidden temporaries of outputs and files of other suffixes are never read
    assert not any(name.startswith(".") or name.endswith(".hdf5") for name in everything)


def test_a_file_that_cannot_be_read_is_a_problem_not_a_stop(tmp_path, monkeypatch):
    write_run(tmp_path / "a.h5")
    write_run(tmp_path / "b.h5")

    def broken(self):
        if self.spec.name == "acc" and "a.h5" in self.group.file.filename:
            raise OSError("Can't read data (inflate() failed)")
        return real(self)

    real = SampledReader.segment_bounds
    monkeypatch.setattr(SampledReader, "segment_bounds", broken)
    a, b = list_runs(tmp_path)
    assert a.integrity == "OSError: Can't read data (inflate() failed)"
    assert b.integrity == "ok"


def test_sub_folders_with_recursive(folder):
    assert "day2/run.h5" not in _names(list_runs(folder))
    entries = list_runs(folder, recursive=True)
    assert _names(entries)[-4] == "day2/run.h5"  # the latest start; then the unknown ones


@pytest.mark.parametrize(
    ("wanted", "names"),
    [
        (["gear3"], ["z_early.h5", "b_late.h5"]),
        (["gear3", "hot"], ["b_late.h5"]),
        (["torque"], ["z_early.h5", "b_late.h5"]),
        (["torque=100Nm"], ["z_early.h5"]),
        (["torque=100"], []),
        (["gear"], []),
    ],
)
def test_tags_filter_all_must_match(folder, wanted, names):
    assert _names(list_runs(folder, tags=wanted)) == names


def test_tag_matching():
    assert tag_matches("torque", ["torque=150Nm"]) and tag_matches("hot", ["hot"])
    assert not tag_matches("torque=150", ["torque=150Nm"]) and not tag_matches("tor", ["torque"])
    assert not tag_matches("150Nm", ["torque=150Nm"])


def test_a_missing_folder_or_a_file_is_refused(tmp_path):
    with pytest.raises(RunFileError, match="folder not found"):
        list_runs(tmp_path / "none")
    write_run(tmp_path / "run.h5")
    with pytest.raises(RunFileError, match="is a file, not a folder"):
        list_runs(tmp_path / "run.h5")


def test_an_empty_folder_lists_nothing(tmp_path):
    assert list_runs(tmp_path) == []


def test_csv_has_every_field(folder):
    entries = list_runs(folder)
    rows = list(csv.DictReader(io.StringIO(catalog_csv(entries))))
    assert [row["name"] for row in rows] == _names(entries)
    assert list(rows[0]) == list(entries[0].to_dict())
    late = rows[1]
    assert late["tags"] == "gear3 hot torque=150Nm" and late["integrity"] == "ok"
    assert float(late["duration_s"]) == pytest.approx(2.0, abs=0.01)
    assert rows[-1]["duration_s"] == "" and rows[-1]["finalized"] == ""


def test_the_samples_are_never_read(folder, monkeypatch):
    """Only the speed channel's edges or values are read; the samples, the other encoders'
    edges, CAN frames and other signals never."""
    read: list[str] = []

    def refuse(name):
        def read_anyway(self, *args, **kwargs):
            raise AssertionError(f"{name} read for {self.spec.name}")

        return read_anyway

    def speed_edges(self, *args, **kwargs):
        read.append(self.spec.name)
        return real_edges(self, *args, **kwargs)

    real_edges = EncoderReader.iter_chunks
    monkeypatch.setattr(SampledReader, "iter_chunks", refuse("samples"))
    monkeypatch.setattr(SampledReader, "segments", refuse("samples"))
    monkeypatch.setattr(CanBusReader, "iter_chunks", refuse("frames"))
    monkeypatch.setattr(EncoderReader, "iter_chunks", speed_edges)
    entries = list_runs(folder, recursive=True)
    assert all(e.problems == [] for e in entries if e.integrity == "ok")
    assert read == ["enc_input"] * 5


def test_every_file_is_read_once(folder, monkeypatch):
    seen: list[str] = []
    real = catalog_module.catalog_entry

    def counted(path, root):
        seen.append(path.name)
        return real(path, root)

    monkeypatch.setattr(catalog_module, "catalog_entry", counted)
    list_runs(folder, include_other=True)
    assert sorted(seen) == sorted(set(seen)) and len(seen) == 11
