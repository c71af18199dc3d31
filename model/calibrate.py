"""Calibration: shaft stiffnesses fitted to the measured resonance frequencies.

The model's resonances are taken from its linear frequency response to the input
torque's harmonic (U-joints at ratio 1, mesh at its mean stiffness, the loads'
speed regulator as a damper): the RMS of each station against input speed, whose
peaks are where a stepped sweep of the full model puts them when the teeth stay in
contact. Each measured resonance (a results file's peaks, sweep edges left out) is
paired once with the model's nearest peak at the same station; then bounded least
squares (scipy) scales the chosen shafts' stiffnesses (factors between
``bounds``) to minimise the relative frequency errors.

A parameter is reported as not identifiable when the resonances hardly depend on
it: its column of the (relative) Jacobian is below ``IDENTIFIABLE`` of the largest,
or it is nearly a combination of the others (the Jacobian's condition number above
1e6).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace

import numpy as np
from scipy.optimize import least_squares

from torsionlab.errors import ConfigError, TorsionlabError
from torsionlab.model.description import Driveline
from torsionlab.model.response import harmonic_response, response_order
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.resultsfile import ResultsFile

__all__ = ["Calibration", "calibrate", "calibrated_text", "model_peaks"]

#: A parameter moving the resonances less than this share of the most influential one's
#: effect is not identifiable from them.
IDENTIFIABLE = 0.01


def model_peaks(
    driveline: Driveline, rpm: np.ndarray, stations: list[str]
) -> dict[str, list[float]]:
    """Resonance frequencies (Hz, sweep edges left out) of each station's linear RMS curve
    over input speeds ``rpm``."""
    order = response_order(driveline)
    curves = harmonic_response(driveline, rpm)
    return {
        s: [p.frequency_hz for p in find_resonances(rpm, curves[s], order=order) if not p.at_edge]
        for s in stations
    }


@dataclass(frozen=True)
class Calibration:
    """The fitted factors, the errors before and after, and what could not be identified."""

    parameters: list[str]
    factors: dict[str, float]
    pairs: list[tuple[str, float]]  # (station, measured Hz)
    errors_before_pct: list[float]
    errors_after_pct: list[float]
    not_identifiable: list[str]
    driveline: Driveline


def _scaled(driveline: Driveline, names: list[str], factors: np.ndarray) -> Driveline:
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


def calibrate(
    driveline: Driveline,
    measured: ResultsFile,
    parameters: list[str],
    *,
    bounds: tuple[float, float] = (0.25, 4.0),
    tolerance: float = 0.15,
) -> Calibration:
    """Fit scale factors of the named shafts' stiffnesses to the measured resonances.

    Raises
    ------
    TorsionlabError
        If a parameter names no shaft, or no measured resonance pairs with the model's.
    """
    known = {s.name for s in driveline.shafts}
    for name in parameters:
        if name not in known:
            raise TorsionlabError(
                f"no shaft called {name!r} (shafts: {', '.join(sorted(known))})", where="--params"
            )
    model_stations = {n.station for n in driveline.inertias if n.station}
    stations = sorted({c.station for c in measured.stations.values()} & model_stations)
    rpm_all = np.concatenate([c.rpm for c in measured.stations.values()])
    rpm = np.linspace(rpm_all.min(), rpm_all.max(), 600)
    measured_peaks = {
        s: [p.frequency_hz for c in measured.stations.values() if c.station == s
            for p in c.peaks if not p.at_edge]
        for s in stations
    }  # fmt: skip
    start = model_peaks(driveline, rpm, stations)
    pairs: list[tuple[str, float, int]] = []  # station, measured Hz, index of the model's peak
    for s in stations:
        for hz in sorted(set(measured_peaks[s])):
            if not start[s]:
                continue
            k = int(np.argmin([abs(f - hz) for f in start[s]]))
            if abs(start[s][k] - hz) <= tolerance * hz and all(
                (s, k) != (q[0], q[2]) for q in pairs
            ):
                pairs.append((s, hz, k))
    if not pairs:
        raise TorsionlabError(
            "no measured resonance is within the tolerance of one of the model's",
            where=str(measured.path),
        )

    def residuals(log_factors: np.ndarray) -> np.ndarray:
        peaks = model_peaks(_scaled(driveline, parameters, np.exp(log_factors)), rpm, stations)
        out = []
        for s, hz, _ in pairs:
            found = peaks[s]
            # follow the paired peak: the model's peak nearest to its measured partner
            f = min(found, key=lambda x: abs(x - hz)) if found else 0.0
            out.append(f / hz - 1.0)
        return np.array(out)

    x0 = np.zeros(len(parameters))
    before = residuals(x0)
    fit = least_squares(
        residuals, x0, bounds=(np.log(bounds[0]), np.log(bounds[1])), diff_step=1e-3, xtol=1e-10
    )
    jac = fit.jac
    influence = np.linalg.norm(jac, axis=0)
    weak = [name for name, v in zip(parameters, influence, strict=True)
            if v < IDENTIFIABLE * max(influence.max(), 1e-300)]  # fmt: skip
    singular = np.linalg.svd(jac, compute_uv=False) if jac.size else np.array([1.0])
    if singular.size > 1 and singular[-1] < 1e-6 * singular[0] and not weak:
        weak = [parameters[int(np.argmin(influence))]]
    factors = dict(zip(parameters, np.exp(fit.x).tolist(), strict=True))
    return Calibration(
        parameters=parameters,
        factors=factors,
        pairs=[(s, hz) for s, hz, _ in pairs],
        errors_before_pct=(100 * before).tolist(),
        errors_after_pct=(100 * fit.fun).tolist(),
        not_identifiable=weak,
        driveline=_scaled(driveline, parameters, np.exp(fit.x)),
    )


def calibrated_text(text: str, calibration: Calibration) -> str:
    """The description's text with the fitted stiffnesses (``k = ...`` of each named
    shaft), and a header saying what changed and the remaining errors."""
    lines = text.splitlines()
    stiffness = {s.name: s.stiffness for s in calibration.driveline.shafts}
    table = [""] * len(lines)  # the table header each line belongs to
    for i, line in enumerate(lines):
        stripped = line.strip()
        table[i] = stripped if stripped.startswith("[") else (table[i - 1] if i else "")
    for name in calibration.parameters:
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
    header.append(
        "# remaining frequency errors (%): "
        + ", ".join(
            f"{s} {hz:.2f} Hz {e:+.2f}"
            for (s, hz), e in zip(calibration.pairs, calibration.errors_after_pct, strict=True)
        )
    )
    if calibration.not_identifiable:
        header.append(
            "# not identifiable from these resonances: " + ", ".join(calibration.not_identifiable)
        )
    return "\n".join(header + lines) + "\n"
