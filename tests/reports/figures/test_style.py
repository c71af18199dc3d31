"""The figures' shared look: amplitude scales (dB against 20 log10(x / reference), units and
the reference in the axis titles), one colour per station, the base layout."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.reports.figures.style import (
    FIGURE_WIDTH_PX,
    SCALES,
    Palette,
    Scale,
    base_layout,
    quantity_title,
)


def test_db_values_are_20_log10_of_the_ratio_to_the_reference():
    x = np.array([1e-6, 3.2e-4, 1e-3, 0.5, 7.0])
    reference = 1e-3
    np.testing.assert_allclose(
        Scale("db", reference=reference).values(x), 20.0 * np.log10(x / reference), rtol=1e-12
    )
    assert Scale("db", reference=reference).values([reference])[0] == 0.0


def test_non_positive_values_are_not_drawn_in_db(recwarn):
    values = Scale("db", reference=2.0).values([0.0, -1.0, 2.0, np.nan])
    assert np.isnan(values[[0, 1, 3]]).all()  # NaN: a gap, never -inf
    assert not np.isinf(values).any()
    assert values[2] == 0.0
    assert not recwarn.list  # no divide-by-zero warning on the console


@pytest.mark.parametrize("kind", ["log", "linear"])
def test_log_and_linear_scales_draw_the_values_themselves(kind):
    x = [0.0, 1e-4, 2.5]
    np.testing.assert_array_equal(Scale(kind).values(x), x)


def test_axis_titles_carry_the_unit_and_the_db_reference():
    assert Scale("log").axis_title("RMS angle", "rad") == "RMS angle (rad)"
    assert Scale("linear").axis_title("RMS acceleration", "m/s^2") == "RMS acceleration (m/s^2)"
    assert Scale("db", 1e-6).axis_title("RMS angle", "rad") == "RMS angle (dB re 1e-06 rad)"
    assert Scale("db", 2.5).unit_text("m/s^2") == "dB re 2.5 m/s^2"
    axis = Scale("db", 1e-3).axis("order RMS", "rad/s")
    assert axis["title_text"] == "order RMS (dB re 0.001 rad/s)" and axis["type"] == "linear"
    assert Scale("log").axis("amplitude", "rad")["type"] == "log"
    assert Scale("linear").axis("amplitude", "rad")["type"] == "linear"
    # powers of ten written as such on every scale
    assert {Scale(kind).axis("a", "rad")["exponentformat"] for kind in SCALES} == {"power"}


def test_describe_names_the_scale_and_the_reference():
    assert "0.001" in Scale("db", 1e-3).describe and "dB" in Scale("db", 1e-3).describe
    assert "logarithmic" in Scale("log").describe
    assert "linear" in Scale("linear").describe


@pytest.mark.parametrize("kind", ["dB", "decibel", "", "lin"])
def test_an_unknown_scale_is_refused(kind):
    with pytest.raises(ValueError, match="scale must be one of log, linear, db"):
        Scale(kind)


@pytest.mark.parametrize("reference", [0.0, -1.0, float("nan"), float("inf")])
def test_a_reference_that_is_not_a_positive_number_is_refused(reference):
    with pytest.raises(ValueError, match="dB reference must be a positive number"):
        Scale("db", reference=reference)


def test_a_station_keeps_its_colour():
    palette = Palette(["input", "drive_shaft"])
    first = palette["input"]
    assert palette["drive_shaft"] != first
    palette["rear_axle_input"]  # a station seen later takes the next colour ...
    assert palette["input"] == first  # ... and the first keeps its own
    # two palettes of the same stations agree: every figure of a report alike
    assert [Palette(["input", "drive_shaft"])[s] for s in ("input", "drive_shaft")] == [
        palette["input"],
        palette["drive_shaft"],
    ]


def test_two_dozen_stations_have_distinct_colours():
    stations = [f"station_{k}" for k in range(24)]
    palette = Palette(stations)
    colours = [palette[s] for s in stations]
    assert len(set(colours)) == 24
    assert all(c.startswith("#") and len(c) == 7 for c in colours)


def test_base_layout():
    layout = base_layout("Title of the figure")
    assert layout["title"]["text"] == "Title of the figure"  # inside: static exports carry it
    assert layout["width"] == FIGURE_WIDTH_PX and layout["template"] == "plotly_white"
    assert layout["height"] >= 380
    tall = base_layout("t", rows=4, panel_titles=True)
    assert tall["height"] > layout["height"]  # a row of panels more, taller
    assert tall["margin"]["t"] > layout["margin"]["t"]  # room for the panels' own titles
    assert base_layout("t", rows=4, height=555)["height"] == 555
    # each call a fresh dict: a figure changing its margins changes no other's
    layout["margin"]["t"] = 0
    assert base_layout("t")["margin"]["t"] > 0


def test_quantity_titles():
    assert quantity_title("angular_velocity") == "angular velocity"
    assert quantity_title("angle") == "angle"
    assert quantity_title("torque_ripple") == "torque ripple"
    assert quantity_title("") == "amplitude"
