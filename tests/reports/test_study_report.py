"""The study report: the RMS curves of every point done coloured by a parameter, natural
frequencies and peaks against each parameter, the sensitivity heat map and table, a partial
study said so at the top, a self-contained page never written over an existing file without
force, and the whole chain from a study file the study writer made."""

from __future__ import annotations

import html
import re

import numpy as np
import pytest

from torsionlab.errors import ConfigError, TorsionlabError
from torsionlab.model.studyfile import read_study
from torsionlab.reports.figures import study as figures
from torsionlab.reports.figures.style import Scale
from torsionlab.reports.study import point_status, write_study_report

from support.scaleout import (
    K11,
    SENSITIVITY,
    STATIONS,
    TD2,
    grid,
    mode_hz,
    point_angle,
    synthetic_study,
    write_study_file,
)

EXTERNAL = re.compile(r"""<(script|link|img)[^>]+(src|href)\s*=\s*["']?(https?:)?//""")


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    return synthetic_study(tmp_path_factory.mktemp("study") / "study.h5")


@pytest.fixture(scope="module")
def partial(tmp_path_factory):
    return synthetic_study(tmp_path_factory.mktemp("study") / "study.h5.partial", points_done=4,
                           failed={1: "k11 must be positive (shaft[k11].k)"})  # fmt: skip


def _curves(figure):
    return [t for t in figure.data if t.meta is not None]


def test_curves_one_per_point_done_coloured_by_the_parameter(finished, partial):
    figure = figures.curve_family(finished, "rear_axle_input", "k11", Scale())
    curves = _curves(figure)
    assert [t.meta for t in curves] == list(range(len(grid())))
    k11 = grid()["k11"].to_numpy()
    lowest, highest = curves[int(np.argmin(k11))], curves[int(np.argmax(k11))]
    assert lowest.line.color == "#440154" and highest.line.color == "#fde725"  # Viridis ends
    # points of one k11 share its colour; the values drawn are the point's curve
    assert curves[0].line.color == curves[1].line.color != curves[2].line.color
    np.testing.assert_allclose(curves[3].y, point_angle(K11[1], TD2[1])[1])
    (bar,) = [t for t in figure.data if t.meta is None]
    assert bar.marker.showscale and bar.marker.colorbar.title.text == "k11 (N m/rad)"
    by_td2 = _curves(figures.curve_family(finished, "flywheel", "td2", Scale()))
    assert by_td2[0].line.color == "#440154" and by_td2[1].line.color == "#fde725"
    # a partial study: only its points done
    assert [t.meta for t in _curves(figures.curve_family(partial, "flywheel", "k11", Scale()))] == [
        0,
        2,
        3,
    ]


def test_natural_frequencies_against_each_parameter(partial):
    figure = figures.natural_frequencies(partial)
    done = [0, 2, 3]
    assert [(t.name, t.xaxis) for t in figure.data] == [("mode 1", "x"), ("mode 2", "x"),
                                                        ("mode 1", "x2"), ("mode 2", "x2")]  # fmt: skip
    np.testing.assert_allclose(figure.data[1].x, grid()["k11"].to_numpy()[done])
    np.testing.assert_allclose(figure.data[1].y, [mode_hz(grid()["k11"][p])[1] for p in done])
    np.testing.assert_allclose(figure.data[3].x, grid()["td2"].to_numpy()[done])
    assert figure.layout.xaxis.title.text == "k11 (N m/rad)"
    assert figure.layout.xaxis2.title.text == "td2 (N m)"


def test_resonance_peaks_frequency_and_amplitude_against_each_parameter(finished):
    figure = figures.resonance_peaks(finished, Scale())
    first = [t for t in figure.data if t.name == "rear_axle_input" and t.xaxis == "x"]
    frequency, amplitude = (
        t for t in figure.data if t.name == "rear_axle_input" and t.yaxis in ("y", "y2")
    )
    assert len(first) == 1
    np.testing.assert_allclose(frequency.x, grid()["k11"])
    np.testing.assert_allclose(frequency.y, [mode_hz(k)[1] for k in grid()["k11"]])
    np.testing.assert_allclose(amplitude.y, 2 * grid()["td2"] / 5000)
    assert figure.layout.yaxis2.title.text == "RMS angle (rad)"


def test_the_sensitivity_heat_map_holds_the_table(finished):
    (heat,) = figures.sensitivity_map(finished).data
    assert list(heat.x) == ["k11", "td2"] and heat.y[0] == "mode 1 (12.00 Hz)"
    np.testing.assert_allclose(heat.z, SENSITIVITY[["k11", "td2"]].to_numpy())
    assert heat.zmid == 0 and heat.zmax == pytest.approx(0.5) and heat.zmin == pytest.approx(-0.5)


def test_each_point_s_status(partial):
    assert point_status(partial) == ["done", "failed", "done", "done", "not run", "not run"]


def test_the_page_is_self_contained_with_every_section(finished, tmp_path):
    text = write_study_report(finished, tmp_path / "s.html").read_text()
    assert not EXTERNAL.search(text) and "Plotly" in text
    assert re.findall(r'<section id="([^"]+)">\s*<h2>', text) == [
        "summary", "parameters", "curves", "natural", "peaks", "sensitivity", "provenance"]  # fmt: skip
    for key in (*(f"curves-{s}" for s in STATIONS), "natural-frequencies", "peak-trends",
                "sensitivity-map"):  # fmt: skip
        assert f'id="{key}"' in text
    plain = html.unescape(text)
    assert 'id="partial"' not in plain
    assert "2 parameters over 6 points, 6 done, 0 failed, 0 not yet run." in plain
    sensitivity = plain.split('<section id="sensitivity">', 1)[1].split("</section>", 1)[0]
    assert "<td>rear_axle_input peak near 40.0 Hz</td><td>resonance</td>" in sensitivity
    assert (
        '<td class="num">+0.5000</td>' in sensitivity
        and '<td class="num">-0.0200</td>' in sensitivity
    )
    parameters = plain.split('<section id="parameters">', 1)[1].split("</section>", 1)[0]
    assert "<th>k11 (N m/rad)</th><th>td2 (N m)</th>" in parameters
    assert (
        '<td class="num">5</td><td class="num">30000</td><td class="num">100</td><td>done</td>'
        in parameters
    )


def test_a_partial_study_says_so_at_the_top_and_draws_what_is_done(partial, tmp_path):
    text = html.unescape(
        write_study_report(partial, tmp_path / "p.html", colour_by="td2").read_text()
    )
    top = text.split('<nav class="toc">', 1)[0]
    assert (
        'id="partial"' in top
        and "Partial study: 3 of 6 points done (2 not yet run, 1 failed)" in top
    )
    summary = text.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    assert "<td>k11 must be positive (shaft[k11].k)</td>" in summary
    assert "RMS angle of 3 points, coloured by td2" in text


def test_an_unknown_colour_parameter_is_refused(finished, tmp_path):
    with pytest.raises(
        ConfigError, match=r"varies no parameter 'k2' \(it varies k11, td2\)"
    ) as caught:
        write_study_report(finished, tmp_path / "s.html", colour_by="k2")
    assert caught.value.where == "colour_by" and not list(tmp_path.iterdir())


def test_an_existing_page_is_refused_without_force(finished, tmp_path):
    out = tmp_path / "s.html"
    out.write_text("mine")
    with pytest.raises(TorsionlabError, match="exists"):
        write_study_report(finished, out)
    assert out.read_text() == "mine"
    write_study_report(finished, out, force=True)
    assert "Study report" in out.read_text() and sorted(p.name for p in tmp_path.iterdir()) == [
        "s.html"
    ]


def test_from_a_study_file_the_study_writer_made(tmp_path):
    """End to end: a partial study file written by model/studyfile.py, read by read_study,
    its report with the sensitivity table read_study computed."""
    path = write_study_file(tmp_path / "study.h5.partial", points_done=4, failed={1: "boom"})
    study = read_study(path)
    out = write_study_report(study, tmp_path / "study.html")
    text = html.unescape(out.read_text())
    assert "Partial study: 3 of 6 points done (2 not yet run, 1 failed)" in text
    assert [t.meta for t in _curves(figures.curve_family(study, "flywheel", "k11", Scale()))] == [
        0,
        2,
        3,
    ]
    for what in study.sensitivity["what"]:
        assert f"<td>{what}</td>" in text
    assert f"SHA-256 of its text {study.spec_sha256}" in text
