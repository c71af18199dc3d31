"""The look every report figure shares: colours per station, amplitude scales, axis titles, layout.

A station keeps one colour in every figure (its measured curve solid, the model's dashed);
amplitudes are drawn on one of three scales (:class:`Scale`): linear, logarithmic, or dB
against a stated reference value in the curve's own unit.

Examples
--------
>>> scale = Scale("db", reference=1e-3)
>>> scale.axis_title("RMS angle", "rad")
'RMS angle (dB re 0.001 rad)'
>>> scale.values([1e-3, 1e-2]).round(1).tolist()
[0.0, 20.0]
>>> Scale("log").axis_title("RMS acceleration", "m/s^2")
'RMS acceleration (m/s^2)'
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "FIGURE_WIDTH_PX",
    "SCALES",
    "Palette",
    "Scale",
    "base_layout",
    "quantity_title",
]

#: Width the figures are laid out for (the report's column), px; static exports use it too.
FIGURE_WIDTH_PX = 1000

#: Height of one panel row, px.
PANEL_HEIGHT_PX = 300

#: The amplitude scales a report can use.
SCALES = ("log", "linear", "db")

#: Distinct colours, one per station (Plotly's D3 then its Dark24 set): colour-blind safe
#: enough for ten stations, distinct for two dozen.
_COLOURS = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf", "#2e91e5", "#e15f99", "#1ca71c", "#fb0d0d", "#da16ff", "#222a2a",
    "#b68100", "#750d86", "#eb663b", "#511cfb", "#00a08b", "#fb00d1", "#fc0080", "#b2828d",
)  # fmt: skip

_QUANTITY_NAMES = {
    "angle": "angle",
    "angular_velocity": "angular velocity",
    "angular_acceleration": "angular acceleration",
    "acceleration": "acceleration",
}


def quantity_title(quantity: str) -> str:
    """A quantity's name for axis titles: ``"angular_velocity"`` -> ``"angular velocity"``."""
    return _QUANTITY_NAMES.get(quantity, quantity.replace("_", " ") or "amplitude")


class Palette:
    """One colour per station, the same in every figure of a report.

    Examples
    --------
    >>> p = Palette(["input", "drive_shaft"])
    >>> p["input"], p["drive_shaft"], p["input"] == p["other"]
    ('#1f77b4', '#ff7f0e', False)
    """

    def __init__(self, stations: Iterable[str] = ()) -> None:
        self._colours: dict[str, str] = {}
        for station in stations:
            self[station]

    def __getitem__(self, station: str) -> str:
        if station not in self._colours:
            self._colours[station] = _COLOURS[len(self._colours) % len(_COLOURS)]
        return self._colours[station]


@dataclass(frozen=True)
class Scale:
    """How amplitudes are drawn: ``"log"`` (log axis), ``"linear"`` or ``"db"``
    (``20 log10(x / reference)``, the reference in the curve's unit).

    Parameters
    ----------
    kind : str
        One of :data:`SCALES`.
    reference : float
        The dB reference value (in each curve's unit), > 0.
    """

    kind: str = "log"
    reference: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SCALES:
            raise ValueError(f"scale must be one of {', '.join(SCALES)}, not {self.kind!r}")
        if not (np.isfinite(self.reference) and self.reference > 0):
            raise ValueError(f"the dB reference must be a positive number, not {self.reference!r}")

    def values(self, x: Sequence[float] | np.ndarray) -> np.ndarray:
        """``x`` as drawn: itself, or in dB (non-positive values as NaN: not drawn)."""
        x = np.asarray(x, dtype=np.float64)
        if self.kind != "db":
            return x
        out = np.full(x.shape, np.nan)
        positive = x > 0
        out[positive] = 20.0 * np.log10(x[positive] / self.reference)
        return out

    def unit_text(self, unit: str) -> str:
        """The axis unit: the curve's unit, or ``dB re <reference> <unit>``."""
        return f"dB re {self.reference:g} {unit}" if self.kind == "db" else unit

    def axis_title(self, what: str, unit: str) -> str:
        """``"<what> (<unit>)"`` in this scale."""
        return f"{what} ({self.unit_text(unit)})"

    @property
    def axis_type(self) -> str:
        """Plotly's axis type for the amplitude axis."""
        return "log" if self.kind == "log" else "linear"

    def axis(self, what: str, unit: str) -> dict[str, Any]:
        """An amplitude axis: its title with the unit, its type, powers of ten written as
        such (``10^-4``, never SI prefixes such as ``100µ``), no labels between decades."""
        return {
            "title_text": self.axis_title(what, unit),
            "type": self.axis_type,
            "exponentformat": "power",
            "minorloglabels": "none",
        }

    @property
    def describe(self) -> str:
        """One sentence for the report: how amplitudes are drawn."""
        if self.kind == "db":
            return (
                f"Amplitudes in dB: 20 log10(x / {self.reference:g}), the reference in each "
                "curve's own unit."
            )
        return f"Amplitudes on a {'logarithmic' if self.kind == 'log' else 'linear'} axis."


def base_layout(
    title: str, *, rows: int = 1, height: int | None = None, panel_titles: bool = False
) -> dict[str, Any]:
    """The layout every figure starts from: its title inside the figure (so a static export
    carries it), tight margins (room for the panels' own titles with ``panel_titles``), a
    white template, the legend at the right."""
    return {
        "title": {
            "text": title,
            "x": 0.0,
            "xref": "paper",
            "xanchor": "left",
            "font": {"size": 16},
        },
        "template": "plotly_white",
        "width": FIGURE_WIDTH_PX,
        "height": height or max(380, 60 + PANEL_HEIGHT_PX * rows),
        "margin": {"t": 90 if panel_titles else 60, "b": 55, "l": 80, "r": 30},
        "legend": {"font": {"size": 11}},
        "font": {"family": "Helvetica, Arial, sans-serif", "size": 12},
    }
