"""Live view of a recording in Rerun: a sink beside the run writer.

Sampled channels go as columns per block (``send_columns``), decimated to at
most ``max_rate_hz`` per channel so a viewer keeps up with 51.2 kHz channels;
encoders as the input-referred speed (rpm) of each block; decoded CAN signals
as scalars; drops as counters; events (a trigger's, limit alarms) as text logs at
``events``. Everything is on the ``time`` timeline (run time, s).

The stream goes to a spawned viewer, an existing viewer at a URL
(``rerun+http://127.0.0.1:9876/proxy``), Rerun's web viewer served on this
machine (:func:`serve_web`: no display needed, open its page in a browser),
and/or an ``.rrd`` file. torsionlab itself opens no listening socket; a spawned
viewer and a served web viewer listen on 127.0.0.1 only, and both stay up after
the command (they are stopped with ``kill PID``).

Nothing here waits on Rerun without a bound:

* before anything is streamed, :func:`viewer_target` finds out whether a viewer
  can be reached: a URL must accept a TCP connection within
  :data:`CONNECT_TIMEOUT_S`; spawning needs the viewer program and a display,
  serving the web viewer needs the program and its two ports free (or a web
  viewer serving on them already), and what is started must listen within
  :data:`VIEWER_START_S`. Otherwise one :class:`~torsionlab.errors.SourceError`
  says why, at once;
* every call into Rerun runs in a sender thread per destination
  (:class:`RerunStream`), behind a bounded queue: a viewer that stops taking data
  never holds up the recording (its blocks are skipped and counted) nor a Ctrl-C;
* closing waits at most :data:`CLOSE_TIMEOUT_S` for the end of the stream;
* Rerun's own (Rust) log lines are silenced (:func:`import_rerun`).
"""

from __future__ import annotations

import contextlib
import http.client
import os
import queue
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from importlib.util import find_spec
from pathlib import Path
from typing import Any
from urllib.parse import quote, urlsplit

import numpy as np

from torsionlab.acquisition.blocks import (
    Block,
    CountBlock,
    EdgeBlock,
    EventBlock,
    SampledBlock,
    SignalBlock,
)
from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.acquisition.runfile.format import EVENT_LABEL_BYTES
from torsionlab.errors import SourceError

__all__ = [
    "CLOSE_TIMEOUT_S",
    "CONNECT_TIMEOUT_S",
    "NO_VIEWER_HINT",
    "RPM_TIMELINE",
    "STALL_TIMEOUT_S",
    "TIMELINE",
    "VIEWER_PORT",
    "VIEWER_START_S",
    "WEB_GRPC_PORT",
    "WEB_SERVER_MEMORY_LIMIT",
    "WEB_VIEWER_PORT",
    "RerunSink",
    "RerunStream",
    "WebViewer",
    "check_viewer",
    "check_viewer_url",
    "import_rerun",
    "log_at",
    "name_part",
    "sensor_path",
    "serve_web",
    "spawn_viewer",
    "speed_path",
    "unit_part",
    "viewer_target",
]

TIMELINE = "time"
#: The input speed's timeline (whole rpm).
RPM_TIMELINE = "rpm"

#: Port of a spawned viewer (Rerun's default), on 127.0.0.1.
VIEWER_PORT = 9876
#: Seconds a viewer's host and port get to accept a TCP connection.
CONNECT_TIMEOUT_S = 1.5
#: Seconds a spawned viewer gets to listen on its port.
VIEWER_START_S = 5.0
#: Seconds a bulk stream may wait for a destination to take anything before it fails.
STALL_TIMEOUT_S = 10.0
#: Seconds closing a stream waits for the end of it to reach every destination.
CLOSE_TIMEOUT_S = 3.0
#: Port of the web viewer's page (HTTP) on 127.0.0.1, Rerun's default (``--web-port``).
WEB_VIEWER_PORT = 9090
#: Port of the web viewer's gRPC proxy, which the stream goes to: the page's port + 1.
WEB_GRPC_PORT = WEB_VIEWER_PORT + 1
#: Memory the web viewer's server may hold (Rerun's ``--server-memory-limit``: a share of
#: the machine's memory). The server keeps the stream for browsers that open the page later
#: and drops its oldest data past this: a quarter of the bench PC at most (Rerun's own
#: default is 1 GiB whatever the machine), three quarters left for the recorder, the
#: processing and the browser, which keeps its own copy of what it shows.
WEB_SERVER_MEMORY_LIMIT = "25%"
#: The viewers other than a spawned or served one (the options of ``acquire`` and ``view``).
_RECORD_OR_URL = "--rrd FILE to record, or --viewer-url URL for a running viewer"
#: What to do instead when no viewer can be reached (the options of ``acquire`` and ``view``).
NO_VIEWER_HINT = f"use --web to serve the web viewer, {_RECORD_OR_URL}"
#: What to do instead when the web viewer cannot be served.
_NO_WEB_HINT = f"use {_RECORD_OR_URL}"
#: The title of the page rerun-sdk's web viewer serves: how a running one is recognised.
_WEB_PAGE_TITLE = b"<title>Rerun Viewer</title>"

_SCHEMES = ("rerun", "rerun+http", "rerun+https")


def import_rerun() -> Any:
    """The ``rerun`` module (rerun-sdk), its Rust log lines silenced.

    The SDK's log level is read from ``RUST_LOG`` once, when it is first imported:
    it is imported with ``RUST_LOG=off`` (the variable is restored afterwards). Its
    exit hook, which flushes every stream without a bound, is removed: the streams
    of this module are closed with a timeout.

    Raises
    ------
    SourceError
        If rerun-sdk is not installed.
    """
    previous = os.environ.get("RUST_LOG")
    os.environ["RUST_LOG"] = "off"
    try:
        import rerun as rr
    except ImportError:
        raise SourceError(
            "the Rerun view needs rerun-sdk, a dependency of torsionlab: pip install rerun-sdk"
        ) from None
    finally:
        if previous is None:
            os.environ.pop("RUST_LOG", None)
        else:
            os.environ["RUST_LOG"] = previous
    rr.unregister_shutdown()
    return rr


# -- reaching a viewer ----------------------------------------------------------------------


def _connect_problem(host: str, port: int, timeout_s: float) -> str | None:
    """None when ``host:port`` accepts a TCP connection within ``timeout_s``, else why not.

    The name look-up runs in the same bounded thread, so a dead DNS cannot hold it up.
    """
    outcome: list[str | None] = []

    def connect() -> None:
        try:
            with socket.create_connection((host, port), timeout=timeout_s):
                outcome.append(None)
        except ConnectionRefusedError:
            outcome.append("connection refused")
        except TimeoutError:
            outcome.append(f"no answer within {timeout_s:g} s")
        except socket.gaierror:
            outcome.append(f"unknown host {host!r}")
        except OSError as exc:
            outcome.append(exc.strerror or type(exc).__name__)

    thread = threading.Thread(target=connect, name="rerun viewer check", daemon=True)
    thread.start()
    thread.join(timeout_s + 0.1)
    return outcome[0] if outcome else f"no answer within {timeout_s:g} s"


def check_viewer_url(url: str, *, where: str | None = None) -> str:
    """Check that a Rerun viewer URL is well formed and its host accepts a connection.

    Parameters
    ----------
    url : str
        ``rerun+http://HOST:PORT/proxy`` (or ``rerun://``, ``rerun+https://``; the
        port is 9876 when omitted).
    where : str, optional
        What the error names (the option that gave the URL).

    Returns
    -------
    str
        ``url``.

    Raises
    ------
    SourceError
        If the URL is not a viewer's, or nothing accepts a TCP connection at its
        host and port within :data:`CONNECT_TIMEOUT_S`.

    Examples
    --------
    >>> check_viewer_url("http://127.0.0.1:9876/proxy", where="--viewer-url")
    Traceback (most recent call last):
    ...
    torsionlab.errors.SourceError: not a Rerun viewer URL, expected ... (--viewer-url)
    """
    expected = "rerun+http://HOST:PORT/proxy"
    try:
        parts = urlsplit(url)
        port = parts.port or VIEWER_PORT
    except ValueError as exc:
        raise SourceError(
            f"not a Rerun viewer URL ({exc}), expected {expected}, got {url!r}", where=where
        ) from None
    if parts.scheme not in _SCHEMES or not parts.hostname or parts.path.rstrip("/") != "/proxy":
        raise SourceError(f"not a Rerun viewer URL, expected {expected}, got {url!r}", where=where)
    problem = _connect_problem(parts.hostname, port, CONNECT_TIMEOUT_S)
    if problem is not None:
        raise SourceError(f"no Rerun viewer answers at {url!r}: {problem}", where=where)
    return url


def _viewer_program() -> str | None:
    """The Rerun viewer program: ``RERUN_CLI_PATH``, rerun-sdk's own, or ``rerun`` on PATH."""
    if os.environ.get("RERUN_CLI_PATH"):  # the override rerun-sdk's launcher honours too
        program = os.environ["RERUN_CLI_PATH"]
        return program if os.path.isfile(program) else None
    suffix = ".exe" if sys.platform.startswith("win") else ""
    spec = find_spec("rerun_cli")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        bundled = Path(folder, "rerun" + suffix)
        if bundled.is_file():
            return str(bundled)
    return shutil.which("rerun")


def _no_display() -> bool:
    """True on a Linux (or other X11/Wayland) system without a display to open a window on."""
    if sys.platform.startswith(("win", "darwin")):
        return False
    return not any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def _exit_reason(log: Any) -> str:
    """The last ``Error:`` line a viewer printed, without its source location."""
    log.seek(0)
    lines = log.read().decode("utf-8", "replace").splitlines()
    errors = [line for line in lines if line.startswith("Error:")]
    if not errors:
        return "no message"
    return errors[-1].rsplit(": ", 1)[-1].strip()[:200]


def _program_problem() -> str | None:
    """Why the viewer program cannot be started (there is none), or None."""
    if _viewer_program() is None:
        return "no Rerun viewer program (rerun-sdk's rerun)"
    return None


def _spawn_problem() -> str | None:
    """Why no viewer can be spawned here (no display, no viewer program), or None."""
    if _no_display():
        return "no display"
    return _program_problem()


def _listening(port: int, host: str = "127.0.0.1") -> bool:
    """True when something (a viewer) accepts connections on ``host:port``."""
    return _connect_problem(host, port, 0.2) is None


def _start_detached(
    arguments: Sequence[str],
    ports: Sequence[int],
    *,
    what: str,
    hint: str,
    where: str | None,
    host: str = "127.0.0.1",
) -> int:
    """Start the viewer program with ``arguments`` and wait until it listens on ``ports``.

    The program runs in a session of its own, so it stays up after the command that
    started it (and a Ctrl-C in the terminal does not reach it). Its messages go to a
    temporary file, read only if it fails.

    Parameters
    ----------
    arguments : sequence of str
        The program's arguments.
    ports : sequence of int
        Ports on ``host`` it must all listen on within :data:`VIEWER_START_S`.
    what : str
        What the messages call it (``"the Rerun viewer"``).
    hint : str
        What to do instead, ending the messages.
    where : str, optional
        What an error names.
    host : str
        Address it listens on.

    Returns
    -------
    int
        Its process id.

    Raises
    ------
    SourceError
        If there is no viewer program; if it exits at start (its reason given) or does
        not listen within :data:`VIEWER_START_S` (it is stopped).
    """
    program = _viewer_program()
    if program is None:
        raise SourceError(f"{what} cannot start here ({_program_problem()}); {hint}", where=where)
    with tempfile.TemporaryFile() as log:
        process = subprocess.Popen(
            [program, *arguments],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,  # stays up after the command ends
        )
        deadline = time.monotonic() + VIEWER_START_S
        while not all(_listening(port, host) for port in ports):
            code = process.poll()
            if code is not None:
                raise SourceError(
                    f"{what} stopped at start (exit {code}: {_exit_reason(log)}); {hint}",
                    where=where,
                )
            if time.monotonic() > deadline:
                process.kill()
                process.wait(timeout=5.0)
                raise SourceError(
                    f"{what} did not start within {VIEWER_START_S:g} s; {hint}", where=where
                )
            time.sleep(0.05)
    return process.pid


@dataclass(frozen=True)
class WebViewer:
    """Rerun's web viewer served on this machine: where to stream, what to open.

    Attributes
    ----------
    grpc_url : str
        The server's gRPC proxy, where the stream goes
        (``rerun+http://127.0.0.1:9091/proxy``).
    browser_url : str
        The page to open in a browser, connected to that proxy.
    pid : int or None
        The server's process id; None for a server found running whose process cannot
        be seen (another user's).
    started : bool
        True when the server was started for this call, False when one was running.

    Examples
    --------
    >>> web = WebViewer.at("127.0.0.1", grpc_port=9091, web_port=9090, pid=4242)
    >>> web.grpc_url
    'rerun+http://127.0.0.1:9091/proxy'
    >>> web.browser_url
    'http://127.0.0.1:9090/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9091%2Fproxy'
    """

    grpc_url: str
    browser_url: str
    pid: int | None
    started: bool = False

    @classmethod
    def at(
        cls, host: str, *, grpc_port: int, web_port: int, pid: int | None, started: bool = False
    ) -> WebViewer:
        """The web viewer whose page is served on ``host:web_port``, its proxy on ``grpc_port``."""
        netloc = f"[{host}]" if ":" in host else host  # an IPv6 address
        grpc_url = f"rerun+http://{netloc}:{grpc_port}/proxy"
        browser_url = f"http://{netloc}:{web_port}/?url={quote(grpc_url, safe='')}"
        return cls(grpc_url=grpc_url, browser_url=browser_url, pid=pid, started=started)


def _serves_web_viewer_page(host: str, port: int) -> bool:
    """True when ``http://host:port/`` answers with the web viewer's page in time."""
    connection = http.client.HTTPConnection(host, port, timeout=CONNECT_TIMEOUT_S)
    try:
        connection.request("GET", "/")
        response = connection.getresponse()
        page = response.read(1 << 16)
    except (OSError, http.client.HTTPException):
        return False
    finally:
        connection.close()
    return response.status == 200 and _WEB_PAGE_TITLE in page


def _listener_pid(host: str, port: int) -> int | None:
    """The process listening on ``host:port``, None when it cannot be seen.

    From psutil (a dependency of rerun-sdk): a process of another user, or a system where
    listing connections needs privileges (macOS), gives None.
    """
    try:
        import psutil
    except ImportError:
        return None
    try:
        connections = psutil.net_connections(kind="tcp")
    except (psutil.Error, OSError):
        return None
    for connection in connections:
        address = connection.laddr
        if (
            connection.status == psutil.CONN_LISTEN
            and address
            and address.port == port
            and address.ip in (host, "0.0.0.0", "::")
        ):
            return connection.pid
    return None


def _check_web_ports(
    host: str, grpc_port: int, web_port: int, *, where: str | None
) -> WebViewer | None:
    """The web viewer serving on both ports already, or None when both are free.

    A web viewer is recognised by its page (:data:`_WEB_PAGE_TITLE`) on ``web_port``
    and, where the processes can be seen, one process listening on both ports.

    Raises
    ------
    SourceError
        If a port is taken by another program, naming the ports and ``--web-port``.
    """
    if grpc_port == web_port:
        raise ValueError(f"the gRPC and web ports must differ, got {web_port} for both")
    taken = [port for port in (web_port, grpc_port) if _listening(port, host)]
    if not taken:
        return None
    if len(taken) == 2 and _serves_web_viewer_page(host, web_port):
        owners = {_listener_pid(host, port) for port in taken}
        if len(owners) == 1:
            return WebViewer.at(host, grpc_port=grpc_port, web_port=web_port, pid=owners.pop())
    ports = " and ".join(f"{host}:{port}" for port in taken)
    are = "is" if len(taken) == 1 else "are"
    raise SourceError(
        f"{ports} {are} in use by another program; "
        "choose other ports with --web-port N, which takes N and N + 1",
        where=where,
    )


def _local_host(bind: str) -> str:
    """The address to reach a server bound to ``bind`` from this machine."""
    return "127.0.0.1" if bind in ("", "0.0.0.0", "::") else bind


def check_viewer(
    *,
    spawn: bool = False,
    url: str | None = None,
    web: bool = False,
    web_port: int = WEB_VIEWER_PORT,
    where: str | None = None,
) -> None:
    """Refuse, at once and before any work, a viewer that cannot be reached.

    A ``url`` is checked by :func:`check_viewer_url`; spawning needs a display and
    the viewer program, unless a viewer listens on :data:`VIEWER_PORT` already;
    serving the web viewer (``web``) needs the viewer program and the ports
    ``web_port`` and ``web_port + 1`` free, unless a web viewer serves on them
    already. Nothing is started.

    Raises
    ------
    SourceError
        Within about two seconds, saying why and what to do instead.

    Examples
    --------
    >>> check_viewer()  # nothing asked for, nothing to check
    """
    if url is not None:
        check_viewer_url(url, where=where)
    elif web:
        running = _check_web_ports("127.0.0.1", web_port + 1, web_port, where=where)
        problem = None if running else _program_problem()
        if problem is not None:
            raise SourceError(
                f"the Rerun web viewer cannot start here ({problem}); {_NO_WEB_HINT}", where=where
            )
    elif spawn and not _listening(VIEWER_PORT):
        problem = _spawn_problem()
        if problem is not None:
            raise SourceError(
                f"no Rerun viewer can start here ({problem}); {NO_VIEWER_HINT}", where=where
            )


def spawn_viewer(*, where: str | None = None) -> str:
    """A Rerun viewer on 127.0.0.1 (:data:`VIEWER_PORT`), started unless one listens there.

    The viewer listens on 127.0.0.1 only (``rerun.spawn`` would bind it to every
    interface) and stays open after the stream ends.

    Returns
    -------
    str
        The URL to stream to.

    Raises
    ------
    SourceError
        At once if there is no display or no viewer program (:func:`check_viewer`);
        if the viewer exits at start (its reason given), or does not listen within
        :data:`VIEWER_START_S` (it is stopped).
    """
    port = VIEWER_PORT
    url = f"rerun+http://127.0.0.1:{port}/proxy"
    if _listening(port):
        return url  # a viewer is open already: stream to it
    check_viewer(spawn=True, where=where)
    _start_detached(
        ["--port", str(port), "--bind", "127.0.0.1"],
        [port],
        what="the Rerun viewer",
        hint=NO_VIEWER_HINT,
        where=where,
    )
    return url


def serve_web(
    *,
    web_port: int = WEB_VIEWER_PORT,
    grpc_port: int | None = None,
    bind: str = "127.0.0.1",
    memory_limit: str = WEB_SERVER_MEMORY_LIMIT,
    where: str | None = None,
) -> WebViewer:
    """Rerun's web viewer served on 127.0.0.1, started unless one serves there already.

    ``rerun --serve-web`` serves the viewer's page over HTTP on ``web_port`` and a gRPC
    proxy on ``grpc_port``, which takes the stream and hands it to every browser that
    opens the page, also later (it keeps up to ``memory_limit`` of it). No display is
    needed. The server runs in a session of its own: it stays up after the command, so
    the operator keeps the view, until it is stopped (``kill PID``). A web viewer found
    serving on both ports is used as it is.

    Parameters
    ----------
    web_port : int
        Port of the page (HTTP).
    grpc_port : int, optional
        Port of the gRPC proxy; ``web_port + 1`` when omitted (:data:`WEB_GRPC_PORT`
        by default).
    bind : str
        Address the server listens on: 127.0.0.1, this machine only.
    memory_limit : str
        Most memory the server may hold, in Rerun's notation (``"25%"`` of the
        machine's, ``"2GiB"``; :data:`WEB_SERVER_MEMORY_LIMIT`).
    where : str, optional
        What an error names (the option that asked for it).

    Returns
    -------
    WebViewer
        Where to stream, the page to open, the server's process id.

    Raises
    ------
    SourceError
        At once if a port is taken by another program (naming ``--web-port``) or there
        is no viewer program; if the server exits at start (its reason given), or does
        not listen on both ports within :data:`VIEWER_START_S` (it is stopped).
    ValueError
        If both ports are the same.
    """
    grpc_port = web_port + 1 if grpc_port is None else grpc_port
    host = _local_host(bind)
    running = _check_web_ports(host, grpc_port, web_port, where=where)
    if running is not None:
        return running  # the operator's page stays connected to it
    arguments = ["--serve-web", "--bind", bind, "--port", str(grpc_port)]
    arguments += ["--web-viewer-port", str(web_port), "--server-memory-limit", memory_limit]
    pid = _start_detached(
        arguments,
        [grpc_port, web_port],
        what="the Rerun web viewer",
        hint=_NO_WEB_HINT,
        where=where,
        host=host,
    )
    return WebViewer.at(host, grpc_port=grpc_port, web_port=web_port, pid=pid, started=True)


def viewer_target(
    *,
    spawn: bool = False,
    url: str | None = None,
    web: bool = False,
    web_port: int = WEB_VIEWER_PORT,
    where: str | None = None,
) -> str:
    """The URL of a viewer that can be reached: ``url`` checked, a spawned or a served one.

    Raises
    ------
    SourceError
        Within about two seconds when no viewer can be reached (see
        :func:`check_viewer_url`, :func:`spawn_viewer` and :func:`serve_web`); a
        started viewer gets :data:`VIEWER_START_S` to listen.
    ValueError
        If none of ``spawn``, ``url`` and ``web`` is given.
    """
    if url is not None:
        return check_viewer_url(url, where=where)
    if web:
        return serve_web(web_port=web_port, where=where).grpc_url
    if spawn:
        return spawn_viewer(where=where)
    raise ValueError("give spawn=True, web=True or a url")


# -- where data go ---------------------------------------------------------------------------


def unit_part(unit: str) -> str:
    """A unit as an entity path part: ``"m/s^2"`` -> ``"m_s2"``, ``""`` -> ``"1"``.

    Examples
    --------
    >>> unit_part("m/s^2"), unit_part("rad"), unit_part("")
    ('m_s2', 'rad', '1')
    """
    part = re.sub(r"[^0-9A-Za-z]+", "_", unit.replace("^", "")).strip("_")
    return part or "1"


def name_part(name: str) -> str:
    """A channel or signal name as one entity path part (no ``/``, no spaces).

    Examples
    --------
    >>> name_part("acc gearbox/x")
    'acc_gearbox_x'
    """
    return re.sub(r"[/\s]+", "_", name)


def speed_path(channel: str) -> str:
    """Where an encoder's speed goes (rpm, referred to the input shaft)."""
    return f"speed/{name_part(channel)}"


def sensor_path(unit: str, channel: str) -> str:
    """Where a sampled channel goes: with the other channels of its unit."""
    return f"sensors/{unit_part(unit)}/{name_part(channel)}"


# -- streaming ------------------------------------------------------------------------------

#: A call into Rerun, made in a sender thread with the destination's recording.
Call = Callable[..., object]

_NEVER = threading.Event()  # never set: what a sender thread with an undelivered stream waits on


class _Destination:
    """One destination (a viewer or an ``.rrd`` file): its own recording and sender thread.

    A destination that fails or stalls does not hold up the others: a viewer that
    dies mid-run leaves the ``.rrd`` file complete.
    """

    def __init__(self, sink: Any, name: str, recording: Any, capacity: int) -> None:
        self.name = name
        self.recording = recording
        self.skipped = 0
        self.error: str | None = None
        self._queue: queue.Queue[Call | float] = queue.Queue(maxsize=capacity)
        self._queue.put(partial(_set_sinks, sink))  # may wait on the network: in the thread
        self._thread = threading.Thread(target=self._run, name=f"rerun {name}", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if isinstance(item, float):  # the end, with its deadline (monotonic s)
                break
            if self.error is None:
                try:
                    item(recording=self.recording)
                except Exception as exc:  # reported when the stream is closed
                    self.error = _one_line(exc)
        remaining = item - time.monotonic()
        if self.error is None and remaining > 0:
            try:
                self.recording.flush(timeout_sec=remaining)
                self.recording.disconnect()  # only after a flush that got through
            except Exception as exc:
                self.error = _one_line(exc)
            else:
                return
        # Releasing a recording Rerun could not deliver waits for ever (rerun-sdk's
        # RecordingStream.__del__ disconnects every orphaned recording): this daemon thread
        # keeps it, idle, until the process ends, when daemon threads are not cleaned up.
        _NEVER.wait()

    def offer(self, call: Call) -> None:
        try:
            self._queue.put_nowait(call)
        except queue.Full:
            self.skipped += 1

    def send(self, call: Call, stall_s: float) -> None:
        if self.error is not None:
            raise SourceError(f"the Rerun stream failed: {self.error}", where=self.name)
        try:
            self._queue.put(call, timeout=stall_s)
        except queue.Full:
            raise SourceError(
                f"the Rerun stream took nothing for {stall_s:g} s", where=self.name
            ) from None

    def close(self, deadline: float) -> str | None:
        """Send the end and wait for it until ``deadline`` (monotonic s); None or what failed."""
        with contextlib.suppress(queue.Full):  # a stuck sender gets no end: the wait times out
            self._queue.put(deadline, timeout=max(0.0, deadline - time.monotonic()))
        self._thread.join(max(0.0, deadline - time.monotonic()))
        if self._thread.is_alive():
            return "the end of the Rerun stream did not get through in time (viewer not responding)"
        if self.error is not None:
            return f"the Rerun stream failed: {self.error}"
        return None


def _set_sinks(sink: Any, *, recording: Any) -> None:
    recording.set_sinks(sink)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0][:200] if text else type(exc).__name__


class RerunStream:
    """A Rerun stream to a viewer and/or an ``.rrd`` file whose calls never wait unbounded.

    Every destination gets its own recording (same application and recording id)
    and a sender thread that makes the calls into Rerun, behind a queue of
    ``capacity`` calls. :meth:`offer` (live data) never waits: a call a destination
    cannot take is skipped and counted; :meth:`send` (bulk data) waits up to
    ``stall_s`` for room and fails when a destination takes nothing for that long.

    Parameters
    ----------
    rr : module
        ``rerun`` (see :func:`import_rerun`).
    application_id : str
        Rerun application id.
    url : str, optional
        A viewer's URL (checked first: :func:`viewer_target`).
    rrd : path, optional
        An ``.rrd`` file to save the stream to.
    recording_id : str, optional
        Rerun recording id (random when omitted).
    capacity : int
        Calls waiting per destination.
    stall_s : float
        Seconds :meth:`send` waits for room.
    """

    def __init__(
        self,
        rr: Any,
        application_id: str,
        *,
        url: str | None = None,
        rrd: str | os.PathLike[str] | None = None,
        recording_id: str | None = None,
        capacity: int = 4096,
        stall_s: float = STALL_TIMEOUT_S,
    ) -> None:
        if url is None and rrd is None:
            raise ValueError("give a url or an rrd file")
        self.stall_s = stall_s
        targets = [(rr.FileSink(str(Path(rrd))), str(rrd))] if rrd is not None else []
        if url is not None:
            targets.append((rr.GrpcSink(url), url))
        self._destinations = [
            _Destination(
                sink, name, rr.RecordingStream(application_id, recording_id=recording_id), capacity
            )
            for sink, name in targets
        ]

    def offer(self, call: Call) -> None:
        """Queue ``call(recording=...)`` for every destination without waiting."""
        for destination in self._destinations:
            destination.offer(call)

    def send(self, call: Call) -> None:
        """Queue ``call(recording=...)`` for every destination, waiting up to ``stall_s``.

        Raises
        ------
        SourceError
            If a destination took nothing for ``stall_s`` or failed (named).
        """
        for destination in self._destinations:
            destination.send(call, self.stall_s)

    def close(self, *, timeout_s: float = CLOSE_TIMEOUT_S) -> list[str]:
        """Flush and close every destination, waiting at most ``timeout_s`` in all.

        Returns
        -------
        list of str
            One line per destination that did not take everything (skipped calls, a
            failure, an end that did not get through), each naming the destination.
        """
        deadline = time.monotonic() + timeout_s
        problems = []
        for destination in self._destinations:
            problem = destination.close(deadline)
            if destination.skipped:
                problems.append(
                    f"the live view skipped {destination.skipped} blocks it could not take "
                    f"in time ({destination.name})"
                )
            if problem is not None:
                problems.append(f"{problem} ({destination.name})")
        return problems


class RerunSink:
    """Send recorded blocks to Rerun, never holding up the recording.

    Parameters
    ----------
    encoders : mapping of str to EncoderChannel
        Encoder declarations (pulses per revolution and speed ratio give the rpm).
    units : mapping of str to str, optional
        Unit of each sampled channel: channels of one unit go together
        (:func:`sensor_path`).
    spawn : bool
        Start a local viewer and stream to it.
    url : str, optional
        Stream to a running viewer at this URL instead.
    rrd : path, optional
        Also save the stream to this file.
    max_rate_hz : float
        Highest rate at which a sampled channel is sent (samples are decimated by
        keeping every k-th one).
    application_id : str
        Rerun application id.
    where : str, optional
        What an error about the viewer names (the option that asked for it).

    Raises
    ------
    SourceError
        At once when no viewer can be reached (:func:`viewer_target`) or rerun-sdk
        is missing.
    """

    def __init__(
        self,
        encoders: Mapping[str, EncoderChannel],
        *,
        units: Mapping[str, str] | None = None,
        spawn: bool = False,
        url: str | None = None,
        rrd: str | os.PathLike[str] | None = None,
        max_rate_hz: float = 2000.0,
        application_id: str = "torsionlab",
        where: str | None = None,
    ) -> None:
        target = viewer_target(spawn=spawn, url=url, where=where) if spawn or url else None
        rr = import_rerun()
        self.rr = rr
        self.encoders = dict(encoders)
        self.units = dict(units or {})
        self.max_rate_hz = max_rate_hz
        self.stream = RerunStream(rr, application_id, url=target, rrd=rrd)
        self._drops: dict[str, int] = {}
        self._last_t = 0.0
        self._edge_tail: dict[str, np.ndarray] = {}

    def write(self, block: Block) -> None:
        """Send one block (skipped, and counted, when the view cannot take it now)."""
        if isinstance(block, SampledBlock):
            step = max(1, int(np.ceil(block.fs / self.max_rate_hz)))
            values = np.asarray(block.samples[::step], dtype=np.float64)
            times = block.t0 + np.arange(values.size) * step / block.fs
            self._columns(
                sensor_path(self.units.get(block.channel, ""), block.channel), times, values
            )
        elif isinstance(block, EdgeBlock):
            spec = self.encoders.get(block.channel)
            if spec is None:
                return
            # the last revolution's edges carry over, so slow shafts show a speed too
            edges = np.concatenate(
                [self._edge_tail.get(block.channel, np.empty(0)), block.timestamps()]
            )
            self._edge_tail[block.channel] = edges[-spec.pulses_per_rev :]
            times, rpm = spec.revolution_rpm(edges)
            step = max(1, rpm.size // 50)  # about 50 speed points per block
            entity = speed_path(block.channel)
            self._columns(entity, times[::step], rpm[::step] / spec.speed_ratio)
        elif isinstance(block, SignalBlock):
            self._columns(
                f"can/{block.bus}/{block.signal}", block.t, np.asarray(block.values, np.float64)
            )
        elif isinstance(block, CountBlock):  # live data: set_time + log at the latest time seen
            key = f"{block.channel}/{block.counter}"
            self._drops[key] = self._drops.get(key, 0) + block.n
            self.stream.offer(
                partial(
                    log_at,
                    self.rr,
                    f"counters/{key}",
                    self.rr.Scalars(float(self._drops[key])),
                    t=self._last_t,
                )
            )
        elif isinstance(block, EventBlock):  # the label as the run file keeps it
            entry = self.rr.TextLog(block.text(EVENT_LABEL_BYTES), level=self.rr.TextLogLevel.INFO)
            self.stream.offer(partial(log_at, self.rr, "events", entry, t=block.t))

    @property
    def last_t(self) -> float:
        """The latest run time sent, s."""
        return self._last_t

    def _columns(self, entity: str, times: np.ndarray, values: np.ndarray) -> None:
        if values.size == 0:
            return
        self._last_t = max(self._last_t, float(times[-1]))
        self.stream.offer(partial(_send_scalars, self.rr, entity, times, values))

    def close(self) -> list[str]:
        """Flush the stream and close it within :data:`CLOSE_TIMEOUT_S`.

        Returns
        -------
        list of str
            What the view did not get, one line each (see :meth:`RerunStream.close`).
        """
        return self.stream.close()


def _send_scalars(
    rr: Any, entity: str, times: np.ndarray, values: np.ndarray, *, recording: Any
) -> None:
    rr.send_columns(
        entity,
        indexes=[rr.TimeColumn(TIMELINE, duration=times)],
        columns=rr.Scalars.columns(scalars=values),
        recording=recording,
    )


def log_at(
    rr: Any,
    entity: str,
    entry: Any,
    *,
    t: float | None = None,
    rpm: float | None = None,
    recording: Any,
) -> None:
    """``rr.log`` of ``entry`` at run time ``t`` (s) and/or speed ``rpm``, in the sender
    thread (the time of a log call is per thread: the other timelines are cleared)."""
    recording.reset_time()
    if t is not None:
        recording.set_time(TIMELINE, duration=t)
    if rpm is not None:
        recording.set_time(RPM_TIMELINE, sequence=round(rpm))
    rr.log(entity, entry, recording=recording)
