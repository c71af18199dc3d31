"""Stand-ins for a Rerun viewer: a port nobody listens on, a listener that accepts
connections and never answers (the worst viewer there is), a real headless Rerun gRPC
server, viewer programs for ``RERUN_CLI_PATH``; and a bound on in-process calls that
could hang."""

from __future__ import annotations

import os
import signal
import socket
import stat
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import pytest


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (just now)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def url(port: int) -> str:
    """The Rerun viewer URL of a port on 127.0.0.1."""
    return f"rerun+http://127.0.0.1:{port}/proxy"


def listening(port: int) -> bool:
    """True when 127.0.0.1:``port`` accepts a connection."""
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
    except OSError:
        return False
    return True


@contextmanager
def silent_listener() -> Iterator[str]:
    """A viewer URL whose port accepts TCP connections and never says a word."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(16)
    server.settimeout(0.2)
    held: list[socket.socket] = []
    done = threading.Event()

    def accept() -> None:
        while not done.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield url(server.getsockname()[1])
    finally:
        done.set()
        thread.join(timeout=5.0)
        for connection in held:
            connection.close()
        server.close()


def rerun_program() -> Path:
    """rerun-sdk's own Rerun program, or skip."""
    spec = find_spec("rerun_cli")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        program = Path(folder, "rerun")
        if program.is_file():
            return program
    pytest.skip("rerun-sdk's rerun program is not installed")


def wait_until_listening(port: int, process: subprocess.Popen[Any], seconds: float) -> None:
    """Wait (at most ``seconds``) for ``process`` to listen on ``port``."""
    deadline = time.monotonic() + seconds
    while not listening(port):
        if process.poll() is not None or time.monotonic() > deadline:
            pytest.fail(f"the Rerun server did not listen on {port} (exit {process.poll()})")
        time.sleep(0.05)


@contextmanager
def rerun_server() -> Iterator[str]:
    """The URL of a real, headless Rerun gRPC server on 127.0.0.1 (stopped at the end)."""
    port = free_port()
    process = subprocess.Popen(
        [str(rerun_program()), "--serve-grpc", "--port", str(port), "--bind", "127.0.0.1"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        wait_until_listening(port, process, 20.0)
        yield url(port)
    finally:
        stop(process.pid)
        process.wait(timeout=10.0)


def stop(pid: int) -> None:
    """End one process we started, by its id (gone already is fine)."""
    with suppress(ProcessLookupError):
        os.kill(pid, signal.SIGTERM)


def viewer_program(folder: Path, body: str) -> Path:
    """An executable shell script standing in for the viewer (``RERUN_CLI_PATH``): it gets
    the viewer's arguments (``--port P --bind 127.0.0.1``) and writes its pid to ``pid``."""
    script = folder / "viewer.sh"
    script.write_text(f'#!/bin/sh\necho $$ > "{folder}/pid"\n{body}\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script


def bounded(call: Callable[[], Any], seconds: float = 30.0) -> Any:
    """``call()``, failing the test if it has not returned within ``seconds`` (a hang)."""
    outcome: list[tuple[bool, Any]] = []

    def run() -> None:
        try:
            outcome.append((True, call()))
        except BaseException as exc:
            outcome.append((False, exc))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    if not outcome:
        pytest.fail(f"still waiting after {seconds:g} s: it hangs")
    ok, value = outcome[0]
    if not ok:
        raise value
    return value
