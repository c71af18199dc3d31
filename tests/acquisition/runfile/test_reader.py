"""open_run: files that are not run files, or damaged ones, are one error naming the file;
structural damage (missing groups, members and attributes, datasets shorter than their
rows) is one error naming the file and the member, or listed with ``allow_damage``; time
slices and chunk iteration; channels without data; segments past the committed samples;
older files without an accelerometer's radius and axis; what the reprs say; a sampled channel
as an xarray DataArray."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.blocks import make_frames
from torsionlab.acquisition.channels import CanBus, CanSignal, EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.errors import RunFileError


def test_missing_file(tmp_path):
    with pytest.raises(RunFileError, match="file not found") as info:
        open_run(tmp_path / "absent.h5")
    assert info.value.where == str(tmp_path / "absent.h5")


def test_directory(tmp_path):
    with pytest.raises(RunFileError, match="is a directory"):
        open_run(tmp_path)


@pytest.mark.parametrize("content", [b"", b"time,value\n0,1\n", b"\x89PNG\r\n\x1a\n" + bytes(100)])
def test_not_hdf5(tmp_path, content):
    path = tmp_path / "run.h5"
    path.write_bytes(content)
    with pytest.raises(RunFileError, match=r"^not an HDF5 file"):
        open_run(path)


def test_truncated(tmp_path, synthetic_run):
    path = tmp_path / "cut.h5"
    data = synthetic_run.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(RunFileError, match=r"^truncated HDF5 file: \d+ of \d+ bytes present"):
        open_run(path)


def test_corrupt_superblock(tmp_path, synthetic_run):
    path = tmp_path / "corrupt.h5"
    data = bytearray(synthetic_run.read_bytes())
    data[8:48] = bytes(40)
    path.write_bytes(bytes(data))
    with pytest.raises(RunFileError, match=r"^(corrupt|truncated) HDF5 file"):
        open_run(path)


def test_foreign_hdf5(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["data"] = np.arange(3)
    with pytest.raises(RunFileError, match="another program"):
        open_run(path)


def test_other_format_name(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "vendor-x"
    with pytest.raises(RunFileError, match="format 'vendor-x', not a torsionlab run file"):
        open_run(path)


def test_results_file(tmp_path):
    path = tmp_path / "results.h5"
    with h5py.File(path, "w") as f:
        f.attrs["format"] = "torsionlab-results"
        f.attrs["format_version"] = 1
    with pytest.raises(RunFileError, match="results file, not a run file"):
        open_run(path)


@pytest.mark.parametrize(
    ("version", "message"), [(2, "newer than this torsionlab"), (0, "invalid"), ("1", "invalid")]
)
def test_format_versions(tmp_path, synthetic_run, version, message):
    path = tmp_path / "run.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = version
    with pytest.raises(RunFileError, match=message):
        open_run(path)


def test_missing_structure_is_reported_as_corrupt(tmp_path, synthetic_run):
    path = tmp_path / "run.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        del f["channels/acc_gearbox"].attrs["kind"]
    with pytest.raises(RunFileError, match="corrupt run file"):
        open_run(path)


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


def test_the_run_file_keeps_them_and_older_files_open(tmp_path):
    specs = [
        SampledChannel(
            name="acc_t",
            fs=100.0,
            unit="m/s^2",
            quantity="acceleration",
            station="gearbox",
            radius=0.05,
        ),
        SampledChannel(name="acc_z", fs=100.0, unit="m/s^2", quantity="acceleration", axis="z"),
    ]
    path = tmp_path / "run.h5"
    with RunWriter(path, specs) as writer:
        for spec in specs:
            writer.append_samples(spec.name, 0.0, np.zeros(100))
    with open_run(path) as run:
        assert run.sampled["acc_t"].spec == specs[0]
        assert (run.sampled["acc_z"].spec.radius, run.sampled["acc_z"].spec.axis) == (None, "z")
    with h5py.File(path, "r+") as f:  # as a writer without the keys left it
        for name in ("acc_t", "acc_z"):
            attrs = f[f"channels/{name}"].attrs
            for key in ("radius", "axis"):
                if key in attrs:
                    del attrs[key]
    with open_run(path) as run:
        old = run.sampled["acc_t"].spec
        assert (old.radius, old.axis, old.quantity) == (None, "", "acceleration")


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


def _damaged_run(tmp_path, damage, *, declared=True):
    """A run of every kind of group, changed by ``damage(file)`` as a bad copy, a hand edit
    or a broken tool would leave it; ``declared``: with the list of declared groups the
    writer records."""
    specs = [
        SampledChannel(name="acc", fs=100.0, unit="g"),
        EncoderChannel(name="enc", ppr=10, timebase_hz=1e6),
        CanBus(name="can", signals=(CanSignal(name="M.speed", unit="rpm"),)),
    ]
    path = tmp_path / "run.h5"
    with RunWriter(path, specs) as w:
        w.append_samples("acc", 0.0, np.arange(100.0))
        w.append_samples("acc", 2.0, np.arange(100.0))
        w.append_edges("enc", np.arange(50) * 1000)
        w.append_frames("can", make_frames([0.0, 0.1, 0.2], [1, 2, 3], [b"\x01"] * 3))
        w.append_signal("can", "M.speed", np.array([0.0, 0.1]), np.array([800.0, 900.0]))
        w.add_event(0.5, "start")
    with h5py.File(path, "r+") as f:
        assert list(f.attrs[fmt.DECLARED]) == fmt.declared_paths(specs)  # the writer records it
        if not declared:
            del f.attrs[fmt.DECLARED]
        damage(f)
    return path


def _delete(member):
    def damage(f):
        del f[member]

    return damage


def _delete_attribute(member, name):
    def damage(f):
        del f[member].attrs[name]

    return damage


def _set_attribute(member, name, value):
    def damage(f):
        f[member].attrs[name] = value

    return damage


def _shorten(member, rows):
    def damage(f):
        f[member].resize(rows, axis=0)

    return damage


def _replace(member, data):
    def damage(f):
        attrs = dict(f[member].attrs)
        del f[member]
        f[member] = data
        f[member].attrs.update(attrs)

    return damage


def _move(source, target):
    def damage(f):
        f.move(source, target)

    return damage


STRUCTURE_DAMAGE = {
    # members the format requires
    "rows": (_delete("channels/acc/rows"), "/channels/acc/rows", "is missing"),
    "segments": (
        _delete("channels/acc/segments"),
        "/channels/acc/segments/start",
        "is missing",
    ),
    "counters": (_delete("channels/acc/counters"), "/channels/acc/counters", "is missing"),
    "edges": (_delete("channels/enc/edges"), "/channels/enc/edges", "is missing"),
    "frames": (_delete("can/can/frames/dlc"), "/can/can/frames/dlc", "is missing"),
    "signals": (_delete("can/can/signals"), "/can/can/signals", "is missing"),
    "signal value": (
        _delete("can/can/signals/M.speed/value"),
        "/can/can/signals/M.speed/value",
        "is missing",
    ),
    "events": (_delete("events"), "/events", "group is missing"),
    "event labels": (_delete("events/label"), "/events/label", "is missing"),
    "finished_utc": (_delete("finished_utc"), "/finished_utc", "dataset is missing"),
    # declared groups that are gone, groups never declared
    "channels group": (
        _delete("channels"),
        "/channels",
        "group is missing (2 declared: acc, enc)",
    ),
    "can group": (_delete("can"), "/can", "group is missing (1 declared: can)"),
    "one channel": (_delete("channels/enc"), "/channels/enc", "declared but missing"),
    "undeclared": (
        _move("channels/enc", "channels/other"),
        "/channels/enc",
        "declared but missing",
    ),
    "channels dataset": (
        _replace("channels", np.zeros(3)),
        "/channels",
        "group is missing (2 declared: acc, enc)",
    ),
    # datasets shorter than their committed rows
    "samples short": (
        _shorten("channels/acc/samples", 10),
        "/channels/acc/samples",
        "holds 10 rows, the table declares 200 (rows)",
    ),
    "segment t0 short": (
        _shorten("channels/acc/segments/t0", 1),
        "/channels/acc/segments/t0",
        "holds 1 rows, the table declares 2 (rows)",
    ),
    "edges short": (
        _shorten("channels/enc/edges", 49),
        "/channels/enc/edges",
        "holds 49 rows, the table declares 50 (rows)",
    ),
    "frame data short": (
        _shorten("can/can/frames/data", 0),
        "/can/can/frames/data",
        "holds 0 rows, the table declares 3 (rows)",
    ),
    "signal times short": (
        _shorten("can/can/signals/M.speed/t", 1),
        "/can/can/signals/M.speed/t",
        "holds 1 rows, the table declares 2 (rows)",
    ),
    "event times short": (
        _shorten("events/t", 0),
        "/events/t",
        "holds 0 rows, the table declares 1 (rows)",
    ),
    # attributes
    "run_id": (_delete_attribute("/", "run_id"), "/", "root attribute 'run_id' is missing"),
    "operator": (
        _delete_attribute("/", "operator"),
        "/",
        "root attribute 'operator' is missing",
    ),
    "fs": (_delete_attribute("channels/acc", "fs"), "/channels/acc", "attribute 'fs' is missing"),
    "unit": (
        _delete_attribute("channels/acc", "unit"),
        "/channels/acc",
        "attribute 'unit' is missing",
    ),
    "ppr": (
        _delete_attribute("channels/enc", "ppr"),
        "/channels/enc",
        "attribute 'ppr' is missing",
    ),
    "kind": (
        _delete_attribute("channels/enc", "kind"),
        "/channels/enc",
        "attribute 'kind' is missing",
    ),
    "bus name": (_delete_attribute("can/can", "name"), "/can/can", "attribute 'name' is missing"),
    "columns": (
        _delete_attribute("channels/acc/rows", "columns"),
        "/channels/acc/rows",
        "lacks its columns attribute",
    ),
    "counter names": (
        _delete_attribute("channels/enc/counters", "names"),
        "/channels/enc/counters",
        "attribute 'names' is missing",
    ),
    "signal unit": (
        _delete_attribute("can/can/signals/M.speed/value", "unit"),
        "/can/can/signals/M.speed/value",
        "attribute 'unit' is missing",
    ),
    # attributes and members that contradict the format
    "negative ppr": (
        _set_attribute("channels/enc", "ppr", -3),
        "/channels/enc",
        "invalid declaration: ppr=-3 must be a positive integer",
    ),
    "zero fs": (
        _set_attribute("channels/acc", "fs", 0.0),
        "/channels/acc",
        "invalid declaration: fs=0.0",
    ),
    "wrong kind": (
        _set_attribute("channels/acc", "kind", "can"),
        "/channels/acc",
        "has kind 'can'",
    ),
    "name": (
        _set_attribute("channels/acc", "name", "other"),
        "/channels/acc",
        "attribute 'name' is 'other', not the group's name",
    ),
    "listed column": (
        _set_attribute("channels/acc/rows", "columns", ["samples", "extra"]),
        "/channels/acc/extra",
        "is missing (listed in the table's columns)",
    ),
    "counter count": (
        _replace("channels/acc/counters", np.zeros(5, np.int64)),
        "/channels/acc/counters",
        "holds shape (5,), its names 2 counters",
    ),
    "segment start": (
        _replace("channels/acc/segments/start", np.array([5, 100])),
        "/channels/acc/segments/start",
        "the 200 samples have no segment starting at 0 (first [5])",
    ),
    "segment order": (
        _replace("channels/acc/segments/start", np.array([0, 0])),
        "/channels/acc/segments/start",
        "segment starts do not rise (row 1: 0 after 0)",
    ),
    "edge type": (
        _replace("channels/enc/edges", np.arange(50.0)),
        "/channels/enc/edges",
        "holds float64 seconds but the channel has a timebase_hz",
    ),
    "frame width": (
        _replace("can/can/frames/data", np.zeros((3, 5), np.uint8)),
        "/can/can/frames/data",
        "rows of shape (5,), a CAN bus stores (8,)",
    ),
    "signal name": (
        _move("can/can/signals/M.speed", "can/can/signals/M speed!"),
        "/can/can/signals/M speed!",
        "signal='M speed!' must be a non-empty name",
    ),
}


@pytest.mark.parametrize("case", STRUCTURE_DAMAGE)
def test_structural_damage_is_refused_naming_the_file_and_the_member(tmp_path, case):
    damage, member, what = STRUCTURE_DAMAGE[case]
    path = _damaged_run(tmp_path, damage)
    with pytest.raises(RunFileError) as info:
        open_run(path).close()
    assert info.value.where == f"{path}: {member}"
    assert info.value.message.startswith(f"corrupt run file: {what}"), info.value.message


@pytest.mark.parametrize("case", STRUCTURE_DAMAGE)
def test_with_allow_damage_the_problems_are_listed_and_the_rest_is_read(tmp_path, case):
    damage, member, what = STRUCTURE_DAMAGE[case]
    path = _damaged_run(tmp_path, damage)
    with h5py.File(path) as f:
        groups = [f[p] for p in ("channels", "can") if isinstance(f.get(p), h5py.Group)]
        present = {g.name for p in groups for g in p.values() if isinstance(g, h5py.Group)}
    with open_run(path, allow_damage=True) as run:
        first = run.problems[0]
        assert first.member == member and first.what.startswith(what), first
        unreadable = {p.group for p in run.problems}
        readers = {**run.channels, **run.can}
        assert {r.group.name for r in readers.values()} == present - unreadable
        for reader in readers.values():
            reader.counters()
        for bus in run.can.values():
            for signal in bus.spec.signals:
                bus.signal(signal.name)
        assert len(run.events()[1]) == (0 if "/events" in unreadable else 1)


def test_a_run_without_the_declared_list_is_checked_without_it(tmp_path):
    """Files written before the list existed: a missing group cannot be told from none."""
    path = _damaged_run(tmp_path, _delete("channels"), declared=False)
    with open_run(path) as run:
        assert run.problems == [] and list(run.can) == ["can"] and run.channels == {}


def test_several_problems_are_counted_in_the_one_line(tmp_path):
    def damage(f):
        del f["channels/enc"].attrs["ppr"]
        f["channels/acc/samples"].resize((10,))
        del f.attrs["notes"]

    path = _damaged_run(tmp_path, damage)
    with pytest.raises(RunFileError) as info:
        open_run(path)
    assert info.value.where == f"{path}: /"
    assert info.value.message == (
        "corrupt run file: root attribute 'notes' is missing; 2 more problems: "
        "torsionlab inspect lists them"
    )
    with open_run(path, allow_damage=True) as run:
        assert [str(p) for p in run.problems] == [
            "/: root attribute 'notes' is missing",
            "/channels/acc/samples: holds 10 rows, the table declares 200 (rows)",
            "/channels/enc: attribute 'ppr' is missing",
        ]
        assert list(run.channels) == [] and list(run.can) == ["can"]
        assert run.metadata.info.notes == ""


def test_the_run_writer_output_has_no_structural_problems(tmp_path, synthetic_run):
    path = _damaged_run(tmp_path, lambda f: None)
    for run_file in (path, synthetic_run):
        with open_run(run_file) as run:
            assert run.problems == []


def test_labels_that_are_not_utf8_are_still_read(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, []) as w:
        w.add_event(1.0, "ok")
    with h5py.File(path, "r+") as f:
        f["events/label"][0] = b"\xff\xfe"
    with open_run(path) as run:
        assert run.events()[1] == ["\ufffd\ufffd"]


def test_reprs_say_what_a_run_and_its_channels_hold(tmp_path):
    path = _damaged_run(tmp_path, lambda f: None)
    with open_run(path) as run:
        assert repr(run) == (
            f"<RunReader {str(path)!r}: run {run.metadata.run_id!r}, 3.0 s, 1 sampled (acc), "
            "1 encoder (enc), 1 CAN bus (can)>"
        )
        assert repr(run.sampled["acc"]) == (
            "<SampledReader 'acc' (other in g): 100 Hz, 200 samples in 2 segments, 0.000-2.990 s>"
        )
        assert repr(run.encoders["enc"]) == (
            "<EncoderReader 'enc': 10 ppr, 1 MHz ticks, 50 edges, 0.000-0.049 s>"
        )
        assert repr(run.can["can"]) == (
            "<CanBusReader 'can' (CAN): 3 frames, 1 signal (M.speed), 0.000-0.200 s>"
        )
        bus = run.can["can"]
    assert repr(run) == f"<RunReader {str(path)!r}: closed>"
    assert repr(bus) == "<CanBusReader 'can': file closed>"


def test_the_repr_of_an_empty_unfinished_or_damaged_run_says_so(tmp_path):
    path = tmp_path / "run.h5"
    RunWriter(path, [SampledChannel(name="acc", fs=100.0, unit="g", station="gearbox")]).close()
    with open_run(path) as run:
        assert "no data, 1 sampled (acc), 0 encoders, 0 CAN buses>" in repr(run)
        assert repr(run.sampled["acc"]).endswith(
            "at 'gearbox'): 100 Hz, 0 samples in 0 segments, no data>"
        )
    damaged = _damaged_run(tmp_path / "d", _delete("/channels/enc/counters"))
    with open_run(damaged, allow_damage=True) as run:
        assert repr(run).endswith("0 encoders, 1 CAN bus (can); damaged (1 problem)>")
    with h5py.File(damaged, "r+") as f:
        del f[fmt.FINISHED_UTC]
    with open_run(damaged, allow_damage=True) as run:
        assert repr(run).endswith("; unfinished, damaged (2 problems)>")


def test_a_sampled_channel_as_a_dataarray_over_time(tmp_path):
    path = _damaged_run(tmp_path, lambda f: None)
    with open_run(path) as run:
        da = run.sampled["acc"].to_xarray(0.5, 2.1)
        whole = run.sampled["acc"].to_xarray()
    assert da.dims == ("time",) and da.name == "acc"
    np.testing.assert_allclose(
        da.time, np.concatenate([np.arange(50, 100), np.arange(200, 210)]) / 100
    )
    np.testing.assert_array_equal(da, np.concatenate([np.arange(50.0, 100.0), np.arange(10.0)]))
    assert (da.attrs["units"], da.attrs["fs_hz"], da.time.attrs["units"]) == ("g", 100.0, "s")
    assert whole.size == 200
