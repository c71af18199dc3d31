"""Rerun's web viewer served on 127.0.0.1 (`serve_web`): its page and its gRPC proxy answer on
the ports asked for, on the loopback address only, in a session of their own; a run file and
live blocks stream to it; a server already there is used again, not started twice; ports
another program holds, a viewer program that fails or is missing give one line at once.
Every server a test starts is killed at its end."""

from __future__ import annotations

import http.server
import os
import re
import socket
import threading
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from importlib.util import find_spec

import numpy as np
import pytest

from torsionlab.acquisition import rerun_sink
from torsionlab.acquisition.blocks import SampledBlock
from torsionlab.errors import SourceError
from torsionlab.reports.view import view

from support.viewers import bounded, listening, silent_listener, url, viewer_program

if find_spec("rerun") is None:
    pytest.skip("rerun-sdk is not installed", allow_module_level=True)
psutil = pytest.importorskip("psutil")  # a dependency of rerun-sdk

NO_WEB_HINT = "use --rrd FILE to record, or --viewer-url URL for a running viewer"
PORTS_TAKEN = (
    "in use by another program; choose other ports with --web-port N, which takes N and N + 1"
)


def two_free_ports() -> tuple[int, int]:
    """Two different TCP ports on 127.0.0.1 that nothing listens on (just now)."""
    with socket.socket() as first, socket.socket() as second:
        first.bind(("127.0.0.1", 0))
        second.bind(("127.0.0.1", 0))
        return int(first.getsockname()[1]), int(second.getsockname()[1])


def end(pid: int) -> None:
    """Stop a server a test started (by its id) and reap it."""
    try:
        process = psutil.Process(pid)
        process.terminate()
        process.wait(timeout=10.0)
    except psutil.NoSuchProcess:
        pass
    except psutil.TimeoutExpired:
        process.kill()
        process.wait(timeout=10.0)


@pytest.fixture
def serve() -> Iterator[Callable[..., rerun_sink.WebViewer]]:
    """``serve_web(**options)`` bounded in time; every server it started is killed at the end."""
    started: list[int] = []

    def serve(**options: object) -> rerun_sink.WebViewer:
        web = bounded(lambda: rerun_sink.serve_web(**options), 30)
        if web.started:
            started.append(web.pid)
        return web

    yield serve
    for pid in started:
        end(pid)


def listening_addresses(pid: int) -> set[tuple[str, int]]:
    """``(address, port)`` of every TCP socket process ``pid`` listens on."""
    return {
        (c.laddr.ip, c.laddr.port)
        for c in psutil.Process(pid).net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    }


def test_the_page_and_the_proxy_are_served_on_loopback_only(serve):
    web_port, grpc_port = two_free_ports()
    web = serve(web_port=web_port, grpc_port=grpc_port)
    assert web.started and web.pid is not None
    assert web.grpc_url == url(grpc_port)
    assert web.browser_url == (
        f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
    )
    with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=10) as page:
        assert page.status == 200
        assert page.headers.get_content_type() == "text/html"
        assert b"<title>Rerun Viewer</title>" in page.read()
    assert listening(grpc_port)
    assert listening_addresses(web.pid) == {("127.0.0.1", web_port), ("127.0.0.1", grpc_port)}
    # detached: its own session, so it outlives the command (and a Ctrl-C in its terminal)
    assert os.getsid(web.pid) == web.pid != os.getsid(0)
    arguments = psutil.Process(web.pid).cmdline()
    limit = arguments.index("--server-memory-limit")
    assert arguments[limit + 1] == rerun_sink.WEB_SERVER_MEMORY_LIMIT == "25%"


def test_the_proxy_takes_the_port_above_the_page_by_default(serve):
    web_port, _ = two_free_ports()
    if listening(web_port + 1):
        pytest.skip(f"port {web_port + 1} is taken on this machine")
    web = serve(web_port=web_port)
    assert web.grpc_url == url(web_port + 1)
    assert rerun_sink.WEB_GRPC_PORT == rerun_sink.WEB_VIEWER_PORT + 1 == 9091


def test_a_run_file_and_live_blocks_stream_to_it(serve, synthetic_run):
    web_port, grpc_port = two_free_ports()
    web = serve(web_port=web_port, grpc_port=grpc_port)
    assert bounded(lambda: view(synthetic_run, url=web.grpc_url), 60) > 0
    sink = rerun_sink.RerunSink({}, url=web.grpc_url, where="--web")
    sink.write(SampledBlock("acc", 0.0, 1000.0, np.ones(100)))
    assert bounded(sink.close) == []  # everything got through
    assert listening(web_port) and listening(grpc_port)  # it stays up after the stream


def test_a_second_serve_uses_the_running_server(serve):
    web_port, grpc_port = two_free_ports()
    first = serve(web_port=web_port, grpc_port=grpc_port)
    again = serve(web_port=web_port, grpc_port=grpc_port)
    assert again == rerun_sink.WebViewer(first.grpc_url, first.browser_url, first.pid, False)
    assert servers_on(web_port) == [first.pid]


def servers_on(web_port: int) -> list[int]:
    """The web viewer servers this test session started with the page on ``web_port``."""
    found = []
    for child in psutil.Process().children():
        try:
            arguments = child.cmdline()
        except psutil.Error:  # ended meanwhile
            continue
        if "--serve-web" in arguments and str(web_port) in arguments:
            found.append(child.pid)
    return found


def test_viewer_target_serves_the_web_viewer(serve, monkeypatch):
    web_port, _ = two_free_ports()
    if listening(web_port + 1):
        pytest.skip(f"port {web_port + 1} is taken on this machine")
    web = serve(web_port=web_port)  # started here, so the fixture stops it
    rerun_sink.check_viewer(web=True, web_port=web_port)  # a running one passes
    assert rerun_sink.viewer_target(web=True, web_port=web_port) == web.grpc_url


@pytest.mark.parametrize("taken", ["page", "proxy", "both"])
def test_ports_another_program_holds_are_refused_in_one_line(taken, serve):
    with ExitStack() as held:
        ports = {
            name: int(held.enter_context(silent_listener()).rsplit(":", 1)[1].split("/")[0])
            for name in ("page", "proxy")
            if taken in (name, "both")
        }
        web_port, grpc_port = two_free_ports()
        web_port, grpc_port = ports.get("page", web_port), ports.get("proxy", grpc_port)
        with pytest.raises(SourceError) as info:
            serve(web_port=web_port, grpc_port=grpc_port, where="--web")
        in_use = " and ".join(f"127.0.0.1:{port}" for port in ports.values())
        are = "are" if taken == "both" else "is"
        assert str(info.value) == f"{in_use} {are} {PORTS_TAKEN} (--web)"
        assert len(str(info.value).splitlines()) == 1
        free = [port for port in (web_port, grpc_port) if port not in ports.values()]
        assert not any(listening(port) for port in free)  # nothing started


class OtherPage(http.server.BaseHTTPRequestHandler):
    """An HTTP server's page that is no Rerun viewer's."""

    def do_GET(self) -> None:
        body = b"<!doctype html><html><title>Something else</title></html>"
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: object) -> None:  # quiet
        pass


def test_a_page_of_another_server_on_both_ports_is_not_taken_for_the_viewer(serve):
    """Something answering HTTP on both ports, with another page: not reused, refused."""
    servers = [http.server.ThreadingHTTPServer(("127.0.0.1", 0), OtherPage) for _ in range(2)]
    threads = [threading.Thread(target=s.serve_forever, daemon=True) for s in servers]
    for thread in threads:
        thread.start()
    try:
        web_port, grpc_port = (s.server_address[1] for s in servers)
        with pytest.raises(SourceError, match=re.escape(f"are {PORTS_TAKEN}")):
            serve(web_port=web_port, grpc_port=grpc_port)
    finally:
        for server in servers:
            server.shutdown()
            server.server_close()


def test_the_same_port_for_page_and_proxy_is_a_mistake():
    with pytest.raises(ValueError, match="must differ"):
        rerun_sink.serve_web(web_port=9090, grpc_port=9090)


def test_a_web_viewer_that_stops_at_start_says_why(monkeypatch, tmp_path, serve):
    body = (
        f'echo "$@" > "{tmp_path}/args"\n'
        'echo "Error: failed to bind: os error at x.rs:1: Address already in use" >&2; exit 1'
    )
    monkeypatch.setenv("RERUN_CLI_PATH", str(viewer_program(tmp_path, body)))
    monkeypatch.delenv("DISPLAY", raising=False)  # the web viewer needs no display
    web_port, grpc_port = two_free_ports()
    with pytest.raises(SourceError) as info:
        serve(web_port=web_port, grpc_port=grpc_port, where="--web")
    assert str(info.value) == (
        f"the Rerun web viewer stopped at start (exit 1: Address already in use); {NO_WEB_HINT} "
        "(--web)"
    )
    assert (tmp_path / "args").read_text().split() == [
        "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
        "--web-viewer-port", str(web_port), "--server-memory-limit", "25%",
    ]  # fmt: skip


def test_a_web_viewer_that_never_listens_is_stopped(monkeypatch, tmp_path, serve):
    monkeypatch.setenv("RERUN_CLI_PATH", str(viewer_program(tmp_path, "exec sleep 60")))
    monkeypatch.setattr(rerun_sink, "VIEWER_START_S", 0.5)
    web_port, grpc_port = two_free_ports()
    with pytest.raises(SourceError, match=r"^the Rerun web viewer did not start within 0\.5 s"):
        serve(web_port=web_port, grpc_port=grpc_port)
    with pytest.raises(ProcessLookupError):  # killed and reaped
        os.kill(int((tmp_path / "pid").read_text()), 0)


def test_no_viewer_program_is_refused_at_once(monkeypatch, tmp_path):
    monkeypatch.setenv("RERUN_CLI_PATH", str(tmp_path / "no-such-rerun"))
    web_port, _ = two_free_ports()
    for attempt in (
        lambda: rerun_sink.check_viewer(web=True, web_port=web_port, where="--web"),
        lambda: rerun_sink.serve_web(web_port=web_port, grpc_port=web_port + 1, where="--web"),
    ):
        with pytest.raises(SourceError) as info:
            bounded(attempt, 5)
        assert str(info.value) == (
            "the Rerun web viewer cannot start here (no Rerun viewer program (rerun-sdk's "
            f"rerun)); {NO_WEB_HINT} (--web)"
        )


def test_no_display_is_no_reason_to_refuse_the_web_viewer(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    web_port, _ = two_free_ports()
    if listening(web_port + 1):
        pytest.skip(f"port {web_port + 1} is taken on this machine")
    rerun_sink.check_viewer(web=True, web_port=web_port)  # nothing started, nothing refused
    assert not listening(web_port)
