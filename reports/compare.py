"""Measured against simulated, like with like: matched resonances, frequency errors, curve
correlation.

:func:`compare` pairs every measured curve with the model's curve of the same quantity
at the same station (:mod:`~torsionlab.processing.quantities`):

* an encoder's torsional angle (rad) with the model's angle of that station; an angular
  velocity or acceleration channel with the model's angular velocity or acceleration;
* an accelerometer with ``radius`` r (m, from the bench configuration) with the
  tangential acceleration ``r * d2theta/dt2`` of the station's torsional vibration (the
  model's angular acceleration curve times r); an accelerometer with ``axis`` x, y or z
  at a gear body's station (the body's name) with that body's translation acceleration;
* anything else is listed as *not comparable* with the reason (an accelerometer without
  radius or axis, a station the model lacks, a quantity the model does not export,
  units that differ), never matched.

For each pair it then

* matches resonances by frequency (:func:`match_resonances`): the closest pairs first,
  each peak used once, a pair only if the frequencies differ by at most
  ``tolerance`` (relative, default 15 %); what is left is listed as unmatched, not
  forced into pairs; peaks at a sweep's edge take part only with ``include_edges``;
* reports per matched mode the measured and simulated frequency and speed, the error
  ``(simulated - measured) / measured`` in %, the amplitude ratio
  (simulated / measured, both in the pair's unit) and both damping estimates;
* gives the Pearson correlation of the two RMS curves over their common speed range
  (a curve-shape measure: 1 for the same shape at any scale).

The paper's table (5.1 / 4.5 / 5.36 %) divides by the model's frequency; the error
here divides by the measurement, as validation against a bench usually does.

Examples
--------
>>> from torsionlab.processing.peaks import Resonance
>>> peak = lambda hz: Resonance(hz * 30, hz, 1.0, 0.5, 0.05, False)
>>> pairs, lone_measured, lone_simulated = match_resonances(
...     [peak(35.0), peak(55.7)], [peak(33.3), peak(53.3), peak(93.3)])
>>> [(m.frequency_hz, s.frequency_hz) for m, s in pairs], [p.frequency_hz for p in lone_simulated]
([(35.0, 33.3), (55.7, 53.3)], [93.3])
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from torsionlab._files import check_output, write_text_atomic
from torsionlab.acquisition.channels import ACCELERATION_AXES
from torsionlab.errors import TorsionlabError
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.quantities import ANGULAR_QUANTITIES, UNITS
from torsionlab.processing.results import ResultsFile, StationCurve

if TYPE_CHECKING:  # pandas is imported when a table is asked for
    import pandas as pd

__all__ = [
    "ACCEPT_PCT",
    "Comparison",
    "CurvePair",
    "ModeMatch",
    "NotComparable",
    "compare",
    "counterpart",
    "curve_correlation",
    "match_resonances",
    "write_comparison",
]

#: Resonances further apart than this (relative frequency) are not the same mode.
TOLERANCE = 0.15

#: Default acceptance tolerance of a matched resonance's frequency error, % (a report's
#: verdict per resonance; the user sets it with ``report --accept``).
ACCEPT_PCT = 5.0

#: A gear body's translation axes (docs/model.md).
BODY_AXES = ACCELERATION_AXES[1:]  # x, y, z: a gear body's translations


def match_resonances(
    measured: Sequence[Resonance], simulated: Sequence[Resonance], *, tolerance: float = TOLERANCE
) -> tuple[list[tuple[Resonance, Resonance]], list[Resonance], list[Resonance]]:
    """Pairs of (measured, simulated) resonances, closest in frequency first, each peak in
    one pair at most and only within ``tolerance``; then the unmatched of each side."""
    candidates = sorted(
        (abs(s.frequency_hz - m.frequency_hz) / m.frequency_hz, i, j)
        for i, m in enumerate(measured)
        for j, s in enumerate(simulated)
        if m.frequency_hz > 0
    )
    used_m: set[int] = set()
    used_s: set[int] = set()
    pairs = []
    for distance, i, j in candidates:
        if distance > tolerance or i in used_m or j in used_s:
            continue
        used_m.add(i)
        used_s.add(j)
        pairs.append((measured[i], simulated[j]))
    pairs.sort(key=lambda pair: pair[0].frequency_hz)
    lone_m = [m for i, m in enumerate(measured) if i not in used_m]
    lone_s = [s for j, s in enumerate(simulated) if j not in used_s]
    return pairs, lone_m, lone_s


def curve_correlation(
    rpm_a: np.ndarray, a: np.ndarray, rpm_b: np.ndarray, b: np.ndarray
) -> float | None:
    """Pearson correlation of two curves on the speeds of the first within the range both
    cover (the second interpolated), or None with fewer than three common points."""
    low, high = max(rpm_a.min(), rpm_b.min()), min(rpm_a.max(), rpm_b.max())
    inside = (rpm_a >= low) & (rpm_a <= high) & np.isfinite(a)
    if inside.sum() < 3:
        return None
    x, y = a[inside], np.interp(rpm_a[inside], rpm_b, b)
    if np.std(x) == 0 or np.std(y) == 0:
        return None
    return float(np.corrcoef(x, y)[0, 1])


def _tangential(angular: StationCurve, radius: float) -> StationCurve:
    """The model's tangential acceleration at ``radius`` (m) from its angular acceleration
    curve (rad/s^2): every RMS value and peak amplitude times the radius."""
    return replace(
        angular,
        name=f"{angular.name} * {radius:g} m",
        unit=UNITS["acceleration"],
        quantity="acceleration",
        rms=angular.rms * radius,
        peaks=[
            replace(p, amplitude=p.amplitude * radius, prominence=p.prominence * radius)
            for p in angular.peaks
        ],
        radius=radius,
        axis="tangential",
    )


def _not_exported(quantity: str, station: str) -> str:
    return f"the model's results hold no {quantity} at {station!r} (simulate them again)"


def counterpart(measured: StationCurve, model: Sequence[StationCurve]) -> StationCurve | str:
    """The model's curve of the measured curve's quantity, in its unit, from the model's
    curves at its station (``model``); or why there is none.

    Examples
    --------
    >>> import numpy as np
    >>> rpm = np.array([1000.0, 2000.0])
    >>> acc = StationCurve("acc", "gearbox", "sampled", "m/s^2", rpm, rpm, [],
    ...                    quantity="acceleration")
    >>> angle = StationCurve("gearbox", "gearbox", "simulated", "rad", rpm, rpm, [],
    ...                      quantity="angle")
    >>> print(counterpart(acc, [angle]))  # doctest: +ELLIPSIS
    an accelerometer without radius (m) or axis ... no gear-body translation at 'gearbox'
    >>> counterpart(replace(acc, radius=0.05), [angle]).startswith("the model's results hold no")
    True
    """
    station, quantity = measured.station, measured.quantity
    if not model:
        return f"station {station!r} is not in the model"
    if quantity == "acceleration" and measured.axis in BODY_AXES:
        found = [c for c in model if c.quantity == "acceleration" and c.axis == measured.axis]
        if not found:
            return f"the model has no gear-body translation along {measured.axis} at {station!r}"
        simulated = found[0]
    elif quantity == "acceleration" and measured.radius is not None:
        found = [c for c in model if c.quantity == "angular_acceleration"]
        if not found:
            return _not_exported("angular_acceleration", station)
        if found[0].unit != UNITS["angular_acceleration"]:
            return f"the model's angular acceleration is in {found[0].unit!r}, not rad/s^2"
        simulated = _tangential(found[0], measured.radius)
    elif quantity == "acceleration":
        if any(c.quantity == "acceleration" and c.axis for c in model):
            return (
                "an accelerometer without axis (x, y or z of the gear body "
                f"{station!r}) in the bench configuration"
            )
        return (
            "an accelerometer without radius (m) or axis in the bench configuration, and the "
            f"model has no gear-body translation at {station!r}"
        )
    elif quantity in ANGULAR_QUANTITIES:
        found = [c for c in model if c.quantity == quantity]
        if not found:
            return _not_exported(quantity, station)
        simulated = found[0]
    else:
        return f"the model has no {quantity!r} (it exports {', '.join(UNITS)})"
    if simulated.unit != measured.unit:
        return f"units differ: measured {measured.unit!r}, model {simulated.unit!r}"
    return simulated


@dataclass(frozen=True)
class CurvePair:
    """A measured curve and the model's curve of the same quantity and unit at its station
    (for a tangential accelerometer, the model's angular acceleration times its radius)."""

    measured: StationCurve
    simulated: StationCurve
    correlation: float | None

    @property
    def station(self) -> str:
        return self.measured.station

    @property
    def quantity(self) -> str:
        return self.measured.quantity

    @property
    def unit(self) -> str:
        return self.measured.unit

    @property
    def overlay(self) -> str:
        """File name of the pair's overlay CSV."""
        return f"overlay_{self.measured.name}.csv"

    def as_dict(self) -> dict[str, object]:
        return {
            "station": self.station,
            "measured": self.measured.name,
            "simulated": self.simulated.name,
            "quantity": self.quantity,
            "unit": self.unit,
            "radius_m": self.measured.radius,
            "correlation": self.correlation,
            "overlay": self.overlay,
        }


@dataclass(frozen=True)
class NotComparable:
    """A measured curve the model has nothing of the same quantity for, and why."""

    measured: StationCurve
    reason: str

    def as_dict(self) -> dict[str, object]:
        m = self.measured
        return {
            "station": m.station,
            "measured": m.name,
            "quantity": m.quantity,
            "unit": m.unit,
            "reason": self.reason,
        }


@dataclass(frozen=True)
class ModeMatch:
    """A resonance found in both the measurement and the model, in one pair of curves."""

    station: str
    measured: Resonance
    simulated: Resonance
    channel: str = ""
    quantity: str = ""
    unit: str = ""

    @property
    def error_pct(self) -> float:
        """(simulated - measured) / measured frequency, %."""
        return 100.0 * (self.simulated.frequency_hz / self.measured.frequency_hz - 1.0)

    @property
    def amplitude_ratio(self) -> float:
        """Simulated / measured peak amplitude (one quantity and unit)."""
        return self.simulated.amplitude / self.measured.amplitude

    def as_dict(self) -> dict[str, object]:
        return {
            "station": self.station,
            "channel": self.channel,
            "quantity": self.quantity,
            "unit": self.unit,
            "measured_hz": self.measured.frequency_hz,
            "simulated_hz": self.simulated.frequency_hz,
            "error_pct": self.error_pct,
            "measured_rpm": self.measured.rpm,
            "simulated_rpm": self.simulated.rpm,
            "amplitude_ratio": self.amplitude_ratio,
            "measured_damping": self.measured.damping_ratio,
            "simulated_damping": self.simulated.damping_ratio,
        }


#: The columns of :meth:`Comparison.modes_frame` (the keys of :meth:`ModeMatch.as_dict`),
#: :meth:`Comparison.pairs_frame` and :meth:`Comparison.unmatched_frame`.
_MODE_NUMBERS = (
    "measured_hz", "simulated_hz", "error_pct", "measured_rpm", "simulated_rpm",
    "amplitude_ratio", "measured_damping", "simulated_damping",
)  # fmt: skip
_MODE_COLUMNS = ("station", "channel", "quantity", "unit", *_MODE_NUMBERS)
_PAIR_COLUMNS = (
    "station", "measured", "simulated", "quantity", "unit", "radius_m", "correlation",
    "overlay", "comparable", "reason",
)  # fmt: skip
_UNMATCHED_COLUMNS = ("side", "station", "channel", "quantity", "frequency_hz", "rpm")
#: Frequency errors a Comparison's repr lists before it elides the rest.
_REPR_ERRORS = 8


@dataclass(frozen=True, repr=False)
class Comparison:
    """Everything :func:`compare` found.

    Attributes
    ----------
    pairs : list of CurvePair
        The measured and simulated curves compared, one quantity each.
    modes : list of ModeMatch
    unmatched : list of dict
        ``{side, station, channel, quantity, frequency_hz, rpm}`` of the resonances
        without a partner.
    not_comparable : list of NotComparable
        The measured curves with no counterpart of their quantity in the model.
    tolerance : float
    """

    pairs: list[CurvePair]
    modes: list[ModeMatch]
    unmatched: list[dict[str, Any]]
    not_comparable: list[NotComparable]
    tolerance: float

    @property
    def correlation(self) -> dict[str, float | None]:
        """Curve-shape correlation of each pair, by measured channel."""
        return {p.measured.name: p.correlation for p in self.pairs}

    def summary(self) -> dict[str, object]:
        """The JSON summary: pairs, modes, unmatched peaks, the curves not comparable,
        correlation (mean over the pairs)."""
        values = [p.correlation for p in self.pairs if p.correlation is not None]
        return {
            "pairs": [p.as_dict() for p in self.pairs],
            "not_comparable": [n.as_dict() for n in self.not_comparable],
            "modes": [m.as_dict() for m in self.modes],
            "unmatched": self.unmatched,
            "correlation": float(np.mean(values)) if values else None,
            "tolerance_pct": 100 * self.tolerance,
        }

    def modes_frame(self) -> pd.DataFrame:
        """The matched modes, one row each: the keys of :meth:`ModeMatch.as_dict` (``*_hz``
        Hz, ``error_pct`` %, ``*_rpm`` rpm, ``amplitude_ratio`` simulated / measured,
        ``*_damping`` ratios, NaN where not estimated)."""
        import pandas as pd

        rows = [m.as_dict() for m in self.modes]
        return pd.DataFrame(rows, columns=list(_MODE_COLUMNS)).astype(
            dict.fromkeys(_MODE_NUMBERS, float)
        )

    def pairs_frame(self) -> pd.DataFrame:
        """Every measured curve, one row each: the pairs (:meth:`CurvePair.as_dict`,
        ``comparable`` True), then the curves not comparable (``comparable`` False, with
        their ``reason``; no ``simulated``, ``correlation`` or ``overlay``). ``radius_m``
        is a tangential accelerometer's radius (m), ``correlation`` the curves' Pearson
        correlation (NaN with too few common speeds)."""
        import pandas as pd

        rows = [{**p.as_dict(), "comparable": True} for p in self.pairs]
        rows += [{**n.as_dict(), "comparable": False} for n in self.not_comparable]
        return pd.DataFrame(rows, columns=list(_PAIR_COLUMNS)).astype(
            {"radius_m": float, "correlation": float, "comparable": bool}
        )

    def unmatched_frame(self) -> pd.DataFrame:
        """The resonances without a partner, one row each: ``side`` (``"measured"`` or
        ``"simulated"``), ``station``, ``channel`` (the measured curve of the pair),
        ``quantity``, ``frequency_hz`` (Hz) and ``rpm``."""
        import pandas as pd

        return pd.DataFrame(self.unmatched, columns=list(_UNMATCHED_COLUMNS)).astype(
            {"frequency_hz": float, "rpm": float}
        )

    def __repr__(self) -> str:
        errors = [f"{m.error_pct:+.1f}" for m in self.modes]
        if len(errors) > _REPR_ERRORS:
            errors = [*errors[:_REPR_ERRORS], "..."]
        listed = f" (errors {', '.join(errors)} %)" if errors else ""

        def count(items: Sequence[object], noun: str) -> str:
            return f"{len(items)} {noun}{'s' * (len(items) != 1)}"

        return (
            f"<Comparison: {count(self.pairs, 'pair')}, {len(self.not_comparable)} not "
            f"comparable, {count(self.modes, 'mode')} matched{listed}, "
            f"{count(self.unmatched, 'peak')} unmatched; tolerance {100 * self.tolerance:g} %>"
        )


def _curves(
    measured: ResultsFile, simulated: ResultsFile, stations: Sequence[str] | None
) -> list[tuple[StationCurve, StationCurve | str]]:
    """Every measured curve (of ``stations``) with its counterpart or the reason for none."""
    model: dict[str, list[StationCurve]] = {}
    for curve in simulated.stations.values():
        model.setdefault(curve.station, []).append(curve)
    chosen = sorted(measured.stations.values(), key=lambda c: (c.station, c.name))
    for name in stations or []:
        if not any(c.station == name for c in chosen):
            known = ", ".join(sorted({c.station for c in chosen})) or "none"
            raise TorsionlabError(
                f"station {name!r} is not in the measured file (its stations: {known})",
                where="--station",
            )
    if stations:
        chosen = [c for c in chosen if c.station in stations]
    if not any(c.station in model for c in chosen):
        raise TorsionlabError(
            "the files share no station (measured: "
            f"{', '.join(sorted({c.station for c in chosen})) or 'none'}; simulated: "
            f"{', '.join(sorted(model)) or 'none'})",
            where=str(simulated.path),
        )
    return [(c, counterpart(c, model.get(c.station, []))) for c in chosen]


def compare(
    measured: ResultsFile,
    simulated: ResultsFile,
    *,
    stations: Sequence[str] | None = None,
    order: float | None = None,
    tolerance: float = TOLERANCE,
    include_edges: bool = False,
) -> Comparison:
    """Compare a measured and a simulated results file, like with like (see the module
    notes).

    ``order`` (of the input) recomputes the peaks' frequencies from their speeds;
    by default each file's own order.

    Raises
    ------
    TorsionlabError
        If the files share no station, or a requested one is not in the measured file.
    """
    found = _curves(measured, simulated, stations)

    def peaks(curve: StationCurve, own_order: float) -> list[Resonance]:
        kept = [p for p in curve.peaks if include_edges or not p.at_edge]
        if order is None or order == own_order:
            return kept
        return [replace(p, frequency_hz=order * p.rpm / 60.0) for p in kept]

    pairs: list[CurvePair] = []
    modes: list[ModeMatch] = []
    unmatched: list[dict[str, Any]] = []
    not_comparable: list[NotComparable] = []
    for m, s in found:
        if isinstance(s, str):
            not_comparable.append(NotComparable(m, s))
            continue
        pairs.append(CurvePair(m, s, curve_correlation(m.rpm, m.rms, s.rpm, s.rms)))
        matched, lone_m, lone_s = match_resonances(
            peaks(m, measured.order), peaks(s, simulated.order), tolerance=tolerance
        )
        modes += [ModeMatch(m.station, a, b, m.name, m.quantity, m.unit) for a, b in matched]
        for side, lone in (("measured", lone_m), ("simulated", lone_s)):
            unmatched += [
                {"side": side, "station": m.station, "channel": m.name, "quantity": m.quantity,
                 "frequency_hz": p.frequency_hz, "rpm": p.rpm}
                for p in lone
            ]  # fmt: skip
    return Comparison(pairs, modes, unmatched, not_comparable, tolerance)


def write_comparison(
    result: Comparison, folder: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """``compare.json`` (the summary) and one overlay CSV per pair (``overlay_<measured
    channel>.csv``: rpm, measured RMS, simulated RMS interpolated on the measured speeds,
    both in the pair's one unit) into ``folder``, each written atomically; existing files
    are kept unless ``force``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    outputs = {folder / "compare.json": json.dumps(result.summary(), indent=2) + "\n"}
    for pair in result.pairs:
        m, s = pair.measured, pair.simulated
        simulated = np.interp(m.rpm, s.rpm, s.rms, left=np.nan, right=np.nan)
        unit = pair.unit.replace(" ", "_")
        lines = [f"rpm,measured_{unit},simulated_{unit}"]
        lines += [
            f"{r:.6g},{a:.6g},{b:.6g}" for r, a, b in zip(m.rpm, m.rms, simulated, strict=True)
        ]
        outputs[folder / pair.overlay] = "\n".join(lines) + "\n"
    for path in outputs:
        check_output(path, force=force)
    for path, text in outputs.items():
        write_text_atomic(path, text, force=force)
    return folder
