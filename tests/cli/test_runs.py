"""`torsionlab runs DIR`: the table of a bench folder, --json, --csv (atomic, never over a
file without --force), --tag filters, --all, --recursive, damaged and unfinished files
listed, an empty folder said so (exit 0), a missing folder refused in one line (exit 2)."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from torsionlab.cli import app

from support.cli import assert_one_line_error, run_cli
from support.runfolders import write_run, write_run_folder


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    path = tmp_path_factory.mktemp("cli-runs") / "bench"
    write_run_folder(path)
    return path


def _rows(out: str) -> dict[str, str]:
    """The table's rows by their file, the cells a row wraps onto more lines joined."""
    rows: dict[str, list[str]] = {}
    for line in out.splitlines():
        cells = [cell.strip() for cell in line.strip("│").split("│")]
        if not line.startswith("│ "):
            continue
        if cells[0]:
            name, rows[cells[0]] = cells[0], cells
        else:
            rows[name] = [f"{a} {b}".strip() for a, b in zip(rows[name], cells, strict=True)]
    return {name: " | ".join(cells) for name, cells in rows.items()}


def test_the_table_lists_each_run(folder):
    result = CliRunner().invoke(app, ["runs", str(folder)])
    assert result.exit_code == 0, result.output
    rows = _rows(result.output)
    late = rows["b_late.h5"]
    for text in ("2026-03-02 10:00:00", "2.0", "bench A / A. Tester", "gear3 hot", "ok"):
        assert text in late, late
    assert "second run-up of the morning, oil at..." in late  # notes cut to 40 characters
    assert "unfinished" in rows["c_unfinished.partial.h5"]
    assert "truncated HDF5 file" in rows["f_truncated.h5"]
    assert "/channels/enc_input: attribute 'ppr' is missing" in rows["g_damaged.h5"]
    assert "results.h5" not in rows and "scope.h5" not in rows
    assert result.output.strip().endswith(f"9 run files in {folder}")
    names = list(rows)
    assert names.index("z_early.h5") < names.index("b_late.h5") < names.index("a_no_start.h5")


def test_json_gives_every_field(folder):
    result = CliRunner().invoke(app, ["runs", str(folder), "--json"])
    assert result.exit_code == 0, result.output
    entries = json.loads(result.output)
    assert [e["name"] for e in entries][:2] == ["z_early.h5", "b_late.h5"]
    late = entries[1]
    assert late["tags"] == ["gear3", "hot", "torque=150Nm"] and late["integrity"] == "ok"
    assert late["start_utc"] == "2026-03-02T10:00:00.000000Z"
    assert 1000 < late["input_rpm_min"] < late["input_rpm_max"] < 2000
    assert late["notes"].endswith("150 N m") and late["speed_channel"] == "enc_input"


def test_tag_filters(folder):
    code, out, _ = run_cli_json(folder, "--tag", "gear3", "--tag", "hot")
    assert code == 0 and [e["name"] for e in out] == ["b_late.h5"]
    code, out, _ = run_cli_json(folder, "--tag", "torque")
    assert [e["name"] for e in out] == ["z_early.h5", "b_late.h5"]
    code, out, _ = run_cli_json(folder, "--tag", "torque=100Nm", "--recursive")
    assert [e["name"] for e in out] == ["z_early.h5"]


def run_cli_json(folder, *args):
    result = CliRunner().invoke(app, ["runs", str(folder), "--json", *args])
    return result.exit_code, json.loads(result.output), result


def test_no_run_matching_the_tags_is_said(capsys, folder):
    code, out, err = run_cli(capsys, "runs", str(folder), "--tag", "cold")
    assert code == 0 and out == f"no run files in {folder} tagged cold\n" and err == ""


def test_a_tag_that_is_none_is_one_line(capsys, folder):
    code, _, err = run_cli(capsys, "runs", str(folder), "--tag", "two words")
    assert_one_line_error(code, err, "tag='two words' must be 1 to 64 letters", "(--tag)")


def test_all_lists_the_other_files(folder):
    result = CliRunner().invoke(app, ["runs", str(folder), "--all"])
    rows = _rows(result.output)
    assert "not a run file (torsionlab results" in rows["results.h5"]
    assert "not a run file (HDF5 file of another" in rows["scope.h5"]


def test_recursive_descends(folder):
    plain = CliRunner().invoke(app, ["runs", str(folder)]).output
    deep = CliRunner().invoke(app, ["runs", str(folder), "-r"]).output
    assert "day2/run.h5" not in plain and "day2/run.h5" in deep


def test_csv_is_written_once_and_replaced_with_force(capsys, tmp_path, folder):
    out = tmp_path / "runs.csv"
    code, stdout, err = run_cli(capsys, "runs", str(folder), "--csv", str(out))
    assert code == 0, err
    assert stdout.strip().endswith(f"csv: {out}")
    with out.open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["name"] for r in rows][:2] == ["z_early.h5", "b_late.h5"]
    assert rows[1]["tags"] == "gear3 hot torque=150Nm"
    out.write_text("precious")
    code, _, err = run_cli(capsys, "runs", str(folder), "--csv", str(out))
    assert_one_line_error(code, err, "output exists; use --force", str(out))
    assert out.read_text() == "precious"
    code, _, err = run_cli(capsys, "runs", str(folder), "--csv", str(out), "--force", "--json")
    assert code == 0, err
    assert out.read_text().startswith("path,name,is_run,")
    assert [p.name for p in tmp_path.iterdir()] == ["runs.csv"]  # no temporary left


def test_an_empty_folder_is_said_and_exits_0(capsys, tmp_path):
    code, out, err = run_cli(capsys, "runs", str(tmp_path))
    assert code == 0 and out == f"no run files in {tmp_path}\n" and err == ""
    code, out, _ = run_cli(capsys, "runs", str(tmp_path), "--json")
    assert code == 0 and json.loads(out) == []


def test_a_folder_of_other_files_only_holds_no_run(capsys, tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    code, out, _ = run_cli(capsys, "runs", str(tmp_path))
    assert code == 0 and out == f"no run files in {tmp_path}\n"


@pytest.mark.parametrize(
    ("name", "message"), [("none", "folder not found"), ("run.h5", "is a file, not a folder")]
)
def test_a_missing_folder_or_a_file_is_one_line(capsys, tmp_path, name, message):
    write_run(tmp_path / "run.h5")
    code, _, err = run_cli(capsys, "runs", str(tmp_path / name))
    assert_one_line_error(code, err, message, str(tmp_path / name))


def test_stored_text_shows_as_text(tmp_path):
    write_run(tmp_path / "run.h5", notes="[bold]x[/bold] \x1b[2J", operator="a\nb")
    result = CliRunner().invoke(app, ["runs", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "[bold]x[/bold] \\x1b[2J" in result.output and "a\\nb" in result.output
    assert "\x1b" not in result.output
