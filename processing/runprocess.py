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
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import h5py
import numpy as np

import torsionlab
from torsionlab._files import sha256_file
from torsionlab.acquisition.benchconfig import Driveline, parse_driveline
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.reader import EncoderReader, RunReader, SampledReader, open_run
from torsionlab.errors import ConfigError, ProcessingError, refuse_existing
from torsionlab.processing.encoder import (
    MIN_GEOMETRY_PPR,
    ShaftAngle,
    geometry_supported,
    torsional_order_limit,
)
from torsionlab.processing.orders import angle_resample
from torsionlab.processing.peaks import NOISE_FACTOR, Resonance
from torsionlab.processing.pieces import (
    RecordSurvey,
    shaft_pieces,
    survey_record,
    torsional_pieces,
)
from torsionlab.processing.quantities import channel_attributes, station_quantity
from torsionlab.processing.reference import (
    PROFILE_POINTS_PER_REV,
    SpeedReference,
    can_reference,
    encoder_reference,
    reference_encoder,
)
from torsionlab.processing.rpmbins import RpmCurve, RpmMapResult
from torsionlab.processing.spectra import (
    Line,
    SteadySegment,
    amplitude_spectrum,
    excitation_lines,
    steady_segments,
)
from torsionlab.processing.sweeps import Sweep, detect_sweeps
from torsionlab.processing.tracking import (
    OrderCut,
    OrderTracks,
    SweepBins,
    SweepCurves,
    order_label,
    sweep_curves,
)

__all__ = [
    "ProcessingParameters",
    "RunResults",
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

    ``order`` is relative to the input shaft (the primary order: the frequencies of
    the RMS curves' resonances, the first order cut); ``more_orders`` further orders
    cut with their resonances; ``bin_rpm`` the width of the speed bins;
    ``revolutions`` the block length of order spectra; ``sweep_min_rpm`` the
    smallest speed span of a sweep (see :mod:`~torsionlab.processing.sweeps`). Stretches where the
    speed stays within ``+- steady_tolerance`` for ``steady_min_s`` s or more get
    fixed-speed spectra at ``resolution_hz``.
    """

    order: float = 2.0
    more_orders: tuple[float, ...] = ()
    bin_rpm: float = 25.0
    revolutions: int = 8
    max_order: float = 20.0
    compensate_geometry: bool = True
    steady_tolerance: float = 0.002
    steady_min_s: float = 4.0
    resolution_hz: float = 0.5
    sweep_min_rpm: float | None = None

    def __post_init__(self) -> None:
        resolution = 1.0 / self.revolutions
        for order in self.orders:
            if not resolution <= order < np.inf:
                raise ValueError(
                    f"order {order:g} is below the order resolution of {self.revolutions}-"
                    f"revolution blocks ({resolution:g})"
                )
        # the angle-domain rate must carry every order asked
        object.__setattr__(self, "max_order", max(self.max_order, *self.orders))

    def compensates(self, ppr: int) -> bool:
        """Whether a wheel of ``ppr`` positions gets its tooth geometry estimated and
        compensated (asked for, and the wheel fine enough:
        :func:`~torsionlab.processing.encoder.geometry_supported`)."""
        return self.compensate_geometry and geometry_supported(ppr)

    @property
    def orders(self) -> tuple[float, ...]:
        """Every order cut: the primary one first, each once."""
        return tuple(dict.fromkeys((self.order, *self.more_orders)))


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
    cuts: dict[float, OrderCut] = field(default_factory=dict)
    sweeps: list[SweepCurves] = field(default_factory=list)
    order_phase: np.ndarray = field(default_factory=lambda: np.empty(0))
    #: further station attributes: ``quantity`` (derived from kind and unit when absent),
    #: an accelerometer's ``radius`` (m) and ``axis`` (processing/quantities.py)
    attributes: dict[str, str | float] = field(default_factory=dict)

    def use_sweeps(self, sweeps: list[SweepCurves], primary: int, order: float) -> None:
        """Set the per-sweep curves; the station's own curves and resonances become
        those of sweep ``primary`` (the RMS curve and the cut at ``order``)."""
        self.sweeps = sweeps
        main = sweeps[primary]
        if main.rms is not None:
            self.rms = main.rms
            self.peaks = main.peaks
        cut = main.cuts.get(order)
        if cut is not None:
            self.order_rpm, self.order_magnitude, self.order_phase = (
                cut.rpm,
                cut.magnitude,
                cut.phase,
            )
            self.order_peaks = main.cut_peaks[order]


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
    notes: list[str] = field(default_factory=list)
    sweeps: list[Sweep] = field(default_factory=list)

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
            "sweeps": [
                {
                    **sweep.as_dict(),
                    "resonances": [
                        {
                            "channel": st.name,
                            "station": st.station or st.name,
                            "unit": st.unit,
                            "curve": "rms" if order is None else "order_cut",
                            "order": self.parameters.order if order is None else order,
                            "rpm": p.rpm,
                            "frequency_hz": p.frequency_hz,
                            "amplitude": p.amplitude,
                            "damping_ratio": p.damping_ratio,
                            "at_edge": p.at_edge,
                        }
                        for st in self.stations
                        if k < len(st.sweeps)
                        for order, found in [
                            (None, st.sweeps[k].peaks),
                            *st.sweeps[k].cut_peaks.items(),
                        ]
                        for p in found
                    ],
                }
                for k, sweep in enumerate(self.sweeps)
            ],
            "warnings": self.warnings,
            "notes": self.notes,
        }


#: Edges of an encoder read at a time (memory does not grow with the run).
CHUNK_EDGES = 1 << 18
#: Samples of a sampled channel processed at a time, and the margin on each side
#: that the anti-alias filter's transients stay in.
CHUNK_SAMPLES = 1 << 21
MARGIN_SAMPLES = 1 << 13
#: The finest timing of edges given in seconds, s (a 1 GHz counter).
FINEST_EDGE_S = 1e-9
#: A DAQ's anti-alias filter passes up to its sample rate over this: above it a sampled
#: channel carries nothing, and its order cuts are left unknown there.
ANTI_ALIAS_MARGIN = 2.56
#: At most this long a chunk of a sampled channel (s): a low-rate channel is not taken
#: whole, whose speed range would set a low anti-alias filter for all of it.
CHUNK_S = 40.0
#: Samples whose mean square enters the speed bins as one value (1.25 ms at 51.2 kHz).
ENERGY_BLOCK = 64


def _pieces(encoder: EncoderReader) -> Iterator[ShaftAngle]:
    spec = encoder.spec
    return shaft_pieces(
        encoder.iter_chunks(CHUNK_EDGES), ppr=spec.ppr, missing_teeth=spec.missing_teeth
    )


def _survey(encoder: EncoderReader, p: ProcessingParameters) -> RecordSurvey:
    """Tooth errors (kept out of the excitation orders of this shaft; none for a wheel
    too coarse to estimate them) and mean rotation."""
    spec = encoder.spec
    exclude = []
    for order in p.orders:
        own = order / spec.speed_ratio  # the excitation order on this shaft
        if abs(own - round(own)) < 0.05 and round(own):
            exclude += [k * round(own) for k in (1, 2)]
    return survey_record(
        _pieces(encoder),
        exclude_orders=sorted(set(exclude)),
        keep_every=max(1, spec.ppr // PROFILE_POINTS_PER_REV),
        geometry=p.compensates(spec.ppr),
    )


def _pickup_notes(encoder: EncoderReader, p: ProcessingParameters) -> tuple[list[str], bool]:
    """What an encoder's pulse count cannot support, and whether it gives torsional results."""
    spec = encoder.spec
    notes = []
    pulses = f"{spec.name} ({spec.ppr} per revolution)"
    if p.compensate_geometry and not p.compensates(spec.ppr):
        notes.append(
            f"{pulses}: tooth geometry not estimated or compensated "
            f"(needs at least {MIN_GEOMETRY_PPR} pulses per revolution)"
        )
    highest = max(p.orders) / spec.speed_ratio  # on this shaft
    limit = torsional_order_limit(spec.ppr)
    torsional = highest < limit
    if not torsional:
        resolved = f"below order {limit:g} of its shaft only" if limit else "of no order"
        notes.append(
            f"{pulses} resolves torsional vibration {resolved} (order {highest:g} asked): "
            "no torsional results, speed only"
        )
    return notes, torsional


_T = TypeVar("_T")


def _named(job: Future[_T], run: RunReader, channel: EncoderReader | SampledReader) -> _T:
    """A channel's job's result; its processing error names the run and the channel."""
    try:
        return job.result()
    except ProcessingError as exc:
        if exc.where is not None:
            raise
        raise ProcessingError(
            exc.message, where=f"{run.path}: channel {channel.spec.name!r}"
        ) from None


def _band_notes(run: RunReader, reference: SpeedReference, p: ProcessingParameters) -> list[str]:
    """Which tracked orders a sampled channel's band does not reach at the run's top speed."""
    low, top = reference.rpm_range
    notes = []
    for channel in run.sampled.values():
        band = channel.spec.fs / ANTI_ALIAS_MARGIN
        for order in p.orders:
            limit = 60.0 * band / order
            name = f"{channel.spec.name} (fs {channel.spec.fs:g} Hz)"
            if limit <= low:
                notes.append(
                    f"{name} carries order {order:g} nowhere in this run (only below "
                    f"{limit:.0f} rpm, fs / {ANTI_ALIAS_MARGIN:g}): its cut is unknown"
                )
            elif limit < top:
                notes.append(
                    f"{name} carries order {order:g} only below {limit:.0f} rpm "
                    f"(fs / {ANTI_ALIAS_MARGIN:g}): its cut is unknown above"
                )
    return notes


def _bin_warnings(sweeps: list[Sweep], p: ProcessingParameters) -> list[str]:
    """Sweeps so fast that a speed bin holds less than a revolution: each bin's RMS then
    depends on the phase of the vibration it catches."""
    found = []
    for sweep in sweeps:
        rate = abs(sweep.rate_rpm_per_s)
        if sweep.direction == "steady" or rate == 0:
            continue
        slowest = sweep.rpm_range[0]
        revolutions = p.bin_rpm / rate * slowest / 60.0
        if revolutions < 1.0:
            needed = rate * 60.0 / max(slowest, 1e-9)
            found.append(
                f"{sweep.label}: a {p.bin_rpm:g} rpm bin holds {revolutions:.2g} revolutions at "
                f"{slowest:.0f} rpm ({rate:.0f} rpm/s); its RMS depends on the phase it catches: "
                f"use --bin-rpm {needed:.0f} or more"
            )
    return found


def _primary_sweep(sweeps: list[Sweep]) -> int:
    """The sweep whose curves are the stations' own: the widest in speed (the first of
    those within 5 % of the widest)."""
    spans = np.array([np.ptp(s.rpm_range) for s in sweeps])
    return int(np.flatnonzero(spans >= 0.95 * spans.max())[0])


def _sweeps(reference: SpeedReference, p: ProcessingParameters, notes: list[str]) -> list[Sweep]:
    """The run's sweeps, or the whole run as one when its speed never sweeps."""
    sweeps = detect_sweeps(reference.t, reference.rpm, min_span_rpm=p.sweep_min_rpm)
    if sweeps:
        notes.append("sweeps: " + "; ".join(s.label for s in sweeps))
        return sweeps
    rpm = reference.rpm[np.isfinite(reference.rpm)]
    if p.sweep_min_rpm is None:
        span = f"a quarter of its {np.ptp(rpm) if rpm.size else 0.0:.0f} rpm range"
    else:
        span = f"{p.sweep_min_rpm:g} rpm"
    notes.append(
        f"no sweep found (no run-up or coast-down spans {span}): the run is binned as one, "
        "without resonances"
    )
    return [
        Sweep(
            0, "steady", float(reference.t[0]), float(reference.t[-1]),
            float(rpm[0]) if rpm.size else np.nan, float(rpm[-1]) if rpm.size else np.nan,
        )
    ]  # fmt: skip


@dataclass(frozen=True)
class _Plan:
    """What every channel of a run is processed against."""

    reference: SpeedReference
    sweeps: list[Sweep]
    primary: int  # the sweep whose curves are the stations' own
    segments: list[SteadySegment]
    p: ProcessingParameters

    def tracks(self, samples_per_rev: int, ratio: float, *, input_angle: bool) -> OrderTracks:
        """Order tracks of a channel resampled in the input shaft's angle (``input_angle``:
        block times follow from the reference) or given its samples' times."""
        p = self.p
        reference = self.reference
        return OrderTracks(
            samples_per_rev=samples_per_rev, ratio=ratio, orders=p.orders,
            revolutions=p.revolutions, max_order=p.max_order, reference=reference,
            bin_rpm=p.bin_rpm,
            angle_to_time=(lambda a: np.interp(a, reference.angle, reference.t))
            if input_angle else None,
        )  # fmt: skip

    def finish(
        self, result: StationResult, bins: SweepBins, tracks: OrderTracks,
        *, band_hz: float | None = None, floor: float = 0.0,
    ) -> StationResult | None:  # fmt: skip
        """The station's per-sweep curves and resonances (None if no sweep has any);
        an order cut is unknown (NaN) where the order lies above ``band_hz``; no
        resonance is smaller than ``floor`` (the channel's resolution, its unit)."""
        result.cuts = tracks.cuts()
        if band_hz is not None:
            for order, cut in result.cuts.items():
                cut.magnitude[order * cut.rpm / 60.0 > band_hz] = np.nan
        result.order_map = tracks.map_result()
        curves = sweep_curves(
            self.sweeps, bins.curves(), result.cuts, primary_order=self.p.order, floor=floor
        )
        if all(c.rms is None for c in curves):
            return None
        primary = (
            self.primary
            if curves[self.primary].rms is not None
            else next(k for k, c in enumerate(curves) if c.rms is not None)
        )
        result.use_sweeps(curves, primary, self.p.order)
        return result


_NO_CURVE = RpmCurve(np.empty(0), np.empty(0), np.empty(0, np.int64), np.empty(0), 1.0, "up")


def _torsional_result(
    encoder: EncoderReader, errors: np.ndarray | None, plan: _Plan
) -> StationResult | None:
    """RMS per rpm, order cuts, rpm-order map and steady-speed spectra of an encoder
    station's torsional vibration, piece by piece, per sweep."""
    spec = encoder.spec
    reference, segments, p = plan.reference, plan.segments, plan.p
    bins = SweepBins(reference, plan.sweeps, p.bin_rpm)
    # the vibration at every pitch of the mean rotation: even in this shaft's angle
    tracks = plan.tracks(spec.ppr, spec.speed_ratio, input_angle=False)
    windows = _SteadyWindows(segments)
    dropouts = double_triggers = 0
    for piece in torsional_pieces(_pieces(encoder), errors=errors):
        dropouts += piece.dropouts
        double_triggers += piece.double_triggers
        if piece.t.size == 0:
            continue
        bins.add(piece.theta, piece.t)
        tracks.add(piece.theta_grid, reference.rpm_at(piece.smooth_t), piece.grid, piece.smooth_t)
        windows.add(piece.smooth_t, piece.theta_grid)
    spectra = {}
    for k, (t, theta) in windows.signals().items():
        # resampled evenly in time at one sample per pitch
        fs = spec.ppr * segments[k].rpm * spec.speed_ratio / 60.0
        spectrum = _up_to(_spectrum(t, theta, fs, p), p.max_order * segments[k].rpm / 60.0)
        if spectrum is not None:
            spectra[k] = spectrum
    result = StationResult(
        name=spec.name,
        kind="torsional",
        station=spec.station,
        unit="rad",
        rms=_NO_CURVE,
        order_rpm=np.empty(0),
        order_magnitude=np.empty(0),
        steady_spectra=spectra,
        dropouts=dropouts,
        double_triggers=double_triggers,
    )
    return plan.finish(result, bins, tracks, floor=_angle_resolution(encoder, reference))


def _angle_resolution(encoder: EncoderReader, reference: SpeedReference) -> float:
    """The smallest torsional angle an encoder's edge times resolve (rad), times the
    resonance rule's noise factor: its shaft's top speed times the timing resolution as a
    standard deviation (a counter tick; edge times given in s are taken as resolved to
    ``FINEST_EDGE_S``, since no bench counter is finer)."""
    spec = encoder.spec
    tick = 1.0 / spec.timebase_hz if spec.timebase_hz else FINEST_EDGE_S
    omega = reference.rpm_range[1] * spec.speed_ratio * 2 * np.pi / 60.0
    return NOISE_FACTOR * omega * tick / np.sqrt(12.0)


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
    input), not the whole band of a 51.2 kHz channel; None when that leaves no line beside
    the mean (a stretch too slow for the resolution)."""
    if spectrum is None:
        return None
    f, amplitude = spectrum
    keep = f <= f_max
    return (f[keep], amplitude[keep]) if keep.sum() >= 2 else None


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
    else:  # lost samples (NaN) left out of their block; a block of them only is unknown
        finite = np.isfinite(blocks)
        energy = np.einsum("ij,ij->i", np.where(finite, blocks, 0.0), np.where(finite, blocks, 0.0))
        count = finite.sum(axis=1)
        rms = np.full(n, np.nan)
        np.sqrt(energy / np.maximum(count, 1), out=rms, where=count > 0)
    middle = t0 + (np.arange(n) * ENERGY_BLOCK + (ENERGY_BLOCK - 1) / 2) / fs
    return rms, middle


#: Samples this close (s) to a lost one are not tracked: the anti-alias filter spreads the
#: step that replacing the lost samples by zeros makes.
LOST_GUARD_S = 0.05


def _near_lost(x: np.ndarray, fs: float) -> np.ndarray | None:
    """Where a chunk's samples are within ``LOST_GUARD_S`` of a lost (NaN) sample, or None
    when none is lost."""
    lost = ~np.isfinite(x)
    if not lost.any():
        return None
    guard = max(1, round(LOST_GUARD_S * fs))
    # dilate: a sample is near a lost one if the window around it holds any
    cumulative = np.concatenate([[0], np.cumsum(lost)])
    index = np.arange(x.size)
    low = np.maximum(index - guard, 0)
    high = np.minimum(index + guard + 1, x.size)
    return (cumulative[high] - cumulative[low]) > 0


def _sampled_result(channel: SampledReader, plan: _Plan) -> StationResult | None:
    """RMS per rpm, order cut and rpm-order map of a sampled channel, chunk by chunk.

    Each chunk is filtered and resampled with margins of its neighbours' samples
    and keeps the even angles of its own time span, so the angle-domain signal
    continues from chunk to chunk as if resampled whole (it restarts after a gap).
    """
    reference, segments, p = plan.reference, plan.segments, plan.p
    bins = SweepBins(reference, plan.sweeps, p.bin_rpm)
    spr = reference.samples_per_rev(p.max_order)
    tracks = plan.tracks(spr, 1.0, input_angle=True)
    previous_stop: tuple[float, float] | None = None  # (time, angle) where the last span ended
    chunk = max(1 << 16, min(CHUNK_SAMPLES, round(channel.spec.fs * CHUNK_S)))
    for block, own in channel.iter_chunks_with_margins(chunk, MARGIN_SAMPLES):
        fs = block.fs
        x = np.asarray(block.samples, dtype=np.float64)
        spans = reference.spans(block.t0, fs, own)
        for lo, hi, _ in spans:
            if hi - lo >= 2:
                bins.add(
                    *_mean_square_blocks(x[lo:hi], block.t0 + lo / fs, fs),
                    samples_per_value=ENERGY_BLOCK,
                )
        lost = _near_lost(x, fs)
        x = np.where(np.isfinite(x), x, 0.0)  # a lost sample must not spread through the filter
        for lo, hi, near in spans:
            if hi - lo < 2:
                previous_stop = None
                tracks.reset()
                continue
            t_start, t_stop = block.t0 + lo / fs, block.t0 + hi / fs
            if previous_stop is not None and abs(previous_stop[0] - t_start) < 0.5 / fs:
                start = previous_stop[1]
            else:  # after a gap, or the first chunk
                start = -np.inf
                tracks.reset()
            ends = t_stop < float(reference.t[near][-1])
            stop = (
                float(np.interp(t_stop, reference.t[near], reference.angle[near]))
                if ends
                else np.inf
            )
            previous_stop = (t_stop, stop)
            # at the lowest speeds of a run (a start from rest) fewer orders are alias-free
            profile_rpm = reference.rpm[near]
            if profile_rpm.size < 2 or not np.all(profile_rpm > 0):
                previous_stop = None
                tracks.reset()
                continue
            # (5 % short of the limit: the resampler judges the speed between profile points)
            orders = min(p.max_order, 0.38 * spr * float(profile_rpm.min() / profile_rpm.max()))
            try:
                theta, y = angle_resample(
                    x, fs, t0=block.t0, t_angle=reference.t[near],
                    angle=reference.angle[near], max_order=orders, samples_per_rev=spr,
                )  # fmt: skip
            except ProcessingError:  # too short a stretch of the speed profile
                previous_stop = None
                tracks.reset()
                continue
            mine = (theta >= start) & (theta < stop)
            theta, y = theta[mine], y[mine]
            rpm = np.interp(theta, reference.angle[near], reference.rpm[near])
            if lost is not None:  # blocks touching lost samples have no known speed: left out
                t_theta = np.interp(theta, reference.angle[near], reference.t[near])
                position = np.clip(
                    np.rint((t_theta - block.t0) * fs).astype(np.int64), 0, x.size - 1
                )
                rpm[lost[position]] = np.nan
            tracks.add(y, rpm, theta)
    if not tracks.parts:  # no block of the channel completed
        return None
    spectra = {}
    for k, segment in enumerate(segments):
        spectrum = _up_to(_sampled_spectrum(channel, segment, p), p.max_order * segment.rpm / 60.0)
        if spectrum is not None:
            spectra[k] = spectrum
    result = StationResult(
        steady_spectra=spectra,
        name=channel.spec.name,
        attributes=channel_attributes(channel.spec),
        kind="sampled",
        station=channel.spec.station,
        unit=channel.spec.unit,
        rms=_NO_CURVE,
        order_rpm=np.empty(0),
        order_magnitude=np.empty(0),
    )
    return plan.finish(result, bins, tracks, band_hz=channel.spec.fs / ANTI_ALIAS_MARGIN)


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
        notes: list[str] = []
        digest = pool.submit(sha256_file, source)
        encoder = reference_encoder(run)
        # every encoder's geometry at once (the reference's is needed first)
        surveys = {name: pool.submit(_survey, e, p) for name, e in run.encoders.items()}
        if encoder is not None:
            reference = encoder_reference(encoder, _named(surveys[encoder.spec.name], run, encoder))
        else:
            can_speed = can_reference(run)
            if can_speed is None:
                raise ProcessingError(
                    "the run has no encoder, tacho or CAN speed signal (rpm) to give the speed",
                    where=run.path,
                )
            reference = can_speed
            warnings.append(f"no encoder: the speed reference is the CAN signal {reference.name}")
        segments = steady_segments(
            reference.t, reference.rpm, tolerance=p.steady_tolerance, min_duration=p.steady_min_s
        )[:MAX_STEADY_SEGMENTS]
        sweeps = _sweeps(reference, p, notes)
        plan = _Plan(reference, sweeps, _primary_sweep(sweeps), segments, p)
        torsional_encoders = []
        for e in run.encoders.values():
            pickup_notes, resolves = _pickup_notes(e, p)
            notes += pickup_notes
            if e is not encoder and (failed := surveys[e.spec.name].exception()) is not None:
                notes.append(f"{e.spec.name}: skipped: {failed}")
                continue
            if missed := surveys[e.spec.name].result().dropouts:
                warnings.append(f"{e.spec.name}: {missed} missing pulses bridged")
            if resolves:
                torsional_encoders.append(e)
        notes += _band_notes(run, reference, p)
        warnings += _bin_warnings(sweeps, p)

        def torsional(e: EncoderReader) -> StationResult | None:
            errors = surveys[e.spec.name].result().errors if p.compensates(e.spec.ppr) else None
            return _torsional_result(e, errors, plan)

        # channels in parallel: filtering, interpolation, inflating and FFTs release the GIL
        # the longest jobs first, so that neither thread is left with a long one at the end
        sampled = {c.spec.name: pool.submit(_sampled_result, c, plan) for c in run.sampled.values()}
        encoders = {e.spec.name: pool.submit(torsional, e) for e in torsional_encoders}
        stations = []
        for name, job in (encoders | sampled).items():
            result = _named(job, run, run.channels[name])
            if result is None:
                notes.append(f"{name}: no finite samples within the run's sweeps: no curves")
            else:
                stations.append(result)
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
            notes=notes,
            sweeps=sweeps,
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


def _sweep_table(group: h5py.Group, sweeps: list[Sweep]) -> None:
    """The run's sweeps: one row each."""
    group.attrs["directions"] = json.dumps([s.direction for s in sweeps])
    for name, unit, values in (
        ("t_start", "s", [s.t_start for s in sweeps]),
        ("t_stop", "s", [s.t_stop for s in sweeps]),
        ("rpm_start", "rpm", [s.rpm_start for s in sweeps]),
        ("rpm_stop", "rpm", [s.rpm_stop for s in sweeps]),
        ("rate", "rpm/s", [s.rate_rpm_per_s for s in sweeps]),
    ):
        _dataset(group, name, np.asarray(values, dtype=np.float64), unit)


def _order_cuts(group: h5py.Group, s: StationResult) -> None:
    """Every order's cut over the whole run, each block tagged with its sweep."""
    for order, cut in s.cuts.items():
        g = group.create_group(order_label(order))
        g.attrs.update({"order": order, "unit": s.unit, "scaling": "rms"})
        sweep_of = np.full(cut.t.size, -1, dtype=np.int64)
        for k, sw in enumerate(s.sweeps):
            sweep_of[(cut.t >= sw.sweep.t_start) & (cut.t <= sw.sweep.t_stop)] = k
        _dataset(g, "t", cut.t, "s")
        _dataset(g, "rpm", cut.rpm, "rpm")
        _dataset(g, "magnitude", cut.magnitude, s.unit)
        _dataset(g, "phase", cut.phase, "rad")
        _dataset(g, "sweep", sweep_of, "1")


def _station_sweeps(group: h5py.Group, s: StationResult) -> None:
    """Each sweep's RMS curve and the resonances of its RMS curve and order cuts."""
    for k, sw in enumerate(s.sweeps):
        g = group.create_group(str(k))
        g.attrs.update(sw.sweep.as_dict())
        if sw.rms is not None:
            rms = g.create_group("rms_vs_rpm")
            rms.attrs.update({"unit": s.unit, "bin_rpm": sw.rms.bin_rpm})
            rms.attrs["direction"] = sw.rms.direction
            _dataset(rms, "rpm", sw.rms.rpm, "rpm")
            _dataset(rms, "rms", sw.rms.rms, s.unit)
            _dataset(rms, "count", sw.rms.count, "1")
        peaks = g.create_group("peaks")
        peaks.attrs["unit"] = s.unit
        _peaks(peaks, sw.peaks)
        cut_peaks = g.create_group("order_peaks", track_order=True)
        for order, found in sw.cut_peaks.items():
            pg = cut_peaks.create_group(order_label(order))
            pg.attrs.update({"unit": s.unit, "order": order})
            _peaks(pg, found)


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
            f.attrs["notes"] = json.dumps(results.notes)
            _sweep_table(f.create_group("sweeps"), results.sweeps)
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
                group.attrs["quantity"] = station_quantity(s.kind, s.unit)
                group.attrs.update(s.attributes)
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
                cut.attrs["order"] = results.parameters.order
                _dataset(cut, "rpm", s.order_rpm, "rpm")
                _dataset(cut, "magnitude", s.order_magnitude, s.unit)
                _dataset(cut, "phase", s.order_phase, "rad")
                _order_cuts(group.create_group("order_cuts", track_order=True), s)
                _station_sweeps(group.create_group("sweeps", track_order=True), s)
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
