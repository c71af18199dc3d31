"""`torsionlab inspect` and `torsionlab import`'s own work: the summary as a table and as
JSON, files that are not run files in one line, structural problems listed, stored text
shown as text (no markup, control characters escaped); the import options, and a starter
configuration never written over an existing file or into a place it cannot be."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.channels import RunInfo, SampledChannel
from torsionlab.acquisition.runfile.writer import RunWriter

from support.cli import assert_one_line_error, run_cli


def test_inspect_table(capsys, synthetic_run):
    code, out, err = run_cli(capsys, "inspect", str(synthetic_run))
    assert code == 0, err
    for text in ("enc_input", "acc_gearbox", "can0/", ".InputSpeed", "no problems found", "v1"):
        assert text in out


def test_inspect_json(capsys, synthetic_run):
    code, out, _ = run_cli(capsys, "inspect", str(synthetic_run), "--json")
    assert code == 0
    summary = json.loads(out)
    channels = {c["name"]: c for c in summary["channels"]}
    assert channels["acc_gearbox"]["rate_hz"] == 12800.0
    assert channels["enc_input"]["input_rpm_max"] > 1990
    assert summary["metadata"]["finalized"] is True and summary["problems"] == []


def test_inspect_not_hdf5(capsys, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "not an HDF5 file", str(path))


def test_inspect_truncated(capsys, tmp_path, synthetic_run):
    path = tmp_path / "cut.h5"
    path.write_bytes(synthetic_run.read_bytes()[:5000])
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "truncated HDF5 file", str(path))


def test_inspect_foreign_hdf5(capsys, tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = [1, 2, 3]
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "another program", str(path))


def test_inspect_newer_version(capsys, tmp_path, synthetic_run):
    path = tmp_path / "new.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs["format_version"] = 7
    code, _, err = run_cli(capsys, "inspect", str(path))
    assert_one_line_error(code, err, "version 7 is newer", str(path))


def test_the_starter_config_is_never_overwritten_without_force(capsys, tmp_path, three_files):
    out = tmp_path / "bench.toml"
    out.write_text("precious")
    args = ["import", str(three_files[3]), "--starter-config", str(out)]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "output exists; use --force", "bench.toml")
    assert out.read_text() == "precious"
    code, stdout, err = run_cli(capsys, *args, "--force")
    assert code == 0, err
    assert "[[sensor]]" in out.read_text() and "check the lines marked CHECK" in stdout
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".bench.toml")] == []


def test_a_failed_starter_config_leaves_nothing(capsys, tmp_path, three_files):
    out = tmp_path / "bench.toml"
    code, _, err = run_cli(capsys, "import", str(three_files[0]), "--starter-config", str(out))
    assert_one_line_error(code, err, "has no sample rate in the file", "--fs")
    assert list(tmp_path.glob("*bench.toml*")) == []


@pytest.mark.parametrize(
    ("extra", "fragments"),
    [
        ([], ("--config is required to import (or --list, --starter-config)",)),
        (["--config", "x.toml"], ("--out is required",)),
        (["--list", "--out", "r.h5"], ("only read the files",)),
        (["--list", "--fs", "-5"], ("must be a positive sample rate in Hz, got -5.0", "--fs")),
    ],
)
def test_option_errors_are_one_line(capsys, three_files, extra, fragments):
    code, _, err = run_cli(capsys, "import", str(three_files[3]), *extra)
    assert_one_line_error(code, err, *fragments)


def test_an_output_that_cannot_be_written_is_named(capsys, tmp_path, three_files):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where a folder should be")
    out = blocker / "bench.toml"
    args = ["import", str(three_files[3]), "--starter-config", str(out)]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(
        code, err, f"error: cannot write the output: {blocker} is a file, not a folder ({out})"
    )
    assert "Error" not in err.replace("error:", "")  # no exception class
    assert blocker.read_text() == "a file where a folder should be"


def test_an_output_in_a_read_only_file_system(capsys, three_files):
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc (Linux)")
    args = ["import", str(three_files[3]), "--starter-config", "/proc/x.toml"]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "error: cannot write the output: ", "(/proc/x.toml)")


def _run_with_text(tmp_path, *, operator, notes="", unit="m/s^2", name="acc", station=""):
    """A small run whose stored text is what a test gives."""
    specs = [SampledChannel(name=name, fs=100.0, unit=unit, station=station)]
    path = tmp_path / "text.h5"
    with RunWriter(path, specs, info=RunInfo(operator=operator, notes=notes)) as writer:
        writer.append_samples(name, 0.0, np.zeros(100))
    return path


@pytest.mark.parametrize(
    ("field", "text"),
    [
        ("operator", "[/bold] x"),
        ("operator", "[bold red]loud[/bold red]"),
        ("notes", "[link=http://x]click[/link]"),
        ("unit", "m/s^2[/]"),
        ("station", "[/]"),
        ("notes", "trailing ["),
    ],
)
def test_stored_text_is_not_read_as_markup(capsys, tmp_path, field, text):
    values = {"operator": "ana"} | {field: text}
    code, out, err = run_cli(capsys, "inspect", str(_run_with_text(tmp_path, **values)))
    assert code == 0, err
    assert text in out


@pytest.mark.parametrize(
    ("field", "text", "visible"),
    [
        ("operator", "ana\x1b[2J\x1b[31m", "ana\\x1b[2J\\x1b[31m"),
        ("operator", "\x1b]0;pwned\x07", "\\x1b]0;pwned\\x07"),
        ("notes", "two\nlines\r", "two\\nlines\\r"),
        ("notes", "tab\there", "tab\\there"),
        ("unit", "g\x9b31m", "g\\x9b31m"),
        ("notes", "abc\u202edcba", "abc\\u202edcba"),
    ],
)
def test_control_characters_in_stored_text_show_as_escapes(capsys, tmp_path, field, text, visible):
    values = {"operator": "ana"} | {field: text}
    code, out, err = run_cli(capsys, "inspect", str(_run_with_text(tmp_path, **values)))
    assert code == 0, err
    assert visible in out
    assert not set(out) & {"\x1b", "\x07", "\r", "\x9b", "\u202e", "\t"}


def test_a_channel_group_named_with_an_escape_sequence(capsys, tmp_path):
    path = _run_with_text(tmp_path, operator="ana")
    with h5py.File(path, "r+") as f:
        f.move("channels/acc", "channels/acc\x1b]8;;x\x07")
    code, out, err = run_cli(capsys, "inspect", str(path))
    assert code == 0, err
    assert "/channels/acc\\x1b]8;;x\\x07: attribute 'name' is 'acc'" in out
    assert "\x1b" not in out


def test_inspect_lists_structural_problems(capsys, tmp_path, synthetic_run):
    path = tmp_path / "cut.h5"
    path.write_bytes(synthetic_run.read_bytes())
    with h5py.File(path, "r+") as f:
        f["channels/acc_gearbox/samples"].resize((10,))
        del f["channels/enc_input"].attrs["ppr"]
    code, out, err = run_cli(capsys, "inspect", str(path))
    assert code == 0, err
    assert "integrity problems (2):" in out
    assert (
        "  - /channels/acc_gearbox/samples: holds 10 rows, the table declares 51200 (rows)" in out
    )
    assert "  - /channels/enc_input: attribute 'ppr' is missing" in out
    code, out, _ = run_cli(capsys, "inspect", str(path), "--json")
    assert sorted(json.loads(out)["problems"]) == [
        "/channels/acc_gearbox/samples: holds 10 rows, the table declares 51200 (rows)",
        "/channels/enc_input: attribute 'ppr' is missing",
    ]


@pytest.mark.parametrize("suffix", ["", ".dbc", ".kcd", ".arxml"])
def test_a_database_that_is_another_file_is_not_echoed(capsys, tmp_path, three_files, suffix):
    """A database path pointing at a password file: the error names the file and the
    position, never a line of it."""
    secret = tmp_path / f"shadow{suffix}"
    secret.write_text("root:$6$very-secret-hash:19000:0:99999:7:::\nbin:*:19000::::::\n")
    config = tmp_path / "bench.toml"
    config.write_text(
        f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{secret}"\n'
        'replay = { channel = "" }\n'
    )
    code, _, err = run_cli(
        capsys, "import", str(three_files[3]), "--config", str(config), "--out", "r.h5"
    )
    kind = {".kcd": "a KCD", ".arxml": "an ARXML"}.get(suffix, "a DBC")
    assert_one_line_error(code, err, f"error: not {kind} database: syntax error at line 1")
    assert err.rstrip().endswith(f"{secret.name})")
    assert "very-secret-hash" not in err and "root:" not in err and "bin:" not in err


# -- nothing hangs: acquire --live / --viewer-url and view refuse an unreachable viewer at
# once, and Ctrl-C during a live recording ends it in seconds with the run file kept --------

LIVE_BENCH = """
[[source]]
name = "bench"
type = "virtual"
duration = 60.0
realtime = true
[[sensor]]
name = "enc"
kind = "encoder"
station = "input"
ppr = 60
live = { source = "bench" }
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "input"
fs = 25600.0
live = { source = "bench" }
"""

NO_DISPLAY = (
    "error: no Rerun viewer can start here (no display); use --web to serve the web viewer, "
    "--rrd FILE to record, or --viewer-url URL for a running viewer"
)


@pytest.fixture
def live_bench(tmp_path):
    path = tmp_path / "bench.toml"
    path.write_text(LIVE_BENCH)
    return path


@pytest.fixture
def headless(monkeypatch):
    """No display, and the spawned viewer's port a free one (no viewer of this machine)."""
    from torsionlab.acquisition import rerun_sink

    from support.viewers import free_port

    if sys.platform.startswith(("win", "darwin")):
        pytest.skip("X11/Wayland only")
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(rerun_sink, "VIEWER_PORT", free_port())


def test_acquire_live_without_a_display_is_refused_at_once(capsys, tmp_path, live_bench, headless):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(live_bench), "--out", str(out), "--live"
    )
    assert_one_line_error(code, err, f"{NO_DISPLAY} (--live)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml"]


def test_view_without_a_display_is_refused_at_once(capsys, synthetic_run, headless):
    started = time.monotonic()
    code, _, err = run_cli(capsys, "view", str(synthetic_run))
    assert time.monotonic() - started < 2.0
    assert_one_line_error(code, err, "use --web to serve the web viewer")
    assert err.strip() == NO_DISPLAY


@pytest.mark.parametrize("command", ["acquire", "view"])
def test_a_viewer_url_nobody_listens_on_is_refused_at_once(
    capsys, tmp_path, live_bench, synthetic_run, command
):
    from support.viewers import free_port, url

    target = url(free_port())
    args = (
        ["acquire", "--config", str(live_bench), "--out", str(tmp_path / "run.h5")]
        if command == "acquire"
        else ["view", str(synthetic_run)]
    )
    code, _, err = run_cli(capsys, *args, "--viewer-url", target)
    assert_one_line_error(
        code, err, f"no Rerun viewer answers at {target!r}: connection refused (--viewer-url)"
    )
    assert not (tmp_path / "run.h5").exists() and not (tmp_path / "run.partial.h5").exists()


@pytest.mark.parametrize(
    "bad", ["http://127.0.0.1:9876/proxy", "127.0.0.1:9876", "rerun+http://h:0x/proxy"]
)
def test_a_viewer_url_that_is_no_viewer_url_is_one_line(capsys, tmp_path, live_bench, bad):
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(live_bench), "--out", str(out), "--viewer-url", bad
    )
    assert_one_line_error(code, err, "not a Rerun viewer URL", repr(bad), "(--viewer-url)")


def test_a_view_a_viewer_never_answers_leaves_no_rrd(capsys, tmp_path, synthetic_run):
    from support.viewers import silent_listener

    rrd = tmp_path / "view.rrd"
    with silent_listener() as target:
        code, _, err = run_cli(
            capsys, "view", str(synthetic_run), "--rrd", str(rrd), "--viewer-url", target
        )
    assert_one_line_error(code, err, "did not get through in time", f"({target})")
    assert list(tmp_path.iterdir()) == []


def _acquire_and_interrupt(tmp_path, live_bench, extra, signum):
    """Start `torsionlab acquire` in a child, send ``signum`` once it records, and return
    (exit code, stdout, stderr, run file); the child gets 30 s to end."""
    exe = shutil.which("torsionlab", path=str(Path(sys.executable).parent))
    assert exe is not None
    out = tmp_path / "run.h5"
    command = [exe, "acquire", "--config", str(live_bench), "--out", str(out), *extra]
    child = subprocess.Popen(  # `timeout --foreground` passes our signal on to acquire, once
        ["timeout", "--foreground", "-k", "5", "120", *command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert child.stderr is not None
    first = child.stderr.readline()  # the first progress line: recording is under way
    assert first[:1].isdigit(), first
    time.sleep(0.5)
    child.send_signal(signum)
    try:
        stdout, stderr = child.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        child.kill()
        child.communicate()
        pytest.fail(f"acquire did not end within 30 s of signal {signum}")
    return child.returncode, stdout, first + stderr, out


@pytest.mark.skipif(shutil.which("timeout") is None, reason="needs POSIX signals, timeout")
@pytest.mark.parametrize(
    ("viewer", "signame"),
    [
        ("never answers", "SIGINT"),
        ("never answers", "SIGTERM"),
        ("rerun", "SIGINT"),
        ("rrd only", "SIGINT"),
    ],
)
def test_ctrl_c_during_a_live_recording_keeps_the_run(tmp_path, live_bench, viewer, signame):
    """SIGINT (Ctrl-C) or SIGTERM while `acquire` streams to a viewer that takes the stream,
    to one that never answers, or only to an .rrd file: the recording stops, the run file is
    finalized and the command ends within seconds."""
    from torsionlab.acquisition.runfile.inspection import inspect_run

    from support.viewers import rerun_server, silent_listener

    rrd = tmp_path / "live.rrd"
    signum = getattr(signal, signame)
    if viewer == "rrd only":
        code, stdout, stderr, out = _acquire_and_interrupt(
            tmp_path, live_bench, ["--rrd", str(rrd)], signum
        )
    else:
        with (silent_listener if viewer == "never answers" else rerun_server)() as target:
            code, stdout, stderr, out = _acquire_and_interrupt(
                tmp_path, live_bench, ["--viewer-url", target, "--rrd", str(rrd)], signum
            )
    assert code == 0, stderr
    assert stdout.startswith("recorded ") and str(out) in stdout
    summary = inspect_run(out)  # closed, finalized and readable
    assert summary.metadata.finalized and summary.channel("acc").duration > 0.4
    assert rrd.stat().st_size > 0
    lines = stderr.splitlines()
    warnings = [line for line in lines if line.startswith("warning: ")]
    # progress lines and our warnings only: no Rust log, no traceback
    assert all(line[:1].isdigit() or line in warnings for line in lines), stderr
    if viewer == "never answers":
        assert warnings == [
            "warning: the end of the Rerun stream did not get through in time (viewer not "
            f"responding) ({target})"
        ]
    else:
        assert warnings == []
