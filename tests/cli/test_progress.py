"""The progress of long commands (cli/_progress.py): plain lines on stderr in a log, few of
them; rich bars on a terminal, closed however the command ends; stdout and JSON untouched."""

from __future__ import annotations

import io
import json
import re

import pytest
from rich.console import Console

from torsionlab._progress import ProgressEvent, Task, track
from torsionlab.cli import _progress
from torsionlab.cli._progress import PlainLines, RichBars, shown_progress
from torsionlab.processing.runprocess import process_run

from support.cli import PROGRESS_LINE, run_cli
from support.drivelines import TWO_DOF


def event(done: float, elapsed: float, **fields) -> ProgressEvent:
    return ProgressEvent(**{"task": 7, "name": "process: enc_input", "done": done,
                            "total": 100.0, "unit": "edges", "elapsed": elapsed} | fields)  # fmt: skip


def lines_of(*events: ProgressEvent) -> list[str]:
    """The lines of a log for ``events``; each one a progress line as the tests know them
    (support.cli.PROGRESS_LINE, which the error checks leave aside)."""
    lines: list[str] = []
    show = PlainLines(lines.append)
    for one in events:
        show(one)
    assert all(PROGRESS_LINE.match(line) for line in lines), lines
    return lines


# -- plain lines ----------------------------------------------------------------------


def test_a_log_gets_a_start_a_line_every_two_seconds_and_ten_percent_and_an_end():
    lines = lines_of(
        event(0, 0.0),
        event(5, 1.0),  # too soon
        event(8, 2.5),  # 2 s on, but not 10 % more
        event(40, 3.0),  # 10 % more and 2 s on: shown
        event(60, 4.0),  # 20 % more, 1 s on: too soon
        event(60, 5.0),  # shown (2 s after the last line)
        event(100, 8.0),  # all read: the end line follows
        event(100, 8.5, finished=True),
    )
    assert lines == [
        "process: enc_input started (100 edges)",
        "process: enc_input 40 % (3.0 s, about 4 s left)",
        "process: enc_input 60 % (5.0 s, about 3 s left)",
        "process: enc_input done (100 edges, 8.5 s)",
    ]


def test_a_log_shows_stages_at_once_parts_indented_and_where_a_task_stopped():
    lines = lines_of(
        event(0, 0.0, name="demo", total=6.0, unit="stages", detail="recording"),
        event(1, 0.5, name="demo", total=6.0, unit="stages", detail="processing"),
        event(0, 0.5, task=8, name="process: run.h5", total=None, unit="channels", depth=1),
        event(3, 9.0, task=8, name="process: run.h5", total=None, unit="channels", depth=1),
        event(4, 11.0, task=8, name="process: run.h5", total=None, unit="channels", depth=1),
        event(4, 11.1, task=8, name="process: run.h5", total=None, unit="channels", depth=1,
              finished=True, failed=True),
        event(1, 12.0, name="demo", total=6.0, unit="stages", finished=True, failed=True),
    )  # fmt: skip
    assert lines == [
        "demo started (6 stages): recording",
        "demo 1/6 stages: processing (0.5 s)",
        "  process: run.h5 started",
        "  process: run.h5 4 channels (11.0 s)",  # a size not known: every 10 s
        "  process: run.h5 stopped at 4 channels (11.1 s)",
        "demo stopped at 17 % (12.0 s)",
    ]


def test_a_log_line_goes_to_stderr_and_shows_stored_names_as_text(capsys):
    PlainLines()(event(0, 0.0, name="process: acc\x1b[2J\nx", total=None))
    captured = capsys.readouterr()
    assert captured.err == "process: acc\\x1b[2J\\nx started\n" and captured.out == ""


# -- bars on a terminal ---------------------------------------------------------------


def terminal() -> tuple[Console, io.StringIO]:
    screen = io.StringIO()
    return Console(file=screen, force_terminal=True, width=120), screen


def test_a_terminal_gets_bars_whose_parts_go_when_they_end():
    console, screen = terminal()
    with shown_progress(console) as progress:
        assert isinstance(progress, RichBars)
        with track(progress, "process: run.h5", total=2, unit="channels") as run:
            part = Task(run.inner(), "process: enc_input", total=10, unit="edges", interval=0)
            with part as channel:
                channel.advance(10)
                progress.bars.refresh()
                assert len(progress.bars.tasks) == 2
            assert len(progress.bars.tasks) == 1  # the part ended: its bar went
            run.advance(2)
    shown = screen.getvalue()
    assert "process: run.h5" in shown and "━" in shown and "2/2 channels" in shown
    assert "  process: enc_input" in shown and "10/10 edges" in shown
    assert shown.endswith("\x1b[?25h")  # the cursor shown again


def test_an_interrupted_command_closes_its_bars():
    console, screen = terminal()
    with pytest.raises(KeyboardInterrupt), shown_progress(console) as progress:  # noqa: SIM117
        with track(progress, "simulate: stepped sweep", total=251, unit="speeds") as sweep:
            sweep.advance(100)
            raise KeyboardInterrupt
    shown = screen.getvalue()
    assert "(stopped)" in shown and "100/251 speeds" in shown
    assert shown.endswith("\x1b[?25h")


def test_a_log_gets_plain_lines():
    console = Console(file=io.StringIO())  # not a terminal
    with shown_progress(console) as progress:
        assert isinstance(progress, PlainLines)


# -- the commands ---------------------------------------------------------------------


def progress_lines(err: str) -> list[str]:
    lines = err.splitlines()
    assert lines and all(PROGRESS_LINE.match(line) for line in lines), err
    return lines


def test_process_shows_its_channels_on_stderr_and_keeps_its_json(capsys, tmp_path, synthetic_run):
    out = tmp_path / "results.h5"
    code, stdout, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out), "--json")
    assert code == 0, err
    lines = progress_lines(err)
    channels = re.fullmatch(r"process: run\.h5 started \((\d+) channels\)", lines[0])
    assert channels, lines[0]
    assert timeless(lines)[-1] == f"process: run.h5 done ({channels[1]} channels, T s)"
    assert any(re.fullmatch(r"  process: \w+ started \([\d.k]+ edges read\)", x) for x in lines)
    # the same results as without progress
    assert json.loads(stdout) == json.loads(json.dumps(process_run(synthetic_run).summary()))


def timeless(lines: list[str]) -> list[str]:
    """Progress lines with their times as ``T``."""
    return [re.sub(r"\d+\.\d s\)", "T s)", line) for line in lines]


def test_simulate_shows_its_speeds_and_keeps_its_json(capsys, tmp_path):
    model = tmp_path / "two-dof.toml"
    model.write_text(TWO_DOF)
    out = tmp_path / "sweep.h5"
    code, stdout, err = run_cli(
        capsys, "simulate", "--model", str(model), "--rpm", "1000:1500:50", "-o", str(out),
        "--spectrum-rpm", "1200", "--json",
    )  # fmt: skip
    assert code == 0, err
    lines = timeless(progress_lines(err))
    assert lines[0].startswith("simulate: spectra at 1200 rpm started (") and lines[0].endswith(
        " s simulated)"
    )
    assert lines[-1] == "simulate: stepped sweep done (11 speeds, T s)"
    assert "simulate: stepped sweep started (11 speeds)" in lines
    summary = json.loads(stdout)
    assert summary["cost"]["points"] == 11 and summary["model"] == "two-dof"


def test_import_shows_its_sensors_and_keeps_its_lines(capsys, tmp_path, three_files):
    config = tmp_path / "bench.toml"
    config.write_text(
        '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 1000\n'
        'replay = { column = 1, file = "a.txt" }\n'
        '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 1\n'
        'replay = { channel = "t_edge_s" }\n'
    )
    out = tmp_path / "r.h5"
    files = [str(three_files[0]), str(three_files[2])]
    code, stdout, err = run_cli(capsys, "import", *files, "--config", str(config), "-o", str(out))
    assert code == 0, err
    assert timeless(progress_lines(err)) == [
        "import: r.h5 started (2 sensors)",
        "  import: acc started",
        "  import: acc done (100 samples, T s)",
        "  import: enc started",
        "  import: enc done (59 edges, T s)",
        "import: r.h5 done (2 sensors, T s)",
    ]
    assert stdout.splitlines() == [
        f"acc: 100 from {three_files[0].name}",
        f"enc: 59 from {three_files[2].name}",
        f"run file: {out}",
    ]


def test_a_terminal_gets_bars_and_stdout_stays_clean(capsys, tmp_path, synthetic_run, monkeypatch):
    console, screen = terminal()
    monkeypatch.setattr(_progress, "stderr_console", lambda: console)
    out = tmp_path / "results.h5"
    code, stdout, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(out), "--json")
    assert code == 0, err
    assert "process: run.h5" in screen.getvalue() and "━" in screen.getvalue()
    assert "process:" not in err and "peaks" in json.loads(stdout)
