"""Time columns as exports round them: the rate and start of their grid, dropped blocks as
new segments, times that repeat, go back or stray refused naming the line."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli, without_progress
from support.replay import acc_config, read_all, time_file


class TestRoundedTimeColumns:
    @pytest.mark.parametrize("fmt", [".4f", ".3f"])  # steps 0.0007/0.0008 s; 0.000/0.001 s
    def test_a_rounded_time_column_gives_the_rate_and_start_of_its_grid(self, tmp_path, fmt):
        t = np.arange(13020) / 1302.0
        path = time_file(tmp_path / "rounded.csv", t, fmt=fmt)
        pieces, samples = read_all(open_replay(path), "acc")
        assert [(p.t0, p.fs) for p in pieces] == [(0.0, 1302.0)]
        np.testing.assert_array_equal(samples, np.arange(t.size))
        (info,) = open_replay(path).list_channels()
        assert info.fs == 1302.0

    def test_float32_times_far_from_zero(self, tmp_path):
        t = (1000.0 + np.arange(20000) / 2000.0).astype(np.float32)
        path = time_file(tmp_path / "f32.csv", t.astype(float), fmt=".9g")
        pieces, _ = read_all(open_replay(path), "acc")
        assert [(p.t0, p.fs) for p in pieces] == [(1000.0, 2000.0)]

    def test_read_in_blocks_the_grid_goes_on_in_one_segment(self, tmp_path, monkeypatch):
        import torsionlab.acquisition.replay.delimited as delimited

        monkeypatch.setattr(delimited, "CHUNK_SAMPLES", 64)  # blocks of 4 KiB: ~300 rows
        t = np.arange(5000) / 1302.0
        path = time_file(tmp_path / "rounded.csv", t, fmt=".4f")
        pieces, _ = read_all(open_replay(path), "acc")
        assert len(pieces) > 10 and {p.fs for p in pieces} == {1302.0}
        starts = np.cumsum([0] + [p.samples.size for p in pieces[:-1]])
        np.testing.assert_allclose([p.t0 for p in pieces], starts / 1302.0, atol=1e-12)
        summary = import_files([path], acc_config(tmp_path, 1302.0), tmp_path / "run.h5")
        assert summary.notes == []
        with open_run(summary.path) as run:
            assert len(run.sampled["acc"].segment_bounds()) == 1
            np.testing.assert_array_equal(run.sampled["acc"].read().samples, np.arange(5000))

    def test_a_dropped_block_is_a_new_segment_with_a_note(self, capsys, tmp_path):
        t = np.arange(20000) / 2000.0
        t[10000:] += 0.5  # 0.5 s lost, then the same rate
        path = time_file(tmp_path / "gap.csv", t, fmt=".6f")
        pieces, _ = read_all(open_replay(path), "acc")
        assert [(p.t0, p.samples.size) for p in pieces] == [(0.0, 10000), (5.5, 10000)]
        bench = tmp_path / "bench.toml"
        bench.write_text(
            '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 2000\n'
            'replay = { channel = "acc" }\n'
        )
        out = tmp_path / "run.h5"
        code, stdout, err = run_cli(
            capsys, "import", str(path), "--config", str(bench), "--out", str(out)
        )
        assert code == 0 and without_progress(err) == "", err
        assert (
            "note: time column 'time' jumps from t = 4.9995 s to 5.5 s: the samples after it "
            "are a new segment" in stdout
        )
        with open_run(out) as run:
            segments = run.sampled["acc"].segment_bounds()
        assert [(start, t0) for start, t0, _ in segments] == [(0, 0.0), (10000, 5.5)]

    @pytest.mark.parametrize(
        ("change", "line", "fragment"),
        [
            (
                lambda t: t.__setitem__(5001, t[5000]),
                5003,
                "does not increase: t = 2.5 s after 2.5 s",
            ),
            (
                lambda t: t.__setitem__(slice(5000, 5010), t[5000:5010][::-1]),
                5003,
                "does not increase",
            ),
            (
                lambda t: t.__setitem__(5001, t[5001] + 0.0002),
                5003,
                "is not sampled at a constant rate",
            ),
            (
                lambda t: t.__setitem__(slice(5001, None), t[5001:] + 0.0002),
                5003,
                "is not sampled at a constant rate",
            ),
        ],
        ids=["repeat", "back", "off the grid", "a step of 1.4 periods"],
    )
    def test_times_that_repeat_go_back_or_stray_are_refused_naming_the_line(
        self, capsys, tmp_path, change, line, fragment
    ):
        t = np.arange(20000) / 2000.0
        change(t)
        path = time_file(tmp_path / "bad.csv", t, fmt=".6f")
        bench = tmp_path / "bench.toml"
        bench.write_text(
            '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 2000\n'
            'replay = { channel = "acc" }\n'
        )
        out = tmp_path / "run.h5"
        code, _, err = run_cli(
            capsys, "import", str(path), "--config", str(bench), "--out", str(out)
        )
        assert_one_line_error(
            code,
            err,
            "time column 'time' (read for sensor 'acc')",
            fragment,
            f"bad.csv: line {line})",
        )
        assert "sensor 'time'" not in err and not out.exists()

    def test_jitter_beyond_the_rounding_is_refused(self, tmp_path):
        t = np.arange(2000) / 2000.0 + np.random.default_rng(3).normal(0.0, 2e-5, 2000)
        path = time_file(tmp_path / "jitter.csv", t, fmt=".6f")
        with pytest.raises(SourceError, match="time column 'time' is not sampled at a constant"):
            open_replay(path).list_channels()

    def test_jitter_within_one_percent_of_a_step_is_accepted(self, tmp_path):
        t = np.arange(2000) / 2000.0 + np.random.default_rng(3).normal(0.0, 1e-8, 2000)
        path = time_file(tmp_path / "jitter.csv", t, fmt=".9f")
        pieces, _ = read_all(open_replay(path), "acc")
        assert [p.fs for p in pieces] == [2000.0] and abs(pieces[0].t0) < 1e-7


def test_a_rate_change_between_chunks_is_refused(tmp_path, monkeypatch):
    import torsionlab.acquisition.replay.delimited as delimited

    monkeypatch.setattr(delimited, "CHUNK_SAMPLES", 100)
    t = np.concatenate([np.arange(100) * 0.001, 0.1 + np.arange(100) * 0.002])
    csv = tmp_path / "data.csv"
    csv.write_text("time,acc\n" + "\n".join(f"{x:.6f},1" for x in t) + "\n")
    text = '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 1000.0\nreplay = { channel = "acc" }\n'
    with pytest.raises(
        SourceError, match=r"(changes from 1000 to 500 Hz|not sampled at a constant rate)"
    ):
        import_files([csv], config(tmp_path, text), tmp_path / "run.h5")
