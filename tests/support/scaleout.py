"""Campaigns and parameter studies made of synthetic numbers, shaped as the readers give them
(``processing/results/campaign.py``'s ``Campaign``, ``model/studyfile.py``'s ``Study``:
pandas tables and xarray arrays with the contract's columns, dims and units), for the reports'
tests: every number known beforehand.

- ``synthetic_campaign(folder)``: five runs (three torque fluctuations, each processed or
  skipped; one run with two tags; one failed), their results files written with
  ``support.resonances``: one station, resonances near 35 and 55.7 Hz shifted per run by
  ``CAMPAIGN_SHIFTS``.
- ``synthetic_study(path, points_done=None)``: a 2-parameter grid (``k1`` in N m/rad, a
  dimensionless ``damping_factor``) over two stations, natural frequencies and peaks as
  known functions of the parameters; ``points_done`` leaves the later points undone
  (a partial study).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import xarray as xr

from torsionlab.processing.results import ResultsFile, read_results

from support.resonances import RPM, curve, results_file

#: Per run: (tags, status, relative shift of its resonances, or None when it failed).
CAMPAIGN_RUNS = {
    "td-050": ("torque=50", "processed", -0.01),
    "td-100": ("torque=100; bench=a", "processed", 0.0),
    "td-100b": ("bench=a; torque=100", "skipped", 0.005),
    "td-150": ("torque=150", "processed", 0.02),
    "broken": ("torque=200", "failed", None),
}
CAMPAIGN_HZ = (35.0, 55.7)
STATION = "rear_axle_input"
FAILED_ERROR = "not an HDF5 file (runs/broken.h5)"


@dataclass(frozen=True)
class SyntheticCampaign:
    """A ``Campaign`` as the contract has it."""

    folder: Path
    runs: pd.DataFrame
    resonances: pd.DataFrame

    def results(self, run: str) -> ResultsFile:
        path = self.runs.set_index("run").loc[run, "results_path"]
        return read_results(path)

    def tags(self) -> list[str]:
        return sorted({t.strip() for tags in self.runs["tags"] for t in tags.split(";") if t})


def campaign_frequencies(run: str) -> list[float]:
    """The frequencies of a run's resonances (Hz)."""
    shift = CAMPAIGN_RUNS[run][2]
    assert shift is not None
    return [f * (1 + shift) for f in CAMPAIGN_HZ]


def synthetic_campaign(folder: Path) -> SyntheticCampaign:
    folder.mkdir(parents=True, exist_ok=True)
    runs, resonances = [], []
    for run, (tags, status, shift) in CAMPAIGN_RUNS.items():
        failed = shift is None
        path = (
            ""
            if failed
            else str(
                results_file(
                    folder / f"{run}.h5", STATION, "rad", campaign_frequencies(run), name="enc_rai"
                )
            )
        )
        runs.append(
            {
                "run": run,
                "run_path": f"runs/{run}.h5",
                "results_path": path,
                "status": status,
                "error": FAILED_ERROR if failed else "",
                "tags": tags,
                "input_sha256": "0" * 64,
                "rpm_min": np.nan if failed else RPM[0],
                "rpm_max": np.nan if failed else RPM[-1],
                "wall_s": 1.5,
            }
        )
        if failed:
            continue
        for peak in read_results(path).stations["enc_rai"].peaks:
            resonances.append(
                {
                    "run": run,
                    "tags": tags,
                    "station": STATION,
                    "channel": "enc_rai",
                    "unit": "rad",
                    "curve": "rms",
                    "order": 2.0,
                    "sweep": 0,
                    "direction": "up",
                    "rpm": peak.rpm,
                    "frequency_hz": peak.frequency_hz,
                    "amplitude": peak.amplitude,
                    "damping_ratio": np.nan,
                    "at_edge": peak.at_edge,
                }
            )
        # an order cut's resonance: not an overall-RMS one, never in the spread
        resonances.append({**resonances[-1], "curve": "order_cut", "frequency_hz": 300.0})
    return SyntheticCampaign(folder, pd.DataFrame(runs), pd.DataFrame(resonances))


# -- studies ------------------------------------------------------------------------------

K11 = (1.0e4, 2.0e4, 3.0e4)  # N m/rad
TD2 = (50.0, 100.0)  # N m
UNITS = {"k11": "N m/rad", "td2": "N m"}
STATIONS = ("flywheel", "rear_axle_input")
MODE_BASE_HZ = (12.0, 40.0)
STUDY_RPM = RPM[::20]  # 800 ... 2980 rpm
STUDY_TOML = """
[study]
title = "k11 and td2"
model = "paper-2020"
[sweep]
rpm = "800:2980:20"
[[parameter]]
name = "k11"
target = "shaft[k11].k"
values = [1e4, 2e4, 3e4]
[[parameter]]
name = "td2"
target = "excitation.torque_amplitude"
values = [50, 100]
"""
SENSITIVITY = pd.DataFrame({
    "what": ["mode 1", "mode 2", "rear_axle_input peak near 40.0 Hz"],
    "kind": ["natural frequency", "natural frequency", "resonance"],
    "station": ["", "", "rear_axle_input"],
    "f_hz": [12.0, 40.0, 40.0],
    "k11": [0.5, 0.1, 0.12],
    "td2": [0.0, -0.01, -0.02],
})  # fmt: skip


@dataclass(frozen=True)
class SyntheticStudy:
    """A ``Study`` as the contract has it."""

    path: Path
    title: str
    model: str
    spec_sha256: str
    parameters: pd.DataFrame
    units: dict[str, str]
    done: np.ndarray
    errors: dict[int, str]
    rms: xr.Dataset
    natural_frequencies: xr.DataArray
    peaks: pd.DataFrame
    sensitivity: pd.DataFrame = field(default_factory=lambda: SENSITIVITY.copy())

    def curves(self, station: str, quantity: str = "angle") -> xr.DataArray:
        return self.rms[quantity].sel(station=station)


def grid() -> pd.DataFrame:
    """The study's points: every k11 with every td2 (k11 the slower), index ``point``."""
    points = pd.DataFrame([(k, t) for k in K11 for t in TD2], columns=["k11", "td2"])
    points.index.name = "point"
    return points


def mode_hz(k11: float) -> np.ndarray:
    """The natural frequencies at ``k11`` (Hz): sqrt(k11 / K11[0]) times the base ones."""
    return np.asarray(MODE_BASE_HZ) * np.sqrt(k11 / K11[0])


def point_angle(k11: float, td2: float) -> np.ndarray:
    """A point's RMS angle (rad), (station, rpm): station k scaled by k + 1, and by td2."""
    one = curve(STUDY_RPM, mode_hz(k11)) * td2 / TD2[0]
    return np.stack([(s + 1) * one for s in range(len(STATIONS))])


def point_peaks(point: int, k11: float, td2: float) -> list[dict]:
    """A point's peaks: its second mode at every station (amplitude (k + 1) td2 / 5000 rad)."""
    f = float(mode_hz(k11)[1])
    return [{"point": point, "station": station, "quantity": "angle", "rpm": 30 * f,
             "frequency_hz": f, "amplitude": (s + 1) * td2 / 5000, "at_edge": False}
            for s, station in enumerate(STATIONS)]  # fmt: skip


def synthetic_study(path: Path, *, points_done: int | None = None,
                    failed: dict[int, str] | None = None) -> SyntheticStudy:  # fmt: skip
    """The study with the first ``points_done`` points done (all by default) but the
    ``failed`` ones (point -> error)."""
    parameters = grid()
    n = len(parameters)
    done = np.arange(n) < (n if points_done is None else points_done)
    errors = dict(failed or {})
    done[list(errors)] = False
    angle = np.full((n, len(STATIONS), STUDY_RPM.size), np.nan)
    frequencies = np.full((n, len(MODE_BASE_HZ)), np.nan)
    peaks = []
    for point, (k11, td2) in enumerate(parameters.itertuples(index=False)):
        if done[point]:
            angle[point], frequencies[point] = point_angle(k11, td2), mode_hz(k11)
            peaks += point_peaks(point, k11, td2)
    dims = ("point", "station", "rpm")
    rms = xr.Dataset(
        {
            "angle": (dims, angle, {"unit": "rad"}),
            "angular_velocity": (dims, angle * 10, {"unit": "rad/s"}),
            "angular_acceleration": (dims, angle * 100, {"unit": "rad/s^2"}),
        },
        coords={"point": np.arange(n), "station": list(STATIONS),
                "rpm": ("rpm", STUDY_RPM, {"unit": "rpm"})},
    )  # fmt: skip
    natural = xr.DataArray(frequencies, dims=("point", "mode"),
                           coords={"point": np.arange(n), "mode": [1, 2]}, attrs={"unit": "Hz"})  # fmt: skip
    peak_table = pd.DataFrame(peaks, columns=["point", "station", "quantity", "rpm",
                                              "frequency_hz", "amplitude", "at_edge"])  # fmt: skip
    return SyntheticStudy(path, "k11 and td2", "paper-2020", "f" * 64, parameters, dict(UNITS),
                          done, errors, rms, natural, peak_table)  # fmt: skip


def write_study_file(path: Path, *, points_done: int | None = None,
                     failed: dict[int, str] | None = None) -> Path:  # fmt: skip
    """A real study file (``model/studyfile.py``'s writer) of :data:`STUDY_TOML` holding
    the synthetic points' results: the first ``points_done`` done but the ``failed`` ones."""
    from torsionlab.model.study import PointResult, parse_study_spec, plan
    from torsionlab.model.studyfile import StudyWriter

    spec = parse_study_spec(STUDY_TOML)
    points = plan(spec)
    assert points.to_numpy().tolist() == grid().to_numpy().tolist()
    errors = failed or {}
    with StudyWriter.create(path, spec, points, stations=list(STATIONS),
                            modes=len(MODE_BASE_HZ)) as writer:  # fmt: skip
        for point, (k11, td2) in enumerate(points.itertuples(index=False)):
            if point in errors:
                writer.write_error(point, errors[point])
            elif points_done is None or point < points_done:
                angle = point_angle(k11, td2)
                peaks = pd.DataFrame(point_peaks(point, k11, td2)).drop(columns="point")
                writer.write_point(point, PointResult(
                    list(STATIONS), STUDY_RPM,
                    {"angle": angle, "angular_velocity": angle * 10,
                     "angular_acceleration": angle * 100},
                    mode_hz(k11), peaks))  # fmt: skip
    return path
