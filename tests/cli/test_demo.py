"""`torsionlab demo`: the whole story, and no output written over."""

from __future__ import annotations

from support.cli import assert_one_line_error, run_cli


def test_demo_runs_the_whole_story(capsys, tmp_path):
    """Record, process, model sweep (coarse here), comparison; refuses to overwrite."""
    out_dir = tmp_path / "demo"
    code, out, err = run_cli(capsys, "demo", "--out", str(out_dir), "--sweep-step", "250")
    assert code == 0, err
    assert (out_dir / "run.h5").exists() and "no problems found" in out
    assert (out_dir / "simulated.h5").exists() and (out_dir / "comparison/compare.json").exists()
    assert "measured against model" in out and "Hz model:" in out
    assert (out_dir / "report.html").stat().st_size > 100_000 and "report:" in out
    code, _, err = run_cli(capsys, "demo", "--out", str(out_dir))
    assert_one_line_error(code, err, "output exists; use --force")
    code, _, err = run_cli(capsys, "demo", "-o", str(out_dir), "-f", "--sweep-step", "500")
    assert code == 0, err
