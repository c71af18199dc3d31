"""Headless Chromium for tests: what the Plotly figures of an HTML page drew, and screenshots.

The browser core is ``scripts/screenshot_report.py`` (standard library only, so that the
script runs with any ``python3``); this module loads it by path and re-exports it:

- ``find_browser() -> str | None``: ``/usr/bin/chromium``, else ``chromium``,
  ``chromium-browser``, ``google-chrome``, ``google-chrome-stable`` on ``PATH``.
- ``render(html_path, *, width=1400, timeout_s=60) -> PageReport``: the page opened in a
  window ``width`` px wide, once every figure drew: ``figures`` (one ``FigureReport`` per
  ``plotly-graph-div``: ``div_id``, ``rendered``, ``title``, ``axis_titles``,
  ``colorbar_titles``, ``trace_count``, ``trace_types``, ``plot_areas_px``, ``mark_count``,
  ``has_marks``, ``problems()``), ``errors`` (exceptions, ``console.error``, failed loads),
  ``title``, ``headings``, ``text``, ``width_px``, ``height_px``, ``figure(div_id)``,
  ``problems()``.
- ``screenshot(html_path, png_path, *, width=1400, height=None, timeout_s=60)``: a PNG of
  the whole page (or of a window ``height`` px high); returns its ``(width, height)``.
- ``png_size(data)``, ``BrowserError``, ``BrowserTimeoutError``.

``needs_browser`` skips a test (with its reason) where no browser is installed.
"""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

import pytest

from support.paths import REPO

#: The script that holds the browser core.
CORE = REPO / "scripts" / "screenshot_report.py"


def _load_core() -> ModuleType:
    name = "torsionlab_screenshot_report"  # not importable by any other name: no clash
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, CORE)
    assert spec is not None and spec.loader is not None, CORE
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up while it runs
    spec.loader.exec_module(module)
    return module


_core = _load_core()

find_browser = _core.find_browser
render = _core.render
screenshot = _core.screenshot
png_size = _core.png_size
PageReport = _core.PageReport
FigureReport = _core.FigureReport
BrowserError = _core.BrowserError
BrowserTimeoutError = _core.BrowserTimeoutError

#: Skips a test where no Chromium or Chrome is installed, saying so.
needs_browser = pytest.mark.skipif(
    find_browser() is None,
    reason="no headless browser: install Debian's package chromium (or Chrome)",
)
