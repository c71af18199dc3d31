#!/usr/bin/env python3
"""Screenshots of an HTML report, and what its Plotly figures drew, in headless Chromium.

    python3 scripts/screenshot_report.py REPORT.html OUT.png [--width 1400] [--height H]

writes a PNG of the whole page laid out ``--width`` CSS pixels wide (one CSS pixel is one
image pixel), or of its top ``--height`` pixels only, after every Plotly figure has drawn.
What a reader would miss is printed as warnings (``PageReport.problems``: page errors such as
uncaught exceptions, ``console.error`` or resources that failed to load; figures that drew
nothing, lack a title or an axis title, or drew no trace). The exit code is 0 when the PNG
was written, 1 when the page or the browser failed or timed out, 2 for bad arguments.

This file is also the browser core of the test suite: ``tests/support/browser.py`` loads it by
path and re-exports :func:`find_browser`, :func:`render`, :func:`screenshot`, :class:`PageReport`
and :class:`FigureReport`. It uses the standard library only, so any ``python3`` >= 3.11 runs
it, and it needs Chromium or Chrome (Debian's package ``chromium``), nothing else.

How: the browser is started headless with a fresh profile in a temporary folder and driven
over the DevTools protocol on a pipe (``--remote-debugging-pipe``: no port, no WebSocket, no
downloaded driver). The page is opened from its file as it is (nothing is written into it);
once it has loaded, a script evaluated in the page waits until every ``plotly-graph-div`` has
drawn and the document stopped changing, then reads what was drawn. Whatever happens (an
error, a timeout, Ctrl-C), the browser's whole process group is killed and its profile
removed. POSIX only (the pipe is handed to the browser as file descriptors 3 and 4).

Examples
--------
In Python (from ``tests/support/browser.py``, which re-exports these)::

    page = render("out/report.html")     # PageReport
    page.figure("campbell").axis_titles  # {'x': 'input speed (rpm)', 'y': 'frequency (Hz)'}
    page.errors                          # [] when the page logged no error
    screenshot("out/report.html", "docs/report.png", width=1400)  # (1400, 5089)
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Where a browser is looked for first, then these names on ``PATH``.
BROWSER_PATHS = ("/usr/bin/chromium",)
BROWSER_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
#: Layout width of the page, CSS px (= image px: the device scale factor is 1).
DEFAULT_WIDTH_PX = 1400
#: Window height the page is laid out in before a full-page screenshot, CSS px.
WINDOW_HEIGHT_PX = 900
#: The document must not change for this long before it counts as drawn, ms.
QUIET_MS = 500
#: A figure that has not drawn while nothing changed for this long never will, ms.
STALL_MS = 3000
#: Once every figure drew, a page that keeps changing (an animation) is waited for this long, ms.
SETTLE_LIMIT_MS = 5000
#: Time left for the browser to close by itself before it is killed, s.
CLOSE_GRACE_S = 3.0

#: Flags of every browser started here (``--no-sandbox`` is added when running as root, where
#: Chromium refuses to start without it).
BROWSER_FLAGS = (
    "--headless",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",  # WebGL traces draw in software, without a deprecation warning
    "--remote-debugging-pipe",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-default-apps",
    "--disable-extensions",
    "--disable-sync",
    "--disable-dev-shm-usage",  # a small /dev/shm (containers) would crash a big page
    "--hide-scrollbars",  # the page is laid out over the whole width, as in the screenshot
    "--mute-audio",
    "--disable-breakpad",  # no crash reports (Debian's build starts the helpers anyway: close())
    "--disable-crash-reporter",
    "--force-color-profile=srgb",
)


class BrowserError(RuntimeError):
    """The browser could not be started, crashed, refused a command or could not open a page."""


class BrowserTimeoutError(BrowserError, TimeoutError):
    """The browser did not finish within the time given (it was killed)."""


@dataclass(frozen=True)
class FigureReport:
    """What one Plotly figure (one ``<div class="plotly-graph-div">``) drew on the page.

    Attributes
    ----------
    div_id
        The ``id`` of the figure's div.
    rendered
        Plotly drew the figure's SVG (``.main-svg``) and laid it out (``_fullLayout``).
    title
        Text of the figure title (``.gtitle``); None where no title was drawn.
    axis_titles
        Title text of every visible axis, None where it has none: cartesian axes by Plotly id
        (``"x"``, ``"y"``, ``"x2"``, ...), polar axes as ``"polar.radialaxis"`` and
        ``"polar.angularaxis"`` (``"polar2...."`` for a second polar subplot; Plotly draws no
        angular-axis title, so that one is always None), and any other axis title Plotly drew
        (ternary, ...) under the name of its class (``g-<name>title``).
    colorbar_titles
        Title text of each colorbar, None where it has none.
    trace_count
        Traces drawn in the SVG: the trace groups of every trace type (``.scatterlayer .trace``,
        ``.barlayer .trace``, ``.heatmaplayer .hm``, ``.contourlayer .contour``, pie, polar,
        ...). WebGL traces draw on a canvas and are not counted here (see ``trace_types``).
    trace_types
        Plotly type of every trace of the figure's data that is meant to show (not hidden by
        ``visible=False`` or ``"legendonly"``): ``"scatter"``, ``"heatmap"``, ``"scattergl"``...
        Drawn or not: a trace without data is counted here, not in ``trace_count``.
    plot_areas_px
        ``(width, height)`` of each subplot's plot area in CSS px, by subplot (``"xy"``,
        ``"x2y2"``, ``"polar"``): the ``.nsewdrag`` rectangle of a cartesian subplot, the
        ``.maindrag`` of a polar one.
    mark_count
        Marks drawn inside the trace groups: paths with a non-empty outline and images (a
        heatmap is one ``image``) of non-zero size.
    """

    div_id: str
    rendered: bool
    title: str | None
    axis_titles: dict[str, str | None]
    colorbar_titles: tuple[str | None, ...]
    trace_count: int
    trace_types: tuple[str, ...]
    plot_areas_px: dict[str, tuple[float, float]]
    mark_count: int

    @property
    def has_marks(self) -> bool:
        """The plot area holds at least one drawn mark (a line, a marker, a bar, an image)."""
        return self.mark_count > 0

    @property
    def plot_area_px(self) -> tuple[float, float] | None:
        """``(width, height)`` of the first subplot's plot area, CSS px; None without one."""
        return next(iter(self.plot_areas_px.values()), None)

    @property
    def webgl_traces(self) -> int:
        """Visible traces drawn with WebGL (on a canvas, so not in ``trace_count``)."""
        return sum(kind.endswith("gl") or kind in WEBGL_TYPES for kind in self.trace_types)

    def problems(self) -> list[str]:
        """What a reader would miss in this figure, one sentence each (empty when none).

        A figure that did not draw, a missing figure or axis title (angular axes aside: they
        have none; the x axes of a stack of panels are named once, under the bottom one), no
        trace or no mark drawn although the data has traces, a plot area of
        no size.
        """
        name = f"figure {self.div_id!r}"
        if not self.rendered:
            return [f"{name}: Plotly drew nothing (no .main-svg)"]
        found = [] if self.title else [f"{name}: no title"]
        titles = self.axis_titles
        # a stack of panels names its shared abscissa once, under the bottom panel
        stacked = sum(a.startswith("y") for a in titles) > 1 and any(
            text for a, text in titles.items() if a.startswith("x")
        )
        found += [
            f"{name}: axis {axis} has no title"
            for axis, text in titles.items()
            if text is None
            and not axis.endswith(".angularaxis")
            and not (stacked and axis.startswith("x"))
        ]
        svg_traces = len(self.trace_types) - self.webgl_traces
        if svg_traces and not self.trace_count:
            found.append(f"{name}: no trace drawn ({len(self.trace_types)} in its data)")
        elif svg_traces and not self.has_marks:
            found.append(f"{name}: its traces drew no mark (empty plot area)")
        found += [
            f"{name}: plot area {subplot} has no size ({width:g} x {height:g} px)"
            for subplot, (width, height) in self.plot_areas_px.items()
            if width <= 0 or height <= 0
        ]
        return found


#: Trace types drawn with WebGL whose names do not end in "gl".
WEBGL_TYPES = frozenset({"scatter3d", "surface", "mesh3d", "cone", "streamtube", "volume",
                         "isosurface", "parcoords", "splom", "densitymap", "scattermap",
                         "choroplethmap"})  # fmt: skip


@dataclass(frozen=True)
class PageReport:
    """What a page showed in headless Chromium once its Plotly figures had drawn.

    Attributes
    ----------
    path
        The HTML file.
    figures
        One report per ``plotly-graph-div``, in page order.
    errors
        What the page reported as errors, in order: uncaught exceptions (``exception: ...``),
        ``console.error`` and failed ``console.assert`` (``console.error: ...``,
        ``console.assert: ...``), the browser's own error log such as resources that failed
        to load (``network: ...``), and dialogs the page opened (``dialog: ...``, accepted at
        once).
    title
        The document title.
    headings
        Text of every ``h1`` ... ``h6``, in page order.
    text
        The page's text outside its figures, scripts and styles, whitespace collapsed.
    width_px, height_px
        Size of the laid-out document, CSS px.
    """

    path: Path
    figures: list[FigureReport]
    errors: list[str]
    title: str
    headings: list[str]
    text: str
    width_px: int
    height_px: int

    @property
    def figure_ids(self) -> list[str]:
        """The div id of every figure, in page order."""
        return [figure.div_id for figure in self.figures]

    def figure(self, div_id: str) -> FigureReport:
        """The report of the figure whose div has ``div_id`` (KeyError naming those there)."""
        for figure in self.figures:
            if figure.div_id == div_id:
                return figure
        raise KeyError(f"no figure {div_id!r} on the page (figures: {self.figure_ids})")

    def problems(self) -> list[str]:
        """The page's errors, then every figure's problems (empty when none)."""
        return [f"page: {error}" for error in self.errors] + [
            problem for figure in self.figures for problem in figure.problems()
        ]


def find_browser() -> str | None:
    """The Chromium or Chrome executable to use, or None when there is none.

    ``/usr/bin/chromium`` first, then ``chromium``, ``chromium-browser``, ``google-chrome`` and
    ``google-chrome-stable`` on ``PATH``.
    """
    for candidate in BROWSER_PATHS:
        if os.access(candidate, os.X_OK):
            return candidate
    return next(filter(None, map(shutil.which, BROWSER_NAMES)), None)


def render(html_path: str | os.PathLike[str], *, width: int = DEFAULT_WIDTH_PX,
           timeout_s: float = 60.0) -> PageReport:  # fmt: skip
    """Open an HTML file in headless Chromium and report what its Plotly figures drew.

    Parameters
    ----------
    html_path
        The page (a self-contained report: it is opened as a ``file://`` URL).
    width
        Width of the window the page is laid out in, CSS px.
    timeout_s
        Limit for everything, the browser's start included, s.

    Raises
    ------
    FileNotFoundError
        ``html_path`` does not exist.
    BrowserError
        No browser, or it failed; :class:`BrowserTimeoutError` past ``timeout_s``.
    """
    path = _existing(html_path)
    with _open_page(path, width=width, height=WINDOW_HEIGHT_PX, timeout_s=timeout_s) as page:
        return page.report(path)


def screenshot(html_path: str | os.PathLike[str], png_path: str | os.PathLike[str], *,
               width: int = DEFAULT_WIDTH_PX, height: int | None = None,
               timeout_s: float = 60.0) -> tuple[int, int]:  # fmt: skip
    """Write a PNG of an HTML page after its Plotly figures have drawn.

    Parameters
    ----------
    html_path
        The page.
    png_path
        The image to write (replaced if it exists; written under a temporary name, then
        renamed, so it is never half-written).
    width
        Width of the page's layout and of the image, px.
    height
        None: the whole page, laid out in a window ``WINDOW_HEIGHT_PX`` high and captured
        beyond it; a number: a window of that height, and the image of it (the page's top).
    timeout_s
        Limit for everything, s.

    Returns
    -------
    tuple of int
        ``(width, height)`` of the PNG, px.

    Raises
    ------
    FileNotFoundError, BrowserError, BrowserTimeoutError
        As :func:`render`.
    """
    path = _existing(html_path)
    with _open_page(path, width=width, height=height or WINDOW_HEIGHT_PX,
                    timeout_s=timeout_s) as page:  # fmt: skip
        return page.screenshot(Path(png_path), whole_page=height is None)


def png_size(data: bytes) -> tuple[int, int]:
    """``(width, height)`` of a PNG image from its header, px (ValueError if not a PNG)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n" or data[12:16] != b"IHDR":
        raise ValueError("not a PNG image")
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _existing(html_path: str | os.PathLike[str]) -> Path:
    path = Path(html_path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"no such page: {html_path}")
    return path


def _figure_report(facts: dict[str, Any]) -> FigureReport:
    return FigureReport(
        div_id=facts["id"],
        rendered=facts["rendered"],
        title=facts["title"] or None,
        axis_titles={axis: text or None for axis, text in facts["axes"].items()},
        colorbar_titles=tuple(text or None for text in facts["colorbars"]),
        trace_count=facts["traces"],
        trace_types=tuple(facts["types"]),
        plot_areas_px={name: (size[0], size[1]) for name, size in facts["areas"].items()},
        mark_count=facts["marks"],
    )


# ---------------------------------------------------------------------------------------------
# The browser and the DevTools protocol over a pipe


class _Browser:
    """A headless browser driven over ``--remote-debugging-pipe``, killed when closed.

    Messages are JSON objects ended by a NUL byte, on file descriptor 3 (to the browser) and
    4 (from it). A thread reads the browser's messages into a queue; the caller's thread
    alone sends commands and takes the answers and events off the queue.
    """

    def __init__(self, executable: str, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.deadline = time.monotonic() + timeout_s
        self.folder = Path(tempfile.mkdtemp(prefix="torsionlab-browser-"))
        self.events: list[dict[str, Any]] = []
        self.session: str | None = None
        self._answers: dict[int, dict[str, Any]] = {}
        self._inbox: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._last_id = 0
        commands_read, self._commands = os.pipe()
        self._replies, replies_write = os.pipe()
        flags = [*BROWSER_FLAGS, f"--user-data-dir={self.folder / 'profile'}"]
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            flags.append("--no-sandbox")
        self._log = (self.folder / "browser.log").open("wb")
        # the crash database and caches go to the temporary folder too: nothing is left in the
        # home folder, and the crash-report helpers (their own sessions, out of the process
        # group) name the folder, so that they can be told from other browsers and ended
        environment = {
            **os.environ,
            "XDG_CONFIG_HOME": str(self.folder / "config"),
            "XDG_CACHE_HOME": str(self.folder / "cache"),
        }

        def as_fds_3_and_4() -> None:  # in the child, before exec
            low = os.dup(commands_read), os.dup(replies_write)  # not 3 or 4 any more
            os.dup2(low[0], 3)
            os.dup2(low[1], 4)

        try:
            self.process = subprocess.Popen(
                [executable, *flags, "about:blank"],
                stdin=subprocess.DEVNULL,
                env=environment,
                stdout=self._log,
                stderr=self._log,
                close_fds=False,  # keeps 3 and 4; Python's own descriptors close at exec
                preexec_fn=as_fds_3_and_4,
                start_new_session=True,  # its own process group: killed whole
            )
        except OSError as error:
            self._release()
            raise BrowserError(f"cannot start the browser {executable}: {error}") from error
        finally:
            os.close(commands_read)
            os.close(replies_write)
        self._reader = threading.Thread(target=self._read, name="browser-pipe", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        pending = b""
        while chunk := os.read(self._replies, 1 << 20):
            *messages, pending = (pending + chunk).split(b"\0")
            for message in messages:
                self._inbox.put(json.loads(message))
        self._inbox.put(None)  # the browser closed its end: it exited

    def send(self, method: str, params: dict[str, Any] | None = None) -> int:
        """Send a command (to the attached page, if any) without waiting; its id."""
        self._last_id += 1
        message: dict[str, Any] = {"id": self._last_id, "method": method, "params": params or {}}
        if self.session and not method.startswith(("Target.", "Browser.")):
            message["sessionId"] = self.session
        data = json.dumps(message).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._commands, data) :]
        except OSError as error:
            raise BrowserError(f"the browser stopped listening: {error}{self._tail()}") from error
        return self._last_id

    def command(self, method: str, params: dict[str, Any] | None = None) -> dict[str, Any]:
        """Send a command and wait for its result."""
        number = self.send(method, params)
        while number not in self._answers:
            self._take()
        answer = self._answers.pop(number)
        if "error" in answer:
            raise BrowserError(f"{method} failed: {answer['error'].get('message', answer)}")
        result: dict[str, Any] = answer.get("result", {})
        return result

    def wait_for_event(self, method: str, since: int) -> dict[str, Any]:
        """The first event ``method`` at or after position ``since`` of ``events``."""
        while True:
            for event in self.events[since:]:
                if event["method"] == method:
                    return event
            since = len(self.events)
            self._take()

    def _take(self) -> None:
        left = self.deadline - time.monotonic()
        try:
            message = self._inbox.get(timeout=max(left, 0.001))
        except queue.Empty:
            raise BrowserTimeoutError(
                f"the browser did not finish within {self.timeout_s:g} s (it was killed)"
            ) from None
        if message is None:
            raise BrowserError(f"the browser exited unexpectedly{self._tail()}")
        if "id" in message:
            self._answers[message["id"]] = message
            return
        self.events.append(message)
        if message["method"] == "Page.javascriptDialogOpening":  # would block the page
            self.send("Page.handleJavaScriptDialog", {"accept": True})
        elif message["method"] in ("Inspector.targetCrashed", "Target.targetCrashed"):
            raise BrowserError(f"the page crashed{self._tail()}")

    def _tail(self) -> str:
        self._log.flush()
        lines = (self.folder / "browser.log").read_text(errors="replace").strip().splitlines()
        return (":\n" + "\n".join(lines[-15:])) if lines else ""

    def close(self) -> None:
        """Ask the browser to close, kill its process group after a grace, remove its profile."""
        try:
            if self.process.poll() is None:
                with contextlib.suppress(OSError, BrowserError):
                    self.send("Browser.close")
                with contextlib.suppress(subprocess.TimeoutExpired):
                    self.process.wait(CLOSE_GRACE_S)
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.process.pid, signal.SIGKILL)  # helpers left over, or the browser
            self.process.wait()
            for helper in _processes_naming(self.folder):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    os.kill(helper, signal.SIGKILL)
            self._reader.join(CLOSE_GRACE_S)
        finally:
            self._release()

    def _release(self) -> None:
        for descriptor in (self._commands, self._replies):
            with contextlib.suppress(OSError):
                os.close(descriptor)
        self._log.close()
        shutil.rmtree(self.folder, ignore_errors=True)


class _Page:
    """One page (tab) of a :class:`_Browser`, attached over the same pipe."""

    def __init__(self, browser: _Browser) -> None:
        self.browser = browser
        target = browser.command("Target.createTarget", {"url": "about:blank"})["targetId"]
        attached = browser.command("Target.attachToTarget", {"targetId": target, "flatten": True})
        browser.session = attached["sessionId"]
        self.width = DEFAULT_WIDTH_PX  # of the window, CSS px (set_window)
        for domain in ("Page", "Runtime", "Log", "Inspector"):
            browser.command(f"{domain}.enable")

    def command(self, method: str, params: dict[str, Any] | None = None) -> dict[str, Any]:
        return self.browser.command(method, params)

    def set_window(self, width: int, height: int) -> None:
        self.width = width
        self.command(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )

    def open(self, path: Path) -> None:
        since = len(self.browser.events)
        opened = self.command("Page.navigate", {"url": path.as_uri()})
        if opened.get("errorText"):
            raise BrowserError(f"cannot open {path}: {opened['errorText']}")
        self.browser.wait_for_event("Page.loadEventFired", since)
        self.wait_until_drawn()

    def evaluate(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page (a promise is awaited)."""
        params = {"expression": expression, "awaitPromise": True, "returnByValue": True}
        answer = self.command("Runtime.evaluate", params)
        if "exceptionDetails" in answer:
            raise BrowserError(f"script failed in the page: {_exception_text(answer)}")
        return answer["result"].get("value")

    def wait_until_drawn(self) -> None:
        """Wait until every Plotly figure drew and the document stopped changing."""
        left_ms = (self.browser.deadline - time.monotonic()) * 1000 - 1000  # 1 s to read after
        limits = f"{QUIET_MS}, {STALL_MS}, {SETTLE_LIMIT_MS}, {max(left_ms, 0):.0f}"
        self.evaluate(f"({_WAIT_JS})({limits})")

    def errors(self) -> list[str]:
        return [text for event in self.browser.events if (text := _error_text(event))]

    def report(self, path: Path) -> PageReport:
        """What the page shows now (see :func:`render`)."""
        facts = self.evaluate(_FACTS_JS)
        return PageReport(
            path=path,
            figures=[_figure_report(figure) for figure in facts["figures"]],
            errors=self.errors(),
            title=facts["title"],
            headings=facts["headings"],
            text=facts["text"],
            width_px=int(facts["width"]),
            height_px=int(facts["height"]),
        )

    def screenshot(self, png_path: Path, *, whole_page: bool) -> tuple[int, int]:
        """Write a PNG of the window, or of the whole document if ``whole_page``; its size.

        The whole document is captured beyond the window, without resizing the window: a
        page whose figures are sized by the window (``height: 100%``, ``vh``) keeps the layout
        it had, where growing the window would grow the page without end.
        """
        params: dict[str, Any] = {"format": "png", "fromSurface": True}
        if whole_page:
            height = int(self.evaluate(_HEIGHT_JS))
            params["captureBeyondViewport"] = True
            params["clip"] = {"x": 0, "y": 0, "width": self.width, "height": height, "scale": 1}
        shot = self.command("Page.captureScreenshot", params)
        data = base64.b64decode(shot["data"])
        partial = png_path.with_name(f".{png_path.name}.{os.getpid()}.tmp")
        try:
            partial.write_bytes(data)
            partial.replace(png_path)
        finally:
            partial.unlink(missing_ok=True)
        return png_size(data)


@contextlib.contextmanager
def _open_page(path: Path, *, width: int, height: int, timeout_s: float) -> Iterator[_Page]:
    executable = find_browser()
    if executable is None:
        raise BrowserError(f"no browser: none of {BROWSER_PATHS + BROWSER_NAMES} was found")
    browser = _Browser(executable, timeout_s)
    try:
        page = _Page(browser)
        page.set_window(width, height)
        page.open(path)
        yield page
    finally:
        browser.close()


def _processes_naming(folder: Path) -> list[int]:
    """Processes whose command line names ``folder`` (from ``/proc``; none where it is absent)."""
    mark = str(folder).encode()
    found = []
    for entry in Path("/proc").glob("[0-9]*"):
        with contextlib.suppress(OSError):
            if mark in (entry / "cmdline").read_bytes():
                found.append(int(entry.name))
    return [pid for pid in found if pid != os.getpid()]


def _exception_text(params: dict[str, Any]) -> str:
    """``Uncaught TypeError: ... (file:///...:12)`` from ``exceptionDetails``."""
    details = params["exceptionDetails"]
    described = (details.get("exception", {}).get("description") or "").splitlines()
    words = [details.get("text", ""), described[0] if described else ""]
    where = f" ({details['url']}:{details.get('lineNumber', 0) + 1})" if details.get("url") else ""
    return " ".join(word for word in words if word) + where


def _error_text(event: dict[str, Any]) -> str | None:
    """One line for an event that reports an error of the page, None for other events."""
    method, params = event["method"], event.get("params", {})
    if method == "Runtime.exceptionThrown":
        return f"exception: {_exception_text(params)}"
    if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
        words = [arg.get("value", arg.get("description", "")) for arg in params.get("args", [])]
        return f"console.{params['type']}: " + " ".join(str(word) for word in words)
    if method == "Log.entryAdded" and params["entry"].get("level") == "error":
        entry = params["entry"]
        where = f" ({entry['url']})" if entry.get("url") else ""
        return f"{entry.get('source', 'browser')}: {entry.get('text', '')}{where}"
    if method == "Page.javascriptDialogOpening":
        return f"dialog: {params.get('type', '')} {params.get('message', '')!r}"
    return None


# ---------------------------------------------------------------------------------------------
# Scripts evaluated in the page (they read it; they change nothing)

_WAIT_JS = """async (quietMs, stallMs, settleMs, limitMs) => {
  const start = performance.now();
  let changed = start;
  let allDrawn = null;
  const observer = new MutationObserver(() => { changed = performance.now(); });
  observer.observe(document, {subtree: true, childList: true, attributes: true,
                              characterData: true});
  const drawn = (gd) => Boolean(gd._fullLayout && gd.querySelector('.main-svg'));
  try {
    for (;;) {
      await new Promise((resolve) => setTimeout(resolve, 50));
      const now = performance.now();
      const figures = Array.from(document.querySelectorAll('.plotly-graph-div'));
      const quiet = now - changed;
      if (now - start > limitMs) return false;
      if (!figures.every(drawn)) {
        allDrawn = null;
        if (quiet >= stallMs) return true;  // what has not drawn by now never will
      } else {
        allDrawn = allDrawn === null ? now : allDrawn;
        if (quiet >= quietMs || now - allDrawn >= settleMs) return true;
      }
    }
  } finally {
    observer.disconnect();
  }
}"""

_HEIGHT_JS = """Math.ceil(Math.max(document.documentElement.scrollHeight,
                            document.body ? document.body.scrollHeight : 0))"""

_FACTS_JS = """(() => {
  const clean = (text) => (text || '').replace(/\\s+/g, ' ').trim();
  const textOf = (element) => (element ? clean(element.textContent) : '');
  const hasSize = (element) => {
    try {
      const box = element.getBBox();
      return box.width > 0 || box.height > 0;
    } catch (error) {
      return false;
    }
  };
  const isMark = (element) => {
    if (element.tagName === 'image') {
      const href = element.getAttribute('href') || element.getAttribute('xlink:href');
      return Boolean(href) && hasSize(element);
    }
    const outline = element.getAttribute('d') || '';
    return /[0-9]/.test(outline) && !/^M0,0Z?$/.test(outline) && hasSize(element);
  };
  const axisTitles = (gd, layout) => {
    const titles = {};
    const seen = new Set(['g']);
    const subplots = layout._subplots || {};
    for (const id of [...(subplots.xaxis || []), ...(subplots.yaxis || [])]) {
      seen.add(id);
      const axis = layout[id.charAt(0) + 'axis' + id.slice(1)];
      if (axis && axis.visible === false) continue;
      titles[id] = textOf(gd.querySelector(`.g-${id}title`));
    }
    for (const id of subplots.polar || []) {
      seen.add(id);
      const polar = layout[id] || {};
      if (!polar.radialaxis || polar.radialaxis.visible !== false) {
        titles[`${id}.radialaxis`] = textOf(gd.querySelector(`.g-${id}title`));
      }
      if (!polar.angularaxis || polar.angularaxis.visible !== false) {
        titles[`${id}.angularaxis`] = '';
      }
    }
    for (const group of gd.querySelectorAll('.infolayer > g')) {
      const match = /^g-(.+)title$/.exec(group.getAttribute('class') || '');
      if (match && !seen.has(match[1])) titles[match[1]] = textOf(group);
    }
    return titles;
  };
  const plotAreas = (gd) => {
    const areas = {};
    for (const drag of gd.querySelectorAll('.draglayer .nsewdrag, .polarlayer .maindrag')) {
      const owner = drag.closest('.polar, .polarlayer > g');
      const name = drag.getAttribute('data-subplot')
        || (owner && (owner.getAttribute('class') || '').split(' ')[0]) || 'plot';
      const box = drag.getBoundingClientRect();
      areas[name] = [box.width, box.height];
    }
    return areas;
  };
  const figure = (gd) => {
    const layout = gd._fullLayout;
    const rendered = Boolean(layout && gd.querySelector('.main-svg'));
    const groups = new Set(gd.querySelectorAll('.main-svg .mlayer > g, .main-svg .trace'));
    let marks = 0;
    for (const group of groups) {
      for (const element of group.querySelectorAll('path, image')) marks += isMark(element);
    }
    return {
      id: gd.id,
      rendered,
      title: textOf(gd.querySelector('.gtitle')),
      axes: rendered ? axisTitles(gd, layout) : {},
      colorbars: Array.from(gd.querySelectorAll('.colorbar')).map(
        (bar) => textOf(bar.querySelector('.cbtitle'))),
      traces: groups.size,
      types: (gd._fullData || []).filter((trace) => {
        const asked = (gd.data || [])[trace.index] || {};  // Plotly hides traces without data
        return asked.visible !== false && asked.visible !== 'legendonly';
      }).map((trace) => trace.type),
      areas: rendered ? plotAreas(gd) : {},
      marks,
    };
  };
  const prose = [];
  if (document.body) {
    const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT, {
      acceptNode: (node) => (node.parentElement.closest(
        '.plotly-graph-div, script, style, noscript, template')
        ? NodeFilter.FILTER_REJECT : NodeFilter.FILTER_ACCEPT),
    });
    while (walker.nextNode()) prose.push(walker.currentNode.nodeValue);
  }
  return {
    figures: Array.from(document.querySelectorAll('.plotly-graph-div')).map(figure),
    title: document.title,
    headings: Array.from(document.querySelectorAll('h1, h2, h3, h4, h5, h6')).map(textOf),
    text: clean(prose.join(' ')),
    width: document.documentElement.scrollWidth,
    height: Math.max(document.documentElement.scrollHeight,
                     document.body ? document.body.scrollHeight : 0),
  };
})()"""


# ---------------------------------------------------------------------------------------------
# The command line


def main(argv: list[str] | None = None) -> int:
    """Run the command line (see the module's docstring); the exit code."""
    parser = argparse.ArgumentParser(
        description="Write a PNG screenshot of an HTML report after its Plotly figures drew."
    )
    parser.add_argument("report", type=Path, help="the HTML page")
    parser.add_argument("out", type=Path, help="the PNG to write (replaced if it exists)")
    parser.add_argument("--width", type=int, default=DEFAULT_WIDTH_PX,
                        help=f"page and image width, px (default {DEFAULT_WIDTH_PX})")  # fmt: skip
    parser.add_argument("--height", type=int, default=None,
                        help="image height, px (default: the whole page)")  # fmt: skip
    parser.add_argument("--timeout", type=float, default=120.0, help="limit, s (default 120)")
    args = parser.parse_args(argv)
    if args.width <= 0 or (args.height is not None and args.height <= 0):
        parser.error("--width and --height must be positive")
    try:
        path = _existing(args.report)
        with _open_page(path, width=args.width, height=args.height or WINDOW_HEIGHT_PX,
                        timeout_s=args.timeout) as opened:  # fmt: skip
            page = opened.report(path)
            width, height = opened.screenshot(args.out, whole_page=args.height is None)
    except (OSError, BrowserError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    for problem in page.problems():
        print(f"warning: {problem}", file=sys.stderr)
    print(f"wrote {args.out} ({width} x {height} px, {len(page.figures)} figures)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
