"""The layout of delimited text: unit rows, comments, preambles, decimal commas, quoted
names, trailing delimiters, code pages, byte-order marks; and every bad form refused
with one line naming the file and line."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError

from support.bench import config
from support.cli import assert_one_line_error, run_cli
from support.replay import DEWESOFT_LIKE, read_all, write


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


def test_csv_with_a_bom_and_european_decimals(tmp_path):
    csv = tmp_path / "export.csv"
    rows = "\n".join(f"{i / 100:.2f};{i * 1.5:.1f}".replace(".", ",") for i in range(20))
    csv.write_bytes(("\ufeffTime [s];Acc 1\n" + rows + "\n").encode("utf-8"))
    text = '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 100.0\nreplay = { channel = "Acc 1" }\n'
    summary = import_files([csv], config(tmp_path, text), tmp_path / "run.h5")
    with open_run(summary.path) as run:
        np.testing.assert_allclose(run.sampled["acc"].read().samples, np.arange(20) * 1.5)
