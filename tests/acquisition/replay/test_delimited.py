"""Delimited text the way rigs export it: headerless, no time column, edge lists, files
larger than a block, header names with a bracketed unit, edge lists with a glitch; bad
rows past the sniffed head refused with one line naming the file and line."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError, SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli
from support.replay import EDGES, F_ROT, FS, PHASE, read_all, write


class TestHeaderless:
    def test_columns_by_index_at_the_configured_rate(self, headerless_runup):
        path, vibration, tacho = headerless_runup
        file = open_replay(path)
        assert file.channels() == [] and file.layout.names is None
        assert file.layout.time_index is None and file.layout.separator == "\t"
        pieces, samples = read_all(file, column=2, fs=FS)
        np.testing.assert_array_equal(samples, tacho)
        assert pieces[0].t0 == 0.0 and all(p.fs == FS for p in pieces)
        np.testing.assert_array_equal(read_all(file, column=1, fs=FS)[1], vibration)

    def test_import_detects_the_tacho_edges(self, tmp_path, headerless_runup):
        path, vibration, _ = headerless_runup
        bench = config(
            tmp_path,
            f"""
[[sensor]]
name = "vib"
kind = "accelerometer"
fs = {FS}
replay = {{ column = 1 }}
[[sensor]]
name = "tacho"
kind = "tacho"
ppr = 1
fs = {FS}
threshold_low = -0.5
threshold_high = 0.5
replay = {{ column = 2 }}
""",
        )
        summary = import_files([path], bench, tmp_path / "run.h5")
        with open_run(summary.path) as run:
            np.testing.assert_allclose(run.sampled["vib"].read().samples, vibration, rtol=1e-6)
            edges = run.encoders["tacho"].read()
        # rising zero crossings of sin(2 pi f t - phase): t_k = (k + phase / 2 pi) / f
        expected = (np.arange(20) + PHASE / (2 * np.pi)) / F_ROT
        assert edges.size >= expected.size - 1
        nearest = expected[np.argmin(np.abs(expected[:, None] - edges[None, :]), axis=0)]
        np.testing.assert_allclose(edges, nearest, atol=2e-6)

    def test_without_a_rate_the_sensor_is_named_and_fs_asked_for(self, headerless_runup):
        file = open_replay(headerless_runup[0])
        with pytest.raises(ConfigError, match=r"sensor 'tacho' no fs: set fs"):
            read_all(file, column=2, sensor="tacho")

    def test_a_name_binding_is_refused_with_the_columns_to_choose(
        self, capsys, tmp_path, headerless_runup
    ):
        bench = write(
            tmp_path / "bench.toml",
            f'[[sensor]]\nname = "tacho"\nkind = "accelerometer"\nfs = {FS}\n'
            'replay = { channel = "tacho" }\n',
        )
        code, _, err = run_cli(
            capsys, "import", str(headerless_runup[0]), "--config", str(bench), "--out",
            str(tmp_path / "run.h5"),
        )  # fmt: skip
        assert_one_line_error(
            code, err, "no header", "sensor 'tacho'", "replay = { column = N }", "1-2", "runup.txt"
        )
        assert not (tmp_path / "run.h5").exists()

    @pytest.mark.parametrize("column", [0, 3])
    def test_a_column_out_of_range(self, capsys, tmp_path, headerless_runup, column):
        bench = write(
            tmp_path / "bench.toml",
            f'[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = {FS}\n'
            f"replay = {{ column = {column} }}\n",
        )
        code, _, err = run_cli(
            capsys, "import", str(headerless_runup[0]), "--config", str(bench), "--out",
            str(tmp_path / "run.h5"),
        )  # fmt: skip
        if column == 0:
            assert_one_line_error(code, err, "bench.toml: sensor 'acc'.replay.column", "positive")
        else:
            assert_one_line_error(code, err, "column 3 of sensor 'acc' is out of range", "has 2")

    def test_whitespace_columns_as_matlab_save_ascii_writes_them(self, tmp_path):
        path = write(tmp_path / "m.txt", "   1.0000000e+00  -2.5000000e-01\n   3.0e+00   4.0e+00\n")
        file = open_replay(path)
        assert file.layout.separator == " " and file.layout.n_columns == 2
        np.testing.assert_array_equal(read_all(file, column=2, fs=1.0)[1], [-0.25, 4.0])


# -- edge lists --------------------------------------------------------------------------------


class TestEdgeLists:
    @pytest.mark.parametrize("header", ["t_edge_s\n", ""])
    @pytest.mark.parametrize("newline", ["\n", "\r\n"])
    def test_one_column_of_edge_times_imports_as_encoder_edges(self, tmp_path, header, newline):
        path = write(
            tmp_path / "edges.csv",
            header + "\n".join(repr(float(e)) for e in EDGES) + "\n",
            newline=newline,
        )
        file = open_replay(path)
        (info,) = file.list_channels()
        assert info.edges and info.length == EDGES.size and info.fs is None
        binding = 'channel = "t_edge_s"' if header else "column = 1"
        bench = config(
            tmp_path,
            f'[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 4\nreplay = {{ {binding} }}\n',
        )
        summary = import_files([path], bench, tmp_path / "run.h5")
        with open_run(summary.path) as run:
            np.testing.assert_array_equal(run.encoders["enc"].read(), EDGES)

    def test_decimal_commas_under_a_header(self, tmp_path):
        text = "t_edge_s\n" + "\n".join(repr(float(e)).replace(".", ",") for e in EDGES) + "\n"
        file = open_replay(write(tmp_path / "e.csv", text))
        assert file.layout.decimal == "," and file.layout.n_columns == 1
        values = np.concatenate(list(file.read_values("t_edge_s", sensor="enc")))
        np.testing.assert_array_equal(values, EDGES)

    def test_edge_times_in_ms_come_back_in_s(self, tmp_path):
        text = "t_edge [ms]\n" + "\n".join(repr(float(e) * 1000) for e in EDGES) + "\n"
        file = open_replay(write(tmp_path / "e.csv", text))
        values = np.concatenate(list(file.read_values("t_edge [ms]", sensor="enc")))
        np.testing.assert_allclose(values, EDGES, rtol=1e-15)


# -- streaming and bad rows --------------------------------------------------------------------


class TestStreaming:
    def test_a_file_larger_than_a_block_comes_back_exactly_in_bounded_pieces(
        self, tmp_path, monkeypatch
    ):
        import torsionlab.acquisition.replay.delimited as delimited

        monkeypatch.setattr(delimited, "CHUNK_SAMPLES", 4096)  # blocks of 8 KiB
        n = 20000
        rows = "\n".join(f"{k / 1000:.3f};{k % 7 - 3}" for k in range(n))
        file = open_replay(write(tmp_path / "big.csv", "time;acc\n" + rows + "\n"))
        pieces, samples = read_all(file, "acc")
        assert len(pieces) > 10 and max(p.samples.size for p in pieces) <= 8192 // 4
        np.testing.assert_array_equal(samples, np.arange(n) % 7 - 3)
        assert {p.fs for p in pieces} == {1000.0}
        np.testing.assert_allclose(
            [p.t0 for p in pieces[1:]], np.cumsum([p.samples.size for p in pieces[:-1]]) / 1000
        )

    @pytest.mark.parametrize(
        ("bad_row", "message"),
        [
            ("99.0", "ragged rows: a row of 1 field among rows of 2"),
            ("99.0,oops", "holds text 'oops' among numbers"),
        ],
    )
    def test_a_bad_row_past_the_head_names_its_line(
        self, capsys, tmp_path, monkeypatch, bad_row, message
    ):
        rows = [f"{k / 1000:.3f},{k}" for k in range(40000)]  # 400 KiB: beyond the sniffed head
        rows[30000] = bad_row
        path = write(tmp_path / "late.csv", "time,acc\n" + "\n".join(rows) + "\n")
        bench = write(
            tmp_path / "bench.toml",
            '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 1000.0\nreplay = { channel = "acc" }\n',
        )
        code, _, err = run_cli(
            capsys, "import", str(path), "--config", str(bench), "--out", str(tmp_path / "r.h5")
        )
        assert_one_line_error(code, err, message, "late.csv: line 30002")
        assert not (tmp_path / "r.h5").exists()


# -- header names with a unit in brackets, in the Windows code page ----------------------------


@pytest.fixture
def german_export(tmp_path):
    """``Zeit [s];Beschl. [m/s²];Drehzahl µ [V]`` in Windows-1252, a keyphasor at 10 rev/s."""
    t = np.arange(4000) / 2000.0
    pulses = np.where((t * 10) % 1 < 0.2, 5.0, 0.0)
    rows = "".join(
        f"{a:.6f};{np.sin(40 * a):.6f};{b:.1f}\r\n" for a, b in zip(t, pulses, strict=True)
    )
    path = tmp_path / "cp1252.csv"
    path.write_bytes(("Zeit [s];Beschl. [m/s²];Drehzahl µ [V]\r\n" + rows).encode("cp1252"))
    return path


class TestBracketedUnits:
    def test_list_shows_the_header_text_and_its_binding(self, capsys, german_export):
        code, out, err = run_cli(capsys, "import", str(german_export), "--list")
        assert code == 0, err
        assert "time column 'Zeit [s]'" in out
        assert 'channel = "Beschl. [m/s²]"' in out and 'channel = "Drehzahl µ [V]"' in out
        assert "│ Beschl. [m/s²] " in out

    @pytest.mark.parametrize("name", ["Beschl. [m/s²]", "Beschl.", " Beschl. "])
    def test_a_binding_with_or_without_the_unit(self, tmp_path, german_export, name):
        file = open_replay(german_export)
        assert file.holds(name) and file.holds(name, 2) and not file.holds(name, 3)
        samples = read_all(file, name)[1]
        np.testing.assert_allclose(samples[:3], np.sin(40 * np.arange(3) / 2000.0), atol=1e-6)

    def test_the_starter_config_round_trip_finds_the_keyphasor(
        self, starter_round_trip, german_export
    ):
        config, run_path = starter_round_trip(german_export)
        assert [(s["name"], s["kind"], s["replay"]["channel"]) for s in config["sensor"]] == [
            ("Beschl._m_s", "accelerometer", "Beschl. [m/s²]"),
            ("Drehzahl_V", "tacho", "Drehzahl µ [V]"),
        ]
        with open_run(run_path) as run:
            edges = run.encoders["Drehzahl_V"].read()
        np.testing.assert_allclose(np.diff(edges), 0.1, atol=1e-3)


# -- edge lists with a glitch ----------------------------------------------------------------


EDGES_60 = np.cumsum(np.full(3000, 1 / 600.0))  # 60 ppr at 600 rpm


def glitched(kind: str):
    edges = EDGES_60.copy()
    if kind == "swapped":
        edges[1000:1003] = edges[1000:1003][::-1]
        return edges
    return np.insert(edges, 2000, edges[2000])


class TestGlitchedEdgeLists:
    @pytest.mark.parametrize(("kind", "line"), [("swapped", 1002), ("duplicated", 2002)])
    def test_list_calls_it_an_edge_list_and_starter_config_names_the_line(
        self, capsys, tmp_path, kind, line
    ):
        path = tmp_path / "edges.txt"
        np.savetxt(path, glitched(kind), fmt="%.9f")
        code, out, err = run_cli(capsys, "import", str(path), "--list")
        assert code == 0, err
        assert f"edge times in s (edge times do not increase at line {line})" in out
        code, _, err = run_cli(
            capsys, "import", str(path), "--starter-config", str(tmp_path / "b.toml")
        )
        assert_one_line_error(
            code, err, f"column 1: edge times do not increase at line {line}", "edges.txt"
        )

    @pytest.mark.parametrize(("kind", "line"), [("swapped", 1002), ("duplicated", 2002)])
    def test_import_as_an_encoder_names_the_line(self, tmp_path, monkeypatch, kind, line):
        import torsionlab.acquisition.replay.delimited as delimited

        monkeypatch.setattr(delimited, "CHUNK_SAMPLES", 1024)  # the glitch past the first block
        path = tmp_path / "edges.txt"
        np.savetxt(path, glitched(kind), fmt="%.9f")
        bench = config(
            tmp_path,
            '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 60\nreplay = { column = 1 }\n',
        )
        with pytest.raises(SourceError, match=f"edge times do not increase at line {line}: "):
            import_files([path], bench, tmp_path / "run.h5")
        assert not (tmp_path / "run.h5").exists()

    def test_a_sampled_column_is_not_an_edge_list(self, tmp_path):
        path = tmp_path / "signal.txt"
        np.savetxt(path, np.sin(np.arange(3000) * 0.1) + np.arange(3000) * 1e-3, fmt="%.9f")
        (info,) = open_replay(path).list_channels()
        assert not info.edges and info.values_text == "samples"

    @pytest.mark.parametrize("header", ["t_edge_ms", "Edge [ms]"])
    def test_edges_in_ms_show_their_unit_and_the_conversion(self, capsys, tmp_path, header):
        path = write(
            tmp_path / "e.csv", header + "\n" + "".join(f"{20.0 * k}\n" for k in range(1, 50))
        )
        (info,) = open_replay(path).list_channels()
        assert (info.unit, info.values_text) == ("ms", "edge times, ms -> s")
        values = np.concatenate(list(open_replay(path).read_values(header, sensor="e")))
        np.testing.assert_allclose(values, 0.02 * np.arange(1, 50))
