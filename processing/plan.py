"""The plan of a run's processing: what every channel is processed against, and what the
run's pickups and sample rates cannot resolve.

:func:`plan_run` takes the run's speed reference and the processing parameters and gives a
:class:`RunPlan`: the sweeps (or the whole run as one when it never sweeps), the primary
sweep (whose curves are the stations' own), the steady stretches; with notes (what was found)
and warnings (speed bins too narrow for the sweep rate). :func:`pickup_notes` and
:func:`band_notes` say what an encoder's pulse count or a sampled channel's band leaves out.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.processing.encoder import MIN_GEOMETRY_PPR, torsional_order_limit
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.reference import SpeedReference
from torsionlab.processing.results import StationResult
from torsionlab.processing.spectra import SteadySegment, steady_segments
from torsionlab.processing.sweeps import Sweep, detect_sweeps
from torsionlab.processing.tracking import OrderTracks, SweepBins, sweep_curves

__all__ = ["ANTI_ALIAS_MARGIN", "RunPlan", "band_notes", "pickup_notes", "plan_run"]

#: A DAQ's anti-alias filter passes up to its sample rate over this: above it a sampled
#: channel carries nothing, and its order cuts are left unknown there.
ANTI_ALIAS_MARGIN = 2.56
#: At most this many steady stretches get spectra (the first ones of the run).
MAX_STEADY_SEGMENTS = 20


def plan_run(
    reference: SpeedReference, p: ProcessingParameters
) -> tuple[RunPlan, list[str], list[str]]:
    """The plan of a run against its speed reference, with its notes and warnings."""
    notes: list[str] = []
    segments = steady_segments(
        reference.t, reference.rpm, tolerance=p.steady_tolerance, min_duration=p.steady_min_s
    )[:MAX_STEADY_SEGMENTS]
    sweeps = _sweeps(reference, p, notes)
    plan = RunPlan(reference, sweeps, _primary_sweep(sweeps), segments, p)
    return plan, notes, _bin_warnings(sweeps, p)


@dataclass(frozen=True)
class RunPlan:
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
            revolutions=p.revolutions, max_order=p.max_order, rpm_range=reference.rpm_range,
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


def pickup_notes(spec: EncoderChannel, p: ProcessingParameters) -> tuple[list[str], bool]:
    """What an encoder's pulse count cannot support, and whether it gives torsional results."""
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


def band_notes(
    channels: Iterable[SampledChannel], reference: SpeedReference, p: ProcessingParameters
) -> list[str]:
    """Which tracked orders a sampled channel's band does not reach at the run's top speed."""
    low, top = reference.rpm_range
    notes = []
    for spec in channels:
        band = spec.fs / ANTI_ALIAS_MARGIN
        for order in p.orders:
            limit = 60.0 * band / order
            name = f"{spec.name} (fs {spec.fs:g} Hz)"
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
