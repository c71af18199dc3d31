"""inspect_run: summary figures against the synthetic truth, every integrity problem, and
structural damage listed (the intact channels still summarized)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

import torsionlab.acquisition.runfile.inspection as inspection
from torsionlab.acquisition.blocks import make_frames
from torsionlab.acquisition.channels import CanBus, CanSignal, EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter


def test_synthetic_run_summary(synthetic_run):
    summary = inspect_run(synthetic_run)
    assert summary.metadata.finalized and summary.all_problems == []
    acc = summary.channel("acc_gearbox")
    assert (acc.kind, acc.unit, acc.count, acc.rate_hz) == ("sampled", "m/s^2", 51200, 12800.0)
    assert acc.duration == pytest.approx(4.0)
    enc = summary.channel("enc_input")
    assert enc.kind == "encoder" and enc.unit == "tick"
    # 1000 -> 2000 rpm in 4 s: per-revolution averages lie inside, within one revolution of the ends
    assert 1000 < enc.rpm_min < 1010 and 1990 < enc.rpm_max < 2000
    out = summary.channel("enc_output")
    assert out.rpm_min == pytest.approx(out.input_rpm_min / 1.35)
    assert 1000 < out.input_rpm_min < 1015 and 1985 < out.input_rpm_max < 2000
    speed = summary.channel("can0/BENCH_SPEED.InputSpeed")
    assert speed.rpm_min == 1000.0 and speed.rpm_max == pytest.approx(1997.5)
    assert summary.channel("can0").count == 400 and summary.n_events == 2
    json.dumps(summary.to_dict())


def test_rpm_of_a_missing_tooth_wheel(tmp_path):
    wheel = EncoderChannel(name="crank", ppr=60, missing_teeth=(58, 59), station="input")
    rev_s = 60.0 / 1500.0
    teeth = np.array([k for k in range(60 * 50) if k % 60 < 58])
    path = tmp_path / "run.h5"
    with RunWriter(path, [wheel]) as writer:
        writer.append_edges("crank", teeth * rev_s / 60)
    summary = inspect_run(path).channel("crank")
    assert summary.rpm_min == pytest.approx(1500.0) and summary.rpm_max == pytest.approx(1500.0)
    assert summary.problems == []  # the gap of the missing teeth is no integrity problem


def test_every_problem_is_found(tmp_path):
    specs = [
        SampledChannel(name="acc", fs=100.0, unit="g", dtype="float64"),
        EncoderChannel(name="enc", ppr=10),
        CanBus(name="can", signals=(CanSignal(name="M.speed", unit="rpm"),)),
    ]
    path = tmp_path / "run.h5"
    with RunWriter(path, specs) as writer:
        writer.append_samples("acc", 0.0, np.arange(100.0))
        writer.append_samples("acc", 1.5, np.array([np.nan, 1.0, np.inf]))  # gap of 0.5 s
        writer.append_samples("acc", 1.0, np.zeros(10))  # back in time
        edges = np.arange(0, 2, 0.01)
        edges = np.concatenate([edges[:50], edges[50:] + 0.5])  # a 0.51 s hole
        edges[120] = edges[119]  # duplicate
        edges[150] = edges[149] - 0.001  # backwards
        writer.append_edges("enc", edges)
        frames = make_frames(
            [0.0, 0.2, 0.1], [1, 2, 3], [b"", b"", b""], is_error=[False, True, False]
        )
        writer.append_frames("can", frames)
        writer.append_signal("can", "M.speed", np.array([0.0, 0.0]), np.array([800.0, 900.0]))
        writer.count("can", "unknown_frames", 4)
        writer.count("acc", "dropped_samples", 2)
    summary = inspect_run(path)
    problems = "\n".join(summary.all_problems)
    assert "acc: gap of 0.5 s at t=1 s" in problems
    assert "acc: time goes back by 0.53 s at t=1 s" in problems
    assert "acc: 2 NaN or infinite samples" in problems
    assert "acc: counters: dropped_samples=2" in problems
    assert "enc: 1 edge timestamps go back in time" in problems
    assert "enc: 1 duplicated edge timestamps" in problems
    assert "enc: 1 gaps in the edge stream (longest 0.51 s at t=0.49 s)" in problems
    assert "can: 1 frame timestamps go back in time (first at t=0.1 s)" in problems
    assert "can: 1 error frames" in problems and "can: counters: unknown_frames=4" in problems
    assert "can/M.speed: 1 duplicated timestamps" in problems
    assert summary.channel("can/M.speed").rpm_max == 900.0


def test_edge_checks_across_chunk_boundaries(tmp_path, monkeypatch):
    import torsionlab.acquisition.runfile.inspection as inspection

    monkeypatch.setattr(inspection, "_CHUNK", 64)
    path = tmp_path / "run.h5"
    edges = np.arange(1000) * 1e-3
    edges[640] = edges[639]  # a duplicate exactly at a chunk boundary
    with RunWriter(path, [EncoderChannel(name="enc", ppr=20)]) as writer:
        writer.append_edges("enc", edges)
    summary = inspect_run(path).channel("enc")
    assert summary.problems == ["1 duplicated edge timestamps (first at t=0.639 s)"]
    assert summary.count == 1000 and summary.rpm_max == pytest.approx(3000.0, rel=0.06)


def test_a_gap_near_a_chunk_boundary_is_counted_once(tmp_path, monkeypatch):
    monkeypatch.setattr(inspection, "_CHUNK", 64)
    edges = np.arange(1000) * 1e-3
    edges[60:] += 1.0  # a 1 s dropout 4 edges before the first chunk boundary
    path = tmp_path / "run.h5"
    with RunWriter(path, [EncoderChannel(name="enc", ppr=20)]) as w:
        w.append_edges("enc", edges)
    (problem,) = inspect_run(path).channel("enc").problems
    assert problem.startswith("1 gaps in the edge stream")


def _with_declared(path, specs):
    """As the writer records them: the groups of every declared channel and bus."""
    with h5py.File(path, "r+") as f:
        f.attrs[fmt.DECLARED] = fmt.declared_paths(specs)


@pytest.fixture
def damaged_copy(tmp_path, synthetic_run):
    """A copy of the synthetic run (with its declared groups) that a test damages."""

    with open_run(synthetic_run) as run:
        specs = run.specs

    def copy(damage):
        path = tmp_path / "damaged.h5"
        path.write_bytes(synthetic_run.read_bytes())
        _with_declared(path, specs)
        with h5py.File(path, "r+") as f:
            damage(f)
        return path

    return copy


@pytest.mark.parametrize(
    ("damage", "problem", "left_out"),
    [
        (
            lambda f: f.__delitem__("channels"),
            "/channels: group is missing (3 declared: acc_gearbox, enc_input, enc_output)",
            {"acc_gearbox", "enc_input", "enc_output"},
        ),
        (
            lambda f: f["channels/acc_gearbox/samples"].resize((10,)),
            "/channels/acc_gearbox/samples: holds 10 rows, the table declares 51200 (rows)",
            {"acc_gearbox"},
        ),
        (
            lambda f: f["channels/enc_input"].attrs.__delitem__("ppr"),
            "/channels/enc_input: attribute 'ppr' is missing",
            {"enc_input"},
        ),
        (
            lambda f: f.attrs.__delitem__("created_utc"),
            "/: root attribute 'created_utc' is missing",
            set(),
        ),
        (
            lambda f: f["can/can0/frames/timestamp"].resize((7,)),
            "/can/can0/frames/timestamp: holds 7 rows, the table declares 400 (rows)",
            {"can0", "can0/BENCH_SPEED.InputSpeed"},
        ),
        (
            lambda f: f.__delitem__("events/t"),
            "/events/t: is missing",
            set(),
        ),
    ],
)
def test_structural_problems_are_listed_and_the_rest_summarized(
    damaged_copy, damage, problem, left_out
):
    summary = inspect_run(damaged_copy(damage))
    assert summary.problems[0] == problem and summary.all_problems[0] == problem
    names = {c.name for c in summary.channels}
    every = {"acc_gearbox", "enc_input", "enc_output", "can0", "can0/BENCH_SPEED.InputSpeed"}
    assert names == every - left_out
    assert summary.to_dict()["problems"][0] == problem
    json.dumps(summary.to_dict())


def test_damaged_events_are_a_problem_and_none_are_counted(damaged_copy):
    summary = inspect_run(damaged_copy(lambda f: f.__delitem__("events")))
    assert summary.problems == ["/events: group is missing"] and summary.n_events == 0


def test_a_run_declaring_nothing_is_a_problem(tmp_path):
    path = tmp_path / "empty.h5"
    RunWriter(path, []).close()
    _with_declared(path, [])
    assert inspect_run(path).problems == ["the run holds no channels and no CAN buses"]


def test_a_group_renamed_against_its_name_is_a_problem(tmp_path):
    specs = [SampledChannel(name="acc", fs=10.0, unit="g"), EncoderChannel(name="enc", ppr=4)]
    path = tmp_path / "run.h5"
    with RunWriter(path, specs) as writer:
        writer.append_samples("acc", 0.0, np.zeros(10))
    _with_declared(path, specs)
    with h5py.File(path, "r+") as f:
        f.move("channels/acc", "channels/acc\x1b[2J")
    summary = inspect_run(path)
    assert summary.problems == [
        "/channels/acc: declared but missing",
        "/channels/acc\x1b[2J: was never declared",
        "/channels/acc\x1b[2J: attribute 'name' is 'acc', not the group's name",
    ]
    assert [c.name for c in summary.channels] == ["enc"]
