"""The headless-browser check of HTML reports (tests/support/browser.py, its core in
scripts/screenshot_report.py) reports what Plotly really drew, the page's errors, and takes
screenshots of the width asked for."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import plotly.graph_objects as go
import plotly.io as pio
import pytest

from support.browser import (
    CORE,
    BrowserTimeoutError,
    FigureReport,
    needs_browser,
    png_size,
    render,
    screenshot,
)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """A page of two figures, plotly.js inlined: a titled scatter, a heatmap with no title."""
    scatter = go.Figure(go.Scatter(x=[1000, 2000, 3000], y=[0.1, 0.4, 0.2], mode="lines+markers"))
    scatter.update_layout(title="RMS against speed", xaxis_title="speed (rpm)",
                          yaxis_title="angle (rad)")  # fmt: skip
    heatmap = go.Figure(go.Heatmap(z=np.arange(12.0).reshape(3, 4)))
    body = "".join([
        "<h1>Browser check</h1><p>Two figures follow.</p>",
        pio.to_html(scatter, include_plotlyjs=True, full_html=False, div_id="scatter"),
        pio.to_html(heatmap, include_plotlyjs=False, full_html=False, div_id="heatmap"),
    ])  # fmt: skip
    path = tmp_path_factory.mktemp("browser") / "page.html"
    path.write_text(f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>check</title>"
                    f"</head><body>{body}</body></html>", encoding="utf-8")  # fmt: skip
    return path


@needs_browser
def test_render_reports_what_each_figure_drew(page):
    report = render(page)
    assert report.figure_ids == ["scatter", "heatmap"]
    assert report.errors == []
    assert (report.title, report.headings) == ("check", ["Browser check"])
    assert report.text == "Browser check Two figures follow."  # figures' own text left out
    scatter, heatmap = report.figures
    assert scatter.rendered and heatmap.rendered
    assert scatter.title == "RMS against speed"
    assert scatter.axis_titles == {"x": "speed (rpm)", "y": "angle (rad)"}
    assert (scatter.trace_count, scatter.trace_types) == (1, ("scatter",))
    assert scatter.mark_count == 4  # the line and its three markers
    width, height = scatter.plot_area_px
    assert 900 < width < 1400 and height > 100  # the page is laid out 1400 px wide
    assert scatter.problems() == []
    # the heatmap draws one image; it has no title of its own or of its axes
    assert (heatmap.trace_count, heatmap.trace_types) == (1, ("heatmap",))
    assert heatmap.has_marks and heatmap.colorbar_titles == (None,)
    assert heatmap.title is None and heatmap.axis_titles == {"x": None, "y": None}
    assert report.problems() == [
        "figure 'heatmap': no title",
        "figure 'heatmap': axis x has no title",
        "figure 'heatmap': axis y has no title",
    ]
    with pytest.raises(KeyError, match="scatter"):
        report.figure("campbell")


@needs_browser
def test_render_reports_the_errors_of_the_page(tmp_path):
    page = tmp_path / "broken.html"
    page.write_text("<html><body><img src='missing.png'><script>console.error('no data', 3);"
                    "undefinedFunction();</script></body></html>")  # fmt: skip
    errors = render(page).errors
    assert len(errors) == 3, errors
    assert any(e.startswith("console.error: no data 3") for e in errors), errors
    uncaught = "exception: Uncaught ReferenceError: undefinedFunction is not defined"
    assert any(e.startswith(uncaught) for e in errors), errors
    assert any(e.startswith("network: ") and "missing.png" in e for e in errors), errors


@needs_browser
def test_a_page_that_hangs_is_killed_at_the_timeout(tmp_path):
    page = tmp_path / "hangs.html"
    page.write_text("<html><body><script>for (;;) {}</script></body></html>")
    start = time.monotonic()
    with pytest.raises(BrowserTimeoutError, match="within 3 s"):
        render(page, timeout_s=3)
    assert time.monotonic() - start < 15


@needs_browser
def test_screenshots_have_the_width_asked_for(page, tmp_path):
    whole = tmp_path / "whole.png"
    assert screenshot(page, whole, width=900) == png_size(whole.read_bytes())
    width, height = png_size(whole.read_bytes())
    assert width == 900 and height > 2 * 450  # both figures, one under the other
    top = tmp_path / "top.png"
    assert screenshot(page, top, width=1000, height=600) == (1000, 600)
    assert png_size(top.read_bytes()) == (1000, 600)


@needs_browser
def test_the_script_writes_a_screenshot(page, tmp_path):
    out = tmp_path / "shot.png"
    done = subprocess.run([sys.executable, str(CORE), str(page), str(out), "--width", "800"],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert png_size(out.read_bytes())[0] == 800
    assert "wrote" in done.stdout and "2 figures" in done.stdout
    assert "figure 'heatmap': no title" in done.stderr  # what a reader would miss


def _figure(**changes) -> FigureReport:
    drawn = dict(div_id="f", rendered=True, title="T", axis_titles={"x": "a", "y": "b"},
                 colorbar_titles=(), trace_count=1, trace_types=("scatter",),
                 plot_areas_px={"xy": (600.0, 400.0)}, mark_count=2)  # fmt: skip
    return FigureReport(**{**drawn, **changes})


@pytest.mark.parametrize(
    ("changes", "problems"),
    [
        ({}, []),
        ({"rendered": False, "title": None}, ["figure 'f': Plotly drew nothing (no .main-svg)"]),
        ({"trace_count": 0, "mark_count": 0}, ["figure 'f': no trace drawn (1 in its data)"]),
        ({"mark_count": 0}, ["figure 'f': its traces drew no mark (empty plot area)"]),
        ({"trace_count": 0, "mark_count": 0, "trace_types": ("scattergl",)}, []),  # on a canvas
        ({"axis_titles": {"polar.radialaxis": "r", "polar.angularaxis": None}}, []),
        (
            {"plot_areas_px": {"xy": (0, 400)}},
            ["figure 'f': plot area xy has no size (0 x 400 px)"],
        ),
    ],
)
def test_what_a_figure_misses(changes, problems):
    assert _figure(**changes).problems() == problems
