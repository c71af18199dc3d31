"""Sensitivity of a study's frequencies to its parameters: one least-squares fit each.

For every tracked frequency f (a natural frequency, or a resonance peak of a station's
curve) the done points of a study give a linear fit over all parameters at once,
``f = a + sum_j c_j p_j``, and the table holds each slope normalised at the means,
``c_j mean(p_j) / mean(f)``: the relative change of f per relative change of p_j
(``d ln f / d ln p``, as the calibration's sensitivity matrix; 0.5 for the stiffness of a
lone spring). What is tracked:

* **natural frequencies** by mode number (the n-th lowest elastic mode of every point,
  ``mode 1`` the lowest). Where two modes
  cross within the study's range the index swaps them and the fit mixes the two;
  zero-frequency (rigid-body) modes are left out;
* **resonance peaks** per station: the peaks of the station's RMS angle curve at the base
  point (the done point nearest the parameters' medians), not at a sweep's edge; in every
  other point the nearest peak of that station within :data:`TRACK_TOLERANCE` of the base
  frequency, points with none left out of that fit.

A linear fit is the *average* sensitivity over the study's range (exact for a linear
dependence; for ``f ~ sqrt(k)`` over +-10 % it differs from the derivative at the mean by
about 0.1 %). A parameter that does not vary, or a fit with fewer points than parameters,
gives NaN. A parameter whose mean is 0 (a phase, a mean transmission error about 0) gives a
normalised sensitivity of 0 whatever its effect: vary it about a non-zero value.

Examples
--------
>>> import numpy as np, pandas as pd
>>> k = np.linspace(0.9, 1.1, 5)
>>> parameters = pd.DataFrame({"k": k, "torque": [1.0, 2.0, 1.0, 2.0, 1.0]})
>>> f = 10 * np.sqrt(k)[:, None]
>>> table = sensitivity_table(parameters, np.ones(5, bool), f, pd.DataFrame())
>>> table[["what", "kind"]].iloc[0].tolist(), float(round(table["k"].iloc[0], 2))
(['mode 1', 'natural frequency'], 0.5)
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from torsionlab.model.study import RIGID_BODY_HZ

__all__ = ["TRACK_TOLERANCE", "base_point", "normalised_slopes", "sensitivity_table"]

#: A resonance is the same in another point when its frequency is within this share of the
#: base point's.
TRACK_TOLERANCE = 0.10
#: The table's columns before the parameters'.
COLUMNS = ["what", "kind", "station", "f_hz"]


def normalised_slopes(parameters: np.ndarray, f: np.ndarray) -> np.ndarray:
    """``c_j mean(p_j) / mean(f)`` of the least-squares fit ``f = a + sum c_j p_j``.

    Parameters
    ----------
    parameters : numpy.ndarray
        (points, parameters) values.
    f : numpy.ndarray
        (points,) the frequency at each point.

    Returns
    -------
    numpy.ndarray
        One value per parameter; NaN for one that does not vary, or for all when there are
        too few points.

    Examples
    --------
    >>> p = np.array([[1.0], [2.0], [3.0]])
    >>> normalised_slopes(p, 3 * p[:, 0]).round(6).tolist()  # f proportional to p
    [1.0]
    """
    parameters = np.asarray(parameters, dtype=float)
    f = np.asarray(f, dtype=float)
    result = np.full(parameters.shape[1], np.nan)
    mean = parameters.mean(axis=0) if len(f) else np.zeros(parameters.shape[1])
    spread = parameters.std(axis=0) if len(f) else np.zeros(parameters.shape[1])
    varying = spread > 1e-12 * np.maximum(np.abs(mean), 1.0)
    if not varying.any() or len(f) < int(varying.sum()) + 1 or np.mean(f) == 0:
        return result
    scaled = (parameters[:, varying] - mean[varying]) / spread[varying]  # well conditioned
    design = np.column_stack([np.ones(len(f)), scaled])
    coefficients, *_ = np.linalg.lstsq(design, f, rcond=None)
    result[varying] = coefficients[1:] / spread[varying] * mean[varying] / np.mean(f)
    return result


def base_point(parameters: pd.DataFrame, done: np.ndarray) -> int | None:
    """The done point nearest the parameters' medians (each scaled by its spread), None
    when no point is done."""
    points = np.flatnonzero(done)
    if points.size == 0:
        return None
    values = parameters.to_numpy(dtype=float)[points]
    spread = values.std(axis=0)
    spread[spread == 0] = 1.0
    distance = np.sum(((values - np.median(values, axis=0)) / spread) ** 2, axis=1)
    return int(points[int(np.argmin(distance))])


def sensitivity_table(
    parameters: pd.DataFrame,
    done: np.ndarray,
    natural_frequencies: np.ndarray,
    peaks: pd.DataFrame,
) -> pd.DataFrame:
    """The sensitivity table of a study (see the module documentation).

    Parameters
    ----------
    parameters : pandas.DataFrame
        One row per point, one column per parameter.
    done : numpy.ndarray
        Which points count.
    natural_frequencies : numpy.ndarray
        (points, modes), Hz.
    peaks : pandas.DataFrame
        Columns point, station, quantity, frequency_hz, at_edge (the angle curves' peaks
        are tracked).

    Returns
    -------
    pandas.DataFrame
        Columns what, kind ("natural frequency" or "resonance"), station ("" for modes),
        f_hz (the mean over the fitted points), then one per parameter.
    """
    names = list(parameters.columns)
    values = parameters.to_numpy(dtype=float)
    done = np.asarray(done, dtype=bool)
    rows: list[list[object]] = []
    natural = np.asarray(natural_frequencies, dtype=float)
    for mode in range(natural.shape[1] if natural.ndim == 2 else 0):
        f = natural[:, mode]
        use = done & np.isfinite(f)
        if not use.any() or np.mean(f[use]) <= RIGID_BODY_HZ:
            continue
        slopes = normalised_slopes(values[use], f[use])
        rows.append([f"mode {mode + 1}", "natural frequency", "", float(np.mean(f[use])), *slopes])
    rows += _resonance_rows(values, done, parameters, peaks)
    return pd.DataFrame(rows, columns=[*COLUMNS, *names]).astype({"f_hz": float})


def _resonance_rows(
    values: np.ndarray, done: np.ndarray, parameters: pd.DataFrame, peaks: pd.DataFrame
) -> list[list[object]]:
    base = base_point(parameters, done)
    if base is None or peaks.empty:
        return []
    angle = peaks[(peaks["quantity"] == "angle") & ~peaks["at_edge"].astype(bool)]
    angle = angle[np.isin(angle["point"].to_numpy(), np.flatnonzero(done))]
    rows: list[list[object]] = []
    for station, found in angle.groupby("station", sort=True):
        by_point = {int(p): group["frequency_hz"].to_numpy() for p, group in found.groupby("point")}
        for f0 in np.sort(by_point.get(base, np.empty(0))):
            points, f = [], []
            for point, frequencies in by_point.items():
                nearest = frequencies[np.argmin(np.abs(frequencies - f0))]
                if abs(nearest - f0) <= TRACK_TOLERANCE * f0:
                    points.append(point)
                    f.append(nearest)
            slopes = normalised_slopes(values[points], np.array(f))
            rows.append(
                [f"{station} peak near {f0:.1f} Hz", "resonance", str(station),
                 float(np.mean(f)), *slopes]
            )  # fmt: skip
    return rows
