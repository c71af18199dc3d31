"""Colour maps, waterfalls and Campbell diagrams on known answers: a map holding one order-2
line peaks at f = 2 rpm / 60 in every speed bin of its frequency map, the order lines and
natural-frequency curves lie where they must, the dB levels span MAP_RANGE_DB below the top."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.model.modal import Crossing
from torsionlab.processing.rpmbins import RpmMapResult
from torsionlab.reports.figures.maps import (
    MAP_RANGE_DB,
    WATERFALL_SPECTRA,
    campbell,
    frequency_map,
    order_map,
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
    np.testing.assert_allclose(line.x, [found.rpm[0], found.rpm[-1]])
    np.testing.assert_allclose(line.y, 2 * np.asarray(line.x) / 60)
    assert figure.layout.xaxis.title.text == "input speed (rpm)"
    assert figure.layout.yaxis.title.text == "frequency (Hz)"


def test_natural_frequencies_on_the_frequency_map_are_horizontal(found):
    in_hz = found.to_frequency()
    top = float(in_hz.axis.max())
    figure = frequency_map(in_hz, "enc_out", "rad", Scale("log"), orders={"order 2": 2.0},
                           natural_hz=[40.0, 75.0, top + 10])  # fmt: skip
    for hz in (40.0, 75.0):
        assert list(_trace(figure, f"model {hz:.1f} Hz").y) == [hz, hz]
    assert not [t for t in figure.data if t.name == f"model {top + 10:.1f} Hz"]  # above the map


def test_natural_frequencies_on_the_order_map_follow_60_f_over_rpm(found):
    figure = order_map(found, "enc_out", "rad", Scale("log"),
                       orders={"order 2": 2.0, "order 12": 12.0},
                       natural_hz=[40.0, 75.0, 500.0])  # fmt: skip
    for hz in (40.0, 75.0):
        trace = _trace(figure, f"model {hz:.1f} Hz")
        order, rpm = np.asarray(trace.x), np.asarray(trace.y)
        assert order.size > 1
        np.testing.assert_allclose(order, 60.0 * hz / rpm)
        assert order.max() <= ORDERS.max()
    # 500 Hz is above order 8 at every speed of the map, order 12 beyond its axis
    assert not [t for t in figure.data if t.name in ("model 500.0 Hz", "order 12")]
    line = _trace(figure, "order 2")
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
    assert heatmap.colorbar.title.text == "dB re 1e-06 rad"
    # the frequency map alike, over its own largest value
    in_hz = frequency_map(found.to_frequency(), "enc_out", "rad", Scale(kind, REFERENCE),
                          orders={}).data[0]  # fmt: skip
    assert in_hz.zmax == pytest.approx(np.nanmax(np.asarray(in_hz.z, dtype=np.float64)))
    assert in_hz.zmax - in_hz.zmin == pytest.approx(MAP_RANGE_DB)
    assert in_hz.colorbar.title.text == "dB re 1e-06 rad"


def test_a_linear_map(found):
    heatmap = order_map(found, "acc", "m/s^2", Scale("linear"), orders={}).data[0]
    assert (heatmap.zmin, heatmap.zmax) == (0.0, pytest.approx(LINE))
    np.testing.assert_allclose(np.asarray(heatmap.z), found.magnitude, rtol=1e-6)
    assert heatmap.colorbar.title.text == "m/s^2"


@pytest.mark.parametrize("bins", [10, 40, 97])
def test_the_waterfall_draws_each_spectrum_at_its_speed(bins):
    found = _one_line_map(1000.0 + 25.0 * np.arange(bins))
    figure = waterfall(found, "enc_out", "rad", Scale("log", REFERENCE))
    assert len(figure.data) == min(bins, WATERFALL_SPECTRA)
    speeds = []
    for trace in figure.data:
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


def test_a_linear_waterfall_names_the_unit():
    figure = waterfall(_one_line_map(1000.0 + 25.0 * np.arange(8)), "acc", "m/s^2",
                       Scale("linear"))  # fmt: skip
    assert "m/s^2" in figure.layout.title.text and "m/s^2" in figure.layout.yaxis.title.text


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
