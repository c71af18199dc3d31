"""`torsionlab study`: its plan, its printed outcome and JSON, exit codes, and its refusals
in one line."""

from __future__ import annotations

import json

from support.cli import assert_one_line_error, run_cli
from support.drivelines import TWO_DOF
from support.studies import write_study


def test_plan_prints_the_points_and_computes_nothing(tmp_path, capsys):
    path = write_study(tmp_path)
    code, out, err = run_cli(capsys, "study", str(path), "--plan")
    assert code == 0, err
    assert "two-dof study: two-dof, grid sampling" in out and "td2 [N m]" in out
    assert out.strip().endswith("6 points x 20 speeds")
    code, out, _ = run_cli(capsys, "study", str(path), "--plan", "--json")
    document = json.loads(out)
    assert document["points"] == 6 and document["plan"][1] == {"point": 1, "k": 0.9, "td2": 5.0}
    assert not list(tmp_path.glob("*.h5*"))


def test_a_study_prints_its_frequencies_and_sensitivities_and_refuses_to_overwrite(
    tmp_path, capsys
):
    path = write_study(tmp_path)
    out_file = tmp_path / "s.h5"
    code, out, err = run_cli(capsys, "study", str(path), "-o", str(out_file), "--workers", "2")
    assert code == 0, err
    assert "6 points, 6 computed, 0 done before, 0 failed" in out
    assert "mode 1 [Hz]" in out and "sensitivity (p/f) df/dp" in out
    assert out.strip().endswith(f"written: {out_file}")
    code, _, err = run_cli(capsys, "study", str(path), "-o", str(out_file))
    assert_one_line_error(code, err, "output exists", str(out_file))
    code, out, err = run_cli(
        capsys, "study", str(path), "-o", str(out_file), "--workers", "1", "--force", "--json"
    )
    summary = json.loads(out)
    assert code == 0 and summary["computed"] == 6 and summary["complete"]
    assert {row["what"] for row in summary["sensitivity"]} >= {"mode 1"}


def test_failed_points_give_their_error_lines_and_exit_2(tmp_path, capsys):
    path = write_study(
        tmp_path, '[[parameter]]\nname = "k"\ntarget = "shaft[a-b].k"\nvalues = [1e4, 9.9e14]\n'
    )
    (tmp_path / "two.toml").write_text(
        TWO_DOF.replace('input = "a"', 'input = "a"\nrigid_above = 1e15')
    )
    code, out, err = run_cli(capsys, "study", str(path), "-o", str(tmp_path / "s.h5"),
                             "--workers", "1")  # fmt: skip
    assert code == 2
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(errors) == 1 and errors[0].startswith("error: point 1: k = 9.9e+14")
    assert "1 failed" in out and "s.h5.partial" in out


def test_bad_studies_and_options_are_refused_in_one_line(tmp_path, capsys):
    path = write_study(tmp_path)
    code, _, err = run_cli(capsys, "study", str(tmp_path / "none.toml"), "--plan")
    assert_one_line_error(code, err, "no such study file")
    code, _, err = run_cli(capsys, "study", str(path))
    assert_one_line_error(code, err, "-o/--out")
    code, _, err = run_cli(
        capsys, "study", str(path), "-o", str(tmp_path / "s.h5"), "--workers", "2",
        "--scheduler", "tcp://127.0.0.1:1",
    )  # fmt: skip
    assert_one_line_error(code, err, "not both")
    code, _, err = run_cli(capsys, "study", str(path), "-o", "s.h5", "--workers", "0")
    assert_one_line_error(code, err, "positive integer of worker processes", "--workers")
    path.write_text(path.read_text().replace("0.9, 1.0", "0.9, 1e20"))
    code, _, err = run_cli(capsys, "study", str(path), "--plan")
    assert_one_line_error(code, err, "point 2", "'k' = 1e+20", "shaft[a-b].k", str(path))
