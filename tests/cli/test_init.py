"""The command line as a whole: help, version, the console script, shell completion, usage
errors in one line, --debug for the traceback, -o/-f on every writing command."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import torsionlab
from torsionlab.cli import main

from support.cli import assert_one_line_error, run_cli


def test_help_lists_every_command(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert code == 0
    commands = ("inspect", "runs", "demo", "process", "modal", "simulate", "compare", "report")
    for name in (*commands, "view", "acquire", "import"):
        assert name in out


def test_no_arguments_shows_help(capsys):
    code, out, _ = run_cli(capsys)
    assert code == 0 and "inspect" in out


def test_version(capsys):
    code, out, _ = run_cli(capsys, "--version")
    assert code == 0 and out.strip() == f"torsionlab {torsionlab.__version__}"


def test_console_script_is_installed():
    exe = shutil.which("torsionlab", path=str(Path(sys.executable).parent))
    assert exe is not None
    result = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    assert result.returncode == 0 and result.stdout.startswith("torsionlab ")


def test_inspect_missing_file_and_usage_errors(capsys, tmp_path):
    code, _, err = run_cli(capsys, "inspect", str(tmp_path / "none.h5"))
    assert_one_line_error(code, err, "file not found")
    code, _, err = run_cli(capsys, "inspect")
    assert_one_line_error(code, err, "Missing argument")
    code, _, err = run_cli(capsys, "inspect", "x.h5", "--colour")
    assert_one_line_error(code, err, "No such option")
    code, _, err = run_cli(capsys, "frobnicate")
    assert_one_line_error(code, err, "frobnicate")


def test_debug_shows_the_traceback(capsys, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    with pytest.raises(torsionlab.RunFileError):
        main(["--debug", "inspect", str(path)])


def test_every_writing_command_takes_out_and_force_short_forms(capsys):
    for command in (
        "acquire",
        "import",
        "process",
        "simulate",
        "compare",
        "report",
        "calibrate",
        "demo",
    ):
        code, out, _ = run_cli(capsys, command, "--help")
        assert code == 0
        for short, long in (("-o", "--out"), ("-f", "--force")):
            assert re.search(rf"{long}\s+{short}\s", out), (command, long)


def test_shell_completion(capsys):
    code, out, _ = run_cli(capsys, "--help")
    assert "--install-completion" in out and "--show-completion" in out
    code, out, _ = run_cli(capsys, "--show-completion", "bash")
    assert code == 0 and "_TORSIONLAB_COMPLETE" in out


@pytest.mark.parametrize(
    ("name", "visible"),
    [
        ("run\x1b[2J.h5", "run\\x1b[2J.h5"),
        ("run\x1b]0;title\x07.h5", "run\\x1b]0;title\\x07.h5"),
        ("two\nlines.h5", "two\\nlines.h5"),
        ("back\rover.h5", "back\\rover.h5"),
        ("[bold]x[/bold].h5", "[bold]x[/bold].h5"),
    ],
)
def test_an_error_quoting_stored_text_stays_one_plain_line(capsys, tmp_path, name, visible):
    code, _, err = run_cli(capsys, "inspect", str(tmp_path / name))
    assert_one_line_error(code, err, "file not found", f"{tmp_path}/{visible})")
    assert not set(err) & {"\x1b", "\x07", "\r"}


def test_an_error_of_a_library_quoting_control_characters(capsys, tmp_path, monkeypatch):
    """An error that is not torsionlab's (an OSError, say) is escaped the same way."""
    import torsionlab.acquisition.runfile.inspection as inspection

    def fail(path):
        raise OSError("disk says \x1b[5mno\x1b[0m\nsecond line")

    monkeypatch.setattr(inspection, "inspect_run", fail)
    code, _, err = run_cli(capsys, "inspect", "x.h5")
    assert_one_line_error(code, err, "error: OSError: disk says \\x1b[5mno\\x1b[0m\\nsecond line")


def test_ctrl_c_in_a_command_ends_it_in_one_line(tmp_path):
    """A Ctrl-C during a long command (a model sweep): `error: interrupted`, exit 130, no
    output left behind."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "sim.h5"
    command = [sys.executable, "-m", "torsionlab.cli", "simulate", "--model", "paper-2020"]
    process = subprocess.Popen(
        [*command, "--rpm", "1000:3500:5", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(6.0)  # imports and the first batches of the sweep
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130
    assert err.strip().splitlines()[-1] == "error: interrupted"
    assert not out.exists()
