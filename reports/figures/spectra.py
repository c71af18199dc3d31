"""Fixed-speed amplitude spectra with their excitation lines labelled (the paper's Fig. 6).

One panel per channel (each in its own unit); the excitation lines dotted through every
panel and labelled above the top one, the labels set in as many rows as it takes for none
to overlap (:func:`label_rows`). Each panel draws its noise floor, the median of its
amplitudes over the band shown, and the amplitude axis stops :data:`DISPLAY_RANGE_DB` below
the panel's largest line or a decade under the floor, whichever is higher: numerical noise
of a simulation (1e-15) is not drawn as if it were signal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from torsionlab.processing.results import SteadyResult
from torsionlab.reports.figures.style import FIGURE_WIDTH_PX, Palette, Scale, base_layout

__all__ = ["DISPLAY_RANGE_DB", "label_rows", "noise_floor", "spectrum"]

#: How far below its largest line a spectrum's amplitude axis reaches, dB.
DISPLAY_RANGE_DB = 100.0

#: Width of one character of a line label, px (11 px font).
_CHAR_PX = 6.6

#: Height of one row of labels above the plot, px.
_ROW_PX = 17


def label_rows(positions_px: Sequence[float], widths_px: Sequence[float], gap_px: float = 6.0
               ) -> list[int]:  # fmt: skip
    """The row of each label (centred at ``positions_px``, ``widths_px`` wide) so that no two
    labels of one row overlap: each label goes to the lowest row with room for it.

    Examples
    --------
    >>> label_rows([100, 110, 300, 120], [50, 50, 50, 50])
    [0, 1, 0, 2]
    """
    right_edges: list[float] = []  # per row: the right edge of its last label
    rows = [0] * len(positions_px)
    for k in sorted(range(len(positions_px)), key=lambda k: positions_px[k] - widths_px[k] / 2):
        left = positions_px[k] - widths_px[k] / 2
        free = [row for row, edge in enumerate(right_edges) if left >= edge + gap_px]
        row = free[0] if free else len(right_edges)
        if not free:
            right_edges.append(-np.inf)
        right_edges[row] = positions_px[k] + widths_px[k] / 2
        rows[k] = row
    return rows


def noise_floor(f: np.ndarray, amplitude: np.ndarray, f_max: float) -> float:
    """The median amplitude over ``0 < f <= f_max`` (NaN without such a value)."""
    band = (f > 0) & (f <= f_max) & np.isfinite(amplitude)
    return float(np.median(amplitude[band])) if band.any() else float("nan")


def _y_range(peak: float, floor: float, scale: Scale) -> list[float] | None:
    if scale.kind == "linear" or not (peak > 0):
        return None
    low = peak * 10 ** (-DISPLAY_RANGE_DB / 20)
    if np.isfinite(floor) and floor > 0:
        low = max(low, floor / 10)
    low_top = np.array([low, peak * 3])
    if scale.kind == "log":
        return list(np.log10(low_top))
    return list(scale.values(low_top))


def _axis_bottom(bottom: float, scale: Scale) -> float:
    """The amplitude at the bottom of an axis whose range starts at ``bottom`` (log10 units
    on a log axis, dB on a dB axis)."""
    if scale.kind == "log":
        return float(10**bottom)
    return float(scale.reference * 10 ** (bottom / 20)) if scale.kind == "db" else bottom


def spectrum(steady: SteadyResult, title: str, scale: Scale, palette: Palette,
             stations: dict[str, str] | None = None) -> Any:  # fmt: skip
    """The spectra of a steady stretch, one panel per channel, lines labelled, noise floors
    drawn. ``stations`` gives each channel's station (its colour); by default the name."""
    from plotly.subplots import make_subplots

    stations = stations or {}
    names = sorted(steady.spectra)
    f_top = max((float(f.max()) for f, _ in steady.spectra.values()), default=1.0)
    highest = max((line.frequency_hz for line in steady.lines), default=0.0)
    f_max = min(f_top, 1.25 * highest) if highest > 0 else f_top
    plot_px = FIGURE_WIDTH_PX - 110
    labels = [f"{line.label} {line.frequency_hz:.1f} Hz" for line in steady.lines]
    shown = [k for k, line in enumerate(steady.lines) if 0 < line.frequency_hz <= f_max]
    rows = label_rows(
        [steady.lines[k].frequency_hz / f_max * plot_px for k in shown],
        [len(labels[k]) * _CHAR_PX for k in shown],
    )
    label_height = (max(rows, default=-1) + 1) * _ROW_PX
    figure = make_subplots(rows=len(names), cols=1, shared_xaxes=True, vertical_spacing=0.05,
                           subplot_titles=names)  # fmt: skip
    for row, name in enumerate(names, start=1):
        f, amplitude = steady.spectra[name]
        unit = steady.units.get(name, "")
        colour = palette[stations.get(name, name)]
        keep = f <= f_max
        figure.add_trace(
            {"type": "scatter", "x": f[keep], "y": scale.values(amplitude[keep]), "mode": "lines",
             "name": f"{name} ({unit})", "line": {"color": colour, "width": 1.3}},
            row=row, col=1,
        )  # fmt: skip
        floor = noise_floor(f, amplitude, f_max)
        peak = float(np.nanmax(amplitude[keep & (f > 0)], initial=0.0))
        y_range = _y_range(peak, floor, scale)
        floor_text = f"noise floor (median) {floor:.2g} {unit}"
        if y_range is None or floor >= _axis_bottom(y_range[0], scale):
            figure.add_trace(
                {"type": "scatter", "x": [0, f_max], "y": scale.values([floor, floor]),
                 "mode": "lines", "name": "noise floor (median)", "showlegend": row == 1,
                 "legendgroup": "floor", "hovertemplate": floor_text + "<extra></extra>",
                 "line": {"color": "#555555", "dash": "dashdot", "width": 1}},
                row=row, col=1,
            )  # fmt: skip
        else:  # said, not drawn: the axis stops above it
            figure.add_annotation(text=f"{floor_text}: below the axis", x=1, y=0,
                                  xref="x domain", yref="y domain", xanchor="right",
                                  yanchor="bottom", showarrow=False, font={"size": 10},
                                  row=row, col=1)  # fmt: skip
        figure.update_yaxes(**scale.axis("amplitude", unit), range=y_range,
                            row=row, col=1)  # fmt: skip
    for k in shown:
        figure.add_vline(x=steady.lines[k].frequency_hz, line_dash="dot", line_width=1,
                         line_color="#999999", row="all", col=1)  # fmt: skip
    for k, row in zip(shown, rows, strict=True):  # above the top panel's title
        figure.add_annotation(
            x=steady.lines[k].frequency_hz, xref="x", yref="paper", y=1.0,
            yshift=26 + row * _ROW_PX, text=labels[k], showarrow=False, yanchor="bottom",
            font={"size": 11}, bgcolor="rgba(255,255,255,0.85)",
        )  # fmt: skip
    layout = base_layout(title, rows=len(names), height=90 + label_height + 230 * len(names))
    layout["margin"]["t"] = 90 + label_height
    figure.update_layout(**layout)
    figure.update_xaxes(title_text="frequency (Hz)", range=[0, f_max], row=len(names), col=1)
    return figure
