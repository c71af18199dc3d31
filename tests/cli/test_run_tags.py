"""The notes and tags options of `torsionlab acquire` and `torsionlab import`: --note and
--tag add to the bench configuration's [run], a tag that is none is refused in one line
before anything is recorded, --ask asks on a terminal (Enter keeps, an answer replaces, a bad
tag is asked again) and is refused without one; inspect shows the tags."""

from __future__ import annotations

import io

import numpy as np
import pytest
import scipy.io.wavfile

from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.cli import _common

from support.cli import assert_one_line_error, run_cli

BENCH = """
[run]
operator = "A. Tester"
notes = "from the config"
tags = ["gear3"]
[[source]]
name = "bench"
type = "virtual"
duration = 0.3
realtime = false
[[sensor]]
name = "enc"
kind = "encoder"
station = "input"
ppr = 60
live = { source = "bench" }
replay = { column = 1 }
"""


@pytest.fixture
def bench(tmp_path):
    path = tmp_path / "bench.toml"
    path.write_text(BENCH)
    return path


def _info(path):
    with open_run(path) as run:
        return run.metadata.info


def test_notes_and_tags_add_to_the_configuration(capsys, tmp_path, bench):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(bench), "--out", str(out),
        "--note", "oil 90 C", "--tag", "hot", "--tag", "torque=150Nm", "--note", "second",
    )  # fmt: skip
    assert code == 0, err
    info = _info(out)
    assert info.notes == "from the config\noil 90 C\nsecond"
    assert info.tags == ("gear3", "hot", "torque=150Nm") and info.operator == "A. Tester"
    code, shown, _ = run_cli(capsys, "inspect", str(out))
    assert code == 0 and "tags: gear3 hot torque=150Nm" in shown


def test_without_options_the_configuration_gives_them(capsys, tmp_path, bench):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(capsys, "acquire", "--config", str(bench), "--out", str(out))
    assert code == 0, err
    assert (_info(out).notes, _info(out).tags) == ("from the config", ("gear3",))


@pytest.mark.parametrize("tag", ["two words", "", "x" * 65, "a/b"])
def test_a_tag_that_is_none_is_refused_before_recording(capsys, tmp_path, bench, tag):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(bench), "--out", str(out), "--tag", "ok", "--tag", tag
    )
    assert_one_line_error(code, err, f"tag={tag!r} must be 1 to 64 letters", "(--tag)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml"]


def test_ask_without_a_terminal_is_refused(capsys, tmp_path, bench, monkeypatch):
    monkeypatch.setattr(_common, "stdin_is_terminal", lambda: False)
    out = tmp_path / "run.h5"
    code, _, err = run_cli(capsys, "acquire", "--config", str(bench), "--out", str(out), "--ask")
    assert_one_line_error(code, err, "needs a terminal", "(--ask)")
    assert not out.exists()


def _ask(capsys, monkeypatch, tmp_path, bench, answers, *extra):
    monkeypatch.setattr(_common, "stdin_is_terminal", lambda: True)
    monkeypatch.setattr("sys.stdin", io.StringIO(answers))
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(bench), "--out", str(out), "--ask", *extra
    )
    assert code == 0, err
    return _info(out), err


def test_ask_keeps_what_is_given_on_enter(capsys, monkeypatch, tmp_path, bench):
    info, asked = _ask(capsys, monkeypatch, tmp_path, bench, "\n\n", "--tag", "hot")
    assert (info.notes, info.tags) == ("from the config", ("gear3", "hot"))
    assert "notes [from the config]" in asked and "tags [gear3 hot]" in asked


def test_ask_answers_replace(capsys, monkeypatch, tmp_path, bench):
    answers = "cold start\ngear2, cold  torque=50Nm\n"
    info, _ = _ask(capsys, monkeypatch, tmp_path, bench, answers)
    assert (info.notes, info.tags) == ("cold start", ("gear2", "cold", "torque=50Nm"))


def test_ask_asks_again_for_a_tag_that_is_none(capsys, monkeypatch, tmp_path, bench):
    info, asked = _ask(capsys, monkeypatch, tmp_path, bench, "\ngear/2\ngear2\n")
    assert info.tags == ("gear2",)
    assert "Error: tag='gear/2' must be 1 to 64 letters" in asked


def test_import_takes_notes_and_tags(capsys, tmp_path, bench):
    wav = tmp_path / "edges.wav"
    scipy.io.wavfile.write(wav, 1000, (np.arange(100) / 1000).astype(np.float32))
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "import", str(wav), "--config", str(bench), "--out", str(out),
        "--note", "from the WAV", "--tag", "imported",
    )  # fmt: skip
    assert code == 0, err
    info = _info(out)
    assert (info.notes, info.tags) == ("from the config\nfrom the WAV", ("gear3", "imported"))
    code, _, err = run_cli(
        capsys, "import", str(wav), "--config", str(bench), "--out", str(out), "--force",
        "--tag", "no good",
    )  # fmt: skip
    assert_one_line_error(code, err, "tag='no good'", "(--tag)")
