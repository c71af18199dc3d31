"""Amplitude against speed: RMS curves per station, measured and model, and the input speed.

Each function returns a Plotly figure with its title, axis titles with units and one panel
per quantity (never two units on one axis). "Overall RMS" is the RMS of the whole signal in
each speed bin (every order and what is not an order), as ``process`` computes it; the
resonances marked on it take their frequencies from the primary order (``order x rpm / 60``):

* :func:`measured_rms` - every measured channel's RMS against input speed (the paper's Fig. 10);
* :func:`overlay` - one panel per compared station, measured solid and model dashed in the
  station's colour, matched resonances marked (Fig. 11);
* :func:`model_rms` - the model's RMS of one quantity at every station (Fig. 7);
* :func:`family` - one station's curves over several runs, e.g. torque fluctuations
  (Figs. 12-13);
* :func:`speed_profile` - the input speed against time with the sweeps marked.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from torsionlab.processing.results import ResultsFile, StationCurve
from torsionlab.reports.compare import Comparison
from torsionlab.reports.figures.style import Palette, Scale, base_layout, quantity_title

__all__ = ["family", "measured_rms", "model_rms", "overlay", "speed_profile"]

RPM_TITLE = "input speed (rpm)"

#: Line styles of a station's second, third ... channel of one unit within a panel.
_DASHES = ("solid", "dot", "dashdot", "longdash")


def _panels(titles: Sequence[str], *, shared_x: bool = True) -> Any:
    from plotly.subplots import make_subplots

    rows = max(len(titles), 1)
    return make_subplots(
        rows=rows,
        cols=1,
        shared_xaxes=shared_x,
        subplot_titles=list(titles) or None,
        vertical_spacing=min(0.12, 0.35 / rows),
    )


def _curve_trace(
    curve: StationCurve, scale: Scale, *, name: str, colour: str, dash: str = "solid", **extra: Any
) -> Any:
    import plotly.graph_objects as go

    return go.Scatter(
        x=curve.rpm,
        y=scale.values(curve.rms),
        mode="lines",
        name=name,
        line={"color": colour, "dash": dash, "width": 2},
        hovertemplate=f"%{{x:.0f}} rpm<br>%{{y:.4g}} {scale.unit_text(curve.unit)}<extra>{name}"
        "</extra>",
        **extra,
    )


def _amplitude_axes(figure: Any, row: int, what: str, unit: str, scale: Scale) -> None:
    figure.update_yaxes(**scale.axis(what, unit), row=row, col=1)


def _headroom(figure: Any, row: int, shown: Sequence[StationCurve], scale: Scale) -> None:
    """Room above and below a log panel's curves for the resonances' labels (a third of a
    decade each side)."""
    if scale.kind != "log":
        return
    values = np.concatenate([c.rms[np.isfinite(c.rms) & (c.rms > 0)] for c in shown])
    if values.size:
        low, high = np.log10(values.min()), np.log10(values.max())
        figure.update_yaxes(range=[low - 0.35, high + 0.35], row=row, col=1)


def _by_unit(curves: Sequence[StationCurve]) -> dict[tuple[str, str], list[StationCurve]]:
    """Curves grouped by (quantity, unit), in the order first seen."""
    groups: dict[tuple[str, str], list[StationCurve]] = {}
    for curve in curves:
        groups.setdefault((curve.quantity, curve.unit), []).append(curve)
    return groups


def measured_rms(measured: ResultsFile, scale: Scale, palette: Palette) -> Any:
    """Every measured channel's RMS against input speed, one panel per quantity and unit,
    each channel in its station's colour (the paper's Fig. 10)."""
    groups = _by_unit(sorted(measured.stations.values(), key=lambda c: (c.station, c.name)))
    titles = [f"overall RMS {quantity_title(q)} ({u})" for q, u in groups]
    figure = _panels(titles)
    for row, ((quantity, unit), curves) in enumerate(groups.items(), start=1):
        seen: dict[str, int] = {}
        for curve in curves:
            k = seen[curve.station] = seen.get(curve.station, -1) + 1
            trace = _curve_trace(
                curve,
                scale,
                name=f"{curve.name} ({curve.station})",
                colour=palette[curve.station],
                dash=_DASHES[k % len(_DASHES)],
            )
            figure.add_trace(trace, row=row, col=1)
        _amplitude_axes(figure, row, f"overall RMS {quantity_title(quantity)}", unit, scale)
    figure.update_xaxes(title_text=RPM_TITLE, row=len(groups), col=1)
    figure.update_layout(
        **base_layout(
            "Measured overall RMS against input speed, every channel (counterpart of the paper's "
            "Fig. 10)",
            rows=len(groups),
            panel_titles=True,
        )
    )
    return figure


def _peak_markers(curve: StationCurve, scale: Scale, colour: str, name: str, symbol: str,
                  below: bool) -> Any:  # fmt: skip
    """A curve's resonances (not at a sweep's edge) marked and labelled with their
    frequencies, the labels above the markers or, with ``below``, under them (a measured and
    a model resonance close together keep their labels apart)."""
    import plotly.graph_objects as go

    peaks = [p for p in curve.peaks if not p.at_edge]
    return go.Scatter(
        x=[p.rpm for p in peaks],
        y=scale.values([p.amplitude for p in peaks]),
        mode="markers+text",
        text=[f"{p.frequency_hz:.1f} Hz" for p in peaks],
        textposition="bottom center" if below else "top center",
        textfont={"size": 10, "color": colour},
        marker={"color": colour, "symbol": symbol, "size": 9, "line": {"width": 1}},
        name=name,
        showlegend=False,
        legendgroup=name,
        hovertemplate="%{x:.0f} rpm, %{text}<extra>" + name + "</extra>",
    )


def _marker_key(name: str, symbol: str) -> Any:
    """A legend entry (grey, no data) saying what a marker symbol stands for."""
    import plotly.graph_objects as go

    return go.Scatter(x=[None], y=[None], mode="markers", name=name, legendgroup=name,
                      marker={"color": "#666666", "symbol": symbol, "size": 9})  # fmt: skip


def overlay(comparison: Comparison, scale: Scale, palette: Palette) -> Any:
    """One panel per compared curve pair: the measured RMS (solid) and the model's (dashed)
    in the station's colour, their resonances marked with their frequencies (the paper's
    Fig. 11)."""
    pairs = sorted(comparison.pairs, key=lambda p: (p.station, p.measured.name))
    titles = [
        f"{p.station}: {p.measured.name} and model {p.simulated.name} "
        f"(overall RMS {quantity_title(p.quantity)})"
        for p in pairs
    ]
    figure = _panels(titles)
    for row, pair in enumerate(pairs, start=1):
        colour = palette[pair.station]
        m, s = pair.measured, pair.simulated
        figure.add_trace(
            _curve_trace(m, scale, name=f"{m.name} measured", colour=colour), row=row, col=1
        )
        figure.add_trace(
            _curve_trace(s, scale, name=f"{pair.station} model", colour=colour, dash="dash"),
            row=row,
            col=1,
        )
        for curve, label, symbol in ((m, "measured", "circle"), (s, "model", "diamond-open")):
            markers = _peak_markers(curve, scale, colour, f"{label} resonances", symbol,
                                    below=label == "model")  # fmt: skip
            figure.add_trace(markers, row=row, col=1)
        _amplitude_axes(
            figure, row, f"overall RMS {quantity_title(pair.quantity)}", pair.unit, scale
        )
        _headroom(figure, row, [m, s], scale)
    for label, symbol in (("measured resonances", "circle"), ("model resonances", "diamond-open")):
        figure.add_trace(_marker_key(label, symbol), row=1, col=1)
    figure.update_xaxes(title_text=RPM_TITLE, row=len(pairs), col=1)
    figure.update_layout(
        **base_layout(
            "Measured (solid) and model (dashed) overall RMS against input speed per station "
            "(counterpart of the paper's Fig. 11)",
            rows=len(pairs),
            panel_titles=True,
        )
    )
    return figure


def model_rms(
    simulated: ResultsFile, scale: Scale, palette: Palette, *, quantity: str = "angle"
) -> Any:
    """The model's RMS of ``quantity`` at every station against input speed (the paper's
    Fig. 7 shows the rear axle's input end)."""
    import plotly.graph_objects as go

    curves = sorted(
        (c for c in simulated.stations.values() if c.quantity == quantity), key=lambda c: c.station
    )
    figure = go.Figure()
    for curve in curves:
        figure.add_trace(
            _curve_trace(curve, scale, name=curve.station, colour=palette[curve.station])
        )
    unit = curves[0].unit if curves else ""
    figure.update_layout(
        **base_layout(
            f"Model overall RMS {quantity_title(quantity)} against input speed, every station "
            "(counterpart of the paper's Fig. 7)"
        ),
        xaxis_title=RPM_TITLE,
    )
    figure.update_yaxes(**scale.axis(f"overall RMS {quantity_title(quantity)}", unit))
    return figure


def family(runs: Sequence[ResultsFile], station: str, scale: Scale) -> Any:
    """One station's RMS curves in every run (e.g. at other torque fluctuations), one panel
    per quantity, one colour per run (distinct: the runs' order need not be a parameter's)
    (the paper's Figs. 12-13)."""
    curves = [(k, c) for k, run in enumerate(runs) for c in run.stations.values()]
    groups = _by_unit([c for _, c in curves if c.station == station])
    colours = Palette([f"run {k}" for k in range(len(runs))])
    figure = _panels([f"overall RMS {quantity_title(q)} ({u})" for q, u in groups])
    for row, ((quantity, unit), members) in enumerate(groups.items(), start=1):
        for k, curve in curves:
            if any(curve is member for member in members):  # identity: == compares arrays
                name = f"{runs[k].path.stem}: {curve.name}"
                trace = _curve_trace(curve, scale, name=name, colour=colours[f"run {k}"])
                figure.add_trace(trace, row, 1)
        _amplitude_axes(figure, row, f"overall RMS {quantity_title(quantity)}", unit, scale)
    figure.update_xaxes(title_text=RPM_TITLE, row=len(groups), col=1)
    figure.update_layout(
        **base_layout(
            f"{station} over {len(runs)} runs (counterpart of the paper's Figs. 12-13)",
            rows=len(groups),
            panel_titles=True,
        )
    )
    return figure


def speed_profile(measured: ResultsFile) -> Any:
    """The input speed against time, each sweep shaded and labelled with its direction."""
    import plotly.graph_objects as go

    figure = go.Figure(
        go.Scatter(
            x=measured.speed_t,
            y=measured.speed_rpm,
            mode="lines",
            name=f"input speed ({measured.reference or 'reference'})",
            line={"color": "#333333"},
        )
    )
    for sweep in measured.sweeps:
        figure.add_vrect(
            x0=sweep.t_start,
            x1=sweep.t_stop,
            fillcolor="#1f77b4" if sweep.direction == "up" else "#d62728",
            opacity=0.08,
            line_width=0,
            annotation_text=f"sweep {sweep.index + 1} ({sweep.direction})",
            annotation_position="bottom right",
        )
    figure.update_layout(
        **base_layout(
            f"Input speed against time ({measured.reference or 'the reference'}), the sweeps shaded"
        ),
        xaxis_title="time (s)",
        yaxis_title=RPM_TITLE,
        showlegend=False,
    )
    return figure
