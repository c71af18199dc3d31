"""PNG and SVG of the report's figures: Plotly's own export (kaleido), from the same figure
objects the HTML draws, so a document shows exactly what the page shows.

Kaleido renders in a headless Chrome or Chromium: the one on ``PATH`` (``chromium``,
``google-chrome``, ...), at ``BROWSER_PATH``, or one fetched once with ``plotly_get_chrome``.
:func:`find_browser` says whether there is one, before any work is done. The figures render
in one browser session, a few tabs at once; each file is counted to ``progress`` when it is
written (task ``report: static files``).
"""

from __future__ import annotations

import asyncio
import logging
import os
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from torsionlab._progress import Progress, Task, track
from torsionlab.errors import TorsionlabError

__all__ = ["FORMATS", "find_browser", "write_static"]

#: The static formats written beside a report.
FORMATS = ("png", "svg")

#: Browser tabs rendering at once (one per core, at most four).
TABS = min(os.cpu_count() or 1, 4)

#: Pixel density of the PNG files (2: sharp on print and on high-density screens).
PNG_SCALE = 2


def find_browser() -> str | None:
    """The Chrome or Chromium kaleido will use, or None when there is none."""
    from choreographer.browsers.chromium import Chromium

    try:
        return Chromium.find_browser(skip_local=False)
    except (OSError, RuntimeError, ValueError):
        return None


def require_browser(where: str) -> None:
    """Raise a one-line error naming ``where`` when no browser can render static figures."""
    if find_browser() is None:
        raise TorsionlabError(
            "static figures need Chrome or Chromium (kaleido renders in it): install one, "
            "set BROWSER_PATH, run `plotly_get_chrome`, or leave the PNG/SVG out "
            "(--no-static)",
            where=where,
        )


def write_static(
    figures: Sequence[tuple[str, Any]],
    folder: Path,
    formats: Sequence[str] = FORMATS,
    *,
    where: str | os.PathLike[str] | None = None,
    progress: Progress | None = None,
) -> list[Path]:
    """Write ``folder/<key>.<format>`` of every ``(key, figure)``, in one browser session;
    ``where`` is what errors name (the figures' final folder; ``folder`` by default);
    ``progress`` receives the files written.

    Returns the paths written, in the order of ``figures`` and ``formats``.

    Raises
    ------
    TorsionlabError
        The browser failed (it did not start, closed, or a figure did not render).
    """
    paths = [folder / f"{key}.{ext}" for key, _ in figures for ext in formats]
    data = {key: figure.to_dict() for key, figure in figures}  # once for both formats
    specs = [
        {
            "fig": data[key],
            "path": folder / f"{key}.{ext}",
            "opts": {
                "format": ext,
                "width": figure.layout.width,
                "height": figure.layout.height,
                "scale": PNG_SCALE if ext == "png" else 1,
            },
        }
        for key, figure in figures
        for ext in formats
    ]
    if not specs:
        return []
    quiet = [logging.getLogger(name) for name in ("kaleido", "choreographer")]
    levels = [log.level for log in quiet]
    for log in quiet:  # their progress lines are not the user's business
        log.setLevel(logging.ERROR)
    from choreographer.errors import ChannelClosedError
    from kaleido.errors import KaleidoError

    try:
        with track(progress, "report: static files", total=len(specs), unit="files") as task:
            _render(specs, task)
    except (RuntimeError, KaleidoError, ChannelClosedError) as exc:  # the browser's failures
        first = exc.args[0] if exc.args else ""
        reason = str(first).split("\n", 1)[0].strip()[:160] or type(exc).__name__
        raise TorsionlabError(
            f"the browser could not render the static figures ({reason}); --no-static "
            "writes the page alone",
            where=str(where or folder),
        ) from None
    finally:
        for log, level in zip(quiet, levels, strict=True):
            log.setLevel(level)
    return paths


def _render(specs: list[dict[str, Any]], task: Task) -> None:
    """Render kaleido's ``specs`` in one browser of :data:`TABS` tabs, each file counted to
    ``task`` when written; in a thread of its own, as kaleido's blocking calls do (a
    notebook's running event loop is no obstacle)."""
    import kaleido

    async def render_all() -> None:
        # no MathJax: the figures hold no LaTeX, and kaleido would fetch it from a CDN
        async with kaleido.Kaleido(n=TABS, mathjax=False) as browser:

            async def render(spec: dict[str, Any]) -> None:
                # a figure that fails is an error, not a file missing from the folder
                await browser.write_fig_from_object(spec, cancel_on_error=True)
                task.advance()

            await asyncio.gather(*(render(spec) for spec in specs))

    failure: list[BaseException] = []

    def run() -> None:
        try:
            asyncio.run(render_all())
        except BaseException as exc:  # raised again in the caller's thread
            failure.append(exc)

    thread = threading.Thread(target=run, name="static-figures")
    thread.start()
    thread.join()
    if failure:
        raise failure[0]
