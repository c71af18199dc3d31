#!/usr/bin/env python3
"""Screenshots of Rerun's web viewer showing a run, a results file or an .rrd recording.

    .venv/bin/python scripts/screenshot_rerun.py FILE OUT.png [--width 1600] [--height 1000]
        [--quiet 3] [--timeout 180]

serves the web viewer as ``torsionlab view FILE --web`` does
(:func:`torsionlab.acquisition.rerun_sink.serve_web`, on two free ports of 127.0.0.1), sends
FILE to it (a run or results file as ``view`` sends it, :func:`torsionlab.reports.view.view`;
an ``.rrd`` recording replayed as it is), opens the viewer's page in headless Chromium in a
window ``--width`` x ``--height`` CSS pixels (one CSS pixel is one image pixel) and writes
OUT.png once the viewer has drawn: its canvas shows and the picture has not changed for
``--quiet`` seconds (the timeline has played to the end of the data). The server and the
browser are stopped at the end, whatever happens. The exit code is 0 when the PNG was written,
1 when the file, the viewer or the browser failed or timed out, 2 for bad arguments.

The viewer draws with WebGL 2, which headless Chromium renders in software (SwiftShader,
``--enable-unsafe-swiftshader`` among the browser's flags): the viewer shows a "Software
rasterizer" badge in its top bar, and it takes some seconds on a small machine. The page asks
the internet for fonts, release notes and analytics; offline those requests fail and the viewer
works without them (its own font is built in).

It needs torsionlab (run it with the project's Python) and Chromium. The
browser and the DevTools protocol are those of ``scripts/screenshot_report.py`` beside it
(loaded by path: ``scripts/`` is no package).

Examples
--------
The pictures of the docs, re-made after a change of the view (the demo writes the files)::

    .venv/bin/python scripts/screenshot_rerun.py demo-output/results.h5 \\
        docs/images/live-results.png
    .venv/bin/python scripts/screenshot_rerun.py demo-output/run.h5 docs/images/live-run.png
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import importlib.util
import os
import socket
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

#: Window (and image) size, CSS px.
DEFAULT_WIDTH_PX = 1600
DEFAULT_HEIGHT_PX = 1000
#: Seconds the picture must stay the same to count as drawn.
QUIET_S = 3.0
#: Seconds between two looks at the picture.
POLL_S = 0.5
#: Seconds the server gets to stop before it is killed.
STOP_GRACE_S = 5.0

#: Whether the viewer's canvas shows (the app started) and the page's own message, if any.
_STATE_JS = """(() => {
  const canvas = document.getElementById('the_canvas_id');
  const message = document.getElementById('center_text');
  return {
    canvas: Boolean(canvas && canvas.classList.contains('visible') && canvas.width > 0),
    message: message && message.classList.contains('visible')
      ? message.textContent.replace(/\\s+/g, ' ').trim() : '',
  };
})()"""


def browser_core() -> ModuleType:
    """``scripts/screenshot_report.py``, loaded by path (once per process)."""
    name = "torsionlab_screenshot_report"  # the name tests/support/browser.py loads it under
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(
        name, Path(__file__).with_name("screenshot_report.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up while it runs
    spec.loader.exec_module(module)
    return module


def two_free_ports() -> tuple[int, int]:
    """Two different TCP ports on 127.0.0.1 that nothing listens on (just now)."""
    with socket.socket() as first, socket.socket() as second:
        first.bind(("127.0.0.1", 0))
        second.bind(("127.0.0.1", 0))
        return int(first.getsockname()[1]), int(second.getsockname()[1])


@contextlib.contextmanager
def served() -> Iterator[Any]:
    """Rerun's web viewer on free ports of 127.0.0.1 (a ``WebViewer``), stopped at the end."""
    from torsionlab.acquisition.rerun_sink import serve_web

    web_port, grpc_port = two_free_ports()
    web = serve_web(web_port=web_port, grpc_port=grpc_port)
    try:
        yield web
    finally:
        if web.started and web.pid is not None:  # a server found there is not ours to stop
            stop(web.pid)


def stop(pid: int) -> None:
    """End the server started here (by its id), killing it after a grace; reaped."""
    import psutil  # a dependency of rerun-sdk

    try:
        server = psutil.Process(pid)
        server.terminate()
        try:
            server.wait(timeout=STOP_GRACE_S)
        except psutil.TimeoutExpired:
            server.kill()
            server.wait(timeout=STOP_GRACE_S)
    except psutil.NoSuchProcess:
        pass


def send(path: Path, grpc_url: str) -> None:
    """Send a run or results file as ``torsionlab view`` does, or replay an ``.rrd`` file."""
    if path.suffix.lower() != ".rrd":
        from torsionlab.reports.view import view

        view(path, url=grpc_url)
        return
    from torsionlab.acquisition.rerun_sink import CLOSE_TIMEOUT_S, import_rerun

    rr = import_rerun()
    # under the file's own application and recording id, so that it adds no recording
    ids = ("torsionlab", path.name)
    with contextlib.suppress(ImportError, ValueError, IndexError):  # older rerun-sdk, no store
        from rerun.chunk import RrdReader

        first = RrdReader(path).recordings()[0]
        ids = (first.application_id, first.recording_id)
    recording = rr.RecordingStream(ids[0], recording_id=ids[1], send_properties=False)
    recording.connect_grpc(grpc_url)
    recording.log_file_from_path(path)  # the recording and blueprint stores it holds
    recording.flush(timeout_sec=CLOSE_TIMEOUT_S)
    recording.disconnect()


def wait_until_drawn(page: Any, *, quiet_s: float, deadline: float) -> bool:
    """Wait until the viewer's canvas shows and its picture stays the same for ``quiet_s``.

    Returns
    -------
    bool
        True when it did; False when the picture still changed at ``deadline``
        (monotonic s).

    Raises
    ------
    BrowserError
        If the canvas never showed by ``deadline`` (the page's message quoted).
    """
    core = browser_core()
    last: bytes | None = None
    unchanged_since = time.monotonic()
    message = ""
    while time.monotonic() < deadline:
        state = page.evaluate(_STATE_JS)
        message = state["message"] or message
        if state["canvas"]:
            picture = base64.b64decode(
                page.command("Page.captureScreenshot", {"format": "png"})["data"]
            )
            now = time.monotonic()
            if picture != last:
                last, unchanged_since = picture, now
            elif now - unchanged_since >= quiet_s:
                return True
        time.sleep(POLL_S)
    if last is None:
        said = f": {message}" if message else ""
        raise core.BrowserError(f"the Rerun viewer did not start in the browser{said}")
    return False


def screenshot(
    path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    width: int = DEFAULT_WIDTH_PX,
    height: int = DEFAULT_HEIGHT_PX,
    quiet_s: float = QUIET_S,
    timeout_s: float = 180.0,
) -> tuple[tuple[int, int], bool]:
    """Write a PNG of the web viewer showing ``path`` once it has drawn.

    Parameters
    ----------
    path
        A run file, a results file or an ``.rrd`` recording.
    png_path
        The image to write (replaced if it exists; never half-written).
    width, height
        Size of the browser window and of the image, px.
    quiet_s
        Seconds the picture must stay the same.
    timeout_s
        Limit for the browser's part (start, loading, drawing), s.

    Returns
    -------
    tuple
        ``((width, height), settled)``: the PNG's size in px, and False when the picture
        still changed at the end of ``timeout_s`` (the PNG shows the last picture).

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    TorsionlabError
        The file is no run, results or ``.rrd`` file, or the viewer could not be served.
    BrowserError
        No browser, it failed, or the viewer never started in it (``BrowserTimeoutError``
        past ``timeout_s``).
    """
    core = browser_core()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    executable = core.find_browser()
    if executable is None:
        raise core.BrowserError("no browser: install Debian's package chromium (or Chrome)")
    with served() as web:
        send(path, web.grpc_url)  # kept by the server for the page that connects next
        browser = core._Browser(executable, timeout_s)
        try:
            page = core._Page(browser)
            page.set_window(width, height)
            opened = page.command("Page.navigate", {"url": f"{web.browser_url}&renderer=webgl"})
            if opened.get("errorText"):
                raise core.BrowserError(f"cannot open the viewer: {opened['errorText']}")
            settled = wait_until_drawn(page, quiet_s=quiet_s, deadline=browser.deadline - 2.0)
            size = page.screenshot(Path(png_path), whole_page=False)
        finally:
            browser.close()
    return size, settled


def main(argv: list[str] | None = None) -> int:
    """Run the command line (see the module's docstring); the exit code."""
    parser = argparse.ArgumentParser(
        description="Write a PNG of Rerun's web viewer showing a run, results or .rrd file.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("file", type=Path, help="run file, results file (.h5) or .rrd")
    parser.add_argument("out", type=Path, help="the PNG to write (replaced if it exists)")
    parser.add_argument(
        "--width", type=int, default=DEFAULT_WIDTH_PX, help="window and image width, px"
    )
    parser.add_argument(
        "--height", type=int, default=DEFAULT_HEIGHT_PX, help="window and image height, px"
    )
    parser.add_argument(
        "--quiet", type=float, default=QUIET_S, help="seconds the picture must stay the same"
    )
    parser.add_argument("--timeout", type=float, default=180.0, help="limit, s")
    args = parser.parse_args(argv)
    if min(args.width, args.height) <= 0 or args.quiet < 0 or args.timeout <= 0:
        parser.error("--width, --height and --timeout must be positive, --quiet not negative")
    from torsionlab.errors import TorsionlabError

    core = browser_core()
    try:
        (width, height), settled = screenshot(
            args.file, args.out, width=args.width, height=args.height, quiet_s=args.quiet,
            timeout_s=args.timeout,
        )  # fmt: skip
    except (OSError, TorsionlabError, core.BrowserError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    if not settled:
        print(f"warning: the picture still changed after {args.timeout:g} s", file=sys.stderr)
    print(f"wrote {args.out} ({width} x {height} px)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
