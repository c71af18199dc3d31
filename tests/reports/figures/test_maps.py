"""Colour maps, waterfalls and Campbell diagrams on known answers: a map holding one order-2
line peaks at f = 2 rpm / 60 in every speed bin of its frequency map, the order lines and
natural-frequency curves lie where they must (the model's as one dotted trace, each labelled
with its Hz), the dB levels span MAP_RANGE_DB below the top, a waterfall's scale bar stands
for its full height, Campbell labels never overlap."""

from __future__ import annotations

from itertools import pairwise

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torsionlab.model.modal import Crossing
from torsionlab.processing.rpmbins import RpmMapResult
from torsionlab.reports.figures.maps import (
    _MODE_COLOUR,
    _ORDER_COLOURS,
    MAP_RANGE_DB,
    WATERFALL_SPECTRA,
    campbell,
    frequency_map,
    order_map,
    spread,
    waterfall,
)
from torsionlab.reports.figures.style import Scale

ORDERS = np.arange(0.0, 8.0 + 1e-9, 0.25)
LINE = 1e-2  # rad, the order-2 line
BACKGROUND = 1e-5  # rad, everywhere else
REFERENCE = 1e-6  # rad, the dB reference


def _one_line_map(rpm: np.ndarray) -> RpmMapResult:
    magnitude = np.full((rpm.size, ORDERS.size), BACKGROUND)
    magnitude[:, ORDERS == 2.0] = LINE
    return RpmMapResult(rpm, ORDERS, magnitude, np.full(rpm.size, 4), 50.0)


@pytest.fixture
def found() -> RpmMapResult:
    return _one_line_map(np.arange(1025.0, 3000.0, 50.0))  # 40 bins


def _trace(figure, name):
    (trace,) = [t for t in figure.data if t.name == name]
    return trace


MODES = "model natural frequencies"


def _segments(trace) -> list[tuple[np.ndarray, np.ndarray]]:
    """The (x, y) of each NaN-separated segment of one trace."""
    x, y = np.asarray(trace.x, dtype=np.float64), np.asarray(trace.y, dtype=np.float64)
    assert np.array_equal(np.isnan(x), np.isnan(y))
    breaks = np.flatnonzero(np.isnan(x))
    starts = np.concatenate([[0], breaks + 1])
    return [(x[a:b], y[a:b]) for a, b in zip(starts, [*breaks, x.size], strict=True) if b > a]


def _assert_order_line(trace, k: int) -> None:
    """An excitation order drawn dashed in its colour (never white: it shows on white)."""
    assert trace.mode == "lines" and trace.line.dash == "dash"
    assert trace.line.color == _ORDER_COLOURS[k % len(_ORDER_COLOURS)]
    assert trace.line.color.lower() not in ("#ffffff", "white")


def test_the_frequency_map_peaks_on_the_order_line(found):
    in_hz = found.to_frequency()
    step = float(in_hz.axis[1] - in_hz.axis[0])
    figure = frequency_map(in_hz, "enc_out", "rad", Scale("log", REFERENCE),
                           orders={"order 2": 2.0}, natural_hz=())  # fmt: skip
    heatmap = figure.data[0]
    assert heatmap.type == "heatmap"
    np.testing.assert_array_equal(heatmap.x, found.rpm)  # speed across, frequency up
    z = np.asarray(heatmap.z, dtype=np.float64)
    assert z.shape == (in_hz.axis.size, found.rpm.size)
    for column, rpm in enumerate(found.rpm):
        top = np.asarray(heatmap.y)[np.nanargmax(z[:, column])]
        assert abs(top - 2 * rpm / 60) <= step, rpm
    line = _trace(figure, "order 2")
    _assert_order_line(line, 0)
    np.testing.assert_allclose(line.x, [found.rpm[0], found.rpm[-1]])
    np.testing.assert_allclose(line.y, 2 * np.asarray(line.x) / 60)
    assert figure.layout.xaxis.title.text == "input speed (rpm)"
    assert figure.layout.yaxis.title.text == "frequency (Hz)"


def test_natural_frequencies_on_the_frequency_map_are_horizontal(found):
    in_hz = found.to_frequency()
    top = float(in_hz.axis.max())
    figure = frequency_map(in_hz, "enc_out", "rad", Scale("log"), orders={"order 2": 2.0},
                           natural_hz=[40.0, 75.0, top + 10])  # fmt: skip
    modes = _trace(figure, MODES)  # one trace for all of them
    assert modes.line.dash == "dot" and modes.line.color == _MODE_COLOUR
    segments = _segments(modes)
    assert len(segments) == 2  # the one above the map left out
    for (x, y), hz in zip(segments, (40.0, 75.0), strict=True):
        assert list(y) == [hz, hz]  # horizontal, across the whole map
        np.testing.assert_allclose(x, [found.rpm[0], found.rpm[-1]])
    # each labelled with its Hz at its start (the map's left edge)
    labels = [(a.text, a.x, a.y) for a in figure.layout.annotations]
    assert labels == [("40.0 Hz", found.rpm[0], 40.0), ("75.0 Hz", found.rpm[0], 75.0)]
    assert all(a.font.color == _MODE_COLOUR for a in figure.layout.annotations)


def test_natural_frequencies_on_the_order_map_follow_60_f_over_rpm(found):
    figure = order_map(found, "enc_out", "rad", Scale("log"),
                       orders={"order 2": 2.0, "order 12": 12.0},
                       natural_hz=[40.0, 75.0, 500.0])  # fmt: skip
    modes = _trace(figure, MODES)  # one trace for all of them
    assert modes.line.dash == "dot" and modes.line.color == _MODE_COLOUR
    # 500 Hz is above order 8 at every speed of the map, order 12 beyond its axis
    segments = _segments(modes)
    assert len(segments) == 2
    for (order, rpm), hz in zip(segments, (40.0, 75.0), strict=True):
        assert order.size > 1
        np.testing.assert_allclose(order, 60.0 * hz / rpm)
        assert order.max() <= ORDERS.max()
    # each labelled with its Hz at its last point (the highest speed)
    labels = [(a.text, a.x, a.y) for a in figure.layout.annotations]
    assert labels == [(f"{hz:.1f} Hz", pytest.approx(order[-1]), pytest.approx(rpm[-1]))
                      for (order, rpm), hz in zip(segments, (40.0, 75.0), strict=True)]  # fmt: skip
    assert [t.name for t in figure.data] == ["measured", "order 2", MODES]
    line = _trace(figure, "order 2")
    _assert_order_line(line, 0)
    assert list(line.x) == [2.0, 2.0]
    assert list(line.y) == pytest.approx([found.rpm.min(), found.rpm.max()])
    assert figure.layout.xaxis.title.text.startswith("order of the input")
    assert figure.layout.yaxis.title.text == "input speed (rpm)"
    heatmap = figure.data[0]
    np.testing.assert_array_equal(heatmap.x, ORDERS)
    np.testing.assert_array_equal(heatmap.y, found.rpm)


@pytest.mark.parametrize("kind", ["log", "db"])
def test_map_levels_are_in_db_over_the_display_range(found, kind):
    figure = order_map(found, "enc_out", "rad", Scale(kind, REFERENCE), orders={})
    heatmap = figure.data[0]
    top = 20 * np.log10(LINE / REFERENCE)  # 80 dB
    assert heatmap.zmax == pytest.approx(top)
    assert heatmap.zmin == pytest.approx(top - MAP_RANGE_DB)
    z = np.asarray(heatmap.z, dtype=np.float64)
    np.testing.assert_allclose(z, 20 * np.log10(found.magnitude / REFERENCE), rtol=1e-6)
    assert heatmap.colorbar.title.text == "order RMS, dB re 1e-06 rad"
    # the frequency map alike, over its own largest value
    in_hz = frequency_map(found.to_frequency(), "enc_out", "rad", Scale(kind, REFERENCE),
                          orders={}).data[0]  # fmt: skip
    assert in_hz.zmax == pytest.approx(np.nanmax(np.asarray(in_hz.z, dtype=np.float64)))
    assert in_hz.zmax - in_hz.zmin == pytest.approx(MAP_RANGE_DB)
    assert in_hz.colorbar.title.text == "order RMS, dB re 1e-06 rad"


def test_a_linear_map(found):
    heatmap = order_map(found, "acc", "m/s^2", Scale("linear"), orders={}).data[0]
    assert (heatmap.zmin, heatmap.zmax) == (0.0, pytest.approx(LINE))
    np.testing.assert_allclose(np.asarray(heatmap.z), found.magnitude, rtol=1e-6)
    assert heatmap.colorbar.title.text == "order RMS, m/s^2"


@pytest.mark.parametrize("bins", [10, 40, 97])
def test_the_waterfall_draws_each_spectrum_at_its_speed(bins):
    found = _one_line_map(1000.0 + 25.0 * np.arange(bins))
    figure = waterfall(found, "enc_out", "rad", Scale("log", REFERENCE))
    *spectra, bar = figure.data  # the scale bar drawn last, over the spectra
    assert bar.name == f"full height: {MAP_RANGE_DB:.0f} dB"
    assert len(spectra) == min(bins, WATERFALL_SPECTRA)
    speeds = []
    for trace in spectra:
        y = np.asarray(trace.y, dtype=np.float64)
        base = float(y.min())
        assert trace.name == f"{base:.0f} rpm"
        assert np.isclose(found.rpm, base).any()
        speeds.append(base)
        x = np.asarray(trace.x, dtype=np.float64)
        assert x[np.argmax(y)] == 2.0  # the order-2 line stands highest
    assert speeds == sorted(speeds, reverse=True)  # back first: the front hides the back
    assert speeds[-1] == found.rpm[0] and speeds[0] == found.rpm[-1]  # both ends drawn
    assert f"{MAP_RANGE_DB:.0f} dB" in figure.layout.title.text


@pytest.mark.parametrize(("orders", "shown"), [(None, 8.0), ({"order 2": 2.0}, 2.5)])
def test_the_waterfall_scale_bar_stands_for_the_full_height(orders, shown):
    """A red bar at 0.97 x the shown order range, from the front spectrum's speed up by a
    spectrum's full height (three spectra apart), with the range it stands for written on
    top; not in the legend."""
    found = _one_line_map(1000.0 + 25.0 * np.arange(WATERFALL_SPECTRA))
    figure = waterfall(found, "enc_out", "rad", Scale("db", REFERENCE), orders=orders)
    bar = _trace(figure, f"full height: {MAP_RANGE_DB:.0f} dB")
    assert bar.showlegend is False and bar.line.color == "#d62728"
    assert list(figure.layout.xaxis.range) == pytest.approx([0.0, shown])
    assert list(bar.x) == pytest.approx([0.97 * shown, 0.97 * shown])
    spacing = 25.0  # every spectrum drawn, 25 rpm apart
    assert list(bar.y) == pytest.approx([found.rpm[0], found.rpm[0] + 3 * spacing])
    # the front spectrum's order-2 line reaches the bar's top: the map's largest value
    front = _trace(figure, f"{found.rpm[0]:.0f} rpm")
    assert float(np.max(front.y)) == pytest.approx(bar.y[1])
    (text,) = figure.layout.annotations
    assert (text.text, text.x, text.y) == ("60 dB", bar.x[1], bar.y[1])
    assert text.font.color == "#d62728"
    assert f"height {3 * spacing:.0f} rpm = 60 dB" in figure.layout.title.text


def test_a_linear_waterfall_names_the_unit():
    figure = waterfall(_one_line_map(1000.0 + 25.0 * np.arange(8)), "acc", "m/s^2",
                       Scale("linear"))  # fmt: skip
    assert "m/s^2" in figure.layout.title.text and "m/s^2" in figure.layout.yaxis.title.text
    # the scale bar stands for the largest value, in the unit
    (text,) = figure.layout.annotations
    assert text.text == f"{LINE:.3g} m/s^2"
    assert _trace(figure, f"full height: {LINE:.3g} m/s^2").showlegend is False


def test_the_campbell_diagram():
    orders = {"order 2": 2.0, "hypoid mesh": 7.4}
    top = 7.4 * 3000 / 60 * 1.1  # 10 % above the highest line at the top speed
    natural = [5.5, 58.9, 109.9, 400.0, top + 1, 900.0]
    crossings = [Crossing("order 2", 2.0, 58.9, 60 * 58.9 / 2),
                 Crossing("hypoid mesh", 7.4, 109.9, 60 * 109.9 / 7.4),
                 Crossing("order 2", 2.0, 109.9, 60 * 109.9 / 2)]  # fmt: skip
    figure = campbell(orders, natural, crossings, (1000.0, 3000.0))
    marks = _trace(figure, "crossings")
    assert marks.mode == "markers"  # crossings of different lines are not one curve
    assert list(marks.x) == [c.rpm for c in crossings]
    assert list(marks.y) == [c.frequency_hz for c in crossings]
    modes = _trace(figure, "natural frequencies")
    drawn = sorted(set(np.asarray(modes.y)[np.isfinite(np.asarray(modes.y))]))
    assert drawn == [5.5, 58.9, 109.9, 400.0]  # those above 1.1 x the top line left out
    assert sorted(a.text for a in figure.layout.annotations) == sorted(
        f"{hz:.1f} Hz" for hz in drawn
    )
    for label, order in orders.items():
        line = _trace(figure, label)
        np.testing.assert_allclose(line.y, order * np.asarray(line.x) / 60)
    assert list(figure.layout.yaxis.range) == pytest.approx([0.0, top])
    assert figure.layout.yaxis.title.text == "frequency (Hz)"
    assert figure.layout.xaxis.title.text == "input speed (rpm)"
    assert not [t for t in figure.data if t.name == "measured resonances"]  # none given
    for k, label in enumerate(orders):
        assert _trace(figure, label).line.color == _ORDER_COLOURS[k]


#: The Campbell diagram's plot area, px: its 380-px figure less the top and bottom margins.
CAMPBELL_PLOT_PX = 380 - 60 - 55


def test_campbell_labels_of_close_frequencies_do_not_overlap():
    """Labels 13 px (one line of 10-px text) apart at least: of 5.5, 8.3, 12.0 and 58.9 Hz on a
    407-Hz axis (13 px = 20.0 Hz), each moved up as little as it takes."""
    orders = {"order 2": 2.0, "hypoid mesh": 7.4}
    top = 7.4 * 3000 / 60 * 1.1
    figure = campbell(orders, [58.9, 5.5, 12.0, 8.3], [], (1000.0, 3000.0))
    gap = 13 * top / CAMPBELL_PLOT_PX
    assert gap == pytest.approx(19.97, abs=0.01)
    placed = {a.text: a.y for a in figure.layout.annotations}
    assert placed == pytest.approx({
        "5.5 Hz": 5.5, "8.3 Hz": 5.5 + gap, "12.0 Hz": 5.5 + 2 * gap, "58.9 Hz": 5.5 + 3 * gap,
    })  # fmt: skip
    # the lines themselves stay at their frequencies
    modes = np.asarray(_trace(figure, "natural frequencies").y, dtype=np.float64)
    assert sorted(set(modes[np.isfinite(modes)])) == [5.5, 8.3, 12.0, 58.9]


def test_campbell_draws_the_measured_resonances():
    orders = {"order 2": 2.0}
    measured = [(1650.0, 55.0), (2380.0, 79.3)]
    figure = campbell(orders, [55.2, 80.0], [], (1000.0, 3000.0), measured=measured)
    marks = _trace(figure, "measured resonances")
    assert marks.mode == "markers"
    assert list(zip(marks.x, marks.y, strict=True)) == measured
    assert marks.marker.symbol == "circle-open"
    assert [t.name for t in figure.data] == [
        "order 2", "natural frequencies", "measured resonances", "crossings"
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("values", "gap", "expected"),
    [
        ([5.5, 8.3, 58.9], 10.0, [5.5, 15.5, 58.9]),
        ([58.9, 8.3, 5.5], 10.0, [58.9, 15.5, 5.5]),  # in the order given
        ([1.0, 1.0, 1.0], 2.0, [1.0, 3.0, 5.0]),  # one frequency thrice
        ([0.0, 5.0, 6.0, 30.0], 10.0, [0.0, 10.0, 20.0, 30.0]),  # pushed up to touch the next
        ([], 10.0, []),
    ],
)
def test_spread_of_known_cases(values, gap, expected):
    assert spread(values, gap) == pytest.approx(expected)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1e3, 1e3), max_size=20), st.floats(0.01, 100.0))
def test_spread_keeps_labels_a_gap_apart_moving_each_up_the_least(values, gap):
    placed = spread(values, gap)
    assert len(placed) == len(values)
    assert all(p >= v for p, v in zip(placed, values, strict=True))  # moved up only
    by_value = sorted(range(len(values)), key=lambda k: values[k])
    for below, above in pairwise(by_value):
        # no two closer than the gap, in the order of their values
        assert placed[above] - placed[below] >= gap * (1 - 1e-9)
        # each where it is or, if that is too close, just a gap above the one below
        assert placed[above] == max(values[above], placed[below] + gap)
    if values:
        assert placed[by_value[0]] == values[by_value[0]]  # the lowest stays
