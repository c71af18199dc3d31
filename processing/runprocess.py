"""Processing of a whole run file: speed, torsional vibration, RMS per rpm, order cuts, resonances.

:func:`process_run` reads a run file channel by channel and gives, for every
encoder station, the torsional displacement's RMS per rpm bin of input speed,
its order cut at the chosen order and its rpm-order map (in rad), and the same
for every sampled channel (an accelerometer, in its unit), with the resonances
of each curve. :func:`write_results` stores them in a results file
(``docs/results-format.md``).

The input speed comes from the encoder on the input station (or, failing that,
the encoder with the speed ratio closest to 1, referred to the input); a run
without encoders takes a CAN speed signal (unit rpm). Other CAN signals in rpm
are compared with it and a disagreement above 1 % is reported.

Everything is read in pieces (encoders in ``CHUNK_EDGES``, sampled channels in
``CHUNK_SAMPLES`` with margins), the channels in parallel threads: memory stays
that of a few pieces per thread whatever the run's length; what grows is only
the speed profile (``PROFILE_POINTS_PER_REV`` points per revolution) and the
order cuts (one value per block of revolutions).
"""

from __future__ import annotations

import datetime as dt
import json
import os
import tempfile
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import torsionlab
from torsionlab._files import sha256_file
from torsionlab.acquisition import runformat as fmt
from torsionlab.acquisition.benchconfig import Driveline, parse_driveline
from torsionlab.acquisition.runreader import EncoderReader, RunReader, SampledReader, open_run
from torsionlab.errors import ConfigError, ProcessingError, refuse_existing
from torsionlab.processing.encoder import ShaftAngle
from torsionlab.processing.orders import OrderSpectraStream, angle_from_rpm, angle_resample
from torsionlab.processing.peaks import Resonance, find_resonances
from torsionlab.processing.pieces import (
    RecordSurvey,
    shaft_pieces,
    survey_record,
    torsional_pieces,
)
from torsionlab.processing.rpmbins import RpmBinner, RpmCurve, RpmMap, RpmMapResult, speed_rising
from torsionlab.processing.spectra import (
    Line,
    SteadySegment,
    amplitude_spectrum,
    excitation_lines,
    steady_segments,
)

__all__ = [
    "ProcessingParameters",
    "RunResults",
    "SpeedReference",
    "StationResult",
    "SteadyResult",
    "process_run",
    "write_results",
]

RESULTS_FORMAT_VERSION = 1
_SPEED_DISAGREEMENT = 0.01


@dataclass(frozen=True)
class ProcessingParameters:
    """Choices of a processing run (stored with the results).

    ``order`` is relative to the input shaft; ``bin_rpm`` the width of the speed
    bins; ``revolutions`` the block length of order spectra. Stretches where the
    speed stays within ``+- steady_tolerance`` for ``steady_min_s`` s or more get
    fixed-speed spectra at ``resolution_hz``.
    """

    order: float = 2.0
    bin_rpm: float = 25.0
    revolutions: int = 8
    max_order: float = 20.0
    compensate_geometry: bool = True
    steady_tolerance: float = 0.002
    steady_min_s: float = 4.0
    resolution_hz: float = 0.5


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
    order_map: RpmMapResult | None = None
    steady_spectra: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    peaks: list[Resonance] = field(default_factory=list)
    order_peaks: list[Resonance] = field(default_factory=list)
    dropouts: int = 0
    double_triggers: int = 0


@dataclass
class SteadyResult:
    """Fixed-speed spectra of one steady stretch of a run, with its excitation lines.

    ``spectra`` maps each channel to its amplitude spectrum ``(f_hz, amplitude)``:
    amplitudes of sines (peak), in the channel's unit (rad for an encoder station's
    torsional displacement).
    """

    segment: SteadySegment
    lines: list[Line]
    spectra: dict[str, tuple[np.ndarray, np.ndarray]]

    def strongest_hz(self, channel: str) -> float:
        """Frequency (Hz) of a channel's largest spectral line (the mean left out)."""
        f, amplitude = self.spectra[channel]
        return float(f[1:][np.argmax(amplitude[1:])])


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
    steady: list[SteadyResult] = field(default_factory=list)
    provenance: dict[str, str] = field(default_factory=dict)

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
            "steady": [
                {
                    "rpm": r.segment.rpm,
                    "t_start": r.segment.t_start,
                    "t_stop": r.segment.t_stop,
                    "lines": [
                        {"label": line.label, "frequency_hz": line.frequency_hz} for line in r.lines
                    ],
                    "strongest_hz": {channel: r.strongest_hz(channel) for channel in r.spectra},
                }
                for r in self.steady
            ],
            "warnings": self.warnings,
        }


#: Edges of an encoder read at a time (memory does not grow with the run).
CHUNK_EDGES = 1 << 18
#: Samples of a sampled channel processed at a time, and the margin on each side
#: that the anti-alias filter's transients stay in.
CHUNK_SAMPLES = 1 << 21
MARGIN_SAMPLES = 1 << 13
#: Samples whose mean square enters the speed bins as one value (1.25 ms at 51.2 kHz).
ENERGY_BLOCK = 64
#: Points per revolution the input speed profile keeps (it is smooth over revolutions).
PROFILE_POINTS_PER_REV = 4
#: Largest ratio of top to bottom speed the angle-domain rate is sized for.
MAX_SPEED_SPAN = 16.0


def _pieces(encoder: EncoderReader) -> Iterator[ShaftAngle]:
    spec = encoder.spec
    return shaft_pieces(
        encoder.iter_chunks(CHUNK_EDGES), ppr=spec.ppr, missing_teeth=spec.missing_teeth
    )


def _survey(encoder: EncoderReader, p: ProcessingParameters) -> RecordSurvey:
    """Tooth errors (kept out of the excitation orders of this shaft) and mean rotation."""
    spec = encoder.spec
    own = p.order / spec.speed_ratio  # the excitation order on this shaft
    exclude = [k * round(own) for k in (1, 2) if abs(own - round(own)) < 0.05 and round(own)]
    return survey_record(
        _pieces(encoder),
        exclude_orders=exclude,
        keep_every=max(1, spec.ppr // PROFILE_POINTS_PER_REV),
    )


@dataclass(frozen=True)
class SpeedReference:
    """The input shaft's speed profile that every channel is binned and tracked against.

    Attributes
    ----------
    name : str
        Where it comes from (an encoder, or ``bus/signal`` of a CAN speed).
    t, rpm, angle : numpy.ndarray
        Times (s), input speed (rpm) and input shaft angle (rad) at them.
    """

    name: str
    t: np.ndarray
    rpm: np.ndarray
    angle: np.ndarray
    rising: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rising", speed_rising(self.t, self.rpm))

    def binner(self, p: ProcessingParameters) -> RpmBinner:
        """Speed bins for one channel's RMS per rpm (run-up)."""
        return RpmBinner(speed_t=self.t, speed_rpm=self.rpm, bin_rpm=p.bin_rpm, rising=self.rising)

    def rpm_at(self, t: np.ndarray) -> np.ndarray:
        """Input speed (rpm) at times ``t`` (NaN outside the profile)."""
        return np.interp(t, self.t, self.rpm, left=np.nan, right=np.nan)

    @property
    def rpm_range(self) -> tuple[float, float]:
        return float(np.nanmin(self.rpm)), float(np.nanmax(self.rpm))

    def samples_per_rev(self, max_order: float) -> int:
        """Angle-domain rate for order tracking over the whole run (see
        :func:`~torsionlab.processing.orders.angle_resample`): enough for ``max_order``
        over the run's speed range, which counts from its 1st percentile and at most
        ``MAX_SPEED_SPAN`` to one (slower stretches keep fewer orders)."""
        low, high = float(np.nanpercentile(self.rpm, 1)), self.rpm_range[1]
        span = min(high / max(low, 1e-9), MAX_SPEED_SPAN)
        return 1 << int(np.ceil(np.log2(2.5 * max_order * span)))


def _encoder_reference(encoder: EncoderReader, survey: RecordSurvey) -> SpeedReference:
    angle = survey.grid / encoder.spec.speed_ratio
    rpm = np.gradient(angle, survey.smooth_t) * 60 / (2 * np.pi)
    return SpeedReference(encoder.spec.name, survey.smooth_t, rpm, angle)


def _can_reference(run: RunReader) -> SpeedReference | None:
    """The first CAN signal in rpm with enough positive values, as the speed reference
    of a run without encoders."""
    for bus in run.can.values():
        for signal in bus.spec.signals:
            if signal.unit.strip().lower() != "rpm":
                continue
            t, values = bus.signal(signal.name)
            ok = np.isfinite(values) & (values > 0)
            t, values = t[ok], values[ok]
            if t.size >= 10 and np.all(np.diff(t) > 0):
                _, angle = angle_from_rpm(t, values)
                return SpeedReference(f"{bus.spec.name}/{signal.name}", t, values, angle)
    return None


def _reference_encoder(run: RunReader) -> EncoderReader | None:
    if not run.encoders:
        return None
    on_input = [e for e in run.encoders.values() if e.spec.station == "input"]
    if on_input:
        return on_input[0]
    return min(run.encoders.values(), key=lambda e: abs(np.log(e.spec.speed_ratio)))


class _OrderTracks:
    """Order cut at the chosen order and rpm-order map, accumulated block by block."""

    def __init__(
        self, *, samples_per_rev: int, ratio: float, reference: SpeedReference,
        p: ProcessingParameters,
    ) -> None:  # fmt: skip
        self.stream = OrderSpectraStream(samples_per_rev=samples_per_rev, revolutions=p.revolutions)
        self.ratio = ratio  # orders of the tracked shaft -> orders of the input
        self.order = p.order
        own_orders = np.arange(samples_per_rev * p.revolutions // 2 + 1) / p.revolutions
        shown = own_orders * ratio <= p.max_order + 1e-9
        low, high = reference.rpm_range
        self.map = RpmMap(own_orders[shown] * ratio, bin_rpm=p.bin_rpm, rpm_min=low, rpm_max=high)
        self.line = int(np.argmin(np.abs(own_orders * ratio - p.order)))
        self.rpm: list[np.ndarray] = []
        self.cut: list[np.ndarray] = []

    def add(self, y: np.ndarray, rpm: np.ndarray) -> None:
        spectra = self.stream.add(y, rpm)
        if spectra is not None:
            self.rpm.append(spectra.rpm)
            self.cut.append(spectra.magnitude[:, self.line].copy())  # not a view of it all
            self.map.add(spectra.rpm, spectra.magnitude)

    def result(self) -> tuple[np.ndarray, np.ndarray, RpmMapResult | None]:
        if not self.rpm:
            return np.empty(0), np.empty(0), None
        rpm, cut = np.concatenate(self.rpm), np.concatenate(self.cut)
        return rpm, cut, self.map.result() if np.isfinite(rpm).any() else None


def _torsional_result(
    encoder: EncoderReader, errors: np.ndarray | None, reference: SpeedReference,
    segments: list[SteadySegment], p: ProcessingParameters,
) -> StationResult:  # fmt: skip
    """RMS per rpm, order cut, rpm-order map and steady-speed spectra of an encoder
    station's torsional vibration, piece by piece."""
    spec = encoder.spec
    binner = reference.binner(p)
    # the vibration at every pitch of the mean rotation: even in this shaft's angle
    tracks = _OrderTracks(
        samples_per_rev=spec.ppr, ratio=spec.speed_ratio, reference=reference, p=p
    )
    windows = _SteadyWindows(segments)
    dropouts = double_triggers = 0
    for piece in torsional_pieces(_pieces(encoder), errors=errors):
        dropouts += piece.dropouts
        double_triggers += piece.double_triggers
        if piece.t.size == 0:
            continue
        rpm = reference.rpm_at(piece.t)
        ok = np.isfinite(rpm)
        binner.add(piece.theta[ok], piece.t[ok])
        tracks.add(piece.theta_grid, reference.rpm_at(piece.smooth_t))
        windows.add(piece.smooth_t, piece.theta_grid)
    order_rpm, order_cut, order_map = tracks.result()
    spectra = {}
    for k, (t, theta) in windows.signals().items():
        # resampled evenly in time at one sample per pitch
        fs = spec.ppr * segments[k].rpm * spec.speed_ratio / 60.0
        spectrum = _up_to(_spectrum(t, theta, fs, p), p.max_order * segments[k].rpm / 60.0)
        if spectrum is not None:
            spectra[k] = spectrum
    return StationResult(
        name=spec.name,
        kind="torsional",
        station=spec.station,
        unit="rad",
        rms=binner.curve(),
        order_rpm=order_rpm,
        order_magnitude=order_cut,
        order_map=order_map,
        steady_spectra=spectra,
        dropouts=dropouts,
        double_triggers=double_triggers,
    )


#: At most this many steady stretches get spectra (the first ones of the run), each from
#: at most its first STEADY_SPECTRUM_S seconds.
MAX_STEADY_SEGMENTS = 20
STEADY_SPECTRUM_S = 20.0


class _SteadyWindows:
    """Collects a signal's samples within the steady stretches, as pieces pass by."""

    def __init__(self, segments: list[SteadySegment]) -> None:
        self.spans = [(s.t_start, min(s.t_stop, s.t_start + STEADY_SPECTRUM_S)) for s in segments]
        self.parts: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}

    def add(self, t: np.ndarray, x: np.ndarray) -> None:
        if t.size == 0:
            return
        for k, (start, stop) in enumerate(self.spans):
            if t[-1] < start or t[0] > stop:
                continue
            inside = (t >= start) & (t <= stop)
            self.parts.setdefault(k, []).append((t[inside], x[inside]))

    def signals(self) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        return {
            k: (np.concatenate([t for t, _ in parts]), np.concatenate([x for _, x in parts]))
            for k, parts in self.parts.items()
        }


def _up_to(
    spectrum: tuple[np.ndarray, np.ndarray] | None, f_max: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """A spectrum cut at ``f_max`` (Hz): the orders processing keeps (``max_order`` of the
    input), not the whole band of a 51.2 kHz channel."""
    if spectrum is None:
        return None
    f, amplitude = spectrum
    keep = f <= f_max
    return f[keep], amplitude[keep]


def _spectrum(
    t: np.ndarray, x: np.ndarray, fs: float, p: ProcessingParameters
) -> tuple[np.ndarray, np.ndarray] | None:
    """Amplitude spectrum of samples at times ``t`` (s), resampled evenly at ``fs`` (Hz),
    or None if too short for the resolution."""
    if t.size < 2:
        return None
    grid = np.arange(t[0], t[-1], 1 / fs)
    if grid.size < fs / p.resolution_hz:
        return None
    return amplitude_spectrum(np.interp(grid, t, x), fs, resolution_hz=p.resolution_hz)


def _mean_square_blocks(x: np.ndarray, t0: float, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """Root mean square of consecutive blocks of ``ENERGY_BLOCK`` samples (the first at
    ``t0``, s), at their middle times: the same RMS per speed bin (to within a block at
    the bin edges) for far fewer speed look-ups."""
    n = x.size // ENERGY_BLOCK
    if n == 0:
        return np.abs(x), t0 + np.arange(x.size) / fs
    blocks = x[: n * ENERGY_BLOCK].reshape(n, ENERGY_BLOCK)
    if np.isfinite(blocks).all():
        rms = np.sqrt(np.einsum("ij,ij->i", blocks, blocks) / ENERGY_BLOCK)
    else:  # lost samples (NaN) left out of their block
        with np.errstate(invalid="ignore"):
            rms = np.sqrt(np.nanmean(blocks**2, axis=1))
    middle = t0 + (np.arange(n) * ENERGY_BLOCK + (ENERGY_BLOCK - 1) / 2) / fs
    return rms, middle


def _sampled_result(
    channel: SampledReader,
    reference: SpeedReference,
    segments: list[SteadySegment],
    p: ProcessingParameters,
) -> StationResult | None:
    """RMS per rpm, order cut and rpm-order map of a sampled channel, chunk by chunk.

    Each chunk is filtered and resampled with margins of its neighbours' samples
    and keeps the even angles of its own time span, so the angle-domain signal
    continues from chunk to chunk as if resampled whole (it restarts after a gap).
    """
    binner = reference.binner(p)
    spr = reference.samples_per_rev(p.max_order)
    tracks = _OrderTracks(samples_per_rev=spr, ratio=1.0, reference=reference, p=p)
    t_first, t_last = float(reference.t[0]), float(reference.t[-1])
    previous_stop: tuple[float, float] | None = None  # (time, angle) where the last chunk ended
    for block, own in channel.iter_chunks_with_margins(CHUNK_SAMPLES, MARGIN_SAMPLES):
        fs = block.fs
        x = np.asarray(block.samples, dtype=np.float64)
        # this chunk's own samples within the speed profile
        lo = max(own.start, int(np.ceil((t_first - block.t0) * fs)))
        hi = min(own.stop, int(np.floor((t_last - block.t0) * fs)) + 1)
        if hi - lo < 2:
            previous_stop = None
            tracks.stream.reset()
            continue
        binner.add(
            *_mean_square_blocks(x[lo:hi], block.t0 + lo / fs, fs), samples_per_value=ENERGY_BLOCK
        )
        x = np.where(np.isfinite(x), x, 0.0)  # a lost sample must not spread through the filter
        t_start, t_stop = block.t0 + own.start / fs, block.t0 + own.stop / fs
        if previous_stop is not None and abs(previous_stop[0] - t_start) < 0.5 / fs:
            start = previous_stop[1]
        else:  # after a gap, or the first chunk
            start = -np.inf
            tracks.stream.reset()
        stop = float(np.interp(t_stop, reference.t, reference.angle)) if t_stop < t_last else np.inf
        previous_stop = (t_stop, stop)
        # the part of the profile around this chunk (no temporaries the size of the run)
        near = slice(
            max(0, int(np.searchsorted(reference.t, block.t0)) - 2),
            int(np.searchsorted(reference.t, block.t_end)) + 2,
        )
        # at the lowest speeds of a run (a start from rest) fewer orders are alias-free
        profile_rpm = reference.rpm[near]
        if profile_rpm.size < 2 or not np.all(profile_rpm > 0):
            previous_stop = None
            tracks.stream.reset()
            continue
        orders = min(p.max_order, 0.4 * spr * float(profile_rpm.min() / profile_rpm.max()))
        try:
            theta, y = angle_resample(
                x, fs, t0=block.t0, t_angle=reference.t[near], angle=reference.angle[near],
                max_order=orders, samples_per_rev=spr,
            )  # fmt: skip
        except ProcessingError:  # too short a stretch of the speed profile
            previous_stop = None
            tracks.stream.reset()
            continue
        mine = (theta >= start) & (theta < stop)
        theta, y = theta[mine], y[mine]
        tracks.add(y, np.interp(theta, reference.angle[near], reference.rpm[near]))
    order_rpm, order_cut, order_map = tracks.result()
    if order_map is None:
        return None
    spectra = {}
    for k, segment in enumerate(segments):
        spectrum = _up_to(_sampled_spectrum(channel, segment, p), p.max_order * segment.rpm / 60.0)
        if spectrum is not None:
            spectra[k] = spectrum
    return StationResult(
        steady_spectra=spectra,
        name=channel.spec.name,
        kind="sampled",
        station=channel.spec.station,
        unit=channel.spec.unit,
        rms=binner.curve(),
        order_rpm=order_rpm,
        order_magnitude=order_cut,
        order_map=order_map,
    )


def _sampled_spectrum(
    channel: SampledReader, segment: SteadySegment, p: ProcessingParameters
) -> tuple[np.ndarray, np.ndarray] | None:
    """Amplitude spectrum of a sampled channel over a steady stretch (its longest
    contiguous part)."""
    blocks = channel.segments(
        segment.t_start, min(segment.t_stop, segment.t_start + STEADY_SPECTRUM_S)
    )
    if not blocks:
        return None
    block = max(blocks, key=lambda b: b.samples.size)
    if block.samples.size < block.fs / p.resolution_hz:
        return None
    return amplitude_spectrum(block.samples, block.fs, resolution_hz=p.resolution_hz)


def _steady_results(
    segments: list[SteadySegment],
    stations: list[StationResult],
    driveline: Driveline | None,
    p: ProcessingParameters,
) -> list[SteadyResult]:
    """Each steady stretch's spectra of every channel, with its excitation lines."""
    results = []
    for k, segment in enumerate(segments):
        lines = excitation_lines(
            segment.rpm,
            orders={f"order {p.order:g}": p.order},
            shafts=driveline.u_joint_shafts if driveline else None,
            meshes=driveline.meshes if driveline else None,
            sidebands=True,
        )
        spectra = {s.name: s.steady_spectra[k] for s in stations if k in s.steady_spectra}
        if spectra:
            results.append(SteadyResult(segment, lines, spectra))
    return results


def _stored_driveline(run: RunReader, warnings: list[str]) -> Driveline | None:
    """The shaft layout of the bench configuration stored in the run, if any."""
    text = run.metadata.info.bench_config
    if not text:
        return None
    try:
        return parse_driveline(text, path=f"{run.path} (stored bench configuration)")
    except ConfigError as exc:
        warnings.append(f"the stored bench configuration gives no shaft layout: {exc}")
        return None


def process_run(
    path: str | os.PathLike[str],
    parameters: ProcessingParameters | None = None,
    *,
    driveline: Driveline | None = None,
) -> RunResults:
    """Process a run file (see the module documentation).

    Raises
    ------
    RunFileError
        If the file cannot be read as a run file.
    ProcessingError
        If the run has no speed reference (no encoder, tacho or CAN speed), or too
        few revolutions to process.

    ``driveline`` (meshes and U-joints, for the excitation lines of fixed-speed
    spectra) defaults to the bench configuration stored in the run.
    """
    p = parameters or ProcessingParameters()
    source = Path(path)
    with open_run(source) as run, ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        warnings: list[str] = []
        digest = pool.submit(sha256_file, source)
        encoder = _reference_encoder(run)
        # every encoder's geometry at once (the reference's is needed first)
        surveys = {name: pool.submit(_survey, e, p) for name, e in run.encoders.items()}
        if encoder is not None:
            reference = _encoder_reference(encoder, surveys[encoder.spec.name].result())
        else:
            can_reference = _can_reference(run)
            if can_reference is None:
                raise ProcessingError(
                    "the run has no encoder, tacho or CAN speed signal (rpm) to give the speed",
                    where=run.path,
                )
            reference = can_reference
            warnings.append(f"no encoder: the speed reference is the CAN signal {reference.name}")
        compensate = p.compensate_geometry
        segments = steady_segments(
            reference.t, reference.rpm, tolerance=p.steady_tolerance, min_duration=p.steady_min_s
        )[:MAX_STEADY_SEGMENTS]

        def torsional(e: EncoderReader) -> StationResult:
            errors = surveys[e.spec.name].result().errors if compensate else None
            return _torsional_result(e, errors, reference, segments, p)

        # channels in parallel: filtering, interpolation, inflating and FFTs release the GIL
        # the longest jobs first, so that neither thread is left with a long one at the end
        sampled = [
            pool.submit(_sampled_result, c, reference, segments, p) for c in run.sampled.values()
        ]
        encoders = [pool.submit(torsional, e) for e in run.encoders.values()]
        stations = [job.result() for job in encoders]
        stations += [result for job in sampled if (result := job.result()) is not None]
        for bus in run.can.values():
            for signal in bus.spec.signals:
                if (
                    signal.unit.strip().lower() != "rpm"
                    or reference.name == f"{bus.spec.name}/{signal.name}"
                ):
                    continue
                t, values = bus.signal(signal.name)
                reference_rpm = reference.rpm_at(t)
                ok = np.isfinite(reference_rpm) & np.isfinite(values) & (reference_rpm > 0)
                if ok.sum() >= 10:
                    difference = float(np.median(np.abs(values[ok] / reference_rpm[ok] - 1)))
                    if difference > _SPEED_DISAGREEMENT:
                        warnings.append(
                            f"speed sources disagree: {bus.spec.name}/{signal.name} differs from "
                            f"{reference.name} by {100 * difference:.3g} % (median)"
                        )
        for s in stations:
            s.peaks = find_resonances(s.rms.rpm, s.rms.rms, order=p.order)
            finite = np.isfinite(s.order_rpm)
            s.order_peaks = find_resonances(
                s.order_rpm[finite], s.order_magnitude[finite], order=p.order
            )
        if driveline is None:
            driveline = _stored_driveline(run, warnings)
        steady = _steady_results(segments, stations, driveline, p)
        return RunResults(
            steady=steady,
            source=source,
            source_sha256=digest.result(),
            run_id=run.metadata.run_id,
            parameters=p,
            reference=reference.name,
            speed_t=reference.t,
            speed_rpm=reference.rpm,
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
            for key, value in results.provenance.items():
                f.attrs[key] = value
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
                if s.order_map is not None:
                    rpm_order = group.create_group("rpm_order_map")
                    rpm_order.attrs["unit"] = s.unit
                    rpm_order.attrs["scaling"] = "rms"
                    rpm_order.attrs["bin_rpm"] = s.order_map.bin_rpm
                    rpm_order.attrs["average"] = "power (rms of the blocks' magnitudes)"
                    _dataset(rpm_order, "rpm", s.order_map.rpm, "rpm")
                    _dataset(rpm_order, "order", s.order_map.axis, "1")
                    _dataset(rpm_order, "magnitude", s.order_map.magnitude, s.unit)
                    _dataset(rpm_order, "count", s.order_map.count, "1")
                for name, peaks in (("peaks", s.peaks), ("order_peaks", s.order_peaks)):
                    peak_group = group.create_group(name)
                    peak_group.attrs["unit"] = s.unit
                    _peaks(peak_group, peaks)
            steady = f.create_group("steady", track_order=True)
            for k, r in enumerate(results.steady):
                group = steady.create_group(str(k))
                group.attrs.update(
                    {"rpm": r.segment.rpm, "t_start": r.segment.t_start, "t_stop": r.segment.t_stop}
                )
                group.attrs["scaling"] = "peak"
                group.attrs["line_labels"] = json.dumps([line.label for line in r.lines])
                _dataset(group, "line_hz", np.array([line.frequency_hz for line in r.lines]), "Hz")
                for channel, (f_hz, amplitude) in r.spectra.items():
                    spectrum = group.create_group(channel)
                    spectrum.attrs["unit"] = (
                        stations[channel].attrs["unit"] if channel in stations else ""
                    )
                    _dataset(spectrum, "f_hz", f_hz, "Hz")
                    _dataset(spectrum, "amplitude", amplitude, spectrum.attrs["unit"])
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target
