"""Amplitude against speed: RMS curves per station, measured and model, and the input speed.

Each function returns a Plotly figure with its title, axis titles with units and one panel
per quantity (never two units on one axis):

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
    titles = [f"RMS {quantity_title(q)} ({u})" for q, u in groups]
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
        _amplitude_axes(figure, row, f"RMS {quantity_title(quantity)}", unit, scale)
    figure.update_xaxes(title_text=RPM_TITLE, row=len(groups), col=1)
    figure.update_layout(
        **base_layout(
            "Measured RMS against input speed, every channel (counterpart of the paper's Fig. 10)",
            rows=len(groups),
            panel_titles=True,
        )
    )
    return figure


def _peak_markers(
    curve: StationCurve, scale: Scale, colour: str, name: str, symbol: str, show: bool
) -> Any:
    import plotly.graph_objects as go

    peaks = [p for p in curve.peaks if not p.at_edge]
    return go.Scatter(
        x=[p.rpm for p in peaks],
        y=scale.values([p.amplitude for p in peaks]),
        mode="markers+text",
        text=[f"{p.frequency_hz:.1f} Hz" for p in peaks],
        textposition="top center",
        textfont={"size": 10, "color": colour},
        marker={"color": colour, "symbol": symbol, "size": 9, "line": {"width": 1}},
        name=name,
        showlegend=show,
        legendgroup=name,
        hovertemplate="%{x:.0f} rpm, %{text}<extra>" + name + "</extra>",
    )


def overlay(comparison: Comparison, scale: Scale, palette: Palette) -> Any:
    """One panel per compared curve pair: the measured RMS (solid) and the model's (dashed)
    in the station's colour, their resonances marked with their frequencies (the paper's
    Fig. 11)."""
    pairs = sorted(comparison.pairs, key=lambda p: (p.station, p.measured.name))
    titles = [
        f"{p.station}: {p.measured.name} and model {p.simulated.name} "
        f"(RMS {quantity_title(p.quantity)})"
        for p in pairs
    ]
    figure = _panels(titles)
    for row, pair in enumerate(pairs, start=1):
        colour = palette[pair.station]
        m, s = pair.measured, pair.simulated
        first = row == 1
        figure.add_trace(
            _curve_trace(m, scale, name=f"{m.name} measured", colour=colour), row=row, col=1
        )
        figure.add_trace(
            _curve_trace(s, scale, name=f"{pair.station} model", colour=colour, dash="dash"),
            row=row,
            col=1,
        )
        for curve, label, symbol in ((m, "measured", "circle"), (s, "model", "diamond-open")):
            markers = _peak_markers(curve, scale, colour, f"{label} resonances", symbol, first)
            figure.add_trace(markers, row=row, col=1)
        _amplitude_axes(figure, row, f"RMS {quantity_title(pair.quantity)}", pair.unit, scale)
    figure.update_xaxes(title_text=RPM_TITLE, row=len(pairs), col=1)
    figure.update_layout(
        **base_layout(
            "Measured (solid) and model (dashed) RMS against input speed per station "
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
            f"Model RMS {quantity_title(quantity)} against input speed, every station "
            "(counterpart of the paper's Fig. 7)"
        ),
        xaxis_title=RPM_TITLE,
    )
    figure.update_yaxes(**scale.axis(f"RMS {quantity_title(quantity)}", unit))
    return figure


def family(runs: Sequence[ResultsFile], station: str, scale: Scale) -> Any:
    """One station's RMS curves in every run (e.g. at other torque fluctuations), one panel
    per quantity, runs in order along a sequential colour scale (the paper's Figs. 12-13)."""
    from plotly.colors import sample_colorscale

    curves = [(k, c) for k, run in enumerate(runs) for c in run.stations.values()]
    groups = _by_unit([c for _, c in curves if c.station == station])
    colours = sample_colorscale("Viridis", list(np.linspace(0.0, 0.9, max(len(runs), 2))))
    figure = _panels([f"RMS {quantity_title(q)} ({u})" for q, u in groups])
    for row, ((quantity, unit), members) in enumerate(groups.items(), start=1):
        for k, curve in curves:
            if any(curve is member for member in members):  # identity: == compares arrays
                name = f"{runs[k].path.stem}: {curve.name}"
                figure.add_trace(_curve_trace(curve, scale, name=name, colour=colours[k]), row, 1)
        _amplitude_axes(figure, row, f"RMS {quantity_title(quantity)}", unit, scale)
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
            annotation_position="top left",
        )
    figure.update_layout(
        **base_layout("Input speed against time, the sweeps shaded"),
        xaxis_title="time (s)",
        yaxis_title=RPM_TITLE,
        showlegend=True,
    )
    return figure
