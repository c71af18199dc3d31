"""Colour maps and waterfalls of a channel's order spectra against speed, and Campbell diagrams.

* :func:`order_map` - the measured rpm-order map (order across, input speed up), the
  excitation orders as vertical lines and each natural frequency of the model as the curve
  ``order = 60 f / rpm`` it follows;
* :func:`frequency_map` - the same spectra against frequency (``f = order * rpm / 60``): the
  measured Campbell diagram, with the order lines and the model's natural frequencies over it;
* :func:`waterfall` - the order spectra stacked by speed, front (lowest speed) hiding back;
* :func:`campbell` - the model's natural frequencies against input speed with the excitation
  lines and their crossings (markers only: crossings of different lines are not a curve).

Colour maps are in dB (``20 log10(x / reference)``, the report's reference in the channel's
unit) over a :data:`MAP_RANGE_DB` display range below the map's largest value, or linear for
a linear report.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from torsionlab.model.modal import Crossing
from torsionlab.processing.rpmbins import RpmMapResult
from torsionlab.reports.figures.style import FIGURE_WIDTH_PX, Scale, base_layout

__all__ = ["MAP_RANGE_DB", "campbell", "frequency_map", "order_map", "spread", "waterfall"]

#: Range of colours of a dB map below its largest value, dB.
MAP_RANGE_DB = 60.0

#: Maps and waterfalls show up to this factor times the highest excitation order (the rest
#: of the map, up to ``max_order``, is in the figure: zoom out).
DISPLAY_MARGIN = 1.25

#: Height of a colour map figure, px.
MAP_HEIGHT_PX = 540

#: Width of a map's plot area, px (the figure less its margins and colour bar), about.
_PLOT_WIDTH_PX = FIGURE_WIDTH_PX - 280

#: Spectra drawn at most in a waterfall.
WATERFALL_SPECTRA = 30

#: Colours of the excitation-order lines (seen on the colour maps and on white).
_ORDER_COLOURS = ("#ff7f0e", "#e377c2", "#d62728", "#bcbd22", "#8c564b", "#ff9896")

#: Colour of the model's natural frequencies (one legend entry, each labelled with its Hz).
_MODE_COLOUR = "#17becf"


def _levels(magnitude: np.ndarray, scale: Scale) -> tuple[np.ndarray, float, float, str]:
    """(values drawn, colour minimum, maximum, colour-bar unit) of a map's magnitudes."""
    if scale.kind == "linear":
        finite = magnitude[np.isfinite(magnitude)]
        top = float(finite.max()) if finite.size else 1.0
        return magnitude, 0.0, top, ""
    db = Scale("db", scale.reference)
    values = db.values(magnitude)
    finite = values[np.isfinite(values)]
    top = float(finite.max()) if finite.size else 0.0
    return values, top - MAP_RANGE_DB, top, f"dB re {scale.reference:g} "


def _shown_order(found: RpmMapResult, orders: Mapping[str, float]) -> float:
    """The highest order an rpm-order view shows: :data:`DISPLAY_MARGIN` x the highest order
    line, at most the map's own top."""
    top = DISPLAY_MARGIN * max(orders.values(), default=np.inf)
    return min(float(found.axis.max()), top)


def _heatmap(x: np.ndarray, y: np.ndarray, z: np.ndarray, scale: Scale, unit: str) -> Any:
    import plotly.graph_objects as go

    values, low, high, prefix = _levels(z, scale)
    return go.Heatmap(
        x=x,
        y=y,
        z=values.astype(np.float32),  # float32: half the page, far below the map's precision
        zmin=low,
        zmax=high,
        colorscale="Viridis",
        colorbar={"title": {"text": f"order RMS, {prefix}{unit}", "side": "right"}},
        name="measured",
        hovertemplate="%{x:.4g}, %{y:.4g}: %{z:.3g}<extra></extra>",
    )


def _order_line(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray, name: str,
                k: int) -> Any:  # fmt: skip
    import plotly.graph_objects as go

    colour = _ORDER_COLOURS[k % len(_ORDER_COLOURS)]
    return go.Scatter(x=x, y=y, mode="lines", name=name,
                      line={"color": colour, "dash": "dash", "width": 2})  # fmt: skip


def _mode_lines(figure: Any, lines: Sequence[tuple[np.ndarray, np.ndarray, float]],
                label_at: str, gap: float) -> None:  # fmt: skip
    """The model's natural frequencies as one dotted trace (``lines``: x, y and the Hz of
    each), each labelled with its frequency at its last point (``label_at="top"``: the labels
    in a row, spread along x at least ``gap`` apart) or its first (``"left"``: in a column,
    spread along y)."""
    import plotly.graph_objects as go

    if not lines:
        return
    gap_ = [np.array([np.nan])]
    figure.add_trace(go.Scatter(
        x=np.concatenate([part for x, _, _ in lines for part in (x, *gap_)]),
        y=np.concatenate([part for _, y, _ in lines for part in (y, *gap_)]),
        mode="lines", name="model natural frequencies",
        line={"color": _MODE_COLOUR, "dash": "dot", "width": 1.5},
    ))  # fmt: skip
    k = -1 if label_at == "top" else 0
    along = [float((x if label_at == "top" else y)[k]) for x, y, _ in lines]
    for (x, y, hz), place in zip(lines, spread(along, gap), strict=True):
        at = (place, float(y[k])) if label_at == "top" else (float(x[k]), place)
        figure.add_annotation(
            x=at[0], y=at[1], text=f"{hz:.1f} Hz", showarrow=False, yanchor="bottom",
            xanchor="center" if label_at == "top" else "left",
            font={"size": 10, "color": _MODE_COLOUR},
        )  # fmt: skip


def order_map(
    found: RpmMapResult,
    channel: str,
    unit: str,
    scale: Scale,
    *,
    orders: Mapping[str, float],
    natural_hz: Sequence[float] = (),
) -> Any:
    """The rpm-order colour map of a channel, with the excitation ``orders`` (label -> order
    of the input) and the curves of the ``natural_hz`` (Hz) over it."""
    import plotly.graph_objects as go

    figure = go.Figure(_heatmap(found.axis, found.rpm, found.magnitude, scale, unit))
    rpm = np.linspace(found.rpm.min(), found.rpm.max(), 100)
    top = _shown_order(found, orders)
    for k, (label, order) in enumerate(orders.items()):
        if 0 < order <= top:
            figure.add_trace(_order_line([order, order], rpm[[0, -1]], label, k))
    curves = []
    for hz in natural_hz:
        follows = 60.0 * hz / rpm  # the order a natural frequency is at each speed
        inside = follows <= top
        if inside.any():
            curves.append((follows[inside], rpm[inside], hz))
    _mode_lines(figure, curves, label_at="top", gap=48 * top / _PLOT_WIDTH_PX)
    figure.update_layout(
        **base_layout(
            f"{channel}: rpm-order map (measured), orders and model natural frequencies",
            height=MAP_HEIGHT_PX,
        ),
        xaxis_title="order of the input (-)",
        yaxis_title="input speed (rpm)",
        xaxis_range=[0, top],
        yaxis_range=[found.rpm.min(), found.rpm.max()],
    )
    figure.update_layout(legend={"orientation": "h", "y": -0.18})
    return figure


def frequency_map(
    found: RpmMapResult,
    channel: str,
    unit: str,
    scale: Scale,
    *,
    orders: Mapping[str, float],
    natural_hz: Sequence[float] = (),
) -> Any:
    """The measured Campbell diagram: a channel's rpm-frequency colour map (``found``'s axis
    in Hz, speed across, frequency up) with the excitation ``orders`` as the lines
    ``f = order * rpm / 60`` and the model's ``natural_hz`` as horizontal lines."""
    import plotly.graph_objects as go

    figure = go.Figure(_heatmap(found.rpm, found.axis, found.magnitude.T, scale, unit))
    rpm = found.rpm[[0, -1]]
    top = min(float(found.axis.max()), DISPLAY_MARGIN * max(orders.values(), default=np.inf)
              * float(rpm[-1]) / 60.0)  # fmt: skip
    for k, (label, order) in enumerate(orders.items()):
        figure.add_trace(_order_line(rpm, order * rpm / 60.0, label, k))
    shown = [hz for hz in natural_hz if 0 < hz <= top]
    _mode_lines(figure, [(rpm, np.array([hz, hz]), hz) for hz in shown], label_at="left",
                gap=13 * top / (MAP_HEIGHT_PX - 200))  # fmt: skip
    figure.update_layout(
        **base_layout(
            f"{channel}: rpm-frequency map (measured Campbell diagram), orders and model "
            "natural frequencies",
            height=MAP_HEIGHT_PX,
        ),
        xaxis_title="input speed (rpm)",
        yaxis_title="frequency (Hz)",
        xaxis_range=[float(rpm[0]), float(rpm[1])],
        yaxis_range=[0, top],
    )
    figure.update_layout(legend={"orientation": "h", "y": -0.18})
    return figure


def waterfall(
    found: RpmMapResult,
    channel: str,
    unit: str,
    scale: Scale,
    *,
    orders: Mapping[str, float] | None = None,
) -> Any:
    """A channel's order spectra stacked by input speed (at most :data:`WATERFALL_SPECTRA`
    of them, evenly chosen): each drawn at its speed, its height the magnitude (dB over
    :data:`MAP_RANGE_DB`, or linear), the lower speeds in front; the order axis shown as far
    as the order maps' (``orders``: the lines drawn there)."""
    import plotly.graph_objects as go

    chosen = np.unique(np.linspace(0, found.rpm.size - 1, WATERFALL_SPECTRA).round().astype(int))
    values, low, high, prefix = _levels(found.magnitude[chosen], scale)
    spacing = float(np.ptp(found.rpm[chosen]) / max(chosen.size - 1, 1)) or found.bin_rpm
    height = 3.0 * spacing
    relative = np.clip((np.nan_to_num(values, nan=low) - low) / (high - low or 1.0), 0.0, 1.0)
    order = found.axis
    figure = go.Figure()
    for k in reversed(range(chosen.size)):  # back first: the front hides what is behind it
        base = float(found.rpm[chosen[k]])
        outline = base + height * relative[k]
        figure.add_trace(
            go.Scatter(
                x=np.concatenate([order, order[::-1]]).astype(np.float32),
                y=np.concatenate([outline, np.full(order.size, base)]).astype(np.float32),
                fill="toself",
                fillcolor="rgba(255,255,255,0.92)",
                mode="lines",
                line={"color": "#1f4e79", "width": 1},
                name=f"{base:.0f} rpm",
                showlegend=False,
                hoverinfo="skip",
            )
        )
    full = f"{high - low:.0f} dB" if prefix else f"{high:.3g} {unit}"
    right = 0.97 * _shown_order(found, orders or {})
    bottom = float(found.rpm[chosen[0]])
    figure.add_trace(  # the scale bar: what a spectrum's full height stands for
        go.Scatter(x=[right, right], y=[bottom, bottom + height], mode="lines+markers",
                   name=f"full height: {full}", line={"color": "#d62728", "width": 3},
                   marker={"symbol": "line-ew", "size": 10, "line": {"width": 2}},
                   showlegend=False, hoverinfo="skip")
    )  # fmt: skip
    figure.add_annotation(
        x=right,
        y=bottom + height,
        text=full,
        showarrow=False,
        xanchor="right",
        yanchor="bottom",
        font={"color": "#d62728"},
    )
    figure.update_layout(
        **base_layout(
            f"{channel}: waterfall of order spectra (each spectrum at its speed; "
            f"height {height:.0f} rpm = {full})",
            height=560,
        ),
        xaxis_title="order of the input (-)",
        yaxis_title=f"input speed (rpm); magnitude in {prefix}{unit} as height",
        xaxis_range=[0, _shown_order(found, orders or {})],
    )
    return figure


def spread(values: Sequence[float], gap: float, *, top: float | None = None) -> list[float]:
    """Positions for labels at ``values`` (sorted or not) at least ``gap`` apart, each moved
    up as little as it takes; with ``top``, a stack pushed above it is moved back down whole
    (its spacing kept, its lowest labels then a little below their values).

    Examples
    --------
    >>> spread([5.5, 8.3, 58.9], gap=10.0)
    [5.5, 15.5, 58.9]
    >>> spread([400.0, 405.0], gap=20.0, top=407.0)
    [387.0, 407.0]
    """
    placed: list[float] = []
    out = [0.0] * len(values)
    for k in sorted(range(len(values)), key=lambda k: values[k]):
        position = max(values[k], placed[-1] + gap) if placed else values[k]
        placed.append(position)
        out[k] = position
    if top is not None and out and max(out) > top:  # the whole stack moved back down
        excess = max(out) - top
        out = [v - excess for v in out]
    return out


def campbell(
    orders: Mapping[str, float],
    natural_hz: Sequence[float],
    crossings: Sequence[Crossing],
    rpm_range: tuple[float, float],
    *,
    measured: Sequence[tuple[float, float]] = (),
) -> Any:
    """The model's Campbell diagram: the excitation lines ``f = order * rpm / 60``, the
    natural frequencies (Hz) up to 10 % above the highest line (labelled without overlap),
    the crossings, and the ``measured`` resonances (rpm, Hz) over them."""
    import plotly.graph_objects as go

    low, high = rpm_range
    rpm = np.array([low, high])
    top = max((order * high / 60 for order in orders.values()), default=1.0) * 1.1
    figure = go.Figure()
    for k, (label, order) in enumerate(orders.items()):
        figure.add_trace(
            go.Scatter(x=rpm, y=order * rpm / 60, mode="lines", name=label,
                       line={"color": _ORDER_COLOURS[k % len(_ORDER_COLOURS)], "width": 2})
        )  # fmt: skip
    shown = [hz for hz in natural_hz if 0 < hz <= top]
    figure.add_trace(
        go.Scatter(
            x=np.repeat([[low, high, np.nan]], len(shown), axis=0).ravel(),
            y=np.repeat(shown, 3).astype(float),
            mode="lines",
            name="natural frequencies",
            line={"color": "#555555", "dash": "dash", "width": 1},
            hovertemplate="%{y:.1f} Hz<extra>natural frequency</extra>",
        )
    )
    plot_px = base_layout("")["height"] - 115  # the plot area's height, about
    for hz, y in zip(shown, spread(shown, gap=13 * top / plot_px, top=top), strict=True):
        figure.add_annotation(
            x=high, y=y, text=f"{hz:.1f} Hz", showarrow=False, xanchor="left", font={"size": 10}
        )
    if measured:
        figure.add_trace(
            go.Scatter(
                x=[rpm for rpm, _ in measured], y=[hz for _, hz in measured], mode="markers",
                name="measured resonances",
                marker={"size": 10, "symbol": "circle-open", "color": "#111111",
                        "line": {"width": 2}},
                hovertemplate="%{x:.0f} rpm, %{y:.1f} Hz<extra>measured</extra>",
            )
        )  # fmt: skip
    figure.add_trace(
        go.Scatter(
            x=[c.rpm for c in crossings],
            y=[c.frequency_hz for c in crossings],
            mode="markers",
            name="crossings",
            marker={"size": 9, "symbol": "x", "color": "#d62728"},
            text=[c.line for c in crossings],
            hovertemplate="%{text}: %{x:.0f} rpm, %{y:.1f} Hz<extra>crossing</extra>",
        )
    )
    layout = base_layout("Campbell diagram of the model: natural frequencies and excitation lines")
    layout["margin"]["r"] = 80
    figure.update_layout(
        **layout,
        xaxis_title="input speed (rpm)",
        yaxis_title="frequency (Hz)",
        yaxis_range=[0, top],
        xaxis_range=[low, high],
    )
    return figure
