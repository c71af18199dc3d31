"""Calibration: shaft stiffnesses fitted to the measured resonances, as far as they
determine them.

Resonances
    The model's resonances come from its linear frequency response to the input
    torque's harmonic (:mod:`~torsionlab.model.response`: U-joints at ratio 1, mesh at
    its mean stiffness, the loads' speed regulator as a damper): each station's RMS
    against input speed, its peaks refined on the exact response. The measured ones
    are a results file's peaks (sweep edges left out), one channel per station (the
    torsional angle, in rad, where the station has one). Peaks of different stations
    within ``GROUP_WIDTH`` of each other are one resonance; its frequency is the median
    of theirs, its *shape* the RMS at its speed at every station measured in rad (the
    model's quantity).

Pairing
    A measured resonance pairs with the model resonance nearest in frequency (closest
    pairs first, each once, within ``tolerance``) whose shape agrees with its own: the
    MAC of the two amplitude vectors, ``(a . b)^2 / ((a . a)(b . b))``, at least
    ``min_mac`` (``MIN_MAC`` = 0.8, the usual threshold of correlated modes) when the
    measured peak shows at two or more of those stations; with fewer, frequency alone
    decides, and ``min_mac=0`` pairs by frequency alone always. A magnitude MAC lacks
    the phase, so unlike modes score higher than with complex shapes; the threshold is
    the upper one for that reason. What does not pair is listed with the reason.

Which factors are fitted
    *Subset selection*, not regularisation. The sensitivity matrix
    ``S[i, j] = d ln f_i / d ln k_j`` of the paired resonances (central differences at
    the start; for a lone spring 0.5, in a chain half the mode's strain-energy share of
    that shaft) is reduced greedily as a column-pivoted QR does: first the factor that
    moves the resonances most, then the one moving them most independently of those
    chosen, while fewer factors than paired resonances are chosen, the independent
    sensitivity stays at least ``MIN_SENSITIVITY`` and the chosen columns' condition
    number at most ``MAX_CONDITION``. Every other factor stays exactly 1 (its start
    value), is written unchanged and is listed with its reason. Tikhonov regularisation
    toward the start would move every factor, the undetermined ones by an amount that
    depends only on the chosen weight, and write that into the model; the subset keeps
    what the resonances cannot tell unchanged and leaves a well-posed fit whose errors
    mean something.

Fit and conditioning
    Bounded least squares (scipy, factors in ``bounds``) of the relative frequency
    errors ``f_model / f_measured - 1``, one per paired resonance, over the log factors
    of the chosen subset; during the fit each pair follows the model resonance nearest
    its measured partner among those whose shape still agrees. Reported: the errors
    before and after, the singular values and condition number of the fitted subset's
    Jacobian at the solution, and each fitted factor's standard error for a
    ``FREQUENCY_UNCERTAINTY`` (1 %) standard error of every measured frequency
    (linearised, ``(J^T J)^-1``).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares, minimize_scalar

from torsionlab._files import check_output, write_text_atomic
from torsionlab.errors import ConfigError, ModelError
from torsionlab.model.description import Driveline
from torsionlab.model.response import response_order, response_solver
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.results import ResultsFile, StationCurve

__all__ = [
    "Calibration",
    "GroupedResonance",
    "ResonancePair",
    "calibrate",
    "calibrated_text",
    "mac",
    "report_lines",
    "write_calibrated",
]

#: Peaks of different stations within this relative frequency of each other are one resonance.
GROUP_WIDTH = 0.02
#: Measured and model resonances further apart than this (relative) do not pair.
TOLERANCE = 0.15
#: Least MAC of the amplitude shapes of a pair (when two or more stations show the peak).
MIN_MAC = 0.8
#: A factor is fitted only if it moves the resonances this much (d ln f / d ln k) by itself.
MIN_SENSITIVITY = 0.02
#: Largest condition number of the fitted subset's sensitivity matrix.
MAX_CONDITION = 100.0
#: Relative standard error of a measured frequency behind the reported standard errors.
FREQUENCY_UNCERTAINTY = 0.01
#: The unit of the channels whose amplitudes make a shape (the model's torsional angle).
SHAPE_UNIT = "rad"
#: Speeds of the model's response grid over the measured range (peaks refined between).
GRID_POINTS = 600
#: Step of the central differences of the sensitivity matrix, in ln k.
LOG_STEP = 1e-3


def mac(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Modal assurance criterion of two amplitude vectors: 1 for the same shape at any
    scale, 0 for shapes with no station in common; 0 if either is all zero.

    Examples
    --------
    >>> mac([1.0, 0.5], [2.0, 1.0]), round(mac([1.0, 0.05], [0.05, 1.0]), 5)
    (1.0, 0.00995)
    """
    x, y = np.abs(np.asarray(a, dtype=np.float64)), np.abs(np.asarray(b, dtype=np.float64))
    denominator = float(x @ x) * float(y @ y)
    return float(x @ y) ** 2 / denominator if denominator > 0 else 0.0


@dataclass(frozen=True)
class GroupedResonance:
    """One resonance as the stations see it.

    Attributes
    ----------
    frequency_hz : float
        Median of its stations' peak frequencies, Hz.
    rpm : float
        Median of their input speeds, rpm.
    peaks_hz : dict of str to float
        Each station showing the peak: its frequency there, Hz.
    shape : dict of str to float
        RMS torsional angle (rad) at ``rpm`` of every station measured in rad.
    """

    frequency_hz: float
    rpm: float
    peaks_hz: dict[str, float]
    shape: dict[str, float]

    def shape_stations_with_peak(self) -> list[str]:
        """The stations of the shape that show the peak."""
        return [s for s in self.shape if s in self.peaks_hz]

    def as_dict(self) -> dict[str, object]:
        return {"frequency_hz": self.frequency_hz, "rpm": self.rpm, "stations": list(self.peaks_hz)}


@dataclass(frozen=True)
class ResonancePair:
    """A measured resonance and the model's (at the start), the MAC of their shapes (None
    where fewer than two stations of the shape show the peak), whether the shape had to
    agree (``shape_checked``), and the frequencies compared: medians over the
    ``stations`` where both show the peak (Hz), with the errors ``model / measured - 1``
    before and after, %."""

    measured: GroupedResonance
    model: GroupedResonance
    stations: list[str]
    measured_hz: float
    model_hz_before: float
    mac: float | None
    shape_checked: bool
    model_hz_after: float
    error_before_pct: float
    error_after_pct: float

    def as_dict(self) -> dict[str, object]:
        return {
            "measured_hz": self.measured_hz,
            "model_hz_before": self.model_hz_before,
            "model_hz_after": self.model_hz_after,
            "stations": self.stations,
            "mac": self.mac,
            "shape_checked": self.shape_checked,
            "error_before_pct": self.error_before_pct,
            "error_after_pct": self.error_after_pct,
        }


@dataclass(frozen=True)
class Calibration:
    """What was fitted, what stayed fixed and why, the pairs and the fit's conditioning.

    Attributes
    ----------
    parameters : list of str
        The shafts asked for.
    factors : dict of str to float
        Stiffness factor of each, 1.0 for the fixed ones.
    fitted : list of str
        The subset fitted, in the order it was chosen.
    fixed : dict of str to str
        The shafts left at their start value, with the reason.
    at_bound : list of str
        Fitted factors that ended on a bound.
    pairs : list of ResonancePair
    unpaired_measured, unpaired_model : list of dict
        Resonances without a partner (``frequency_hz``, ``stations``; the measured with
        a ``reason``).
    sensitivity : numpy.ndarray
        ``d ln f_i / d ln k_j`` at the start, paired resonances by ``parameters``.
    singular_values : numpy.ndarray
        Of the fitted subset's Jacobian at the solution (empty if nothing was fitted).
    condition_number : float or None
        Their ratio, largest to smallest.
    standard_error_pct : dict of str to float
        Relative standard error of each fitted factor, %, for a ``FREQUENCY_UNCERTAINTY``
        error of each measured frequency.
    driveline : Driveline
        The calibrated model.
    """

    parameters: list[str]
    factors: dict[str, float]
    fitted: list[str]
    fixed: dict[str, str]
    at_bound: list[str]
    pairs: list[ResonancePair]
    unpaired_measured: list[dict[str, object]]
    unpaired_model: list[dict[str, object]]
    sensitivity: np.ndarray
    singular_values: np.ndarray
    condition_number: float | None
    standard_error_pct: dict[str, float]
    tolerance: float
    min_mac: float
    driveline: Driveline

    @property
    def rms_error_pct(self) -> tuple[float, float]:
        """RMS of the pairs' errors before and after, %."""
        before = [p.error_before_pct for p in self.pairs]
        after = [p.error_after_pct for p in self.pairs]
        return float(np.sqrt(np.mean(np.square(before)))), float(np.sqrt(np.mean(np.square(after))))

    def summary(self) -> dict[str, object]:
        """JSON-ready summary (``torsionlab calibrate --json``)."""
        before, after = self.rms_error_pct
        return {
            "factors": self.factors,
            "fitted": self.fitted,
            "fixed": self.fixed,
            "at_bound": self.at_bound,
            "pairs": [p.as_dict() for p in self.pairs],
            "unpaired_measured": self.unpaired_measured,
            "unpaired_model": self.unpaired_model,
            "rms_error_before_pct": before,
            "rms_error_after_pct": after,
            "conditioning": {
                "condition_number": self.condition_number,
                "singular_values": self.singular_values.tolist(),
                "standard_error_pct": self.standard_error_pct,
                "frequency_uncertainty_pct": 100 * FREQUENCY_UNCERTAINTY,
            },
            "sensitivity": {
                "parameters": self.parameters,
                "measured_hz": [p.measured_hz for p in self.pairs],
                "d_ln_f_d_ln_k": self.sensitivity.tolist(),
            },
            "tolerance_pct": 100 * self.tolerance,
            "min_mac": self.min_mac,
        }


def _scaled(driveline: Driveline, names: Sequence[str], factors: np.ndarray) -> Driveline:
    scale = dict(zip(names, factors, strict=True))
    return replace(
        driveline,
        shafts=tuple(
            replace(
                s,
                stiffness=s.stiffness * scale[s.name],
                damping=s.damping * np.sqrt(scale[s.name]),  # keeps eq. 12's damping ratio
            )
            if s.name in scale
            else s
            for s in driveline.shafts
        ),
    )


def _group(peaks: dict[str, list[tuple[float, float]]]) -> list[tuple[float, dict[str, float]]]:
    """Each station's (rpm, Hz) peaks grouped into resonances: (median rpm, station -> Hz)."""
    ordered = sorted((hz, station, rpm) for station, found in peaks.items() for rpm, hz in found)
    groups: list[list[tuple[float, str, float]]] = []
    for hz, station, rpm in ordered:
        current = groups[-1] if groups else None
        if (
            current is not None
            and hz <= current[0][0] * (1 + GROUP_WIDTH)
            and all(station != member[1] for member in current)
        ):
            current.append((hz, station, rpm))
        else:
            groups.append([(hz, station, rpm)])
    return [(float(np.median([m[2] for m in g])), {m[1]: m[0] for m in g}) for g in groups]


def _resonances(
    grouped: list[tuple[float, dict[str, float]]], shape_at: Callable[[float], dict[str, float]]
) -> list[GroupedResonance]:
    return [
        GroupedResonance(float(np.median(list(peaks.values()))), rpm, peaks, shape_at(rpm))
        for rpm, peaks in grouped
    ]


def _channel(curves: list[StationCurve]) -> StationCurve:
    """A station's channel for calibration: the one measured in the model's unit, if any."""
    return next((c for c in curves if c.unit == SHAPE_UNIT), curves[0])


def _measured_resonances(
    channels: dict[str, StationCurve], shape_stations: list[str]
) -> list[GroupedResonance]:
    peaks = {
        s: [(p.rpm, p.frequency_hz) for p in c.peaks if not p.at_edge] for s, c in channels.items()
    }

    def shape_at(rpm: float) -> dict[str, float]:
        shape = {}
        for s in shape_stations:
            c = channels[s]
            good = np.isfinite(c.rms)
            shape[s] = float(np.interp(rpm, c.rpm[good], c.rms[good])) if good.any() else 0.0
        return shape

    return _resonances(_group(peaks), shape_at)


def _model_resonances(
    driveline: Driveline, rpm: np.ndarray, stations: list[str], shape_stations: list[str]
) -> list[GroupedResonance]:
    """The model's resonances at ``stations`` over the speeds ``rpm``, each peak refined
    on the exact response between the grid's points."""
    solve = response_solver(driveline)
    order = response_order(driveline)
    curves = solve(rpm)
    peaks: dict[str, list[tuple[float, float]]] = {}
    for s in stations:
        found = []
        for p in find_resonances(rpm, curves[s], order=order):
            if p.at_edge:
                continue
            k = int(np.searchsorted(rpm, p.rpm))
            best = minimize_scalar(
                lambda r, s=s: -float(solve(np.array([r]))[s][0]),
                bounds=(float(rpm[max(k - 2, 0)]), float(rpm[min(k + 1, rpm.size - 1)])),
                method="bounded",
                options={"xatol": 1e-7},
            )
            found.append((float(best.x), order * float(best.x) / 60.0))
        peaks[s] = found

    def shape_at(r: float) -> dict[str, float]:
        at = solve(np.array([r]))
        return {s: float(at[s][0]) for s in shape_stations}

    return _resonances(_group(peaks), shape_at)


def _distance(model: GroupedResonance, measured: GroupedResonance) -> float:
    return abs(model.frequency_hz / measured.frequency_hz - 1.0)


def _shape_mac(measured: GroupedResonance, model: GroupedResonance) -> float | None:
    """MAC of the two shapes, or None where fewer than two of its stations show the peak."""
    if len(measured.shape_stations_with_peak()) < 2:
        return None
    keys = list(measured.shape)
    return mac([measured.shape[k] for k in keys], [model.shape[k] for k in keys])


def _agrees(shape: float | None, min_mac: float) -> bool:
    return min_mac == 0 or shape is None or shape >= min_mac


def _pair(
    measured: list[GroupedResonance],
    model: list[GroupedResonance],
    *,
    tolerance: float,
    min_mac: float,
) -> tuple[list[tuple[int, int, float | None]], list[dict[str, object]], list[dict[str, object]]]:
    """Pairs (measured index, model index, MAC), then the unpaired of each side."""
    candidates = []
    for i, m in enumerate(measured):
        for j, s in enumerate(model):
            d, shape = _distance(s, m), _shape_mac(m, s)
            if d <= tolerance and _agrees(shape, min_mac):
                candidates.append((d, i, j, shape))
    pairs: list[tuple[int, int, float | None]] = []
    for _, i, j, shape in sorted(candidates, key=lambda c: c[:3]):
        if all(i != p[0] and j != p[1] for p in pairs):
            pairs.append((i, j, shape))
    pairs.sort(key=lambda p: measured[p[0]].frequency_hz)
    lone_measured = [
        {**m.as_dict(), "reason": _why_unpaired(m, model, tolerance=tolerance, min_mac=min_mac)}
        for i, m in enumerate(measured)
        if all(p[0] != i for p in pairs)
    ]
    lone_model = [s.as_dict() for j, s in enumerate(model) if all(p[1] != j for p in pairs)]
    return pairs, lone_measured, lone_model


def _why_unpaired(
    m: GroupedResonance, model: list[GroupedResonance], *, tolerance: float, min_mac: float
) -> str:
    if not model:
        return "the model has no resonance in the measured speed range"
    nearest = min(model, key=lambda r: _distance(r, m))
    d = 100 * (nearest.frequency_hz / m.frequency_hz - 1)
    if abs(d) > 100 * tolerance:
        return (
            f"no model resonance within {100 * tolerance:g} % (nearest {nearest.frequency_hz:.2f}"
            f" Hz, {d:+.1f} %)"
        )
    shape = _shape_mac(m, nearest)
    if not _agrees(shape, min_mac):
        return (
            f"model {nearest.frequency_hz:.2f} Hz ({d:+.1f} %) has another shape "
            f"(MAC {shape:.2f} < {min_mac:g})"
        )
    return f"model {nearest.frequency_hz:.2f} Hz pairs with a closer measured resonance"


def _check_parameters(driveline: Driveline, parameters: Sequence[str]) -> list[str]:
    known = {s.name for s in driveline.shafts}
    names = list(parameters)
    if not names:
        raise ConfigError("name at least one shaft to fit", where="parameters")
    for name in names:
        if name not in known:
            raise ConfigError(
                f"no shaft called {name!r} (shafts: {', '.join(sorted(known))})",
                where="parameters",
            )
        if names.count(name) > 1:
            raise ConfigError(f"shaft {name!r} is named twice", where="parameters")
    return names


def _select(
    sensitivity: np.ndarray, names: list[str], resonances: int
) -> tuple[list[int], dict[str, str]]:
    """The subset to fit (column indices, in the order chosen) and every other's reason."""
    largest = np.abs(sensitivity).max(axis=0) if sensitivity.size else np.zeros(len(names))
    fixed = {
        names[j]: f"moves no paired resonance (largest |d ln f / d ln k| {largest[j]:.2g} < "
        f"{MIN_SENSITIVITY:g})"
        for j in range(len(names))
        if largest[j] < MIN_SENSITIVITY
    }
    remaining = [j for j in range(len(names)) if names[j] not in fixed]
    chosen: list[int] = []
    while remaining:
        columns = sensitivity[:, remaining]
        if chosen:
            basis, _ = np.linalg.qr(sensitivity[:, chosen])
            columns = columns - basis @ (basis.T @ columns)
        independent = np.linalg.norm(columns, axis=0)
        best = int(np.argmax(independent))
        taken = ", ".join(names[c] for c in chosen)
        if len(chosen) >= resonances:
            reason = (
                f"{resonances} paired resonance{'s' if resonances > 1 else ''} determine at "
                f"most {resonances} factor{'s' if resonances > 1 else ''}; {taken} move them more"
            )
            fixed |= {names[j]: reason for j in remaining}
            break
        if independent[best] < MIN_SENSITIVITY:
            fixed |= {
                names[j]: f"acts as a combination of {taken} (independent sensitivity "
                f"{independent[k]:.2g} < {MIN_SENSITIVITY:g})"
                for k, j in enumerate(remaining)
            }
            break
        j = remaining.pop(best)
        condition = float(np.linalg.cond(sensitivity[:, [*chosen, j]]))
        if condition > MAX_CONDITION:
            fixed[names[j]] = (
                f"fitting it with {taken} gives condition number {condition:.3g} > "
                f"{MAX_CONDITION:g}"
            )
            continue
        chosen.append(j)
    return chosen, {n: fixed[n] for n in names if n in fixed}


@dataclass(frozen=True)
class _Partner:
    """A pair as the fit sees it: the stations where both show the peak and the measured
    frequency there (their median, Hz)."""

    measured: GroupedResonance
    model: GroupedResonance
    mac: float | None
    stations: tuple[str, ...]
    measured_hz: float


def _partner(measured: GroupedResonance, model: GroupedResonance, shape: float | None) -> _Partner:
    common = tuple(s for s in measured.peaks_hz if s in model.peaks_hz) or tuple(measured.peaks_hz)
    hz = float(np.median([measured.peaks_hz[s] for s in common]))
    return _Partner(measured, model, shape, common, hz)


@dataclass(frozen=True)
class _Problem:
    """The paired resonances' frequencies in the model, for any stiffness factors."""

    driveline: Driveline
    rpm: np.ndarray
    stations: list[str]
    shape_stations: list[str]
    partners: list[_Partner]
    min_mac: float

    def frequencies(self, names: Sequence[str], log_factors: np.ndarray) -> np.ndarray:
        """The model's frequency of each pair (Hz) with the named shafts scaled by
        ``exp(log_factors)``: of the resonance nearest its measured partner among those
        whose shape agrees, the median over the pair's stations."""
        scaled = _scaled(self.driveline, names, np.exp(log_factors))
        return self.frequencies_of(
            _model_resonances(scaled, self.rpm, self.stations, self.shape_stations)
        )

    def frequencies_of(self, found: Sequence[GroupedResonance]) -> np.ndarray:
        """Each pair's frequency (Hz) among the model resonances ``found`` (see
        :meth:`frequencies`)."""
        out = []
        for p in self.partners:
            agreeing = [r for r in found if _agrees(_shape_mac(p.measured, r), self.min_mac)]
            if not agreeing:
                out.append(0.0)  # the resonance is gone: the largest possible error
                continue
            r = min(agreeing, key=lambda x: _distance(x, p.measured))
            there = [r.peaks_hz[s] for s in p.stations if s in r.peaks_hz]
            out.append(float(np.median(there)) if there else r.frequency_hz)
        return np.array(out)

    def sensitivity(self, names: Sequence[str]) -> np.ndarray:
        """``d ln f_i / d ln k_j`` at the start (central differences), pairs by ``names``."""
        out = np.empty((len(self.partners), len(names)))
        step = np.array([LOG_STEP])
        for j, name in enumerate(names):
            up, down = self.frequencies([name], step), self.frequencies([name], -step)
            with np.errstate(divide="ignore", invalid="ignore"):
                out[:, j] = np.nan_to_num(np.log(up / down) / (2 * LOG_STEP))
        return out


def _conditioning(jac: np.ndarray, fitted: list[str]) -> tuple[np.ndarray, float, dict[str, float]]:
    """Singular values and condition number of the fit's Jacobian, and each factor's
    relative standard error (%) for a ``FREQUENCY_UNCERTAINTY`` error of every frequency:
    the diagonal of ``(J^T J)^-1 = V diag(1 / s^2) V^T``."""
    _, singular, rows = np.linalg.svd(jac, full_matrices=False)
    if singular.size < len(fitted) or singular[-1] <= 0:
        return singular, math.inf, {}
    spread = np.sqrt(((rows / singular[:, None]) ** 2).sum(axis=0))
    errors = {
        n: 100 * FREQUENCY_UNCERTAINTY * float(v) for n, v in zip(fitted, spread, strict=True)
    }
    return singular, float(singular[0] / singular[-1]), errors


def calibrate(
    driveline: Driveline,
    measured: ResultsFile,
    parameters: Sequence[str],
    *,
    bounds: tuple[float, float] = (0.25, 4.0),
    tolerance: float = TOLERANCE,
    min_mac: float = MIN_MAC,
) -> Calibration:
    """Fit stiffness factors of the named shafts to the measured resonances (see the
    module notes): those the resonances determine, the others left at 1.

    Parameters
    ----------
    driveline : Driveline
        The model at its start values (it needs an ``[excitation]``).
    measured : ResultsFile
        A measurement's resonances and RMS curves (``torsionlab process``).
    parameters : sequence of str
        Names of the shafts whose stiffness may be scaled.
    bounds : (float, float)
        Smallest and largest factor, around 1.
    tolerance : float
        Largest relative frequency difference of a pair.
    min_mac : float
        Least shape MAC of a pair (0: frequency alone pairs).

    Raises
    ------
    ConfigError
        If a parameter names no shaft, or twice; if the files share no station.
    ModelError
        If no measured resonance pairs with one of the model's.
    ValueError
        If ``bounds``, ``tolerance`` or ``min_mac`` are out of range.
    """
    low, high = bounds
    if not (0 < low < 1 < high and math.isfinite(high)):
        raise ValueError(f"{bounds=} must be (low, high) with 0 < low < 1 < high")
    if not 0 < tolerance < 1:
        raise ValueError(f"{tolerance=} must be in (0, 1)")
    if not 0 <= min_mac <= 1:
        raise ValueError(f"{min_mac=} must be in [0, 1]")
    names = _check_parameters(driveline, parameters)
    model_stations = {n.station for n in driveline.inertias if n.station}
    by_station: dict[str, list[StationCurve]] = {}
    for curve in measured.stations.values():
        if curve.station in model_stations:
            by_station.setdefault(curve.station, []).append(curve)
    if not by_station:
        raise ConfigError(
            f"the measurement shares no station with the model {driveline.name!r} (measured: "
            f"{', '.join(sorted({c.station for c in measured.stations.values()})) or 'none'}; "
            f"model: {', '.join(sorted(model_stations)) or 'none'})",
            where=str(measured.path),
        )
    channels = {s: _channel(curves) for s, curves in sorted(by_station.items())}
    stations = list(channels)
    shape_stations = [s for s, c in channels.items() if c.unit == SHAPE_UNIT]
    rpm_all = np.concatenate([c.rpm for c in channels.values()])
    rpm_all = rpm_all[np.isfinite(rpm_all)]
    if rpm_all.size < 2 or rpm_all.min() == rpm_all.max():
        raise ConfigError(
            "the measurement's RMS curves cover no speed range", where=str(measured.path)
        )
    rpm = np.linspace(rpm_all.min(), rpm_all.max(), GRID_POINTS)
    seen = _measured_resonances(channels, shape_stations)
    start = _model_resonances(driveline, rpm, stations, shape_stations)
    pairing, lone_measured, lone_model = _pair(seen, start, tolerance=tolerance, min_mac=min_mac)
    if not pairing:
        reasons = "; ".join(f"{r['frequency_hz']:.2f} Hz: {r['reason']}" for r in lone_measured)
        raise ModelError(
            "no measured resonance pairs with one of the model's ("
            + (reasons or "the measurement shows none away from the sweep's edges")
            + ("; a least MAC of 0 pairs by frequency alone)" if "MAC" in reasons else ")"),
            where=str(measured.path),
        )
    partners = [_partner(seen[i], start[j], shape) for i, j, shape in pairing]
    problem = _Problem(driveline, rpm, stations, shape_stations, partners, min_mac)
    measured_hz = np.array([p.measured_hz for p in partners])
    before = problem.frequencies_of(start)  # the unscaled model, solved once already
    sensitivity = problem.sensitivity(names)
    chosen, fixed = _select(sensitivity, names, len(partners))
    fitted = [names[j] for j in chosen]
    x = np.zeros(len(fitted))
    after = before
    singular = np.empty(0)
    condition: float | None = None
    errors: dict[str, float] = {}
    if fitted:
        fit = least_squares(
            lambda v: problem.frequencies(fitted, v) / measured_hz - 1.0,
            x,
            bounds=(math.log(low), math.log(high)),
            jac="3-point",
            diff_step=LOG_STEP,
            xtol=1e-10,
            ftol=1e-12,
        )
        x = fit.x
        after = problem.frequencies(fitted, x)
        singular, condition, errors = _conditioning(fit.jac, fitted)
    edge = 1e-6
    at_bound = [n for n, v in zip(fitted, x, strict=True)
                if v <= math.log(low) + edge or v >= math.log(high) - edge]  # fmt: skip
    pairs = [
        ResonancePair(
            measured=p.measured,
            model=p.model,
            stations=list(p.stations),
            measured_hz=p.measured_hz,
            model_hz_before=float(b),
            mac=p.mac,
            shape_checked=p.mac is not None and min_mac > 0,
            model_hz_after=float(a),
            error_before_pct=float(100 * (b / p.measured_hz - 1)),
            error_after_pct=float(100 * (a / p.measured_hz - 1)),
        )
        for p, b, a in zip(partners, before, after, strict=True)
    ]
    return Calibration(
        parameters=names,
        factors=dict.fromkeys(names, 1.0) | dict(zip(fitted, np.exp(x).tolist(), strict=True)),
        fitted=fitted,
        fixed=fixed,
        at_bound=at_bound,
        pairs=pairs,
        unpaired_measured=lone_measured,
        unpaired_model=lone_model,
        sensitivity=sensitivity,
        singular_values=singular,
        condition_number=condition,
        standard_error_pct=errors,
        tolerance=tolerance,
        min_mac=min_mac,
        driveline=_scaled(driveline, fitted, np.exp(x)),
    )


def report_lines(calibration: Calibration) -> list[str]:
    """The calibration in a few lines of text: factors, conditioning, pairs, unpaired."""
    c = calibration
    lines = [
        "fitted: "
        + (
            ", ".join(
                f"{n} x{c.factors[n]:.4f}"
                + (
                    f" (+/- {c.standard_error_pct[n]:.1f} % per 1 % frequency error)"
                    if n in c.standard_error_pct
                    else ""
                )
                for n in c.fitted
            )
            or "none"
        )
    ]
    lines += [f"fixed at x1: {n}: {reason}" for n, reason in c.fixed.items()]
    lines += [f"at a bound: {n} x{c.factors[n]:.4f}" for n in c.at_bound]
    if c.condition_number is not None:
        lines.append(
            f"conditioning of the fitted subset: condition number {c.condition_number:.3g}, "
            "singular values " + ", ".join(f"{v:.3g}" for v in c.singular_values)
        )
    before, after = c.rms_error_pct
    lines.append(f"paired resonances (RMS error {before:.2f} % -> {after:.2f} %):")
    for p in c.pairs:
        shape = "MAC -" if p.mac is None else f"MAC {p.mac:.2f}"
        shape += "" if p.shape_checked else " (frequency only)"
        lines.append(
            f"  measured {p.measured_hz:7.2f} Hz ~ model {p.model_hz_before:7.2f} Hz -> "
            f"{p.model_hz_after:7.2f} Hz ({len(p.stations)} stations), {shape}: error "
            f"{p.error_before_pct:+6.2f} % -> {p.error_after_pct:+6.2f} %"
        )
    lines += [
        f"unpaired measured {r['frequency_hz']:.2f} Hz: {r['reason']}" for r in c.unpaired_measured
    ]
    lines += [f"unpaired model {r['frequency_hz']:.2f} Hz" for r in c.unpaired_model]
    lines.append("sensitivity d ln f / d ln k at the start (rows: measured resonances):")
    lines.append(" " * 12 + "".join(f"{n:>9}" for n in c.parameters))
    for p, row in zip(c.pairs, c.sensitivity, strict=True):
        lines.append(f"  {p.measured_hz:7.2f} Hz" + "".join(f"{v:9.4f}" for v in row))
    return lines


def calibrated_text(text: str, calibration: Calibration) -> str:
    """The description's text with the fitted stiffnesses (``k = ...`` of each fitted
    shaft; the fixed ones unchanged) and a header of comments: the factors, the fixed
    shafts with their reasons, the conditioning and the pairs."""
    lines = text.splitlines()
    stiffness = {s.name: s.stiffness for s in calibration.driveline.shafts}
    table = [""] * len(lines)  # the table header each line belongs to
    for i, line in enumerate(lines):
        stripped = line.strip()
        table[i] = stripped if stripped.startswith("[") else (table[i - 1] if i else "")
    for name in calibration.fitted:
        # the [[shaft]] table whose name is this one, and its k
        pattern = rf'\s*name\s*=\s*["\']{re.escape(name)}["\']'
        start = next(
            (
                i
                for i, line in enumerate(lines)
                if table[i] == "[[shaft]]" and re.match(pattern, line)
            ),
            None,
        )
        if start is None:
            raise ConfigError(f"shaft {name!r} has no 'name = \"{name}\"' line to update")
        for i in range(start + 1, len(lines)):
            if lines[i].lstrip().startswith("[["):
                raise ConfigError(f"shaft {name!r} gives no 'k = ...' to update")
            if re.match(r"\s*k\s*=", lines[i]):
                lines[i] = (
                    f"k = {stiffness[name]:.8g}  # calibrated x{calibration.factors[name]:.4f}"
                )
                break
    header = ["# Calibrated by torsionlab calibrate: stiffness factors " + ", ".join(
        f"{n} x{f:.4f}" for n, f in calibration.factors.items())]  # fmt: skip
    header += [f"# {line}" for line in report_lines(calibration)]
    return "\n".join(header + lines) + "\n"


def write_calibrated(
    calibration: Calibration, out: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """Write the calibrated description (:func:`calibrated_text` of the model's file)
    to ``out`` atomically (a temporary file renamed over it).

    Raises
    ------
    RunFileError
        If ``out`` exists and ``force`` is false.
    ConfigError
        If the model was not read from a file.
    """
    out = Path(out)
    check_output(out, force=force)
    source = calibration.driveline.source
    if not source:
        raise ConfigError("the model was not read from a file: nothing to rewrite", where=str(out))
    text = calibrated_text(Path(source).read_text(encoding="utf-8"), calibration)
    return write_text_atomic(out, text, force=True)
