"""Processing of a whole run file: speed, torsional vibration, RMS per rpm, order cuts, resonances.

:func:`process_run` reads a run file channel by channel and gives, for every
encoder station, the torsional displacement's RMS per rpm bin of input speed and
its order cut at the chosen order (both in rad), and, for every accelerometer,
its RMS per rpm and order cut (in its unit), with the resonances of each curve.
:func:`write_results` stores them in a results file (``docs/results-format.md``).

The input speed comes from the encoder on the input station (or, failing that,
the encoder with the speed ratio closest to 1, referred to the input); CAN
signals in rpm are compared with it and a disagreement above 1 % is reported.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import torsionlab
from torsionlab.acquisition import runformat as fmt
from torsionlab.acquisition.runreader import EncoderReader, RunReader, SampledReader, open_run
from torsionlab.errors import ProcessingError, refuse_existing
from torsionlab.processing.encoder import (
    ShaftAngle,
    compensate_teeth,
    edge_angles,
    estimate_tooth_errors,
)
from torsionlab.processing.orders import angle_resample, order_spectra
from torsionlab.processing.peaks import Resonance, find_resonances
from torsionlab.processing.rpmbins import RpmBinner, RpmCurve, rms_per_rpm
from torsionlab.processing.torsional import mean_rotation, torsional_vibration

__all__ = ["ProcessingParameters", "RunResults", "StationResult", "process_run", "write_results"]

RESULTS_FORMAT_VERSION = 1
_SPEED_DISAGREEMENT = 0.01


@dataclass(frozen=True)
class ProcessingParameters:
    """Choices of a processing run (stored with the results).

    ``order`` is relative to the input shaft; ``bin_rpm`` the width of the speed
    bins; ``revolutions`` the block length of order spectra.
    """

    order: float = 2.0
    bin_rpm: float = 25.0
    revolutions: int = 8
    max_order: float = 20.0
    compensate_geometry: bool = True


@dataclass
class StationResult:
    """Curves of one encoder station or one sampled channel."""

    name: str
    kind: str  # "torsional" (an encoder's station) or "sampled" (e.g. an accelerometer)
    station: str
    unit: str
    rms: RpmCurve
    order_rpm: np.ndarray
    order_magnitude: np.ndarray
    peaks: list[Resonance] = field(default_factory=list)
    order_peaks: list[Resonance] = field(default_factory=list)
    dropouts: int = 0
    double_triggers: int = 0


@dataclass
class RunResults:
    """Everything :func:`process_run` found in a run."""

    source: Path
    source_sha256: str
    run_id: str
    parameters: ProcessingParameters
    reference: str
    speed_t: np.ndarray
    speed_rpm: np.ndarray
    stations: list[StationResult]
    warnings: list[str]

    def summary(self) -> dict[str, Any]:
        """The JSON summary: peaks per station and order, and the speed range covered."""
        peaks = []
        for s in self.stations:
            for p in s.peaks:
                peaks.append(
                    {
                        "station": s.station or s.name,
                        "channel": s.name,
                        "order": self.parameters.order,
                        "rpm": p.rpm,
                        "frequency_hz": p.frequency_hz,
                        "amplitude": p.amplitude,
                        "unit": s.unit,
                        "damping_ratio": p.damping_ratio,
                        "at_edge": p.at_edge,
                    }
                )
        finite = self.speed_rpm[np.isfinite(self.speed_rpm)]
        return {
            "source": str(self.source),
            "reference": self.reference,
            "rpm_range": [float(finite.min()), float(finite.max())] if finite.size else None,
            "parameters": asdict(self.parameters),
            "peaks": peaks,
            "warnings": self.warnings,
        }


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _shaft(encoder: EncoderReader, parameters: ProcessingParameters) -> ShaftAngle:
    spec = encoder.spec
    shaft = edge_angles(encoder.read(), ppr=spec.ppr, missing_teeth=spec.missing_teeth)
    if parameters.compensate_geometry and shaft.t.size > 3 * spec.ppr + 1:
        own = parameters.order / spec.speed_ratio  # the excitation order on this shaft
        exclude = [k * round(own) for k in (1, 2) if abs(own - round(own)) < 0.05 and round(own)]
        shaft = compensate_teeth(shaft, estimate_tooth_errors(shaft, exclude_orders=exclude))
    return shaft


def _reference(run: RunReader) -> EncoderReader:
    if not run.encoders:
        raise ProcessingError("the run has no encoder or tacho to give the speed", where=run.path)
    on_input = [e for e in run.encoders.values() if e.spec.station == "input"]
    if on_input:
        return on_input[0]
    return min(run.encoders.values(), key=lambda e: abs(np.log(e.spec.speed_ratio)))


#: Samples of a sampled channel processed at a time: memory does not grow with the run.
CHUNK_SAMPLES = 1 << 21


#: Samples whose mean square enters the speed bins as one value (1.25 ms at 51.2 kHz).
ENERGY_BLOCK = 64


def _mean_square_blocks(x: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root mean square of consecutive blocks of ``ENERGY_BLOCK`` samples, at their middle
    times: the same RMS per speed bin (to within a block at the bin edges) for far fewer
    speed look-ups."""
    n = x.size // ENERGY_BLOCK * ENERGY_BLOCK
    if n == 0:
        return x, t
    squares = np.asarray(x[:n], dtype=np.float64).reshape(-1, ENERGY_BLOCK) ** 2
    rms = np.sqrt(np.nanmean(squares, axis=1))
    middle = t[:n].reshape(-1, ENERGY_BLOCK).mean(axis=1)
    return rms, middle


def _sampled_result(
    channel: SampledReader,
    speed_t: np.ndarray,
    speed_rpm: np.ndarray,
    input_angle: np.ndarray,
    p: ProcessingParameters,
) -> StationResult | None:
    """RMS per rpm and order cut of a sampled channel, read piece by piece.

    Each piece is order-tracked on its own; blocks of whole revolutions do not
    straddle pieces (a few of ``CHUNK_SAMPLES`` samples each are left out).
    """
    binner = RpmBinner(speed_t=speed_t, speed_rpm=speed_rpm, bin_rpm=p.bin_rpm)
    cut_rpm, cut = [], []
    for block in channel.iter_chunks(CHUNK_SAMPLES):
        t = block.times()
        inside = (t >= speed_t[0]) & (t <= speed_t[-1])
        if inside.sum() < 2:
            continue
        samples, t = block.samples[inside], t[inside]
        binner.add(*_mean_square_blocks(samples, t), samples_per_value=ENERGY_BLOCK)
        theta, y = angle_resample(
            samples, block.fs, t0=float(t[0]), t_angle=speed_t, angle=input_angle,
            max_order=p.max_order,
        )  # fmt: skip
        spr = round(2 * np.pi / (theta[1] - theta[0]))
        if y.size < spr * p.revolutions:
            continue
        y_rpm = np.interp(np.interp(theta, input_angle, speed_t), speed_t, speed_rpm)
        spectra = order_spectra(y, samples_per_rev=spr, revolutions=p.revolutions, rpm=y_rpm)
        cut_rpm.append(spectra.rpm)
        cut.append(spectra.cut(p.order))
    if not cut:
        return None
    return StationResult(
        name=channel.spec.name,
        kind="sampled",
        station=channel.spec.station,
        unit=channel.spec.unit,
        rms=binner.curve(),
        order_rpm=np.concatenate(cut_rpm),
        order_magnitude=np.concatenate(cut),
    )


def process_run(
    path: str | os.PathLike[str], parameters: ProcessingParameters | None = None
) -> RunResults:
    """Process a run file (see the module documentation).

    Raises
    ------
    RunFileError
        If the file cannot be read as a run file.
    ProcessingError
        If the run has no encoder, or too few revolutions to process.
    """
    p = parameters or ProcessingParameters()
    source = Path(path)
    with open_run(source) as run:
        warnings: list[str] = []
        reference = _reference(run)
        ref_shaft = _shaft(reference, p)
        grid, smooth_t = mean_rotation(ref_shaft)
        # input angle and speed along the mean rotation of the reference shaft
        input_angle = grid / reference.spec.speed_ratio
        omega = np.gradient(input_angle, smooth_t)
        speed_t, speed_rpm = smooth_t, omega * 60 / (2 * np.pi)

        def rpm_at(t: np.ndarray) -> np.ndarray:
            return np.interp(t, speed_t, speed_rpm, left=np.nan, right=np.nan)

        stations = []
        for encoder in run.encoders.values():
            shaft = ref_shaft if encoder is reference else _shaft(encoder, p)
            t, theta = torsional_vibration(shaft)
            rpm = rpm_at(t)
            ok = np.isfinite(rpm)
            curve = rms_per_rpm(theta[ok], t[ok], rpm=rpm[ok], bin_rpm=p.bin_rpm)
            # edges are even in this shaft's angle: an order spectrum without resampling
            ratio = encoder.spec.speed_ratio
            spectra = order_spectra(
                theta, samples_per_rev=encoder.spec.ppr, revolutions=p.revolutions, rpm=rpm
            )
            cut = spectra.magnitude[:, int(np.argmin(np.abs(spectra.orders * ratio - p.order)))]
            result = StationResult(
                name=encoder.spec.name,
                kind="torsional",
                station=encoder.spec.station,
                unit="rad",
                rms=curve,
                order_rpm=spectra.rpm,
                order_magnitude=cut,
                dropouts=shaft.dropouts,
                double_triggers=shaft.double_triggers,
            )
            stations.append(result)
        # sampled channels in parallel: filtering, interpolation and FFTs release the GIL
        # (h5py serialises the reads themselves)
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
            sampled = pool.map(
                lambda channel: _sampled_result(channel, speed_t, speed_rpm, input_angle, p),
                list(run.sampled.values()),
            )
            stations += [result for result in sampled if result is not None]
        for bus in run.can.values():
            for signal in bus.spec.signals:
                if signal.unit.strip().lower() != "rpm":
                    continue
                t, values = bus.signal(signal.name)
                encoder_rpm = rpm_at(t)
                ok = np.isfinite(encoder_rpm) & np.isfinite(values) & (encoder_rpm > 0)
                if ok.sum() >= 10:
                    difference = float(np.median(np.abs(values[ok] / encoder_rpm[ok] - 1)))
                    if difference > _SPEED_DISAGREEMENT:
                        warnings.append(
                            f"speed sources disagree: {bus.spec.name}/{signal.name} differs from "
                            f"{reference.spec.name} by {100 * difference:.3g} % (median)"
                        )
        for s in stations:
            s.peaks = find_resonances(s.rms.rpm, s.rms.rms, order=p.order)
            finite = np.isfinite(s.order_rpm)
            s.order_peaks = find_resonances(
                s.order_rpm[finite], s.order_magnitude[finite], order=p.order
            )
        return RunResults(
            source=source,
            source_sha256=_sha256(source),
            run_id=run.metadata.run_id,
            parameters=p,
            reference=reference.spec.name,
            speed_t=speed_t,
            speed_rpm=speed_rpm,
            stations=stations,
            warnings=warnings,
        )


def _dataset(group: h5py.Group, name: str, data: np.ndarray, unit: str) -> None:
    dataset = group.create_dataset(name, data=np.asarray(data), compression="gzip")
    dataset.attrs["unit"] = unit


def _peaks(group: h5py.Group, peaks: list[Resonance]) -> None:
    columns = {
        "rpm": ("rpm", [p.rpm for p in peaks]),
        "frequency_hz": ("Hz", [p.frequency_hz for p in peaks]),
        "amplitude": (group.attrs.get("unit", ""), [p.amplitude for p in peaks]),
        "prominence": (group.attrs.get("unit", ""), [p.prominence for p in peaks]),
        "damping_ratio": (
            "1",
            [np.nan if p.damping_ratio is None else p.damping_ratio for p in peaks],
        ),
        "at_edge": ("1", [p.at_edge for p in peaks]),
    }
    for name, (unit, values) in columns.items():
        _dataset(
            group, name, np.asarray(values, dtype=bool if name == "at_edge" else np.float64), unit
        )


def write_results(results: RunResults, out: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write a results file atomically (temporary file, then rename); refuses to replace an
    existing file unless ``force``."""
    target = Path(out)
    refuse_existing(target, force=force)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=".tmp", dir=target.parent
    )
    os.close(handle)
    try:
        with h5py.File(temporary, "w") as f:
            f.attrs["format"] = fmt.RESULTS_FORMAT_NAME
            f.attrs["format_version"] = RESULTS_FORMAT_VERSION
            f.attrs["software_version"] = torsionlab.__version__
            f.attrs["created_utc"] = dt.datetime.now(dt.UTC).isoformat().replace("+00:00", "Z")
            f.attrs["source_file"] = str(results.source)
            f.attrs["source_sha256"] = results.source_sha256
            f.attrs["source_run_id"] = results.run_id
            f.attrs["parameters"] = json.dumps(asdict(results.parameters))
            f.attrs["reference"] = results.reference
            f.attrs["warnings"] = json.dumps(results.warnings)
            speed = f.create_group("speed")
            _dataset(speed, "t", results.speed_t, "s")
            _dataset(speed, "rpm", results.speed_rpm, "rpm")
            stations = f.create_group("stations", track_order=True)
            for s in results.stations:
                group = stations.create_group(s.name)
                group.attrs.update(
                    {
                        "kind": s.kind,
                        "station": s.station,
                        "unit": s.unit,
                        "order": results.parameters.order,
                    }
                )
                group.attrs.update({"dropouts": s.dropouts, "double_triggers": s.double_triggers})
                rms = group.create_group("rms_vs_rpm")
                rms.attrs["unit"] = s.unit
                rms.attrs["bin_rpm"] = s.rms.bin_rpm
                rms.attrs["direction"] = s.rms.direction
                _dataset(rms, "rpm", s.rms.rpm, "rpm")
                _dataset(rms, "rms", s.rms.rms, s.unit)
                _dataset(rms, "count", s.rms.count, "1")
                _dataset(rms, "spread", s.rms.spread, s.unit)
                cut = group.create_group("order_cut")
                cut.attrs["unit"] = s.unit
                cut.attrs["scaling"] = "rms"
                _dataset(cut, "rpm", s.order_rpm, "rpm")
                _dataset(cut, "magnitude", s.order_magnitude, s.unit)
                for name, peaks in (("peaks", s.peaks), ("order_peaks", s.order_peaks)):
                    peak_group = group.create_group(name)
                    peak_group.attrs["unit"] = s.unit
                    _peaks(peak_group, peaks)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target
