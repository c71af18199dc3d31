"""Per-channel streaming pipelines: an encoder station's or a sampled channel's curves.

Each channel is read in pieces (encoders in ``CHUNK_EDGES``, sampled channels in
``CHUNK_SAMPLES`` with margins) and processed against the run's
:class:`~torsionlab.processing.plan.RunPlan` (its speed reference, sweeps and steady
stretches): memory stays that of a few pieces whatever the run's length. What grows is only
the order cuts (one value per block of revolutions) and the steady stretches' samples.

* :func:`survey_encoder`: an encoder's tooth errors and mean rotation (first pass);
* :func:`torsional_station`: an encoder station's torsional vibration (rad): RMS per rpm,
  order cuts, rpm-order map, steady spectra;
* :func:`sampled_station`: the same for a sampled channel (an accelerometer, in its unit),
  resampled chunk by chunk in the input angle.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

from torsionlab._progress import Task
from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.acquisition.runfile.reader import EncoderReader, SampledReader
from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import ShaftAngle
from torsionlab.processing.orders import angle_resample
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.peaks import NOISE_FACTOR
from torsionlab.processing.pieces import (
    RecordSurvey,
    TorsionalPiece,
    shaft_pieces,
    survey_record,
    torsional_pieces,
)
from torsionlab.processing.plan import ANTI_ALIAS_MARGIN, RunPlan
from torsionlab.processing.quantities import channel_attributes
from torsionlab.processing.reference import PROFILE_POINTS_PER_REV, SpeedReference
from torsionlab.processing.results import StationResult
from torsionlab.processing.rpmbins import RpmCurve
from torsionlab.processing.spectra import SteadySegment, amplitude_spectrum
from torsionlab.processing.tracking import Bins, OrderTracks, SweepBins

__all__ = [
    "SampledTrack",
    "excluded_orders",
    "sampled_station",
    "survey_encoder",
    "survey_shaft",
    "torsional_station",
    "track_piece",
]


#: Edges of an encoder read at a time (memory does not grow with the run).
CHUNK_EDGES = 1 << 18
#: Samples of a sampled channel processed at a time, and the margin on each side
#: that the anti-alias filter's transients stay in.
CHUNK_SAMPLES = 1 << 21
MARGIN_SAMPLES = 1 << 13
#: The finest timing of edges given in seconds, s (a 1 GHz counter).
FINEST_EDGE_S = 1e-9
#: At most this long a chunk of a sampled channel (s): a low-rate channel is not taken
#: whole, whose speed range would set a low anti-alias filter for all of it.
CHUNK_S = 40.0
#: Samples whose mean square enters the speed bins as one value (1.25 ms at 51.2 kHz).
ENERGY_BLOCK = 64


def _counted(chunks: Iterator[np.ndarray], task: Task | None) -> Iterator[np.ndarray]:
    """The chunks, each counted to ``task`` (its values) once the next one is asked for."""
    for chunk in chunks:
        yield chunk
        if task is not None:
            task.advance(chunk.size)


def _pieces(encoder: EncoderReader, task: Task | None = None) -> Iterator[ShaftAngle]:
    """An encoder's pieces, the edges read counted to ``task``."""
    spec = encoder.spec
    return shaft_pieces(
        _counted(encoder.iter_chunks(CHUNK_EDGES), task),
        ppr=spec.ppr,
        missing_teeth=spec.missing_teeth,
    )


def survey_encoder(
    encoder: EncoderReader, p: ProcessingParameters, *, task: Task | None = None
) -> RecordSurvey:
    """An encoder's tooth errors and mean rotation (see :func:`survey_shaft`); the edges
    read are counted to ``task``."""
    return survey_shaft(_pieces(encoder, task), encoder.spec, p)


def excluded_orders(spec: EncoderChannel, p: ProcessingParameters) -> list[int]:
    """The whole orders of an encoder's shaft kept out of its tooth-error estimate: the
    excitation orders that fall on whole orders of this shaft, and twice them (the
    vibration there is not the wheel's geometry)."""
    exclude = []
    for order in p.orders:
        own = order / spec.speed_ratio  # the excitation order on this shaft
        if abs(own - round(own)) < 0.05 and round(own):
            exclude += [k * round(own) for k in (1, 2)]
    return sorted(set(exclude))


def survey_shaft(
    pieces: Iterable[ShaftAngle], spec: EncoderChannel, p: ProcessingParameters
) -> RecordSurvey:
    """A shaft's tooth errors (kept out of the excitation orders of this shaft; none for a
    wheel too coarse to estimate them) and mean rotation, from its pieces."""
    return survey_record(
        pieces,
        exclude_orders=excluded_orders(spec, p),
        keep_every=max(1, spec.ppr // PROFILE_POINTS_PER_REV),
        geometry=p.compensates(spec.ppr),
    )


def track_piece(
    piece: TorsionalPiece, bins: Bins, tracks: OrderTracks, reference: SpeedReference
) -> None:
    """Add a piece of an encoder station's torsional vibration to its RMS per rpm (at the
    edges) and its order tracks (at every pitch of the mean rotation: even in the
    shaft's angle), against the speed ``reference``."""
    bins.add(piece.theta, piece.t)
    tracks.add(piece.theta_grid, reference.rpm_at(piece.smooth_t), piece.grid, piece.smooth_t)


_NO_CURVE = RpmCurve(np.empty(0), np.empty(0), np.empty(0, np.int64), np.empty(0), 1.0, "up")


def torsional_station(
    encoder: EncoderReader, errors: np.ndarray | None, plan: RunPlan, *, task: Task | None = None
) -> StationResult | None:
    """RMS per rpm, order cuts, rpm-order map and steady-speed spectra of an encoder
    station's torsional vibration, piece by piece, per sweep; the edges read are counted to
    ``task``."""
    spec = encoder.spec
    reference, segments, p = plan.reference, plan.segments, plan.p
    bins = SweepBins(reference, plan.sweeps, p.bin_rpm)
    # the vibration at every pitch of the mean rotation: even in this shaft's angle
    tracks = plan.tracks(spec.ppr, spec.speed_ratio, input_angle=False)
    windows = _SteadyWindows(segments)
    dropouts = double_triggers = 0
    for piece in torsional_pieces(_pieces(encoder, task), errors=errors):
        dropouts += piece.dropouts
        double_triggers += piece.double_triggers
        if piece.t.size == 0:
            continue
        track_piece(piece, bins, tracks, reference)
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


#: A steady stretch's spectrum is taken from at most its first this many seconds.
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


class SampledTrack:
    """What a sampled channel's chunks accumulate into: its RMS per rpm (``bins``) and its
    order tracks, the chunks resampled in the input angle against a speed reference.

    Each chunk is filtered and resampled with margins of its neighbours' samples and
    keeps the even angles of its own samples, so the angle-domain signal continues from
    chunk to chunk as if resampled whole (it restarts after a gap). ``process`` feeds it
    a recording's chunks against the whole run's reference; a live view feeds it chunks
    as they arrive, against the reference known so far.

    Parameters
    ----------
    bins : SweepBins or LiveBins
        Takes the RMS per speed bin (anything with ``add(x, t, samples_per_value=)``).
    tracks : OrderTracks
        Takes the angle-domain signal.
    samples_per_rev : int
        Angle-domain rate, samples per input revolution.
    max_order : float
        Highest input order resampled.
    """

    def __init__(
        self, bins: Bins, tracks: OrderTracks, *, samples_per_rev: int, max_order: float
    ) -> None:
        self.bins = bins
        self.tracks = tracks
        self.spr = samples_per_rev
        self.max_order = max_order
        self._previous_stop: tuple[float, float] | None = None  # (time, angle) of the last span

    def _restart(self) -> None:
        self._previous_stop = None
        self.tracks.reset()

    def add(
        self, x: np.ndarray, t0: float, fs: float, own: slice, reference: SpeedReference
    ) -> None:
        """Add a chunk: samples ``x`` from ``t0`` (s) at ``fs`` (Hz), of which ``own`` are its
        own (the rest margins), against the speed ``reference``."""
        spr = self.spr
        x = np.asarray(x, dtype=np.float64)
        spans = reference.spans(t0, fs, own)
        for lo, hi, _ in spans:
            if hi - lo >= 2:
                self.bins.add(
                    *_mean_square_blocks(x[lo:hi], t0 + lo / fs, fs),
                    samples_per_value=ENERGY_BLOCK,
                )
        lost = _near_lost(x, fs)
        x = np.where(np.isfinite(x), x, 0.0)  # a lost sample must not spread through the filter
        for lo, hi, near in spans:
            if hi - lo < 2:
                self._restart()
                continue
            t_start, t_stop = t0 + lo / fs, t0 + hi / fs
            previous = self._previous_stop
            if previous is not None and abs(previous[0] - t_start) < 0.5 / fs:
                start = previous[1]
            else:  # after a gap, or the first chunk
                start = -np.inf
                self.tracks.reset()
            ends = t_stop < float(reference.t[near][-1])
            stop = (
                float(np.interp(t_stop, reference.t[near], reference.angle[near]))
                if ends
                else np.inf
            )
            self._previous_stop = (t_stop, stop)
            # at the lowest speeds of a run (a start from rest) fewer orders are alias-free
            profile_rpm = reference.rpm[near]
            if profile_rpm.size < 2 or not np.all(profile_rpm > 0):
                self._restart()
                continue
            # (5 % short of the limit: the resampler judges the speed between profile points)
            orders = min(self.max_order, 0.38 * spr * float(profile_rpm.min() / profile_rpm.max()))
            try:
                theta, y = angle_resample(
                    x, fs, t0=t0, t_angle=reference.t[near],
                    angle=reference.angle[near], max_order=orders, samples_per_rev=spr,
                )  # fmt: skip
            except ProcessingError:  # too short a stretch of the speed profile
                self._restart()
                continue
            mine = (theta >= start) & (theta < stop)
            theta, y = theta[mine], y[mine]
            rpm = np.interp(theta, reference.angle[near], reference.rpm[near])
            if lost is not None:  # blocks touching lost samples have no known speed: left out
                t_theta = np.interp(theta, reference.angle[near], reference.t[near])
                position = np.clip(np.rint((t_theta - t0) * fs).astype(np.int64), 0, x.size - 1)
                rpm[lost[position]] = np.nan
            self.tracks.add(y, rpm, theta)


def sampled_station(
    channel: SampledReader, plan: RunPlan, *, task: Task | None = None
) -> StationResult | None:
    """RMS per rpm, order cut and rpm-order map of a sampled channel, chunk by chunk
    (see :class:`SampledTrack`); each chunk's own samples are counted to ``task``."""
    reference, segments, p = plan.reference, plan.segments, plan.p
    bins = SweepBins(reference, plan.sweeps, p.bin_rpm)
    spr = reference.samples_per_rev(p.max_order)
    tracks = plan.tracks(spr, 1.0, input_angle=True)
    track = SampledTrack(bins, tracks, samples_per_rev=spr, max_order=p.max_order)
    chunk = max(1 << 16, min(CHUNK_SAMPLES, round(channel.spec.fs * CHUNK_S)))
    for block, own in channel.iter_chunks_with_margins(chunk, MARGIN_SAMPLES):
        track.add(block.samples, block.t0, block.fs, own, reference)
        if task is not None:
            task.advance(own.stop - own.start)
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
