"""The notebook's figures: each ``Plots`` method draws the figure the report draws (the
functions of reports/figures with the same inputs), names what it cannot find, keeps its
model and palette on another scale; ``Results`` is a results file with ``plot``."""

from __future__ import annotations

from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from torsionlab.errors import TorsionlabError
from torsionlab.model.description import Driveline, load_driveline
from torsionlab.model.modal import campbell, excitation_orders, modes
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.results import (
    OrderCut,
    ResultsFile,
    StationCurve,
    SteadyResult,
    SweepCurves,
)
from torsionlab.processing.rpmbins import RpmMapResult
from torsionlab.processing.spectra import Line, SteadySegment
from torsionlab.processing.sweeps import Sweep
from torsionlab.reports.compare import compare
from torsionlab.reports.figures import curves, cuts, maps, spectra
from torsionlab.reports.figures.style import Palette, Scale
from torsionlab.reports.plots import Plots, Results, speed_range

RPM = np.arange(1000.0, 3000.0, 10.0)
SWEEP = Sweep(0, "up", 0.0, 20.0, 1000.0, 3000.0)
ORDERS = np.arange(0.0, 8.0 + 1e-9, 0.25)


def _sdof(rpm: np.ndarray, fn_hz: float, order: float = 2.0) -> np.ndarray:
    r = order * rpm / 60 / fn_hz
    return 1e-3 / (1 - r**2 + 0.04j * r)


def _curve(name: str, station: str, kind: str, unit: str, scale: float = 1.0,
           *, with_map: bool = True) -> StationCurve:  # fmt: skip
    h = scale * _sdof(RPM, 55.0)
    t = np.linspace(SWEEP.t_start, SWEEP.t_stop, RPM.size)
    cut = OrderCut(2.0, t, RPM, np.abs(h), np.angle(h))
    peak = Resonance(1650.0, 55.0, float(np.abs(h).max()), 1.0, 0.02)
    magnitude = np.full((RPM.size, ORDERS.size), 1e-6 * scale)
    magnitude[:, ORDERS == 2.0] = np.abs(h)[:, None]
    found = RpmMapResult(RPM, ORDERS, magnitude, np.ones(RPM.size, int), 10.0)
    return StationCurve(
        name, station, kind, unit, RPM, np.abs(h), [peak], quantity="angle" if unit == "rad"
        else "acceleration", order_rpm=RPM, order_magnitude=np.abs(h),
        order_phase=np.angle(h), order_peaks=[peak], cuts={2.0: cut},
        order_map=found if with_map else None,
        sweeps=(SweepCurves(SWEEP, None, [peak], {2.0: cut}, {2.0: [peak]}),),
    )  # fmt: skip


def _steady() -> SteadyResult:
    f = np.arange(0.0, 300.0, 0.5)
    amplitude = np.full(f.size, 1e-9)
    amplitude[f == 50.0] = 1e-4
    return SteadyResult(SteadySegment(5.0, 10.0, 1500.0), [Line("order 2", 50.0)],
                        {"enc_out": (f, amplitude)}, {"enc_out": "rad"})  # fmt: skip


@pytest.fixture(scope="module")
def measured() -> ResultsFile:
    stations = {
        "enc_out": _curve("enc_out", "transmission_output", "torsional", "rad"),
        "acc_out": _curve("acc_out", "transmission_output", "sampled", "m/s^2", 30.0,
                          with_map=False),
        "enc_in": _curve("enc_in", "input", "torsional", "rad", 0.5),
    }  # fmt: skip
    t = np.linspace(0.0, 20.0, 201)
    return ResultsFile(Path("bench/results.h5"), 2.0, stations, {"source": "run.h5"},
                       sweeps=(SWEEP,), reference="enc_in", speed_t=t,
                       speed_rpm=1000.0 + 100.0 * t, steady=(_steady(),))  # fmt: skip


@pytest.fixture(scope="module")
def simulated() -> ResultsFile:
    stations = {s: _curve(s, s, "simulated", "rad", 1.1) for s in ("transmission_output", "input")}
    return ResultsFile(Path("model/simulated.h5"), 2.0, stations, {})


@pytest.fixture(scope="module")
def driveline() -> Driveline:
    return load_driveline("paper-2020")


def _palette(results: ResultsFile) -> Palette:
    return Palette(sorted({c.station for c in results.stations.values()}))


def _same(a, b) -> None:
    assert a.to_json() == b.to_json()


def test_the_figures_without_a_model_are_the_reports(measured, simulated):
    plots = Plots(measured)
    scale = Scale("log")
    enc = measured.stations["enc_out"]
    found = enc.order_map
    _same(plots.speed(), curves.speed_profile(measured))
    _same(plots.rms(), curves.measured_rms(measured, scale, _palette(measured)))
    _same(plots.overlay(simulated),
          curves.overlay(compare(measured, simulated), scale, _palette(measured)))  # fmt: skip
    _same(Plots(simulated).model_rms(),
          curves.model_rms(simulated, scale, _palette(simulated)))  # fmt: skip
    _same(plots.family([simulated], "input"), curves.family([measured, simulated], "input", scale))
    tracked = {"order 2 (tracked)": 2.0}
    _same(plots.order_map("enc_out"), maps.order_map(found, "enc_out", "rad", scale,
                                                     orders=tracked))  # fmt: skip
    _same(
        plots.frequency_map("enc_out"),
        maps.frequency_map(found.to_frequency(), "enc_out", "rad", scale, orders=tracked),
    )
    _same(plots.waterfall("enc_out"),
          maps.waterfall(found, "enc_out", "rad", scale, orders=tracked))  # fmt: skip
    _same(plots.bode("enc_out"), cuts.bode(enc, scale))
    _same(plots.nyquist("enc_out"), cuts.nyquist(enc))
    stations = {c.name: c.station for c in measured.stations.values()}
    _same(plots.spectrum(0), spectra.spectrum(measured.steady[0], "Spectra at 1500 rpm "
          "(counterpart of the paper's Fig. 6)", scale, _palette(measured), stations))  # fmt: skip
    assert plots.natural_hz() == [] and plots.lines("enc_out") == tracked


def test_the_figures_with_a_model_draw_its_orders_and_modes(measured, driveline):
    plots = Plots(measured, model=driveline)
    scale = Scale("log")
    found = measured.stations["enc_out"].order_map
    natural = [m.frequency_hz for m in modes(driveline) if m.frequency_hz > 0]
    lines = {"order 2 (tracked)": 2.0,
             **{k: v for k, v in excitation_orders(driveline).items() if v != 2.0}}  # fmt: skip
    assert plots.lines("enc_out") == lines and len(lines) > 1
    assert plots.natural_hz() == natural
    _same(plots.order_map("enc_out"), maps.order_map(found, "enc_out", "rad", scale,
                                                     orders=lines, natural_hz=natural))  # fmt: skip
    _same(
        plots.frequency_map("enc_out"),
        maps.frequency_map(
            found.to_frequency(), "enc_out", "rad", scale, orders=lines, natural_hz=natural
        ),
    )
    span = speed_range(measured)
    assert span == (RPM.min(), RPM.max())
    with_modes = [m for m in modes(driveline) if m.frequency_hz > 0]
    model_only = maps.campbell(excitation_orders(driveline), natural,
                               campbell(driveline, with_modes, rpm_range=span), span)  # fmt: skip
    _same(plots.campbell(measured=False), model_only)
    # this file's resonances over it: all three channels peak at 1650 rpm, 55 Hz (marked once)
    _same(
        plots.campbell(),
        maps.campbell(
            excitation_orders(driveline),
            natural,
            campbell(driveline, with_modes, rpm_range=span),
            span,
            measured=[(1650, 55.0)],
        ),
    )


def test_the_model_as_a_name_or_a_description(measured, driveline):
    by_name = Plots(measured, model="paper-2020")
    assert isinstance(by_name.model, Driveline) and by_name.model == driveline
    assert Plots(measured, model=driveline).model is driveline
    # a method's own model= is the same figure as the Plots' model
    _same(Plots(measured).order_map("enc_out", model="paper-2020"),
          Plots(measured, model=driveline).order_map("enc_out"))  # fmt: skip
    _same(Plots(measured).campbell(model=driveline), by_name.campbell())
    assert Plots(measured).natural_hz("paper-2020") == by_name.natural_hz()


def test_the_campbell_diagram_marks_the_resonances_not_at_an_edge(measured, driveline):
    """Every channel's RMS-curve peaks, each (rpm, Hz) once, those at a sweep's edge left out."""
    enc = measured.stations["enc_out"]
    (peak,) = enc.peaks
    second = replace(peak, rpm=2210.4, frequency_hz=73.68)
    edge = replace(peak, rpm=2990.0, frequency_hz=99.7, at_edge=True)
    stations = {**measured.stations, "enc_out": replace(enc, peaks=[peak, second, edge])}
    figure = Plots(replace(measured, stations=stations), model=driveline).campbell()
    (marks,) = [t for t in figure.data if t.name == "measured resonances"]
    assert list(zip(marks.x, marks.y, strict=True)) == [(1650, 55.0), (2210, 73.7)]
    assert marks.mode == "markers"


def test_a_campbell_diagram_needs_a_model(measured):
    with pytest.raises(TorsionlabError, match="needs a model"):
        Plots(measured).campbell()


@pytest.mark.parametrize("method", ["order_map", "frequency_map", "waterfall", "bode", "nyquist",
                                    "lines"])  # fmt: skip
def test_an_unknown_channel_is_named_with_the_known_ones(measured, method):
    with pytest.raises(TorsionlabError) as caught:
        getattr(Plots(measured), method)("enc_nowhere")
    text = str(caught.value)
    assert "'enc_nowhere'" in text
    assert all(name in text for name in measured.stations), text
    assert caught.value.where == "bench/results.h5"


@pytest.mark.parametrize("method", ["order_map", "frequency_map", "waterfall"])
def test_a_channel_without_a_map_is_named(measured, method):
    with pytest.raises(TorsionlabError, match="'acc_out' has no rpm-order map") as caught:
        getattr(Plots(measured), method)("acc_out")
    assert caught.value.where == "bench/results.h5"


@pytest.mark.parametrize("k", [1, -1, 7])
def test_a_steady_stretch_out_of_range_is_refused(measured, k):
    with pytest.raises(TorsionlabError, match=rf"no steady stretch {k} \(the results hold 1\)"):
        Plots(measured).spectrum(k)


def test_with_scale_keeps_the_model_and_the_colours(measured, driveline):
    plots = Plots(measured, model=driveline)
    plots.palette["a station only this notebook drew"]
    db = plots.with_scale("db", 1e-3)
    assert db.scale == Scale("db", 1e-3) and plots.scale == Scale("log")
    assert db.model is driveline and db.palette is plots.palette and db.results is measured
    assert db.rms().layout.yaxis.title.text == "overall RMS angle (dB re 0.001 rad)"
    assert plots.rms().layout.yaxis.title.text == "overall RMS angle (rad)"
    _same(db.bode("enc_out"), cuts.bode(measured.stations["enc_out"], Scale("db", 1e-3)))
    with pytest.raises(ValueError, match="scale must be one of"):
        plots.with_scale("decibel")


def test_results_of_keeps_every_field(measured):
    results = Results.of(measured)
    assert isinstance(results, ResultsFile)
    for field in fields(ResultsFile):
        assert getattr(results, field.name) is getattr(measured, field.name), field.name
    plots = results.plot
    assert isinstance(plots, Plots) and plots.results is results
    assert plots.scale == Scale("log") and plots.model is None
    assert "results.h5" in repr(plots) and "order_map" in repr(plots)


def test_natural_frequencies_follow_the_model_asked_for(measured):
    """A model given per call is the one drawn (no stale cache), the construction's is kept."""
    from dataclasses import replace

    paper = load_driveline("paper-2020")
    plots = Plots(measured, model=paper)
    for factor in (0.5, 0.8, 1.3, 2.0):
        variant = replace(paper, shafts=tuple(replace(s, stiffness=s.stiffness * factor)
                                              for s in paper.shafts))  # fmt: skip
        expected = [m.frequency_hz for m in modes(variant) if m.frequency_hz > 0]
        assert plots.natural_hz(variant) == pytest.approx(expected)
    own = [m.frequency_hz for m in modes(paper) if m.frequency_hz > 0]
    assert plots.natural_hz() == pytest.approx(own)
