"""What a simulation writes: a run file (run-up) or a results file (stepped sweep).

A run-up becomes a run file like a measurement: every station of the model is a
virtual encoder (edge times where its physical angle passes each of ``ppr``
even positions, float seconds) and the input torque a sampled channel, so
``torsionlab process`` treats it as it treats the bench. A stepped sweep
becomes a results file (``docs/results-format.md``) with each station's RMS per
speed point and its resonances, its provenance the model: per station the
torsional angle (curve ``<station>``, rad), angular velocity
(``<station>.angular_velocity``, rad/s) and acceleration
(``<station>.angular_acceleration``, rad/s^2), and per gear body the translation
acceleration along each axis (``<body>.<x|y|z>.acceleration``, m/s^2, station
``<body>``, attribute ``axis``), each curve with its ``quantity``.

Both carry the model's name, the SHA-256 of its text and its assumptions.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from torsionlab.acquisition.channels import EncoderChannel, RunInfo, SampledChannel
from torsionlab.acquisition.kinematics import edge_times
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.errors import ModelError
from torsionlab.model.description import Driveline
from torsionlab.model.modal import excitation_orders
from torsionlab.model.simulate import RunupResult, SweepResult
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.peaks import Resonance, find_resonances
from torsionlab.processing.quantities import UNITS
from torsionlab.processing.results import RunResults, StationResult, SteadyResult, write_results
from torsionlab.processing.rpmbins import RpmCurve
from torsionlab.processing.spectra import Line, SteadySegment

__all__ = ["model_provenance", "sweep_order", "sweep_resonances", "write_runup", "write_sweep"]


def model_provenance(driveline: Driveline) -> dict[str, str]:
    """Name, source, SHA-256 of the description's text and the assumptions (JSON)."""
    text = Path(driveline.source).read_bytes() if driveline.source else b""
    return {
        "model": driveline.name,
        "model_source": driveline.source,
        "model_sha256": hashlib.sha256(text).hexdigest(),
        "model_assumptions": json.dumps(list(driveline.assumptions)),
    }


def sweep_order(driveline: Driveline) -> float:
    """The order a stepped sweep's curves are read against: the input torque's harmonic
    (2 without an excitation)."""
    return driveline.excitation.order if driveline.excitation else 2.0


def sweep_resonances(driveline: Driveline, rpm: np.ndarray, rms: np.ndarray) -> list[Resonance]:
    """The resonances of one RMS curve of a stepped sweep (rpm, the curve's unit), as its
    results file holds them (also a parameter study's peaks)."""
    return find_resonances(rpm, rms, order=sweep_order(driveline))


def _station_ratio(driveline: Driveline, station: str) -> float:
    node = next(n for n in driveline.inertias if n.station == station)
    return node.speed_ratio / driveline.input_speed_ratio


def write_runup(
    result: RunupResult,
    driveline: Driveline,
    out: str | os.PathLike[str],
    *,
    ppr: int = 60,
    force: bool = False,
) -> Path:
    """A run file of a simulated run-up: virtual encoders at every station (``ppr`` edges
    per revolution of its shaft) and the input torque."""
    fs = 1.0 / float(result.t[1] - result.t[0])
    channels: list[EncoderChannel | SampledChannel] = [
        EncoderChannel(
            name=f"enc_{station}",
            ppr=ppr,
            station=station,
            speed_ratio=_station_ratio(driveline, station),
        )
        for station in result.angles
    ]
    channels.append(
        SampledChannel(name="input_torque", fs=fs, unit="N m", quantity="torque", station="input")
    )
    info = RunInfo(
        operator="torsionlab simulate",
        notes=json.dumps(model_provenance(driveline)),
        bench_config="",
    )
    for station, angle in result.angles.items():
        if not np.all(np.isfinite(angle)) or not np.all(np.diff(angle) > 0):
            raise ModelError(
                f"station {station!r} does not turn steadily forward: the simulation diverged "
                "or the speed is too low for its steps",
                where=driveline.source or driveline.name,
            )
    writer = RunWriter(out, channels, info=info, force=force, background_flush=False)
    try:
        for station, angle in result.angles.items():
            edges = edge_times(angle - angle[0], result.t, ppr=ppr)
            writer.append_edges(f"enc_{station}", edges)
        writer.append_samples("input_torque", 0.0, result.input_torque.astype(np.float32))
    except BaseException:
        writer.discard()  # a simulation can be run again: no partial file blocks the rerun
        raise
    writer.close()
    return Path(out)


def write_sweep(
    result: SweepResult,
    driveline: Driveline,
    out: str | os.PathLike[str],
    *,
    spectra: tuple[float, float, dict[str, tuple[np.ndarray, np.ndarray]]] | None = None,
    force: bool = False,
) -> tuple[Path, RunResults]:
    """A results file of a stepped sweep: RMS per speed point and resonances of every
    station's angle, angular velocity and acceleration and of every gear body's
    translation accelerations (see the module notes), and with ``spectra = (rpm,
    window_s, {station: (f_hz, amplitude)})`` the fixed-speed spectra at that speed with
    the model's excitation lines."""
    order = sweep_order(driveline)
    step = float(np.median(np.diff(result.rpm))) if result.rpm.size > 1 else 0.0

    def curve(
        name: str, station: str, quantity: str, rms: np.ndarray, **extra: str
    ) -> StationResult:
        return StationResult(
            name=name,
            kind="simulated",
            station=station,
            unit=UNITS[quantity],
            rms=RpmCurve(
                rpm=result.rpm,
                rms=rms,
                count=result.windows,
                spread=np.full(rms.size, np.nan),
                bin_rpm=step,
                direction="up",
            ),
            order_rpm=np.empty(0),
            order_magnitude=np.empty(0),
            peaks=sweep_resonances(driveline, result.rpm, rms),
            attributes={"quantity": quantity, **extra},
        )

    stations = [curve(s, s, "angle", result.rms[:, k]) for k, s in enumerate(result.stations)]
    for quantity, values in (
        ("angular_velocity", result.velocity_rms),
        ("angular_acceleration", result.acceleration_rms),
    ):
        stations += [
            curve(f"{s}.{quantity}", s, quantity, values[:, k])
            for k, s in enumerate(result.stations)
        ]
    for k, translation in enumerate(result.body_translations):
        body, axis = translation.rsplit(".", 1)
        stations.append(
            curve(
                f"{translation}.acceleration",
                body,
                "acceleration",
                result.body_acceleration_rms[:, k],
                axis=axis,
            )
        )
    provenance = model_provenance(driveline)
    results = RunResults(
        source=Path(driveline.source or driveline.name),
        source_sha256=provenance["model_sha256"],
        run_id="simulated",
        parameters=ProcessingParameters(order=order, bin_rpm=step or 25.0),
        reference="model",
        speed_t=np.arange(result.rpm.size, dtype=np.float64),
        speed_rpm=result.rpm,
        stations=stations,
        warnings=[f"{int(np.sum(~result.settled))} speed points did not settle within the windows"]
        if not result.settled.all()
        else [],
        provenance=provenance | {"simulation": "stepped sweep"},
        steady=[] if spectra is None else [_steady(driveline, *spectra)],
    )
    return write_results(results, out, force=force), results


def _steady(
    driveline: Driveline,
    rpm: float,
    window_s: float,
    spectra: dict[str, tuple[np.ndarray, np.ndarray]],
) -> SteadyResult:
    lines = [
        Line(label, order * rpm / 60.0) for label, order in excitation_orders(driveline).items()
    ]
    return SteadyResult(
        SteadySegment(0.0, window_s, rpm), sorted(lines, key=lambda x: x.frequency_hz), spectra
    )
