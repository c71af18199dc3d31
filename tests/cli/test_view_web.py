"""`torsionlab view --web` and `torsionlab acquire --web`: one line on stderr saying where to
open the web viewer and how to stop it, before the stream; `--web` with `--rrd` does both,
with `--live` or `--viewer-url` it is refused; `--web-port` moves both of its ports; ports
another program holds, and a file that is no run, are refused in one line before anything
starts. Every server a test starts is killed at its end."""

from __future__ import annotations

import re
import socket
import time
from collections.abc import Iterator
from contextlib import ExitStack
from importlib.util import find_spec

import pytest

from support.cli import assert_one_line_error, run_cli
from support.viewers import listening, silent_listener

if find_spec("rerun") is None:
    pytest.skip("rerun-sdk is not installed", allow_module_level=True)
psutil = pytest.importorskip("psutil")  # a dependency of rerun-sdk

BENCH = """
[[source]]
name = "bench"
type = "virtual"
duration = 1.0
realtime = false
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
fs = 6400.0
live = { source = "bench" }
"""


def announced(err: str, web_port: int) -> tuple[int, str]:
    """The server's pid and what follows the URL in the line that says where to open it."""
    page = re.escape(
        f"web viewer: http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A"
        f"{web_port + 1}%2Fproxy (serving on 127.0.0.1 only"
    )
    found = re.fullmatch(rf"{page}(, already running)?; stop it with kill (\d+)\)", err.strip())
    assert found, err
    return int(found[2]), found[1] or ""


def listener(port: int) -> int | None:
    """The pid of the process listening on 127.0.0.1:``port``, if any."""
    for connection in psutil.net_connections(kind="tcp"):
        if connection.status == psutil.CONN_LISTEN and connection.laddr.port == port:
            return connection.pid
    return None


@pytest.fixture
def web_port() -> Iterator[int]:
    """A port N with N and N + 1 free (the web viewer's page and proxy); the server that a
    test started on them is killed at the end."""
    for _ in range(50):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = int(probe.getsockname()[1])
        if port < 65534 and not listening(port) and not listening(port + 1):
            break
    else:
        pytest.fail("no two free ports side by side")
    yield port
    for pid in {listener(port), listener(port + 1)} - {None}:
        server = psutil.Process(pid)
        assert "--serve-web" in server.cmdline()  # ours: started on the port picked above
        server.terminate()
        try:
            server.wait(timeout=10.0)
        except psutil.TimeoutExpired:
            server.kill()
            server.wait(timeout=10.0)


@pytest.fixture
def bench(tmp_path):
    path = tmp_path / "bench.toml"
    path.write_text(BENCH)
    return path


def test_view_web_says_where_to_open_it_and_keeps_it_up(capsys, synthetic_run, web_port):
    code, out, err = run_cli(
        capsys, "view", str(synthetic_run), "--web", "--web-port", str(web_port)
    )
    assert code == 0, err
    pid, running = announced(err, web_port)
    assert running == "" and pid == listener(web_port) == listener(web_port + 1)
    assert re.fullmatch(
        rf"{re.escape(str(synthetic_run))}: [\d,]+ values sent to the web viewer\n", out
    )
    # a second view goes to the same server, still up
    code, _, err = run_cli(capsys, "view", str(synthetic_run), "--web", "--web-port", str(web_port))
    assert code == 0, err
    assert announced(err, web_port) == (pid, ", already running")


def test_view_web_with_rrd_does_both(capsys, synthetic_run, web_port, tmp_path):
    rrd = tmp_path / "run.rrd"
    code, out, err = run_cli(
        capsys, "view", str(synthetic_run), "--web", "--web-port", str(web_port), "--rrd", str(rrd)
    )
    assert code == 0, err
    announced(err, web_port)
    assert out.endswith(f"values sent to {rrd}, the web viewer\n")
    assert rrd.stat().st_size > 10_000


def test_acquire_web_streams_the_recording(capsys, bench, web_port, tmp_path):
    out = tmp_path / "run.h5"
    rrd = tmp_path / "run.rrd"
    args = ["--out", str(out), "--web", "--web-port", str(web_port), "--rrd", str(rrd)]
    code, stdout, err = run_cli(capsys, "acquire", "--config", str(bench), *args)
    assert code == 0, err
    assert stdout.startswith("recorded ") and "acc 6400" in stdout  # 1 s at 6.4 kHz
    pid, _ = announced(err, web_port)
    assert pid == listener(web_port)
    assert out.is_file() and rrd.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("command", "other"),
    [
        ("view", ["--viewer-url", "rerun+http://127.0.0.1:9876/proxy"]),
        ("acquire", ["--live"]),
        ("acquire", ["--viewer-url", "rerun+http://127.0.0.1:9876/proxy"]),
    ],
)
def test_web_with_another_viewer_is_refused(
    capsys, synthetic_run, bench, tmp_path, web_port, command, other
):
    target = ["--config", str(bench), "--out", str(tmp_path / "run.h5")]
    args = target if command == "acquire" else [str(synthetic_run)]
    code, _, err = run_cli(capsys, command, *args, "--web", "--web-port", str(web_port), *other)
    assert_one_line_error(
        code,
        err,
        f"--web and {other[0]} cannot go together: choose one viewer (--rrd goes with either) (--web)",
    )
    assert not listening(web_port) and not (tmp_path / "run.h5").exists()


@pytest.mark.parametrize("command", ["view", "acquire"])
@pytest.mark.parametrize("taken", [0, 1])
def test_ports_another_program_holds_are_one_line_before_anything(
    capsys, synthetic_run, bench, tmp_path, command, taken
):
    """The page's port or the proxy's (the one above it) held by a program that is no web
    viewer: one line naming it and --web-port, at once, and nothing recorded."""
    with ExitStack() as held:
        for _ in range(50):
            port = int(held.enter_context(silent_listener()).rsplit(":", 1)[1].split("/")[0])
            web_port = port - taken
            if web_port >= 1 and not listening(web_port + 1 - taken):
                break
        target = ["--config", str(bench), "--out", str(tmp_path / "run.h5")]
        args = target if command == "acquire" else [str(synthetic_run)]
        started = time.monotonic()
        code, _, err = run_cli(capsys, command, *args, "--web", "--web-port", str(web_port))
        assert time.monotonic() - started < 5.0
        assert_one_line_error(
            code,
            err,
            f"127.0.0.1:{port} is in use by another program; choose other ports with --web-port N, which takes N and N + 1 (--web)",
        )
        assert not listening(web_port + 1 - taken)  # the other port: nothing started
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml"]


def test_a_file_that_is_no_run_starts_no_web_viewer(capsys, tmp_path, web_port):
    other = tmp_path / "notes.h5"
    other.write_text("hello")
    code, _, err = run_cli(capsys, "view", str(other), "--web", "--web-port", str(web_port))
    assert_one_line_error(code, err, "not an HDF5 file")
    assert not listening(web_port) and not listening(web_port + 1)


@pytest.mark.parametrize("port", ["0", "65535", "http"])
def test_a_web_port_out_of_range_is_one_line(capsys, synthetic_run, port):
    code, _, err = run_cli(capsys, "view", str(synthetic_run), "--web", "--web-port", port)
    assert_one_line_error(code, err, "--web-port")
