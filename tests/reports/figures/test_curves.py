"""RMS against speed: the overlay of measured and model per station (one colour each, model
dashed), the measured curves (never two units on one axis), the model's, one station over
several runs, the input speed against time."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from torsionlab.processing.results import ResultsFile, read_results
from torsionlab.processing.sweeps import Sweep
from torsionlab.reports.compare import compare
from torsionlab.reports.figures.curves import (
    RPM_TITLE,
    family,
    measured_rms,
    model_rms,
    overlay,
    speed_profile,
)
from torsionlab.reports.figures.style import Palette, Scale

from support.resonances import (
    MEASURED_HZ,
    OMEGA,
    RADIUS,
    RPM,
    accelerometer,
    curve,
    station_result,
    write_curves,
)


def _axis(figure, trace):
    """The layout entry of a trace's y axis (``yaxis``, ``yaxis2`` ...)."""
    return figure.layout["yaxis" + trace.yaxis[1:]]


def _by_axis(figure, traces=None):
    found: dict[str, list] = {}
    for trace in figure.data if traces is None else traces:
        found.setdefault(trace.yaxis, []).append(trace)
    return found


@pytest.fixture
def read_mixed(mixed):
    return tuple(read_results(p) for p in mixed)


@pytest.mark.parametrize("kind", ["log", "db"])
def test_overlay_one_panel_per_pair_one_colour_per_station(read_mixed, kind):
    measured, simulated = read_mixed
    comparison = compare(measured, simulated, tolerance=0.1)
    scale = Scale(kind, reference=1e-3)
    palette = Palette()
    figure = overlay(comparison, scale, palette)
    pairs = {p.measured.name: p for p in comparison.pairs}
    assert len(pairs) == 4
    curves = [t for t in figure.data if t.mode == "lines"]
    panels = _by_axis(figure, curves)
    assert len(panels) == len(pairs)  # one panel per pair
    assert len(figure.layout.annotations) == len(pairs)  # each with its title
    colours: dict[str, str] = {}
    for traces in panels.values():
        measured_trace, model_trace = traces
        pair = pairs[measured_trace.name.removesuffix(" measured")]
        assert model_trace.name == f"{pair.station} model"
        # measured solid, model dashed, in the station's colour
        assert measured_trace.line.dash == "solid" and model_trace.line.dash == "dash"
        assert measured_trace.line.color == model_trace.line.color == palette[pair.station]
        assert colours.setdefault(pair.station, measured_trace.line.color) == palette[pair.station]
        title = _axis(figure, measured_trace).title.text
        assert title.endswith(f"({scale.unit_text(pair.unit)})"), title
        np.testing.assert_allclose(measured_trace.y, scale.values(pair.measured.rms))
        np.testing.assert_allclose(model_trace.y, scale.values(pair.simulated.rms))
        # the resonances of both marked in the panel
        markers = [t for t in figure.data if t.yaxis == measured_trace.yaxis
                   and t.mode == "markers+text"]  # fmt: skip
        assert sorted(t.name for t in markers) == ["measured resonances", "model resonances"]
        assert not any(t.showlegend for t in markers)  # one grey key per symbol instead
    keys = [t for t in figure.data if t.mode == "markers"]
    assert [t.name for t in keys] == ["measured resonances", "model resonances"]
    assert {t.marker.color for t in keys} == {"#666666"}
    # no two stations share a colour
    assert len(set(colours.values())) == len(colours) == 3
    assert figure.layout["xaxis" + str(len(pairs))].title.text == RPM_TITLE


def test_overlay_marks_the_resonances_with_their_frequencies(pair):
    measured, simulated = (read_results(p) for p in pair)
    figure = overlay(compare(measured, simulated), Scale("log"), Palette())
    (marks,) = [t for t in figure.data if t.name == "measured resonances" and t.text]
    assert [float(text.split()[0]) for text in marks.text] == pytest.approx(
        list(MEASURED_HZ), abs=0.1
    )
    assert figure.layout.yaxis.title.text == "overall RMS angle (rad)"


@pytest.mark.parametrize("kind", ["log", "db"])
def test_overlay_legend_keys_labels_and_headroom(pair, kind):
    """Two grey legend-only keys stand for the marker symbols (the markers themselves are not
    in the legend); model labels below their markers, measured above; a log panel has 0.35
    decade above and below its curves, a dB panel its own range."""
    measured, simulated = (read_results(p) for p in pair)
    comparison = compare(measured, simulated)
    figure = overlay(comparison, Scale(kind, reference=1e-6), Palette())
    keys = [t for t in figure.data if t.mode == "markers"]
    assert [(t.name, t.marker.symbol) for t in keys] == [
        ("measured resonances", "circle"),
        ("model resonances", "diamond-open"),
    ]
    for key in keys:
        assert list(key.x) == [None] and list(key.y) == [None]  # draws nothing
        assert key.showlegend is not False and key.legendgroup == key.name
    in_legend = [t.name for t in figure.data if t.showlegend is not False]
    assert in_legend.count("measured resonances") == in_legend.count("model resonances") == 1
    (measured_marks,) = [t for t in figure.data if t.name == "measured resonances" and t.text]
    (model_marks,) = [t for t in figure.data if t.name == "model resonances" and t.text]
    assert measured_marks.textposition == "top center"
    assert model_marks.textposition == "bottom center"
    (shown,) = comparison.pairs
    if kind == "log":
        values = np.concatenate([shown.measured.rms, shown.simulated.rms])
        values = values[np.isfinite(values) & (values > 0)]
        low, high = np.log10(values.min()), np.log10(values.max())
        assert list(figure.layout.yaxis.range) == pytest.approx([low - 0.35, high + 0.35])
    else:
        assert figure.layout.yaxis.range is None


def test_measured_rms_never_puts_two_units_on_one_axis(read_mixed):
    measured, _ = read_mixed
    scale = Scale("log")
    palette = Palette()
    figure = measured_rms(measured, scale, palette)
    by_name = {f"{c.name} ({c.station})": c for c in measured.stations.values()}
    assert sorted(t.name for t in figure.data) == sorted(by_name)  # every channel once
    units_seen = []
    for traces in _by_axis(figure).values():
        units = {by_name[t.name].unit for t in traces}
        assert len(units) == 1, units
        (unit,) = units
        assert _axis(figure, traces[0]).title.text.endswith(f"({unit})")
        units_seen.append(unit)
        for trace in traces:
            assert trace.line.color == palette[by_name[trace.name].station]
    # rad, deg, m/s^2 and rad/s: each in a panel of its own
    assert sorted(units_seen) == sorted({c.unit for c in measured.stations.values()})
    # a station's second channel of one unit in a panel in another line style
    (accelerations,) = [ts for ts in _by_axis(figure).values()
                        if by_name[ts[0].name].unit == "m/s^2" and len(ts) > 2]  # fmt: skip
    pinion = [t for t in accelerations if by_name[t.name].station == "pinion_body"]
    assert len({t.line.dash for t in pinion}) == len(pinion) == 2


def test_model_rms_draws_every_station_of_the_quantity(read_mixed):
    _, simulated = read_mixed
    palette = Palette()
    figure = model_rms(simulated, Scale("log"), palette)
    stations = sorted(c.station for c in simulated.stations.values() if c.quantity == "angle")
    assert [t.name for t in figure.data] == stations
    assert all(t.line.color == palette[t.name] for t in figure.data)
    assert len({t.line.color for t in figure.data}) == len(stations)
    assert figure.layout.yaxis.title.text == "overall RMS angle (rad)"
    assert figure.layout.xaxis.title.text == RPM_TITLE
    velocity = model_rms(simulated, Scale("db", 1e-2), palette, quantity="angular_velocity")
    assert velocity.layout.yaxis.title.text == "overall RMS angular velocity (dB re 0.01 rad/s)"
    assert "angular velocity" in velocity.layout.title.text


@pytest.fixture
def runs(tmp_path):
    """Three runs of one bench, its modes a little lower in each: an encoder (rad) and a
    tangential accelerometer (m/s^2) at the transmission output."""
    found = []
    for k in range(3):
        modes = [f * (1 - 0.02 * k) for f in MEASURED_HZ]
        angle = curve(RPM, modes)
        found.append(read_results(write_curves(tmp_path / f"td-{k}.h5", [
            station_result("enc_out", "transmission_output", "rad", angle),
            station_result("acc_out", "transmission_output", "m/s^2",
                           RADIUS * OMEGA**2 * angle, kind="sampled",
                           attributes=accelerometer(radius=RADIUS)),
            station_result("enc_in", "input", "rad", angle / 2),
        ])))  # fmt: skip
    return found


def test_family_one_trace_per_run_in_distinct_colours(runs):
    figure = family(runs, "transmission_output", Scale("log"))
    panels = _by_axis(figure)
    assert len(panels) == 2  # rad and m/s^2 apart
    run_colours = Palette(["run 0", "run 1", "run 2"])
    for traces in panels.values():
        assert [t.name.split(":")[0] for t in traces] == ["td-0", "td-1", "td-2"]
        channel = {t.name.split(": ")[1] for t in traces}
        assert len(channel) == 1  # one curve per run in each panel
        quantity, unit = ("angle", "rad") if channel == {"enc_out"} else ("acceleration", "m/s^2")
        assert _axis(figure, traces[0]).title.text == f"overall RMS {quantity} ({unit})"
        # one colour per run, the same in every panel, no two runs alike
        colours = [t.line.color for t in traces]
        assert colours == [run_colours[f"run {k}"] for k in range(3)]
        assert len(set(colours)) == 3
    for run, trace in zip(runs, next(iter(panels.values())), strict=True):
        np.testing.assert_allclose(trace.y, run.stations["enc_out"].rms)
    assert [a.text for a in figure.layout.annotations] == [
        "overall RMS angle (rad)",
        "overall RMS acceleration (m/s^2)",
    ]
    assert "over 3 runs" in figure.layout.title.text


def test_family_of_a_station_in_one_run_only(runs, tmp_path):
    other = read_results(write_curves(tmp_path / "other.h5", [
        station_result("enc_shaft", "drive_shaft", "rad", curve(RPM, MEASURED_HZ))
    ]))  # fmt: skip
    figure = family([*runs[:2], other], "drive_shaft", Scale("log"))
    assert [t.name for t in figure.data] == ["other: enc_shaft"]


def test_speed_profile_shades_each_sweep():
    t = np.linspace(0.0, 22.0, 221)
    rpm = np.interp(t, [0, 10, 12, 22], [1000, 3000, 3000, 1000])
    sweeps = (Sweep(0, "up", 0.0, 10.0, 1000.0, 3000.0), Sweep(1, "down", 12.0, 22.0, 3000.0,
                                                                1000.0))  # fmt: skip
    results = ResultsFile(Path("run.h5"), 2.0, {}, {}, sweeps=sweeps, reference="enc_input",
                          speed_t=t, speed_rpm=rpm)  # fmt: skip
    figure = speed_profile(results)
    (trace,) = figure.data
    np.testing.assert_array_equal(trace.x, t)
    np.testing.assert_array_equal(trace.y, rpm)
    assert "enc_input" in trace.name
    assert [(s.x0, s.x1) for s in figure.layout.shapes] == [(0.0, 10.0), (12.0, 22.0)]
    assert [a.text for a in figure.layout.annotations] == ["sweep 1 (up)", "sweep 2 (down)"]
    assert figure.layout.xaxis.title.text == "time (s)"
    assert figure.layout.yaxis.title.text == RPM_TITLE
    # one trace, named in the title: no legend
    assert figure.layout.showlegend is False
    assert "(enc_input)" in figure.layout.title.text
