"""The HTML report: self-contained, a summary first and provenance last, every figure drawn in
headless Chromium with a title and axis titles carrying units, the PNG/SVG files the same
figures as the page, empty sections saying why, options and refusals."""

from __future__ import annotations

import html
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from torsionlab.cli import main
from torsionlab.model.description import load_driveline
from torsionlab.processing.results import read_results
from torsionlab.reports import page as page_module
from torsionlab.reports.compare import compare
from torsionlab.reports.report import ReportOptions, write_report

from support.browser import needs_browser, render
from support.resonances import MEASURED_HZ, results_file

#: An axis title names its unit in brackets: "frequency (Hz)", "RMS angle (dB re 1 rad)".
UNIT = re.compile(r"\(([^()]*[A-Za-z^/][^()]*|-)\)")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    """A report of curves only (no order maps, no spectra) with a family of two runs."""
    folder = tmp_path_factory.mktemp("report")
    measured = results_file(folder / "measured.h5", "rear_axle_input", "rad", MEASURED_HZ,
                            name="enc_rear_axle_input")  # fmt: skip
    simulated = results_file(folder / "simulated.h5", "rear_axle_input", "rad", [33.3, 53.3, 93.3],
                             kind="simulated")  # fmt: skip
    other = results_file(folder / "td2-200.h5", "rear_axle_input", "rad",
                         [f * 0.98 for f in MEASURED_HZ], name="enc_rear_axle_input")  # fmt: skip
    out = folder / "report.html"
    assert main(["report", str(measured), str(simulated), "--out", str(out),
                 "--family", str(other), "--accept", "10"]) == 0  # fmt: skip
    return out


def _sections(text: str) -> list[str]:
    return re.findall(r'<section id="([^"]+)">\s*<h2>', text)


def test_report_is_self_contained_with_summary_first_and_provenance_last(small):
    text = small.read_text()
    # no external scripts, styles, fonts or images: it opens offline
    assert not re.search(r"""<(script|link|img)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", text)
    assert "url(http" not in text and "@import" not in text
    assert "Plotly" in text and text.count("<script>") >= 1  # plotly.js inlined
    sections = _sections(text)
    assert sections[0] == "summary" and sections[-1] == "provenance"
    assert sections == ["summary", "run", "curves", "orders", "spectra", "model", "family",
                        "resonances", "provenance"]  # fmt: skip
    # a table of contents linking every section
    toc = text.split('<nav class="toc">', 1)[1].split("</nav>", 1)[0]
    assert all(f'href="#{key}"' in toc for key in sections)
    for key in ("overlay", "measured-rms", "model-rms", "campbell", "family-rear_axle_input"):
        assert f'id="{key}"' in text and f'href="#fig-{key}"' in toc
        for ext in ("png", "svg"):
            assert (small.parent / "report_figures" / f"{key}.{ext}").stat().st_size > 1000
    assert "td2-200: enc_rear_axle_input" in text  # the family figure's trace
    assert "SHA-256" in text and "the model&#39;s assumptions" in text


def test_the_summary_judges_each_resonance_against_the_acceptance_tolerance(small):
    text = html.unescape(small.read_text())
    summary = text.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    # the support curves' offsets are -4.9, -4.3 and +5.7 %: all within +-10 %
    assert summary.count('<tr class="pass">') == 3 and 'class="fail"' not in summary
    assert "ACCEPTED at \u00b110 % in frequency: 3 of 3 matched resonances within" in summary
    for error in ("-4.86", "-4.31", "+5.66"):
        assert error in summary


def test_empty_sections_say_why(small):
    text = html.unescape(small.read_text())
    orders = text.split('<section id="orders">', 1)[1].split('<section id="spectra">', 1)[0]
    assert "No rpm-order map in the results for this channel" in orders
    spectra = text.split('<section id="spectra">', 1)[1].split('<section id="model">', 1)[0]
    assert "No model spectrum: the model results hold no steady stretch" in spectra
    assert "No measured spectrum: the measured results hold no steady stretch" in spectra


def test_a_report_without_family_says_how_to_draw_one(tmp_path, mixed):
    measured, simulated = (read_results(p) for p in mixed)
    path, static = write_report(measured, simulated, compare(measured, simulated),
                                load_driveline("paper-2020"), tmp_path / "r.html",
                                options=ReportOptions(static=False))  # fmt: skip
    text = html.unescape(path.read_text())
    assert static == [] and not (tmp_path / "r_figures").exists()
    assert "No further runs given: pass --family RESULTS.h5" in text
    # every measured curve not compared is listed with its reason
    for lone in compare(measured, simulated).not_comparable:
        assert lone.reason in text


def test_report_refuses_to_overwrite(small, capsys):
    measured, simulated = small.parent / "measured.h5", small.parent / "simulated.h5"
    assert main(["report", str(measured), str(simulated), "--out", str(small)]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--scale", "cubic"], "must be one of log, linear, db, got 'cubic' (--scale)"),
        (["--accept", "0"], "must be in (0, 100) %, got 0.0 (--accept)"),
        (["--db-reference", "-1"], "must be a positive reference value, got -1.0 (--db-reference)"),
    ],
)
def test_report_refuses_bad_options_in_one_line(small, tmp_path, capsys, options, message):
    measured, simulated = small.parent / "measured.h5", small.parent / "simulated.h5"
    code = main(["report", str(measured), str(simulated), "--out", str(tmp_path / "r.html"),
                 *options])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and message in err, err
    assert not list(tmp_path.iterdir())


def test_without_a_browser_static_figures_are_refused_before_any_work(small, tmp_path, capsys,
                                                                     monkeypatch):  # fmt: skip
    monkeypatch.setattr(page_module, "require_browser", _no_browser)
    measured, simulated = small.parent / "measured.h5", small.parent / "simulated.h5"
    out = tmp_path / "r.html"
    assert main(["report", str(measured), str(simulated), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "static figures need Chrome or Chromium" in err and "--no-static" in err
    assert not list(tmp_path.iterdir())
    assert main(["report", str(measured), str(simulated), "--out", str(out), "--no-static"]) == 0
    assert out.exists() and not (tmp_path / "r_figures").exists()


def _no_browser(where: str) -> None:
    from torsionlab.errors import TorsionlabError

    raise TorsionlabError("static figures need Chrome or Chromium (...) (--no-static)",
                          where=where)  # fmt: skip


def test_the_db_scale_states_its_reference_on_every_amplitude_axis(tmp_path, small):
    measured, simulated = small.parent / "measured.h5", small.parent / "simulated.h5"
    out = tmp_path / "db.html"
    assert main(["report", str(measured), str(simulated), "--out", str(out), "--no-static",
                 "--scale", "db", "--db-reference", "1e-6"]) == 0  # fmt: skip
    text = html.unescape(out.read_text())
    assert "RMS angle (dB re 1e-06 rad)" in text
    assert "20 log10(x / 1e-06)" in text  # said in the section and the provenance


# -- the demo's report in a real browser ----------------------------------------------


def _units(figure) -> list[str]:
    """Axis titles of a figure that name no unit."""
    return [f"{figure.div_id}: axis {axis} title {title!r} names no unit"
            for axis, title in figure.axis_titles.items() if title and not UNIT.search(title)]  # fmt: skip


@pytest.fixture(scope="module")
def demo_page(demo):
    return render(demo.report_path, timeout_s=180)


@needs_browser
def test_every_figure_of_the_demo_report_draws_with_titles_and_units(demo, demo_page):
    text = demo.report_path.read_text()
    assert demo_page.errors == []
    assert len(demo_page.figures) == text.count("<figure id=")
    problems = []
    for figure in demo_page.figures:
        problems += figure.problems()  # drawn, titled, every axis titled, marks in the plot
        if figure.plot_area_px[0] < 100 or figure.plot_area_px[1] < 100:
            problems.append(f"{figure.div_id}: plot area {figure.plot_area_px} px")
        problems += _units(figure)
    assert problems == []


@needs_browser
def test_the_demo_report_has_every_figure_type_an_analyst_expects(demo, demo_page):
    ids = demo_page.figure_ids
    measured = read_results(demo.results_path)
    for channel in measured.stations:
        for kind in ("map", "campbell", "waterfall", "bode"):
            assert f"orders-{channel}-{kind}" in ids
    assert any(i.endswith("-nyquist") for i in ids)
    for key in ("speed", "measured-rms", "overlay", "model-rms", "spectrum-model-0", "campbell"):
        assert key in ids
    titles = " ".join(f.title or "" for f in demo_page.figures)
    for figure_number in ("Fig. 6", "Fig. 7", "Fig. 10", "Fig. 11"):
        assert f"paper's {figure_number})" in titles
    # each colour map carries the dB reference in its colour bar
    maps = [f for f in demo_page.figures if f.div_id.endswith(("-map", "-campbell"))]
    assert all(any("dB re 1" in t for t in f.colorbar_titles) for f in maps)
    # the measured Campbell diagram draws the order lines and the model's natural frequencies
    assert all(f.trace_count >= 3 for f in maps)


def _svg_facts(path: Path) -> tuple[str, dict[str, str], int]:
    """(title, axis titles by axis id, traces drawn) of a Plotly SVG export."""
    tree = ET.parse(path)
    title, axes, traces = "", {}, 0
    for element in tree.iter():
        classes = (element.get("class") or "").split()
        text = "".join(element.itertext()).strip()
        if element.tag.endswith("text") and "gtitle" in classes:
            title = text
        for c in classes:
            match = re.fullmatch(r"([xy]\d*)title", c)
            if element.tag.endswith("text") and match:
                axes[match.group(1)] = text
        if element.tag.endswith("g") and "trace" in classes:
            traces += 1
    return title, axes, traces


@needs_browser
def test_the_static_figures_are_the_figures_of_the_page(demo, demo_page):
    folder = demo.report_path.with_name("report_figures")
    assert sorted(p.stem for p in folder.glob("*.svg")) == sorted(demo_page.figure_ids)
    assert sorted(p.stem for p in folder.glob("*.png")) == sorted(demo_page.figure_ids)
    differ = []
    for figure in demo_page.figures:
        title, axes, traces = _svg_facts(folder / f"{figure.div_id}.svg")
        drawn = {k: v for k, v in figure.axis_titles.items() if v and "." not in k}
        if (title, axes) != (figure.title, drawn):
            differ.append(f"{figure.div_id}: svg {title!r} {axes}, page {figure.title!r} {drawn}")
        # every trace the page draws is a <g class="trace"> of the svg, but a heatmap's image
        heatmap = "heatmap" in figure.trace_types
        if traces != figure.trace_count - heatmap:
            differ.append(
                f"{figure.div_id}: {traces} traces in the svg, {figure.trace_count} drawn"
            )
    assert differ == []


def test_the_demo_summary_lists_the_resonances_the_model_lacks(demo):
    text = html.unescape(demo.report_path.read_text())
    summary = text.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    assert "NOT ACCEPTED at \u00b15 % in frequency" in summary
    lone = [u for u in demo.comparison.unmatched if u["side"] == "measured"]
    assert lone and summary.count("no model partner") == len(lone)
    for u in lone:
        assert f"{u['frequency_hz']:.2f}" in summary
    # every matched resonance with its amplitude ratio in dB and its curves' correlation
    for m in demo.comparison.modes:
        assert f"{20 * math.log10(m.amplitude_ratio):+.1f}" in summary


def test_numbers_are_right_aligned_and_text_left(small):
    text = small.read_text()
    summary = text.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    row = re.search(r'<tr class="pass">(.*?)</tr>', summary).group(1)
    cells = re.findall(r"<td( class=\"num\")?>([^<]*)</td>", row)
    assert [bool(numeric) for numeric, _ in cells[:5]] == [False, False, False, True, True]
    assert cells[1][1] == "rear_axle_input" and float(cells[4][1]) == pytest.approx(35.0, abs=0.1)
