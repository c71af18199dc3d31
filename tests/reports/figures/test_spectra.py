"""Fixed-speed spectra: label rows never overlap (any positions and widths), the noise floor is
the band's median (drawn where the amplitude axis holds it, else said in its panel), and a
simulated spectrum (numerical noise of 1e-15 and a few lines) is drawn down to DISPLAY_RANGE_DB
below its largest line, every line once and labelled once."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torsionlab.processing.results import SteadyResult
from torsionlab.processing.spectra import Line, SteadySegment
from torsionlab.reports.figures import spectra
from torsionlab.reports.figures.spectra import DISPLAY_RANGE_DB, label_rows, noise_floor, spectrum
from torsionlab.reports.figures.style import Palette, Scale

GAP_PX = 6.0


def _conflict(positions, widths, i, j, gap=GAP_PX) -> bool:
    """Two labels too close for one row: their extents (plus the gap) overlap."""
    return abs(positions[i] - positions[j]) < (widths[i] + widths[j]) / 2 + gap


def _max_overlap(positions, width, gap=GAP_PX) -> int:
    """Most labels of one width whose extents (plus the gap) meet at one point: no placement
    gets by with fewer rows."""
    starts = np.sort(np.asarray(positions) - width / 2)
    return max((int(np.sum((starts <= s) & (s < starts + width + gap))) for s in starts), default=0)


labels = st.lists(st.tuples(st.floats(0.0, 1000.0), st.floats(1.0, 300.0)), min_size=0, max_size=30)


@settings(max_examples=200, deadline=None)
@given(labels)
def test_no_two_labels_of_a_row_overlap(found):
    positions = [p for p, _ in found]
    widths = [w for _, w in found]
    rows = label_rows(positions, widths, gap_px=GAP_PX)
    assert len(rows) == len(found) and all(r >= 0 for r in rows)
    for i in range(len(found)):
        for j in range(i):
            if rows[i] == rows[j]:
                assert not _conflict(positions, widths, i, j), (i, j, rows)
    # none higher than it has to be: every row below a label's holds one it would overlap
    for i, row in enumerate(rows):
        for lower in range(row):
            assert any(
                rows[j] == lower and _conflict(positions, widths, i, j) for j in range(len(found))
            ), (i, lower, rows)
    assert sorted(set(rows)) == list(range(len(set(rows))))  # no empty row between


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 1000.0), max_size=30), st.floats(1.0, 300.0))
def test_labels_of_one_width_take_the_fewest_rows_possible(positions, width):
    rows = label_rows(positions, [width] * len(positions), gap_px=GAP_PX)
    assert max(rows, default=-1) + 1 == _max_overlap(positions, width)


def test_rows_of_known_cases():
    # neighbours 40 px apart overlap (60 px wide), the next but one do not: two rows
    assert label_rows([0, 40, 80, 120, 160], [60] * 5) == [0, 1, 0, 1, 0]
    # three over one another, a fourth far off: three rows, the fourth in the first
    assert label_rows([100, 110, 300, 120], [50, 50, 50, 50]) == [0, 1, 0, 2]
    # apart by more than their width and the gap: one row, whatever the order given
    assert label_rows([500, 100, 300], [100, 100, 100]) == [0, 0, 0]
    assert label_rows([], []) == []


def test_the_noise_floor_is_the_median_over_the_band():
    f = np.arange(0.0, 11.0)  # 0 .. 10 Hz
    amplitude = np.array([1e3, 5, 1, 4, 2, 3, np.nan, 1e3, 1e3, 1e3, 1e3])
    # the mean (f = 0), NaN and everything above f_max left out: median of 5, 1, 4, 2, 3
    assert noise_floor(f, amplitude, f_max=6.0) == 3.0
    assert noise_floor(f, amplitude, f_max=2.0) == pytest.approx(3.0)  # of 5 and 1
    assert np.isnan(noise_floor(f, amplitude, f_max=0.5))


UNITS = {"enc_rear_axle_input": "rad", "acc_gearbox": "m/s^2"}
PEAKS = {"enc_rear_axle_input": 2e-3, "acc_gearbox": 0.4}
LINES = [
    Line("order 2", 50.0),
    Line("U-joint 2x drive_shaft", 51.2),
    Line("order 2 - 1", 52.5),
    Line("hypoid mesh", 123.4),
    Line("order 4", 100.0),
    Line("order 6", 150.0),
]


@pytest.fixture
def simulated_steady():
    """A simulation's spectra at 1500 rpm: numerical noise (~1e-15) and lines at LINES."""
    f = np.arange(0.0, 400.0, 0.1)
    noise = np.random.default_rng(1).uniform(0.5e-15, 2e-15, f.size)
    found = {}
    for name, peak in PEAKS.items():
        amplitude = noise.copy()
        for k, line in enumerate(LINES):
            amplitude[np.argmin(np.abs(f - line.frequency_hz))] = peak / (k + 1)
        found[name] = (f, amplitude)
    return SteadyResult(SteadySegment(10.0, 20.0, 1500.0), LINES, found, UNITS)


@pytest.fixture
def measured_steady(simulated_steady):
    """The same lines over a measurement's noise: 0.5e-3 to 2e-3 times each channel's largest
    line (a floor some 58 dB down, inside the amplitude axis)."""
    spectra = {}
    for name, (f, amplitude) in simulated_steady.spectra.items():
        noise = amplitude < 1e-12
        spectra[name] = (f, np.where(noise, amplitude * 1e12 * PEAKS[name], amplitude))
    return replace(simulated_steady, spectra=spectra)


def _panels(figure):
    """Each channel's panel: name -> (its spectrum trace, its y axis's layout name)."""
    found = {}
    for trace in figure.data:
        if trace.name != "noise floor (median)":
            name = trace.name.split(" (")[0]
            found[name] = (trace, "yaxis" + trace.yaxis[1:])
    return found


def _bottom_xaxis(figure, rows):
    return figure.layout["xaxis" + (str(rows) if rows > 1 else "")]


@pytest.mark.parametrize("kind", ["log", "db", "linear"])
def test_a_simulated_spectrum(simulated_steady, kind):
    scale = Scale(kind, reference=1e-6)
    figure = spectrum(simulated_steady, "Spectra at 1500 rpm", scale, Palette(),
                      stations={"enc_rear_axle_input": "rear_axle_input"})  # fmt: skip
    panels = _panels(figure)
    assert set(panels) == set(UNITS)
    for name, (trace, axis) in panels.items():
        layout_axis = figure.layout[axis]
        assert layout_axis.title.text == scale.axis_title("amplitude", UNITS[name])
        peak = PEAKS[name]
        if kind == "linear":
            assert layout_axis.range is None
            continue
        low, high = layout_axis.range
        if kind == "log":  # Plotly's log ranges are log10 of the values
            assert low >= np.log10(peak * 10 ** (-DISPLAY_RANGE_DB / 20)) - 1e-9, name
            assert high > np.log10(peak)
        else:
            assert low >= 20 * np.log10(peak / 1e-6) - DISPLAY_RANGE_DB - 1e-9, name
            assert high > 20 * np.log10(peak / 1e-6)
            drawn = np.asarray(trace.y)
            assert np.nanmax(drawn) == pytest.approx(20 * np.log10(peak / 1e-6))
    bottom = _bottom_xaxis(figure, len(UNITS))
    assert bottom.title.text == "frequency (Hz)"
    # up to a quarter above the highest line
    assert list(bottom.range) == pytest.approx([0.0, 1.25 * 150.0])


def test_the_noise_floor_is_drawn_at_the_median(measured_steady):
    figure = spectrum(measured_steady, "t", Scale("log"), Palette())
    floors = [t for t in figure.data if t.name == "noise floor (median)"]
    assert len(floors) == len(UNITS)
    assert sum(bool(t.showlegend) for t in floors) == 1  # one legend entry for all panels
    assert {t.line.dash for t in floors} == {"dashdot"}
    f, amplitude = measured_steady.spectra["acc_gearbox"]
    (floor,) = [t for t in floors if t.yaxis == _panels(figure)["acc_gearbox"][0].yaxis]
    expected = noise_floor(f, amplitude, 1.25 * 150.0)
    assert list(floor.y) == pytest.approx([expected, expected])
    assert 0.5e-3 * 0.4 <= expected <= 2e-3 * 0.4
    assert list(floor.x) == pytest.approx([0.0, 1.25 * 150.0])
    # inside the axis: the axis reaches a decade under the floor
    assert figure.layout[_panels(figure)["acc_gearbox"][1]].range[0] == pytest.approx(
        np.log10(expected / 10)
    )
    assert not [a for a in figure.layout.annotations if "noise floor" in a.text]


@pytest.mark.parametrize("kind", ["log", "db"])
def test_a_noise_floor_below_the_axis_is_said_in_its_panel(simulated_steady, kind):
    """Numerical noise (1e-15) lies far below the axis (DISPLAY_RANGE_DB under the largest
    line): no line for it, a note in the panel's lower right corner with its value."""
    figure = spectrum(simulated_steady, "t", Scale(kind, reference=1e-6), Palette())
    assert not [t for t in figure.data if t.name == "noise floor (median)"]
    notes = {a.text: a for a in figure.layout.annotations if "noise floor" in a.text}
    assert len(notes) == len(UNITS)
    for name, (trace, _) in _panels(figure).items():
        f, amplitude = simulated_steady.spectra[name]
        floor = noise_floor(f, amplitude, 1.25 * 150.0)
        assert 0.5e-15 <= floor <= 2e-15
        note = notes[f"noise floor (median) {floor:.2g} {UNITS[name]}: below the axis"]
        # in this channel's panel, at its lower right corner
        assert (note.xref, note.yref) == (f"{trace.xaxis} domain", f"{trace.yaxis} domain")
        assert (note.x, note.y, note.xanchor, note.yanchor) == (1, 0, "right", "bottom")


def test_every_line_is_drawn_in_every_panel_and_labelled_once(simulated_steady):
    figure = spectrum(simulated_steady, "t", Scale("log"), Palette())
    x_axes = {t.xaxis for t in figure.data}
    for line in LINES:
        drawn = [s for s in figure.layout.shapes if s.x0 == line.frequency_hz]
        assert sorted(s.xref for s in drawn) == sorted(x_axes), line
        assert all(s.x1 == line.frequency_hz for s in drawn)
        texts = [a.text for a in figure.layout.annotations]
        assert texts.count(f"{line.label} {line.frequency_hz:.1f} Hz") == 1, line


def test_the_labels_of_a_row_do_not_overlap(simulated_steady):
    figure = spectrum(simulated_steady, "t", Scale("log"), Palette())
    layout = figure.layout
    plot_px = layout.width - layout.margin.l - layout.margin.r
    f_max = _bottom_xaxis(figure, len(UNITS)).range[1]
    texts = {f"{line.label} {line.frequency_hz:.1f} Hz" for line in LINES}
    found = [a for a in layout.annotations if a.text in texts]
    positions = [a.x / f_max * plot_px for a in found]
    widths = [len(a.text) * spectra._CHAR_PX for a in found]
    rows = [a.yshift for a in found]
    assert len(set(rows)) >= 3  # 50, 51.2 and 52.5 Hz are within one label of each other
    for i in range(len(found)):
        for j in range(i):
            if rows[i] == rows[j]:
                assert not _conflict(positions, widths, i, j, gap=0.0), (found[i].text,
                                                                         found[j].text)  # fmt: skip
    # the labels stand above the plot, the top margin holds all their rows
    assert all(a.yref == "paper" and a.y == 1.0 for a in found)
    assert layout.margin.t >= max(rows) + 17


def test_a_channel_keeps_its_station_colour(simulated_steady):
    palette = Palette(["rear_axle_input", "transmission_output"])
    figure = spectrum(simulated_steady, "t", Scale("log"), palette,
                      stations={"enc_rear_axle_input": "rear_axle_input"})  # fmt: skip
    panels = _panels(figure)
    assert panels["enc_rear_axle_input"][0].line.color == palette["rear_axle_input"]
    assert panels["acc_gearbox"][0].line.color == palette["acc_gearbox"]  # by its name
    assert panels["acc_gearbox"][0].line.color != palette["rear_axle_input"]
