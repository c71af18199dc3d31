"""A campaign's figures: every run's RMS curves by tag family, the spread of each resonance.

* :func:`family_curves` - one station's overall RMS in every run, one panel per quantity and
  unit, each run coloured by its tag family (the paper's Figs. 12-13 over a whole campaign);
* :func:`resonance_spread` - per resonance cluster (a station's resonance seen in many runs),
  its frequencies across the runs as a box with every run's point, and their deviation from
  the cluster's mean in %;
* :func:`value_colours` - a colour per value on a sequential scale (Viridis);
* :func:`family_colours` - a colour per family: a sequential scale (Viridis) in the order of
  the families' values when they are numbers (``torque=50``, ``torque=100``), distinct
  colours otherwise.

Examples
--------
>>> family_colours(["torque=50", "torque=150", "torque=100"])
{'torque=50': '#440154', 'torque=100': '#22908c', 'torque=150': '#fde725'}
>>> family_colours(["bench-a", "bench-b"])
{'bench-a': '#1f77b4', 'bench-b': '#ff7f0e'}
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from torsionlab.processing.results import StationCurve
from torsionlab.reports.figures.curves import RPM_TITLE, _by_unit, _panels
from torsionlab.reports.figures.style import Palette, Scale, base_layout, quantity_title

__all__ = [
    "RunCurve",
    "family_colours",
    "family_curves",
    "family_order",
    "numeric_value",
    "resonance_spread",
    "value_colours",
]

#: The sequential colour scale of values (numeric families, a study's parameter).
VALUE_SCALE = "Viridis"

#: The colour of the runs that have no tag of the grouping, beside numeric families.
OTHER_COLOUR = "#7f7f7f"


@dataclass(frozen=True)
class RunCurve:
    """A channel's RMS curve in one run of a campaign, with the run's tag family."""

    run: str
    family: str
    curve: StationCurve


#: A tag's value that stands for a number: the number, then a unit if any (``50``,
#: ``50Nm``, ``-10 degC``, ``2.5e3rpm``).
_NUMBER = re.compile(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(?:[^\d\s.+-]\S*)?\s*")


def numeric_value(family: str) -> float | None:
    """The number a family stands for, after its last ``=`` and before a unit
    (``"torque=50"`` and ``"torque=50Nm"`` -> 50.0), or None when it is no number.

    Examples
    --------
    >>> [numeric_value(f) for f in ("torque=50", "torque=83.5Nm", "temp=-10 degC", "gear=3rd")]
    [50.0, 83.5, -10.0, 3.0]
    >>> numeric_value("gear=high") is None
    True
    """
    found = _NUMBER.fullmatch(family.rsplit("=", 1)[-1])
    if found is None:
        return None
    value = float(found.group(1))
    return value if math.isfinite(value) else None


def _hex(rgb: str) -> str:
    """Plotly's ``rgb(r, g, b)`` as ``#rrggbb``."""
    parts = rgb[rgb.index("(") + 1 : rgb.index(")")].split(",")
    return "#" + "".join(f"{round(float(p)):02x}" for p in parts[:3])


def value_colours(values: Sequence[float] | np.ndarray) -> list[str]:
    """A colour per value on :data:`VALUE_SCALE`, from the lowest value (dark) to the
    highest (all in its middle when they are equal)."""
    from plotly.colors import sample_colorscale

    x = np.asarray(values, dtype=np.float64)
    span = float(np.nanmax(x) - np.nanmin(x)) if x.size else 0.0
    where = np.full(x.shape, 0.5) if span == 0 else (x - np.nanmin(x)) / span
    return [_hex(c) for c in sample_colorscale(VALUE_SCALE, where.tolist())]


def family_order(families: Iterable[str]) -> list[str]:
    """Distinct families in order: those standing for numbers by their value, then the
    others by name.

    Examples
    --------
    >>> family_order(["torque=100", "untagged", "torque=50", "torque=100"])
    ['torque=50', 'torque=100', 'untagged']
    """

    def key(family: str) -> tuple[bool, float, str]:
        value = numeric_value(family)
        return (value is None, 0.0 if value is None else value, family)

    return sorted(set(families), key=key)


def family_colours(families: Sequence[str]) -> dict[str, str]:
    """A colour per family (in the order of their values when they are numbers)."""

    numbers = {f: v for f in families if (v := numeric_value(f)) is not None}
    others = [f for f in families if f not in numbers]
    if len(numbers) < 2 or len(others) > 1:
        palette = Palette(families)
        return {f: palette[f] for f in families}
    ordered = sorted(numbers, key=numbers.__getitem__)
    colours = dict(zip(ordered, value_colours([numbers[f] for f in ordered]), strict=True))
    return {**colours, **dict.fromkeys(others, OTHER_COLOUR)}


def family_curves(
    station: str, curves: Sequence[RunCurve], colours: dict[str, str], scale: Scale
) -> Any:
    """One station's overall RMS in every run, one panel per quantity and unit, one trace
    per run and channel in its family's colour (the legend names each family once; a
    trace's ``meta`` is its run, its hover names run and channel)."""
    mine = [c for c in curves if c.curve.station == station]
    groups = _by_unit([c.curve for c in mine])
    figure = _panels([f"overall RMS {quantity_title(q)} ({u})" for q, u in groups])
    shown: set[str] = set()
    for row, ((quantity, unit), members) in enumerate(groups.items(), start=1):
        for entry in mine:
            if not any(entry.curve is member for member in members):  # identity, not arrays
                continue
            figure.add_trace(
                _run_trace(entry, scale, colours, first=entry.family not in shown), row=row, col=1
            )
            shown.add(entry.family)
        figure.update_yaxes(
            **scale.axis(f"overall RMS {quantity_title(quantity)}", unit), row=row, col=1
        )
    figure.update_xaxes(title_text=RPM_TITLE, row=max(len(groups), 1), col=1)
    runs = len({c.run for c in mine})
    figure.update_layout(
        **base_layout(
            f"{station}: overall RMS in {runs} runs, coloured by tag family",
            rows=len(groups),
            panel_titles=True,
        ),
        legend_title_text="family",
    )
    return figure


def _run_trace(entry: RunCurve, scale: Scale, colours: dict[str, str], *, first: bool) -> Any:
    import plotly.graph_objects as go

    curve = entry.curve
    label = f"{entry.run}: {curve.name} ({entry.family})"
    return go.Scatter(
        x=curve.rpm,
        y=scale.values(curve.rms),
        mode="lines",
        name=entry.family,
        legendgroup=entry.family,
        showlegend=first,
        meta=entry.run,
        line={"color": colours[entry.family], "width": 1.5},
        hovertemplate=f"%{{x:.0f}} rpm<br>%{{y:.4g}} {scale.unit_text(curve.unit)}"
        f"<extra>{label}</extra>",
    )


def resonance_spread(members: pd.DataFrame, table: pd.DataFrame) -> Any:
    """Per resonance cluster (``table``'s rows, in order), its resonances (``members``: a
    row per resonance with ``cluster``, ``run``, ``frequency_hz``) as a box with every
    point: the frequency (Hz) above, the deviation from the cluster's mean (%) below."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    figure = make_subplots(
        rows=2,
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.08,
        subplot_titles=["resonance frequency in each run", "deviation from the cluster's mean"],
    )
    means = dict(zip(table["cluster"], table["mean_hz"], strict=True))
    for cluster in table["cluster"]:
        found = members[members["cluster"] == cluster]
        frequency = found["frequency_hz"].to_numpy(np.float64)
        deviation = 100.0 * (frequency / means[cluster] - 1.0)
        for row, values, unit in ((1, frequency, "Hz"), (2, deviation, "%")):
            figure.add_trace(
                go.Box(
                    x=[cluster] * len(found),
                    y=values,
                    name=cluster,
                    boxpoints="all",
                    jitter=0.4,
                    pointpos=0,
                    text=found["run"].tolist(),
                    showlegend=False,
                    marker={"size": 6},
                    line={"color": "#1f77b4"},
                    hovertemplate=f"%{{text}}: %{{y:.3f}} {unit}<extra>{cluster}</extra>",
                ),
                row=row,
                col=1,
            )
    figure.update_yaxes(title_text="frequency (Hz)", row=1, col=1)
    figure.update_yaxes(title_text="deviation (%)", row=2, col=1)
    figure.update_xaxes(
        title_text="resonance cluster (station, mean frequency, unit)", row=2, col=1
    )
    figure.update_layout(
        **base_layout("Spread of each resonance across the runs", rows=2, panel_titles=True)
    )
    return figure
