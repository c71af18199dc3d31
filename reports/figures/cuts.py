"""Order cuts: magnitude and phase against speed (Bode), and around each resonance (Nyquist).

* :func:`bode` - every tracked order of a channel, in each sweep: RMS magnitude (the report's
  scale) above, phase (degrees, unwrapped along the sweep) below;
* :func:`nyquist` - the primary order's cut around each of its resonances as the complex
  amplitude ``magnitude * exp(i phase)`` (real across, imaginary up, equal scales), the
  blocks coloured by speed and the resonance's block marked: a single mode draws a circle.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from torsionlab.processing.peaks import Resonance
from torsionlab.processing.results import OrderCut, StationCurve
from torsionlab.reports.figures.style import Scale, base_layout

__all__ = [
    "MAX_BODE_TURNS",
    "MAX_PHASE_TURNS",
    "NYQUIST_MIN_SHARE",
    "NYQUIST_PANELS",
    "NYQUIST_SPAN",
    "bode",
    "bode_phase",
    "nyquist",
    "nyquist_resonances",
    "phase_turns",
]

#: Half-width of the speed span drawn around a resonance, relative to its speed (at least
#: three times its damping ratio where estimated).
NYQUIST_SPAN = 0.08

#: Resonances drawn at most (the most prominent).
NYQUIST_PANELS = 3

#: A resonance is drawn only if its prominence is at least this share of the channel's
#: most prominent one (-20 dB): noise spikes of a cut draw no circle.
NYQUIST_MIN_SHARE = 0.1

#: The most turns a Bode phase makes across a sweep and is still unwrapped (each mode turns
#: it by half a turn; more is a phase drifting from block to block).
MAX_BODE_TURNS = 2.0

#: Largest phase turn (turns) across a resonance's span for a Nyquist plot: two close modes
#: turn it by one.
MAX_PHASE_TURNS = 1.25

_ORDER_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


def _cuts_by_sweep(curve: StationCurve) -> list[tuple[str, OrderCut]]:
    """(label, cut) of every order in every sweep; the whole run's cut where the results
    hold no sweeps."""
    if curve.sweeps:
        return [
            (f"order {order:g}, sweep {sw.sweep.index + 1} ({sw.sweep.direction})", cut)
            for sw in curve.sweeps
            for order, cut in sw.cuts.items()
            if cut.rpm.size
        ]
    return [(f"order {order:g}", cut) for order, cut in curve.cuts.items() if cut.rpm.size]


def bode_phase(cut: OrderCut) -> tuple[np.ndarray, bool]:
    """A cut's phase as the Bode plot draws it, degrees, and whether it is held to a fixed
    angle: unwrapped along the sweep when it turns at most :data:`MAX_BODE_TURNS` times over
    it, else wrapped to (-180, 180] (drawn as points: a phase that drifts from block to
    block, see :func:`phase_turns`)."""
    unwrapped = np.unwrap(cut.phase)
    if cut.phase.size < 2 or np.ptp(unwrapped) <= MAX_BODE_TURNS * 2 * np.pi:
        return np.degrees(unwrapped), True
    wrapped = np.degrees(np.angle(np.exp(1j * cut.phase)))
    wrapped[wrapped <= -180.0] += 360.0  # (-180, 180]
    return wrapped, False


def bode(curve: StationCurve, scale: Scale) -> Any:
    """Magnitude and phase of every tracked order of a channel against input speed (the
    phase unwrapped, or wrapped where it drifts: :func:`bode_phase`)."""
    from plotly.subplots import make_subplots

    figure = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.06,
                           row_heights=[0.6, 0.4])  # fmt: skip
    orders = sorted(curve.cuts)
    drifting = False
    for label, cut in _cuts_by_sweep(curve):
        colour = _ORDER_COLOURS[orders.index(cut.order) % len(_ORDER_COLOURS)]
        dash = "dash" if "(down)" in label else "solid"
        style = {"color": colour, "dash": dash, "width": 1.5}
        figure.add_trace(
            {"type": "scatter", "x": cut.rpm, "y": scale.values(cut.magnitude), "name": label,
             "mode": "lines", "line": style, "legendgroup": label},
            row=1, col=1,
        )  # fmt: skip
        phase, held = bode_phase(cut)
        drifting |= not held
        figure.add_trace(
            {"type": "scatter", "x": cut.rpm, "y": phase, "name": label,
             "mode": "lines" if held else "markers", "line": style,
             "marker": {"color": colour, "size": 3}, "legendgroup": label, "showlegend": False},
            row=2, col=1,
        )  # fmt: skip
    figure.update_yaxes(**scale.axis("order RMS", curve.unit), row=1, col=1)
    figure.update_yaxes(title_text="phase (deg)", row=2, col=1)
    figure.update_xaxes(title_text="input speed (rpm)", row=2, col=1)
    figure.update_layout(
        **base_layout(
            f"{curve.name}: order cuts, magnitude and phase (Bode)"
            + ("; the phase drifts from block to block: wrapped, as points" if drifting else ""),
            height=560,
        )
    )
    return figure


def _span(curve: StationCurve, peak: Resonance) -> np.ndarray:
    """The blocks of the primary cut drawn around a resonance (a mask over the blocks)."""
    half = max(NYQUIST_SPAN, 3.0 * (peak.damping_ratio or 0.0)) * peak.rpm
    return np.abs(curve.order_rpm - peak.rpm) <= half


def phase_turns(curve: StationCurve, peak: Resonance) -> float:
    """How far the primary cut's phase turns across the span drawn around ``peak``, in turns
    (360 degrees). A resonance of one mode turns it by half a turn; a phase that turns by
    many is not held to a fixed angle (an order between the order lines of the blocks the
    cut came from) and draws no circle."""
    inside = _span(curve, peak)
    if inside.sum() < 2:
        return 0.0
    order = np.argsort(curve.order_rpm[inside])
    return float(np.ptp(np.unwrap(curve.order_phase[inside][order])) / (2 * np.pi))


def nyquist_resonances(curve: StationCurve) -> list[Resonance]:
    """The primary order cut's resonances a Nyquist plot is drawn for: not at a sweep's
    edge, with a phase stored that turns by at most :data:`MAX_PHASE_TURNS` across the span
    (:func:`phase_turns`), at least :data:`NYQUIST_MIN_SHARE` as prominent as the most
    prominent; the :data:`NYQUIST_PANELS` most prominent of those, by speed."""
    if curve.order_phase.size != curve.order_rpm.size or not curve.order_rpm.size:
        return []
    found = [
        p for p in curve.order_peaks if not p.at_edge and phase_turns(curve, p) <= MAX_PHASE_TURNS
    ]
    top = max((p.prominence for p in found), default=0.0)
    found = [p for p in found if p.prominence >= NYQUIST_MIN_SHARE * top]
    strongest = sorted(found, key=lambda p: p.prominence, reverse=True)[:NYQUIST_PANELS]
    return sorted(strongest, key=lambda p: p.rpm)


def nyquist(curve: StationCurve) -> Any:
    """The primary order's complex amplitude around each of its resonances, one panel each."""
    from plotly.subplots import make_subplots

    found = nyquist_resonances(curve)
    figure = make_subplots(
        rows=1,
        cols=max(len(found), 1),
        subplot_titles=[f"{p.frequency_hz:.1f} Hz at {p.rpm:.0f} rpm" for p in found] or None,
        horizontal_spacing=0.12,
    )
    rpm, magnitude, phase = curve.order_rpm, curve.order_magnitude, curve.order_phase
    drawn = [_span(curve, p) for p in found]
    shown = rpm[np.any(drawn, axis=0)] if drawn else rpm
    colours = {"cmin": float(shown.min()), "cmax": float(shown.max())} if shown.size else {}
    for col, (peak, near) in enumerate(zip(found, drawn, strict=True), start=1):
        inside = np.flatnonzero(near)
        inside = inside[np.argsort(rpm[inside])]
        z = magnitude[inside] * np.exp(1j * phase[inside])
        nearest = int(np.argmin(np.abs(rpm[inside] - peak.rpm))) if inside.size else 0
        figure.add_trace(
            {"type": "scatter", "x": z.real, "y": z.imag, "mode": "lines+markers",
             "name": f"{peak.frequency_hz:.1f} Hz", "line": {"color": "#999999", "width": 1},
             "marker": {"color": rpm[inside], "colorscale": "Viridis", "size": 6,
                        "showscale": col == 1, **colours,
                        "colorbar": {"title": {"text": "input speed (rpm)"}}},
             "text": [f"{r:.0f} rpm" for r in rpm[inside]], "showlegend": False},
            row=1, col=col,
        )  # fmt: skip
        if inside.size:
            figure.add_trace(
                {"type": "scatter", "x": [z.real[nearest]], "y": [z.imag[nearest]],
                 "mode": "markers", "name": "resonance", "showlegend": col == 1,
                 "marker": {"symbol": "x", "size": 12, "color": "#d62728"}},
                row=1, col=col,
            )  # fmt: skip
        axis = "" if col == 1 else str(col)
        figure.update_xaxes(title_text=f"real ({curve.unit})", exponentformat="power",
                            row=1, col=col)  # fmt: skip
        figure.update_yaxes(title_text=f"imaginary ({curve.unit})", row=1, col=col,
                            scaleanchor=f"x{axis}", scaleratio=1,
                            exponentformat="power")  # fmt: skip
    figure.update_layout(
        **base_layout(
            f"{curve.name}: order {curve.order:g} around each resonance (Nyquist)",
            height=480,
            panel_titles=True,
        )
    )
    figure.update_layout(legend={"orientation": "h", "y": -0.2})
    return figure
