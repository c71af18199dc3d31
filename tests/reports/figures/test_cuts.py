"""Order cuts: Bode (magnitude and phase in degrees, one trace each per order and sweep,
coast-downs dashed; the phase unwrapped where it turns at most MAX_BODE_TURNS, wrapped and drawn
as points where it drifts from block to block) and Nyquist on a single-degree-of-freedom cut
with known answers (noise spikes weaker than NYQUIST_MIN_SHARE draw no panel)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from torsionlab.processing.peaks import Resonance
from torsionlab.processing.results import OrderCut, StationCurve, SweepCurves
from torsionlab.processing.sweeps import Sweep
from torsionlab.reports.figures.cuts import (
    MAX_BODE_TURNS,
    MAX_PHASE_TURNS,
    NYQUIST_MIN_SHARE,
    NYQUIST_SPAN,
    bode,
    bode_phase,
    nyquist,
    nyquist_resonances,
    phase_turns,
)
from torsionlab.reports.figures.style import Scale

UP = Sweep(0, "up", 0.0, 20.0, 1000.0, 3000.0)
DOWN = Sweep(1, "down", 25.0, 45.0, 3000.0, 1000.0)


def _ramp(rpm: np.ndarray, order: float) -> np.ndarray:
    """A phase falling over the 2000-rpm sweep by 0.76 turn (order 2) or 1.53 turns (order 4),
    rad (unwrapped): stored wrapped it jumps, and it turns less than MAX_BODE_TURNS."""
    return -0.0012 * order * (rpm - 1000.0)


def _cut(order: float, sweep: Sweep) -> OrderCut:
    t = np.linspace(sweep.t_start, sweep.t_stop, 201)
    rpm = np.interp(t, [sweep.t_start, sweep.t_stop], [sweep.rpm_start, sweep.rpm_stop])
    wrapped = np.angle(np.exp(1j * _ramp(rpm, order)))  # as stored: in (-pi, pi]
    return OrderCut(order, t, rpm, 1e-4 * order * (1 + rpm / 3000), wrapped)


def _station(*, sweeps: bool = True) -> StationCurve:
    orders = (2.0, 4.0)
    whole = {o: _cut(o, UP) for o in orders}
    per_sweep = tuple(SweepCurves(s, None, cuts={o: _cut(o, s) for o in orders})
                      for s in (UP, DOWN))  # fmt: skip
    rpm = np.arange(1000.0, 3000.0, 25.0)
    return StationCurve("enc_out", "transmission_output", "torsional", "rad", rpm,
                        np.ones(rpm.size), [], cuts=whole,
                        sweeps=per_sweep if sweeps else ())  # fmt: skip


def _rows(figure):
    """(magnitude traces, phase traces): those on the upper and the lower axis."""
    return ([t for t in figure.data if t.yaxis == "y"],
            [t for t in figure.data if t.yaxis == "y2"])  # fmt: skip


@pytest.mark.parametrize("kind", ["log", "db"])
def test_bode_one_magnitude_and_one_phase_trace_per_order_and_sweep(kind):
    curve = _station()
    scale = Scale(kind, reference=1e-5)
    figure = bode(curve, scale)
    magnitude, phase = _rows(figure)
    expected = [f"order {o:g}, sweep {s.index + 1} ({s.direction})"
                for s in (UP, DOWN) for o in (2.0, 4.0)]  # fmt: skip
    assert [t.name for t in magnitude] == [t.name for t in phase] == expected
    for trace, sweep_curves_cut in zip(magnitude, _cuts(curve), strict=True):
        np.testing.assert_allclose(trace.y, scale.values(sweep_curves_cut.magnitude))
    # coast-downs dashed, run-ups solid; an order keeps its colour in every sweep
    for traces in (magnitude, phase):
        assert [t.line.dash for t in traces] == ["solid", "solid", "dash", "dash"]
        assert traces[0].line.color == traces[2].line.color != traces[1].line.color
    assert figure.layout.yaxis.title.text == scale.axis_title("order RMS", "rad")
    assert figure.layout.yaxis2.title.text == "phase (deg)"
    assert figure.layout.xaxis2.title.text == "input speed (rpm)"


def _cuts(curve: StationCurve) -> list[OrderCut]:
    return [cut for sw in curve.sweeps for cut in sw.cuts.values()]


def test_bode_phase_is_unwrapped_in_degrees():
    curve = _station()
    figure = bode(curve, Scale("log"))
    _, phase = _rows(figure)
    for trace, cut in zip(phase, _cuts(curve), strict=True):
        assert np.ptp(cut.phase) > 6.0 and np.abs(np.diff(cut.phase)).max() > np.pi  # wraps
        assert np.ptp(_ramp(cut.rpm, cut.order)) < MAX_BODE_TURNS * 2 * np.pi
        assert trace.mode == "lines"
        drawn = np.asarray(trace.y)
        assert np.abs(np.diff(drawn)).max() < 90.0  # continuous: no 360-degree jumps
        # the ramp itself, from the first block's phase on (whole turns apart at most)
        turns = (drawn - np.degrees(_ramp(cut.rpm, cut.order))) / 360.0
        np.testing.assert_allclose(turns, np.round(turns[0]), atol=1e-9)
        assert -180.0 < drawn[0] <= 180.0
    assert "drifts" not in figure.layout.title.text


def test_bode_of_a_run_without_sweeps_draws_the_whole_cuts():
    magnitude, phase = _rows(bode(_station(sweeps=False), Scale("linear")))
    assert [t.name for t in magnitude] == [t.name for t in phase] == ["order 2", "order 4"]
    assert {t.line.dash for t in magnitude} == {"solid"}


def _drifting(order: float, sweep: Sweep) -> OrderCut:
    """A cut whose phase advances by 0.6 turn from each block to the next (an order not held
    to an angle: no unwrapping can follow it)."""
    held = _cut(order, sweep)
    advance = 0.1 + 2 * np.pi * 0.6 * np.arange(held.rpm.size)
    return replace(held, phase=np.angle(np.exp(1j * advance)))


def test_a_drifting_phase_is_wrapped_and_drawn_as_points():
    drifting = _drifting(2.0, UP)
    # unwrapped, 0.6 turn a block reads as 0.4 turn back: 80 turns over the sweep
    assert np.ptp(np.unwrap(drifting.phase)) / (2 * np.pi) == pytest.approx(0.4 * 200)
    degrees, held = bode_phase(drifting)
    assert not held
    np.testing.assert_allclose(degrees, np.degrees(drifting.phase), atol=1e-9)
    assert np.all((degrees > -180.0) & (degrees <= 180.0))
    # in the figure: the drifting order as points, the held one a line; the title says why
    curve = replace(_station(sweeps=False), cuts={2.0: drifting, 4.0: _cut(4.0, UP)})
    figure = bode(curve, Scale("log"))
    magnitude, phase = _rows(figure)
    assert [t.name for t in phase] == ["order 2", "order 4"]
    assert [t.mode for t in phase] == ["markers", "lines"]
    assert [t.mode for t in magnitude] == ["lines", "lines"]
    np.testing.assert_allclose(phase[0].y, degrees)
    assert "the phase drifts from block to block" in figure.layout.title.text
    # a run whose every cut holds its phase says nothing of it
    assert "drifts" not in bode(_station(sweeps=False), Scale("log")).layout.title.text


@pytest.mark.parametrize(("turns", "held"), [(0.5, True), (1.9, True), (2.1, False)])
def test_the_phase_is_unwrapped_up_to_max_bode_turns(turns, held):
    rpm = np.linspace(1000.0, 3000.0, 201)
    falling = -2 * np.pi * turns * (rpm - 1000.0) / 2000.0 + 1.0
    cut = OrderCut(2.0, np.linspace(0.0, 20.0, rpm.size), rpm, np.ones(rpm.size),
                   np.angle(np.exp(1j * falling)))  # fmt: skip
    degrees, unwrapped = bode_phase(cut)
    assert MAX_BODE_TURNS == 2.0 and unwrapped is held
    expected = falling if held else np.angle(np.exp(1j * falling))
    np.testing.assert_allclose(degrees, np.degrees(expected), atol=1e-9)


FN_HZ = 50.0
ORDER = 2.0
PEAK_RPM = 60 * FN_HZ / ORDER + 2.3  # between two blocks, as a refined peak is


def _sdof(zeta: float, damping: float | None = None, *, peaks=None) -> StationCurve:
    """The order-2 cut of one mode at FN_HZ (damping ratio ``zeta``): magnitude and phase of
    H = 1 / (1 - r^2 + 2 i zeta r), r = f / fn, f = order rpm / 60; the resonance with the
    damping ratio ``damping`` estimated."""
    rpm = np.arange(1000.0, 2000.0, 5.0)[::-1]  # a coast-down: blocks in falling speed
    r = ORDER * rpm / 60 / FN_HZ
    h = 1e-3 / (1 - r**2 + 2j * zeta * r)
    peak = Resonance(PEAK_RPM, ORDER * PEAK_RPM / 60, float(np.abs(h).max()), 1.0, damping)
    return StationCurve("enc_out", "transmission_output", "torsional", "rad", rpm, np.abs(h),
                        [], order=ORDER, order_rpm=rpm, order_magnitude=np.abs(h),
                        order_phase=np.angle(h),
                        order_peaks=[peak] if peaks is None else peaks)  # fmt: skip


def _points(figure):
    (trace,) = [t for t in figure.data if t.mode == "lines+markers"]
    return trace, np.asarray(trace.x) + 1j * np.asarray(trace.y)


@pytest.mark.parametrize(
    ("zeta", "damping", "span"),
    [(0.05, 0.05, 0.15), (0.01, 0.01, NYQUIST_SPAN), (0.01, None, NYQUIST_SPAN)],
    ids=["3 zeta", "NYQUIST_SPAN", "damping not estimated"],
)
def test_nyquist_of_a_single_mode(zeta, damping, span):
    """Half-width of the span: 3 zeta where that is wider than NYQUIST_SPAN."""
    curve = _sdof(zeta, damping)
    figure = nyquist(curve)
    trace, z = _points(figure)
    rpm = curve.order_rpm
    inside = np.abs(rpm - PEAK_RPM) <= span * PEAK_RPM
    order = np.argsort(rpm[inside])  # drawn along rising speed
    expected = (curve.order_magnitude * np.exp(1j * curve.order_phase))[inside][order]
    np.testing.assert_allclose(z, expected, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(trace.marker.color, rpm[inside][order])
    # the complex amplitude itself: 1e-3 H
    r = ORDER * rpm[inside][order] / 60 / FN_HZ
    np.testing.assert_allclose(z, 1e-3 / (1 - r**2 + 2j * zeta * r), rtol=1e-12)
    # the marked point: the block nearest the peak's speed
    (mark,) = [t for t in figure.data if t.name == "resonance"]
    nearest = np.argmin(np.abs(rpm - PEAK_RPM))
    assert rpm[nearest] == 1500.0
    assert mark.x[0] + 1j * mark.y[0] == pytest.approx(
        curve.order_magnitude[nearest] * np.exp(1j * curve.order_phase[nearest])
    )
    # equal scales, units on both axes
    assert figure.layout.yaxis.scaleanchor == "x" and figure.layout.yaxis.scaleratio == 1
    assert figure.layout.xaxis.title.text == "real (rad)"
    assert figure.layout.yaxis.title.text == "imaginary (rad)"
    assert figure.layout.xaxis.exponentformat == figure.layout.yaxis.exponentformat == "power"


def test_the_span_follows_three_damping_ratios():
    wide = _points(nyquist(_sdof(0.05, damping=0.05)))[1]
    narrow = _points(nyquist(_sdof(0.05, damping=None)))[1]
    # +-15 % and +-8 % of 1502.3 rpm in 5-rpm blocks
    assert wide.size == np.sum(np.abs(np.arange(1000.0, 2000.0, 5.0) - PEAK_RPM) <= 0.15 * PEAK_RPM)
    assert narrow.size == np.sum(np.abs(np.arange(1000.0, 2000.0, 5.0) - PEAK_RPM)
                                 <= NYQUIST_SPAN * PEAK_RPM)  # fmt: skip
    assert wide.size > narrow.size


def test_one_panel_per_resonance():
    first = Resonance(1300.0, ORDER * 1300 / 60, 1.0, 1.0, None)
    second = Resonance(1800.0, ORDER * 1800 / 60, 1.0, 1.0, None)
    figure = nyquist(_sdof(0.02, peaks=[first, second]))
    panels = [t for t in figure.data if t.mode == "lines+markers"]
    assert [t.xaxis for t in panels] == ["x", "x2"]
    assert [a.text for a in figure.layout.annotations] == ["43.3 Hz at 1300 rpm",
                                                           "60.0 Hz at 1800 rpm"]  # fmt: skip
    for trace, peak in zip(panels, (first, second), strict=True):
        assert np.abs(np.asarray(trace.marker.color) - peak.rpm).max() <= NYQUIST_SPAN * peak.rpm
    assert figure.layout.yaxis2.scaleanchor == "x2"
    assert sum(bool(t.showlegend) for t in figure.data if t.name == "resonance") == 1


def test_a_resonance_keeps_its_half_turn_unwrapped():
    """A mode turns the phase by half a turn: the Bode phase holds it, unwrapped, even where
    the stored phase wraps through 180 degrees."""
    curve = _sdof(0.01, 0.01)
    stored = np.angle(np.exp(1j * (curve.order_phase - 2.0)))  # from -2 rad down past -pi
    assert np.abs(np.diff(stored)).max() > np.pi  # stored, it jumps by a turn
    cut = OrderCut(ORDER, np.arange(stored.size, dtype=float), curve.order_rpm,
                   curve.order_magnitude, stored)  # fmt: skip
    degrees, held = bode_phase(cut)
    assert held
    # the mode's own phase, from the first block's stored angle on (whole turns apart)
    turns = (degrees - np.degrees(curve.order_phase - 2.0)) / 360.0
    np.testing.assert_allclose(turns, np.round(turns[0]), atol=1e-9)
    assert np.abs(np.diff(degrees)).max() < 90.0
    assert 170.0 < np.ptp(degrees) < 180.0  # a half turn


def test_a_single_mode_turns_the_phase_by_half_a_turn():
    curve = _sdof(0.01, 0.01)
    (peak,) = curve.order_peaks
    # over +-8 % about the mode, the phase of H falls from -0.12 rad to 0.12 rad short of -pi
    r = ORDER * np.array([0.92, 1.08]) * PEAK_RPM / 60 / FN_HZ
    expected = np.ptp(np.unwrap(np.angle(1 / (1 - r**2 + 0.02j * r)))) / (2 * np.pi)
    assert phase_turns(curve, peak) == pytest.approx(expected, abs=0.01)
    assert 0.4 < phase_turns(curve, peak) < 0.5 < MAX_PHASE_TURNS
    assert nyquist_resonances(curve) == [peak]


@pytest.mark.parametrize("why", ["no peak", "at the edge", "no phase", "phase turning"])
def test_no_resonance_no_nyquist(why):
    curve = _sdof(0.02)
    if why == "no peak":
        curve = replace(curve, order_peaks=[])
    elif why == "at the edge":
        curve = replace(curve, order_peaks=[replace(curve.order_peaks[0], at_edge=True)])
    elif why == "no phase":  # results without the phase of the primary cut
        curve = replace(curve, order_phase=np.empty(0))
    else:  # not held to an angle: turns by many turns across the span
        turning = np.angle(np.exp(-0.05j * curve.order_rpm))
        curve = replace(curve, order_phase=turning)
        assert phase_turns(curve, curve.order_peaks[0]) > MAX_PHASE_TURNS
    assert nyquist_resonances(curve) == []
    assert len(nyquist(curve).data) == 0


def test_nyquist_draws_the_most_prominent_resonances_only():
    """Of many resonances, the NYQUIST_PANELS most prominent, in order of speed."""
    from dataclasses import replace

    from torsionlab.reports.figures.cuts import NYQUIST_PANELS, nyquist_resonances

    base = _sdof(0.02).order_peaks[0]
    many = [replace(base, rpm=base.rpm * (1 + 0.001 * k), prominence=float(k)) for k in range(6)]
    kept = nyquist_resonances(_sdof(0.02, peaks=many))
    assert NYQUIST_PANELS == 3
    assert [p.prominence for p in kept] == [3.0, 4.0, 5.0]
    assert [p.rpm for p in kept] == sorted(p.rpm for p in kept)


def test_a_weak_spike_draws_no_nyquist_panel():
    """A resonance less prominent than NYQUIST_MIN_SHARE x the channel's strongest is left out
    (a noise spike of the cut); one just as prominent is kept."""
    (main,) = _sdof(0.02).order_peaks
    strong = replace(main, prominence=1.0)
    weak = Resonance(1300.0, ORDER * 1300 / 60, 0.09, 0.09, None)
    share = Resonance(1800.0, ORDER * 1800 / 60, 0.1, NYQUIST_MIN_SHARE * 1.0, None)
    assert NYQUIST_MIN_SHARE == 0.1
    curve = _sdof(0.02, peaks=[weak, strong, share])
    assert nyquist_resonances(curve) == [strong, share]
    figure = nyquist(curve)
    assert [a.text for a in figure.layout.annotations] == [
        f"{main.frequency_hz:.1f} Hz at {main.rpm:.0f} rpm",
        "60.0 Hz at 1800 rpm",
    ]
    # the weak spike alone is drawn: it is the strongest there is
    assert nyquist_resonances(_sdof(0.02, peaks=[weak])) == [weak]
