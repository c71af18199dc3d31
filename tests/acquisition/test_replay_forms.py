"""Delimited text the way rigs export it: headerless, no time column, unit rows, comments,
decimal commas, quoted names, trailing delimiters, ms time, edge lists; and every bad form
refused with one line naming the file and line."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import READERS, ReplayFile, open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError, SourceError

from support.cli import assert_one_line_error, run_cli


def write(path, text: str, *, newline: str = "\n"):
    path.write_bytes(text.replace("\n", newline).encode("utf-8"))
    return path


def config(tmp_path, text: str):
    return parse_bench_config(text, path=tmp_path / "bench.toml")


def read_all(file: ReplayFile, name: str = "", *, column=None, fs=None, sensor="s"):
    pieces = list(file.read_channel(name, sensor=sensor, column=column, fs=fs))
    return pieces, np.concatenate([p.samples for p in pieces])


# -- the run-up from another rig: headerless, TAB, no time column, sine tacho ---------------

FS = 1302.0
F_ROT = 10.0  # Hz: 600 rpm
PHASE = 0.3  # rad


@pytest.fixture
def headerless_runup(tmp_path):
    """Vibration in column 1, a once-per-revolution sine in column 2, 2 s at 1302 Hz."""
    t = np.arange(int(2 * FS)) / FS
    vibration = 0.0245430765714399 * np.sin(2 * np.pi * 3 * F_ROT * t)
    tacho = np.sin(2 * np.pi * F_ROT * t - PHASE)
    path = tmp_path / "runup.txt"
    np.savetxt(path, np.column_stack([vibration, tacho]), delimiter="\t", fmt="%.17g")
    return path, vibration, tacho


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


# -- headers, unit rows, preambles ------------------------------------------------------------

DEWESOFT_LIKE = """Dewesoft data export
Start time: 12.03.2024 10:00:00
Sample rate: 1000 Hz

"Time";"AI 1";"Acc X";
[ms];[V];[m/s^2];
0;0,25;-1,5;
1;0,5;-1,25;
2;0,75;-1;
3;1;-0,75;


"""


class TestHeaders:
    def test_a_header_without_time_column_takes_fs(self, tmp_path):
        path = write(tmp_path / "h.csv", "acc,tacho\n0.5,1\n0.25,0\n-0.5,1\n")
        file = open_replay(path)
        assert file.channels() == ["acc", "tacho"] and file.time_column is None
        pieces, samples = read_all(file, "tacho", fs=500.0)
        np.testing.assert_array_equal(samples, [1, 0, 1])
        assert pieces[0].fs == 500.0 and pieces[0].t0 == 0.0
        with pytest.raises(ConfigError, match="set fs"):
            read_all(file, "acc")

    @pytest.mark.parametrize("newline", ["\n", "\r\n"])
    def test_preamble_quoted_header_unit_row_ms_decimal_comma_trailing_delimiter(
        self, tmp_path, newline
    ):
        path = write(tmp_path / "dewe.txt", DEWESOFT_LIKE, newline=newline)
        file = open_replay(path)
        layout = file.layout
        assert (layout.separator, layout.decimal, layout.n_columns) == (";", ",", 3)
        assert layout.names == ("Time", "AI 1", "Acc X")
        assert layout.units == ("ms", "V", "m/s^2")
        assert file.time_column == "Time" and file.channels() == ["AI 1", "Acc X"]
        pieces, samples = read_all(file, "Acc X")
        np.testing.assert_array_equal(samples, [-1.5, -1.25, -1.0, -0.75])
        assert pieces[0].fs == 1000.0 and pieces[0].t0 == 0.0  # ms -> s
        listing = {c.name: c for c in file.list_channels()}
        assert listing["Acc X"].unit == "m/s^2" and listing["AI 1"].unit == "V"
        assert listing["Acc X"].length == 4 and listing["Acc X"].fs == 1000.0
        assert listing["Acc X"].column == 3

    def test_comment_lines_and_a_plain_unit_row(self, tmp_path):
        text = (
            "# logger 7\n% exported by hand\n// v2\nt,acc,volt\ns,g,mV\n0,1,2\n0.5,3,4\n1.0,5,6\n"
        )
        file = open_replay(write(tmp_path / "c.csv", text))
        assert file.layout.units == ("s", "g", "mV") and file.layout.preamble == "header + unit row"
        pieces, samples = read_all(file, "volt")
        np.testing.assert_array_equal(samples, [2, 4, 6])
        assert pieces[0].fs == 2.0

    def test_numpy_savetxt_commented_header(self, tmp_path):
        file = open_replay(write(tmp_path / "s.txt", "# t acc\n0.0 1.0\n0.1 2.0\n0.2 3.0\n"))
        assert file.time_column == "t" and file.channels() == ["acc"]
        assert read_all(file, "acc")[0][0].fs == 10.0

    def test_time_in_ms_from_the_name_and_its_start(self, tmp_path):
        rows = "\n".join(f"{100 + 2 * k},{k}" for k in range(50))
        file = open_replay(write(tmp_path / "ms.csv", "Time [ms],acc\n" + rows + "\n"))
        pieces, samples = read_all(file, "acc")
        assert pieces[0].fs == 500.0 and pieces[0].t0 == pytest.approx(0.1)
        np.testing.assert_array_equal(samples, np.arange(50))

    def test_a_unit_row_that_says_s_makes_a_time_column(self, tmp_path):
        file = open_replay(write(tmp_path / "u.csv", "clock,acc\n[s],[g]\n0,1\n0.25,2\n"))
        assert file.time_column == "clock" and read_all(file, "acc")[0][0].fs == 4.0

    def test_a_windows_code_page_header(self, tmp_path):
        path = tmp_path / "de.csv"
        path.write_bytes("Zeit [s];Beschleunigung [m/s²]\n0;1,5\n0,5;2,5\n".encode("cp1252"))
        file = open_replay(path)
        assert file.layout.encoding == "cp1252" and file.layout.units == ("s", "m/s²")
        pieces, samples = read_all(file, "Beschleunigung [m/s²]")
        np.testing.assert_array_equal(samples, [1.5, 2.5])
        assert pieces[0].fs == 2.0

    def test_names_with_spaces_in_a_space_separated_file(self, tmp_path):
        file = open_replay(write(tmp_path / "fw.txt", "Time    Acc X\n0.00    1\n0.25    2\n"))
        assert file.time_column == "Time" and file.channels() == ["Acc X"]

    def test_empty_fields_and_nan_are_nan(self, tmp_path):
        file = open_replay(write(tmp_path / "n.csv", "a,b\n1,\n2,nan\n3,4\n"))
        np.testing.assert_array_equal(read_all(file, "b", fs=1.0)[1], [np.nan, np.nan, 4.0])

    def test_a_name_and_a_column_must_agree(self, tmp_path):
        file = open_replay(write(tmp_path / "a.csv", "a,b\n1,2\n3,4\n"))
        assert file.holds("b", 2) and not file.holds("a", 2)
        assert "column 2 of sensor 's' is 'b', not 'a'" in str(file.missing("a", "s", 2))

    def test_duplicate_names_are_bound_by_column(self, tmp_path):
        file = open_replay(write(tmp_path / "d.csv", "x,x,y\n1,2,3\n4,5,6\n"))
        assert not file.holds("x") and "2 columns are named 'x'" in str(file.missing("x", "s"))
        np.testing.assert_array_equal(read_all(file, column=2, fs=1.0)[1], [2, 5])
        assert [c.name for c in file.list_channels()] == ["", "", "y"]


# -- edge lists ------------------------------------------------------------------------------

EDGES = np.array([0.0125, 0.0375, 0.0625, 0.0875, 0.1125, 0.125, 0.1375])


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


# -- streaming and bad forms ---------------------------------------------------------------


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


BAD_TEXT = {
    "empty": ("", "empty file"),
    "blank": ("\n\n  \n", "empty file"),
    "header only": ("time,acc\n", "no rows of numbers"),
    "text column": (
        "t,acc,state\n0,1,OK\n1,2,OK\n",
        "column 3 holds text 'OK' among numbers",
        "bad.csv: line 2)",
    ),
    "text among numbers": (
        "t,acc\n0,1\n1,x\n2,3\n",
        "column 2 holds text 'x' among numbers",
        "bad.csv: line 3)",
    ),
    "ragged": (
        "t,acc\n0,1\n1\n2,3\n",
        "ragged rows: a row of 1 field among rows of 2",
        "bad.csv: line 3)",
    ),
    "too many": (
        "t,acc\n0,1\n1,2,3\n2,3\n",
        "ragged rows: a row of 3 fields among rows of 2",
        "bad.csv: line 3)",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_TEXT))
def test_bad_text_is_one_line_naming_the_file(capsys, tmp_path, case):
    text, *fragments = BAD_TEXT[case]
    path = write(tmp_path / "bad.csv", text)
    code, out, err = run_cli(capsys, "import", str(path), "--list")
    assert_one_line_error(code, err, *fragments, "bad.csv")
    assert out == ""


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


def test_a_missing_file(tmp_path):
    with pytest.raises(SourceError, match="replay file not found"):
        open_replay(tmp_path / "absent.txt")


# -- import --list and --starter-config ------------------------------------------------------


def kinds(config: dict) -> dict[str, str]:
    return {s["name"]: s["kind"] for s in config["sensor"]}


class TestStarterConfig:
    def test_headerless_with_the_rate_given(self, starter_round_trip, headerless_runup):
        path, vibration, tacho = headerless_runup
        config, run_path = starter_round_trip(path, fs=FS)
        assert kinds(config) == {"runup_col1": "analog", "runup_col2": "analog"}
        assert [s["replay"] for s in config["sensor"]] == [
            {"column": 1, "file": "runup.txt"},
            {"column": 2, "file": "runup.txt"},
        ]
        with open_run(run_path) as run:
            assert run.sampled["runup_col2"].read().fs == FS
            np.testing.assert_allclose(run.sampled["runup_col2"].read().samples, tacho, rtol=1e-6)
            np.testing.assert_allclose(
                run.sampled["runup_col1"].read().samples, vibration, rtol=1e-6
            )

    def test_headerless_without_a_rate_asks_for_fs(self, capsys, tmp_path, headerless_runup):
        out = tmp_path / "bench.toml"
        code, _, err = run_cli(
            capsys, "import", str(headerless_runup[0]), "--starter-config", str(out)
        )
        assert_one_line_error(code, err, "column 1 has no sample rate", "--fs HZ", "runup.txt")
        assert not out.exists()

    def test_units_make_kinds_and_the_rate_comes_from_the_time_column(
        self, starter_round_trip, tmp_path
    ):
        path = write(tmp_path / "dewe.txt", DEWESOFT_LIKE)
        config, run_path = starter_round_trip(path)
        assert kinds(config) == {"AI_1": "analog", "Acc_X": "accelerometer"}
        volts, acc = config["sensor"]
        assert (volts["quantity"], volts["unit"], volts["fs"]) == ("voltage", "V", 1000.0)
        assert (acc["unit"], acc["replay"]["channel"]) == ("m/s^2", "Acc X")
        with open_run(run_path) as run:
            np.testing.assert_array_equal(
                run.sampled["Acc_X"].read().samples, [-1.5, -1.25, -1.0, -0.75]
            )
            assert run.sampled["AI_1"].spec.unit == "V"

    def test_an_edge_list_becomes_an_encoder(self, starter_round_trip, tmp_path):
        path = write(
            tmp_path / "counter.csv",
            "\n".join(repr(float(e)) for e in EDGES) + "\n",
            newline="\r\n",
        )
        config, run_path = starter_round_trip(path)
        (sensor,) = config["sensor"]
        assert (sensor["kind"], sensor["ppr"], sensor["replay"]) == (
            "encoder",
            1,
            {"column": 1, "file": "counter.csv"},
        )
        with open_run(run_path) as run:
            np.testing.assert_array_equal(run.encoders["counter_col1"].read(), EDGES)

    def test_a_channel_named_tacho_becomes_a_tacho_with_levels(self, starter_round_trip, tmp_path):
        t = np.arange(4000) / 2000.0
        tacho = 2.5 + 2.5 * np.sin(2 * np.pi * 25 * t)  # 0 ... 5 V, 25 rev/s
        rows = "\n".join(f"{a:.4f},{b:.6f},0" for a, b in zip(t, tacho, strict=True))
        path = write(tmp_path / "bench.csv", "time,Tacho [V],acc [g]\n" + rows + "\n")
        config, run_path = starter_round_trip(path)
        assert kinds(config) == {"Tacho_V": "tacho", "acc_g": "accelerometer"}
        sensor = config["sensor"][0]
        assert sensor["ppr"] == 1 and sensor["fs"] == 2000.0
        assert sensor["threshold_low"] == sensor["threshold_high"] == "auto"
        text = (tmp_path / "starter.toml").read_text()
        assert "30 % / 70 % of its range: 1.5 / 3.5" in text  # of 0 ... 5 V
        with open_run(run_path) as run:
            edges = run.encoders["Tacho_V"].read()
        # the pulse train crosses its middle (2.5 V) upwards at k / 25 s
        np.testing.assert_allclose(edges, np.arange(1, 50)[: edges.size] / 25.0, atol=1e-5)
        assert edges.size >= 48

    def test_list_shows_names_columns_rates_units_lengths(self, capsys, tmp_path):
        path = write(tmp_path / "dewe.txt", DEWESOFT_LIKE)
        code, out, err = run_cli(capsys, "import", str(path), "--list")
        assert code == 0, err
        assert "header + unit row; time column 'Time'" in out
        rows = [line for line in out.splitlines() if "Acc X" in line or "AI 1" in line]
        assert len(rows) == 2
        assert all("1000" in r and "4" in r and "samples" in r for r in rows)
        assert 'channel = "Acc X"' in rows[1] and "m/s^2" in rows[1]


# -- time columns as exports round them ------------------------------------------------------


def time_file(path, t, *, fmt: str, values=None):
    """A ``time,acc`` file with the times written with ``fmt`` and acc = sample number."""
    values = np.arange(t.size, dtype=float) if values is None else values
    rows = "\n".join(f"{a:{fmt}},{float(b)!r}" for a, b in zip(t, values, strict=True))
    return write(path, "time,acc\n" + rows + "\n")


def acc_config(tmp_path, fs: float, extra: str = ""):
    return config(
        tmp_path,
        f'[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = {fs}\n{extra}'
        'replay = { channel = "acc" }\n',
    )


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
        assert code == 0 and err == "", err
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


# -- values that do not fit the sensor's dtype ------------------------------------------------


class TestDtype:
    def test_a_value_beyond_float32_is_one_line_naming_file_line_and_channel(
        self, capsys, tmp_path, recwarn
    ):
        t = np.arange(200) / 2000.0
        values = np.ones(200)
        values[101] = 1e308
        path = time_file(tmp_path / "huge.tsv", t, fmt=".6f", values=values)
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
            "value 1e+308 at line 103 (channel 'acc' of sensor 'acc')",
            "does not fit its dtype float32",
            'set dtype = "float64"',
            "huge.tsv",
        )
        assert not out.exists() and not [w for w in recwarn if "overflow" in str(w.message)]

    def test_float64_keeps_it(self, tmp_path, recwarn):
        values = np.ones(200)
        values[101] = 1e308
        path = time_file(tmp_path / "huge.tsv", np.arange(200) / 2000.0, fmt=".6f", values=values)
        bench = acc_config(tmp_path, 2000.0, 'dtype = "float64"\n')
        with open_run(import_files([path], bench, tmp_path / "run.h5").path) as run:
            np.testing.assert_array_equal(run.sampled["acc"].read().samples, values)
        assert not recwarn.list

    def test_an_integer_dtype_takes_whole_numbers_only(self, tmp_path):
        t = np.arange(100) / 1000.0
        path = time_file(tmp_path / "counts.csv", t, fmt=".3f", values=np.arange(100) - 50.0)
        bench = acc_config(tmp_path, 1000.0, 'dtype = "int16"\n')
        with open_run(import_files([path], bench, tmp_path / "run.h5").path) as run:
            stored = run.sampled["acc"].read().samples
        np.testing.assert_array_equal(stored, np.arange(100) - 50)
        half = time_file(tmp_path / "half.csv", t, fmt=".3f", values=np.arange(100) / 2)
        with pytest.raises(
            SourceError, match=r"value 0.5 at line 3 .* does not fit its dtype int16"
        ):
            import_files([half], bench, tmp_path / "run2.h5")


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


# -- kinds guessed from names -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("Drehzahl", "tacho"),
        ("n_motor", "tacho"),
        ("rpm_pulse", "tacho"),
        ("keyphasor", "tacho"),
        ("Tacho", "tacho"),
        ("Impuls", "tacho"),
        ("Drehzahl [rpm]", "analog"),  # a speed signal, not pulses
        ("acc", "analog"),
    ],
)
def test_names_that_say_pulses_or_speed_make_a_tacho(starter_round_trip, tmp_path, name, kind):
    t = np.arange(2000) / 1000.0
    pulses = np.where((t * 20) % 1 < 0.3, 5.0, 0.0)
    rows = "".join(f"{a:.3f},{b:.1f}\n" for a, b in zip(t, pulses, strict=True))
    path = write(tmp_path / "speed.csv", f"time,{name}\n" + rows)
    config, _ = starter_round_trip(path)
    assert [s["kind"] for s in config["sensor"]] == [kind]


def test_a_speed_named_signal_without_pulses_stays_analog(starter_round_trip, tmp_path):
    t = np.arange(2000) / 1000.0
    rows = "".join(f"{a:.3f},{1000 + 500 * a:.1f}\n" for a in t)
    path = write(tmp_path / "speed.csv", "time,speed\n" + rows)
    config, _ = starter_round_trip(path)
    assert [s["kind"] for s in config["sensor"]] == ["analog"]
    assert (tmp_path / "starter.toml").read_text().endswith("}\n")
