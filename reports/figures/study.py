"""A parameter study's figures, from a study file
(:func:`~torsionlab.model.studyfile.read_study`); only the points done are drawn:

* :func:`curve_family` - one station's RMS curves of every point, coloured by one
  parameter's value on a sequential scale (Viridis, its colour bar in the parameter's unit);
* :func:`natural_frequencies` - each mode's natural frequency against each parameter (one
  panel per parameter);
* :func:`resonance_peaks` - the resonance peaks of the RMS curves against each parameter:
  their frequency (left) and amplitude (right), one colour per station;
* :func:`sensitivity_map` - the sensitivity table as a heat map: rows the tracked
  frequencies, columns the parameters, the normalised sensitivity ``(p / f) df/dp`` (a
  diverging scale centred on zero: red raises the frequency, blue lowers it).

Examples
--------
>>> parameter_title("k1", "N m/rad"), parameter_title("inertia_factor", "")
('k1 (N m/rad)', 'inertia_factor (-)')
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from torsionlab.reports.figures.campaign import VALUE_SCALE, value_colours
from torsionlab.reports.figures.curves import RPM_TITLE
from torsionlab.reports.figures.style import (
    Palette,
    Scale,
    base_layout,
    quantity_title,
)

if TYPE_CHECKING:
    from torsionlab.model.studyfile import Study

__all__ = [
    "curve_family",
    "natural_frequencies",
    "parameter_title",
    "resonance_peaks",
    "sensitivity_map",
]


def parameter_title(name: str, unit: str) -> str:
    """A parameter's axis title: its name and unit (``-`` for a factor)."""
    return f"{name} ({unit or '-'})"


def _done(study: Study) -> np.ndarray:
    """The points done, as their numbers."""
    return np.flatnonzero(np.asarray(study.done, dtype=bool))


def curve_family(
    study: Study, station: str, parameter: str, scale: Scale, *, quantity: str = "angle"
) -> Any:
    """One station's RMS ``quantity`` of every point done against input speed, each curve
    coloured by its point's value of ``parameter`` (a colour bar beside); a trace's ``meta``
    is its point."""
    import plotly.graph_objects as go

    curves = study.curves(station, quantity)
    unit = str(study.rms[quantity].attrs.get("unit", ""))
    points = [p for p in _done(study) if np.isfinite(curves.sel(point=p).values).any()]
    values = study.parameters[parameter].to_numpy(np.float64)
    colours = dict(zip(points, value_colours(values[points]), strict=True))
    rpm = curves["rpm"].values
    figure = go.Figure()
    others = [p for p in study.parameters.columns if p != parameter]
    for point in points:
        row = study.parameters.loc[point]
        where = ", ".join(f"{p} = {row[p]:.4g}" for p in [parameter, *others])
        figure.add_trace(
            go.Scatter(
                x=rpm,
                y=scale.values(curves.sel(point=point).values),
                mode="lines",
                line={"color": colours[point], "width": 1.5},
                name=f"point {point}",
                showlegend=False,
                meta=int(point),
                hovertemplate=f"%{{x:.0f}} rpm<br>%{{y:.4g}} {scale.unit_text(unit)}"
                f"<extra>point {point}: {where}</extra>",
            )
        )
    if points:
        shown = values[points]
        figure.add_trace(
            go.Scatter(
                x=[None],
                y=[None],
                mode="markers",
                showlegend=False,
                hoverinfo="skip",
                marker={
                    "color": [float(shown.min()), float(shown.max())],
                    "colorscale": VALUE_SCALE,
                    "showscale": True,
                    "colorbar": {
                        "title": {
                            "text": parameter_title(parameter, study.units.get(parameter, ""))
                        }
                    },
                },
            )
        )
    what = f"RMS {quantity_title(quantity)}"
    figure.update_layout(
        **base_layout(f"{station}: {what} of {len(points)} points, coloured by {parameter}"),
        xaxis_title=RPM_TITLE,
    )
    figure.update_yaxes(**scale.axis(what, unit))
    return figure


def _parameter_rows(study: Study, columns: int, titles: Sequence[str] = ()) -> Any:
    from plotly.subplots import make_subplots

    rows = max(len(study.parameters.columns), 1)
    return make_subplots(
        rows=rows,
        cols=columns,
        vertical_spacing=min(0.12, 0.4 / rows),
        horizontal_spacing=0.1,
        subplot_titles=list(titles) or None,
    )


def _parameter_axes(figure: Any, study: Study, columns: int) -> None:
    for row, name in enumerate(study.parameters.columns, start=1):
        for col in range(1, columns + 1):
            figure.update_xaxes(
                title_text=parameter_title(name, study.units.get(name, "")), row=row, col=col
            )


def natural_frequencies(study: Study) -> Any:
    """Each mode's natural frequency (Hz) against each parameter, one panel per parameter,
    one colour per mode (numbered as in the study file and its sensitivity table; a free
    rotation, 0 Hz, is not drawn), over the points done."""
    import plotly.graph_objects as go

    figure = _parameter_rows(study, 1)
    done = _done(study)
    found = study.natural_frequencies
    palette = Palette()
    for row, name in enumerate(study.parameters.columns, start=1):
        x = study.parameters[name].to_numpy(np.float64)[done]
        for mode in found["mode"].values:
            y = found.sel(mode=mode).values[done]
            if not (y > 0).any():  # not computed (a study file of before, with 0 Hz)
                continue
            label = f"mode {mode}"
            figure.add_trace(
                go.Scatter(
                    x=x,
                    y=y,
                    mode="markers",
                    name=label,
                    legendgroup=label,
                    showlegend=row == 1,
                    marker={"color": palette[label], "size": 7},
                    hovertemplate=f"{name} = %{{x:.4g}}<br>%{{y:.2f}} Hz<extra>{label}</extra>",
                ),
                row=row,
                col=1,
            )
        figure.update_yaxes(title_text="natural frequency (Hz)", row=row, col=1)
    _parameter_axes(figure, study, 1)
    rows = len(study.parameters.columns)
    figure.update_layout(**base_layout("Natural frequencies against each parameter", rows=rows))
    return figure


def resonance_peaks(study: Study, scale: Scale, *, quantity: str = "angle") -> Any:
    """The resonance peaks (inside the sweep) of the RMS ``quantity`` curves against each
    parameter: frequency (Hz, left) and amplitude (right), one colour per station."""
    import plotly.graph_objects as go

    figure = _parameter_rows(study, 2)
    peaks = study.peaks
    peaks = peaks[(peaks["quantity"] == quantity) & ~peaks["at_edge"].astype(bool)]
    peaks = peaks[np.isin(peaks["point"].to_numpy(), _done(study))]
    unit = str(study.rms[quantity].attrs.get("unit", "")) if quantity in study.rms else ""
    stations = [str(s) for s in study.rms["station"].values]
    palette = Palette(stations)
    for row, name in enumerate(study.parameters.columns, start=1):
        for station in stations:
            found = peaks[peaks["station"] == station]
            if found.empty:
                continue
            x = study.parameters[name].to_numpy(np.float64)[found["point"].to_numpy(np.int64)]
            for col, y, shown in (
                (1, found["frequency_hz"], "%{y:.2f} Hz"),
                (2, scale.values(found["amplitude"]), f"%{{y:.4g}} {scale.unit_text(unit)}"),
            ):
                figure.add_trace(
                    go.Scatter(
                        x=x,
                        y=y,
                        mode="markers",
                        name=station,
                        legendgroup=station,
                        showlegend=row == 1 and col == 1,
                        marker={"color": palette[station], "size": 7},
                        hovertemplate=f"{name} = %{{x:.4g}}<br>{shown}<extra>{station}</extra>",
                    ),
                    row=row,
                    col=col,
                )
        figure.update_yaxes(title_text="resonance frequency (Hz)", row=row, col=1)
        figure.update_yaxes(**scale.axis(f"RMS {quantity_title(quantity)}", unit), row=row, col=2)
    _parameter_axes(figure, study, 2)
    rows = len(study.parameters.columns)
    figure.update_layout(
        **base_layout(
            f"Resonance peaks of the RMS {quantity_title(quantity)} against each parameter: "
            "frequency and amplitude",
            rows=rows,
        )
    )
    return figure


def sensitivity_map(study: Study) -> Any:
    """The sensitivity table as a heat map: a row per tracked frequency, a column per
    parameter, each cell ``(p / f) df/dp`` (written in it)."""
    import plotly.graph_objects as go

    table = study.sensitivity
    names = [p for p in study.parameters.columns if p in table.columns]
    z = table[names].to_numpy(np.float64) if names else np.empty((len(table), 0))
    reach = float(np.nanmax(np.abs(z))) if np.isfinite(z).any() else 1.0
    figure = go.Figure(
        go.Heatmap(
            z=z,
            x=names,
            y=[f"{w} ({f:.2f} Hz)" for w, f in zip(table["what"], table["f_hz"], strict=True)],
            colorscale="RdBu",
            reversescale=True,
            zmid=0.0,
            zmin=-reach,
            zmax=reach,
            text=[[f"{v:+.3f}" for v in row] for row in z],
            texttemplate="%{text}",
            colorbar={"title": {"text": "(p / f) df/dp (-)"}},
            hovertemplate="%{y}<br>%{x}: %{z:+.4f}<extra></extra>",
        )
    )
    height = max(380, 120 + 36 * len(table))
    figure.update_layout(
        **base_layout(
            "Sensitivity of each tracked frequency to each parameter, normalised", height=height
        ),
        xaxis_title="parameter (-)",
        yaxis_title="tracked frequency (Hz)",
    )
    figure.update_yaxes(autorange="reversed")
    return figure
