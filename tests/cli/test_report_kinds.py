"""`torsionlab report`'s three kinds: MEASURED SIMULATED (validation), --campaign RESULTS_DIR
or --study STUDY.h5; exactly one, each with its own options, or one error line naming them
(exit 2, nothing written)."""

from __future__ import annotations

import pytest

from support.cli import assert_one_line_error, run_cli
from support.scaleout import write_study_file

KINDS = "give one kind of report: MEASURED SIMULATED (validation), --campaign RESULTS_DIR or --study STUDY.h5"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], KINDS),
        (["a.h5", "b.h5", "--campaign", "runs"], f"{KINDS}, not MEASURED SIMULATED and --campaign RESULTS_DIR"),
        (["--campaign", "runs", "--study", "s.h5"], f"{KINDS}, not --campaign RESULTS_DIR and --study STUDY.h5"),
        (["a.h5", "--study", "s.h5"], f"{KINDS}, not MEASURED SIMULATED and --study STUDY.h5"),
        (["a.h5"], "the validation report needs SIMULATED after MEASURED"),
        (["--study", "s.h5", "--group-by", "torque="],
         "belongs to the campaign report (--campaign RESULTS_DIR), not the study one (--group-by)"),
        (["a.h5", "b.h5", "--group-by", "torque="],
         "belongs to the campaign report (--campaign RESULTS_DIR), not the validation one (--group-by)"),
        (["--campaign", "runs", "--colour-by", "k11"],
         "belongs to the study report (--study STUDY.h5), not the campaign one (--colour-by)"),
        (["--campaign", "runs", "--family", "c.h5"],
         "belongs to the validation report (MEASURED SIMULATED), not the campaign one (--family)"),
    ],
)  # fmt: skip
def test_exactly_one_kind_with_its_own_options(capsys, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, "report", "-o", "r.html", *args)
    assert_one_line_error(code, err, message)
    assert list(tmp_path.iterdir()) == []


def test_a_folder_without_a_campaign_summary_is_one_line(capsys, tmp_path):
    (tmp_path / "runs").mkdir()
    code, _, err = run_cli(capsys, "report", "--campaign", str(tmp_path / "runs"), "-o",
                           str(tmp_path / "r.html"), "--no-static")  # fmt: skip
    assert_one_line_error(code, err, "no campaign summary", f"({tmp_path / 'runs'})")
    assert not (tmp_path / "r.html").exists()


@pytest.fixture(scope="module")
def study_file(tmp_path_factory):
    return write_study_file(tmp_path_factory.mktemp("study") / "study.h5")


def test_an_unknown_colour_parameter_names_the_option(capsys, tmp_path, study_file):
    out = tmp_path / "r.html"
    code, _, err = run_cli(capsys, "report", "--study", str(study_file), "-o", str(out),
                           "--colour-by", "k2", "--no-static")  # fmt: skip
    assert_one_line_error(
        code, err, "the study varies no parameter 'k2' (it varies k11, td2) (--colour-by)"
    )
    assert not out.exists()


def test_a_study_report_and_its_refusal_to_overwrite(capsys, tmp_path, study_file):
    out = tmp_path / "r.html"
    args = (
        "report",
        "--study",
        str(study_file),
        "-o",
        str(out),
        "--colour-by",
        "td2",
        "--no-static",
    )
    code, printed, _ = run_cli(capsys, *args)
    assert code == 0 and printed.startswith(f"report: {out} (") and "static" not in printed
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "exists")
    assert run_cli(capsys, *args, "--force")[0] == 0
