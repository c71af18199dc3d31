"""Measured against simulated: matched resonances, frequency errors, curve correlation.

:func:`compare` pairs the stations two results files share (a measured channel at a
station with the simulated one of the same name, preferring channels in the same
unit), then for each station:

* matches resonances by frequency (:func:`match_resonances`): the closest pairs first,
  each peak used once, a pair only if the frequencies differ by at most
  ``tolerance`` (relative, default 15 %); what is left is listed as unmatched, not
  forced into pairs; peaks at a sweep's edge take part only with ``include_edges``;
* reports per matched mode the measured and simulated frequency and speed, the error
  ``(simulated - measured) / measured`` in %, the amplitude ratio
  (simulated / measured) and both damping estimates;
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
from typing import Any

import numpy as np

from torsionlab.errors import TorsionlabError, refuse_existing
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.resultsfile import ResultsFile, StationCurve

__all__ = [
    "Comparison",
    "ModeMatch",
    "compare",
    "curve_correlation",
    "match_resonances",
    "write_comparison",
]

#: Resonances further apart than this (relative frequency) are not the same mode.
TOLERANCE = 0.15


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


@dataclass(frozen=True)
class ModeMatch:
    """A resonance found in both the measurement and the model, at one station."""

    station: str
    measured: Resonance
    simulated: Resonance

    @property
    def error_pct(self) -> float:
        """(simulated - measured) / measured frequency, %."""
        return 100.0 * (self.simulated.frequency_hz / self.measured.frequency_hz - 1.0)

    @property
    def amplitude_ratio(self) -> float:
        """Simulated / measured peak amplitude."""
        return self.simulated.amplitude / self.measured.amplitude

    def as_dict(self) -> dict[str, object]:
        return {
            "station": self.station,
            "measured_hz": self.measured.frequency_hz,
            "simulated_hz": self.simulated.frequency_hz,
            "error_pct": self.error_pct,
            "measured_rpm": self.measured.rpm,
            "simulated_rpm": self.simulated.rpm,
            "amplitude_ratio": self.amplitude_ratio,
            "measured_damping": self.measured.damping_ratio,
            "simulated_damping": self.simulated.damping_ratio,
        }


@dataclass(frozen=True)
class Comparison:
    """Everything :func:`compare` found.

    Attributes
    ----------
    pairs : list of (StationCurve, StationCurve)
        The measured and simulated curve of each station compared.
    modes : list of ModeMatch
    unmatched : list of dict
        ``{side, station, frequency_hz, rpm}`` of the resonances without a partner.
    correlation : dict of str to float or None
        Curve-shape correlation per station.
    tolerance : float
    """

    pairs: list[tuple[StationCurve, StationCurve]]
    modes: list[ModeMatch]
    unmatched: list[dict[str, Any]]
    correlation: dict[str, float | None]
    tolerance: float

    def summary(self) -> dict[str, object]:
        """The JSON summary: modes, unmatched peaks, correlation (mean over stations)."""
        values = [c for c in self.correlation.values() if c is not None]
        return {
            "modes": [m.as_dict() for m in self.modes],
            "unmatched": self.unmatched,
            "correlation": float(np.mean(values)) if values else None,
            "correlation_by_station": self.correlation,
            "tolerance_pct": 100 * self.tolerance,
            "stations": [{"measured": m.name, "simulated": s.name} for m, s in self.pairs],
        }


def _pairs(
    measured: ResultsFile, simulated: ResultsFile, stations: Sequence[str] | None
) -> list[tuple[StationCurve, StationCurve]]:
    by_station: dict[str, list[StationCurve]] = {}
    for curve in measured.stations.values():
        by_station.setdefault(curve.station, []).append(curve)
    pairs = []
    for sim in simulated.stations.values():
        if stations and sim.station not in stations:
            continue
        candidates = by_station.get(sim.station, [])
        if candidates:
            same_unit = [c for c in candidates if c.unit == sim.unit]
            pairs.append(((same_unit or candidates)[0], sim))
    if stations:
        missing = sorted(set(stations) - {s.station for _, s in pairs})
        if missing:
            raise TorsionlabError(f"station {missing[0]!r} is not in both files", where="--station")
    if not pairs:
        raise TorsionlabError(
            "the files share no station (measured: "
            f"{', '.join(sorted(by_station)) or 'none'}; simulated: "
            f"{', '.join(sorted(s.station for s in simulated.stations.values())) or 'none'})",
            where=str(simulated.path),
        )
    return pairs


def compare(
    measured: ResultsFile,
    simulated: ResultsFile,
    *,
    stations: Sequence[str] | None = None,
    order: float | None = None,
    tolerance: float = TOLERANCE,
    include_edges: bool = False,
) -> Comparison:
    """Compare a measured and a simulated results file (see the module notes).

    ``order`` (of the input) recomputes the peaks' frequencies from their speeds;
    by default each file's own order.

    Raises
    ------
    TorsionlabError
        If the files share no station, or a requested one.
    """
    pairs = _pairs(measured, simulated, stations)

    def peaks(curve: StationCurve, own_order: float) -> list[Resonance]:
        found = [p for p in curve.peaks if include_edges or not p.at_edge]
        if order is None or order == own_order:
            return found
        return [replace(p, frequency_hz=order * p.rpm / 60.0) for p in found]

    modes: list[ModeMatch] = []
    unmatched: list[dict[str, Any]] = []
    correlation: dict[str, float | None] = {}
    for m, s in pairs:
        matched, lone_m, lone_s = match_resonances(
            peaks(m, measured.order), peaks(s, simulated.order), tolerance=tolerance
        )
        modes += [ModeMatch(s.station, a, b) for a, b in matched]
        for side, lone in (("measured", lone_m), ("simulated", lone_s)):
            unmatched += [
                {"side": side, "station": s.station, "frequency_hz": p.frequency_hz, "rpm": p.rpm}
                for p in lone
            ]
        correlation[s.station] = curve_correlation(m.rpm, m.rms, s.rpm, s.rms)
    return Comparison(pairs, modes, unmatched, correlation, tolerance)


def write_comparison(
    result: Comparison, folder: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """``compare.json`` (the summary) and one overlay CSV per station (rpm, measured RMS,
    simulated RMS interpolated on the measured speeds) into ``folder``, each written
    atomically; existing files are kept unless ``force``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    outputs = {folder / "compare.json": json.dumps(result.summary(), indent=2) + "\n"}
    for m, s in result.pairs:
        rpm = m.rpm
        simulated = np.interp(rpm, s.rpm, s.rms, left=np.nan, right=np.nan)
        lines = [f"rpm,measured_{m.unit.replace(' ', '_')},simulated_{s.unit.replace(' ', '_')}"]
        lines += [f"{r:.6g},{a:.6g},{b:.6g}" for r, a, b in zip(rpm, m.rms, simulated, strict=True)]
        outputs[folder / f"overlay_{s.station}.csv"] = "\n".join(lines) + "\n"
    for path in outputs:
        refuse_existing(path, force=force)
    for path, text in outputs.items():
        temporary = path.with_name(f".{path.name}.tmp")
        temporary.write_text(text)
        os.replace(temporary, path)
    return folder
