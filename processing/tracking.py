"""What a channel's samples accumulate into, sweep by sweep: RMS per rpm, order cuts, the map.

A channel is read in pieces once; each piece's values go to every sweep whose
time span they reach (:class:`SweepBins`: one RMS-per-rpm binner per sweep, with
the sweep's direction), and its angle-domain blocks to :class:`OrderTracks`
(order cuts with magnitude and phase at every tracked order, each block tagged
with its time, so that each sweep gets its own part of every cut; and the
rpm-order map of the whole run). :func:`sweep_curves` turns what was
accumulated into each sweep's curves and resonances.

Orders are orders of the input shaft; magnitudes RMS in the channel's unit;
phases rad, of ``cos(order * angle + phase)`` against the reference shaft's angle.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Protocol

import numpy as np

from torsionlab.errors import ProcessingError
from torsionlab.processing.orders import OrderSpectraStream
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.reference import SpeedReference
from torsionlab.processing.results.data import OrderCut, SweepCurves
from torsionlab.processing.rpmbins import RpmBinner, RpmCurve, RpmMap, RpmMapResult
from torsionlab.processing.sweeps import Sweep

__all__ = ["Bins", "OrderTracks", "SweepBins", "sweep_curves"]


class Bins(Protocol):
    """What takes a channel's values for its RMS per rpm (:class:`SweepBins`, or a live
    view's bins)."""

    def add(self, x: np.ndarray, t: np.ndarray, *, samples_per_value: int = 1) -> None:
        """Add values ``x`` at times ``t`` (s, increasing)."""
        ...


class SweepBins:
    """RMS per rpm of one channel for every sweep (one binner each, in its direction).

    Parameters
    ----------
    reference : SpeedReference
    sweeps : sequence of Sweep
    bin_rpm : float
        Bin width, rpm.
    """

    def __init__(self, reference: SpeedReference, sweeps: Sequence[Sweep], bin_rpm: float) -> None:
        self.sweeps = list(sweeps)
        self.binners: list[RpmBinner | None] = []
        for sweep in self.sweeps:
            lo, hi = np.searchsorted(reference.t, [sweep.t_start, sweep.t_stop], side="left")
            span = slice(int(lo), int(min(hi + 1, reference.t.size)))
            try:
                binner = reference.binner(bin_rpm, span=span)
            except (ValueError, ProcessingError):  # a sweep too short for the profile's points
                binner = None
            self.binners.append(binner)

    def add(self, x: np.ndarray, t: np.ndarray, *, samples_per_value: int = 1) -> None:
        """Add a piece of the channel: values ``x`` at times ``t`` (s, increasing)."""
        if t.size < 2:
            return
        for sweep, binner in zip(self.sweeps, self.binners, strict=True):
            if binner is None or t[-1] < sweep.t_start or t[0] > sweep.t_stop:
                continue
            lo, hi = np.searchsorted(t, [sweep.t_start, sweep.t_stop])
            binner.add(x[lo : hi + 1], t[lo : hi + 1], samples_per_value=samples_per_value)

    def curves(self) -> list[RpmCurve | None]:
        """Each sweep's RMS curve (None for a sweep no sample fell in)."""
        out: list[RpmCurve | None] = []
        for sweep, binner in zip(self.sweeps, self.binners, strict=True):
            try:
                curve = None if binner is None else binner.curve()
            except ProcessingError:  # no samples in its bins
                curve = None
            out.append(None if curve is None else replace(curve, direction=sweep.direction))
        return out


class OrderTracks:
    """Order cuts (magnitude and phase) at several orders and the rpm-order map of one
    channel, accumulated block by block from its angle-domain signal.

    Parameters
    ----------
    samples_per_rev : int
        Angle-domain rate of the signal (samples per revolution of its shaft).
    ratio : float
        Speed of the signal's shaft over the input's (its orders times this are
        orders of the input).
    orders : sequence of float
        Input orders to cut.
    revolutions : int
        Block length, revolutions of the signal's shaft.
    max_order : float
        Highest input order in the map.
    rpm_range : (float, float)
        The map's speed range, rpm.
    bin_rpm : float
        Map's bin width, rpm.
    angle_to_time : callable, optional
        Time (s) at which the signal's shaft reaches given angles (rad), for pieces
        added without their samples' times.
    """

    def __init__(
        self, *, samples_per_rev: int, ratio: float, orders: Sequence[float], revolutions: int,
        max_order: float, rpm_range: tuple[float, float], bin_rpm: float,
        angle_to_time: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> None:  # fmt: skip
        self.angle_to_time = angle_to_time
        self.half_block = np.pi * revolutions  # rad: from a block's first sample to its middle
        lines = np.arange(samples_per_rev * revolutions // 2 + 1) / revolutions  # this shaft's
        shown = lines * ratio <= max_order + 1e-9
        low, high = rpm_range
        self.map = RpmMap(lines[shown] * ratio, bin_rpm=bin_rpm, rpm_min=low, rpm_max=high)
        self.orders = tuple(orders)
        self.own_orders = [o / ratio for o in self.orders]  # the cuts, in this shaft's orders
        self.stream = OrderSpectraStream(
            samples_per_rev=samples_per_rev, revolutions=revolutions,
            phase_orders=tuple(self.own_orders),
        )  # fmt: skip
        self.parts: list[tuple[np.ndarray, ...]] = []

    def add(
        self, y: np.ndarray, rpm: np.ndarray, angle: np.ndarray, t: np.ndarray | None = None
    ) -> None:
        """Add a piece of the angle-domain signal with each sample's input speed (rpm),
        angle of the signal's shaft (rad) and time (s; from ``angle_to_time`` when None)."""
        spectra = self.stream.add(y, rpm, t=t, angle=angle)
        if spectra is None:
            return
        assert spectra.start_angle is not None
        if spectra.t is not None:
            times = spectra.t
        else:
            assert self.angle_to_time is not None, "give t or angle_to_time"
            times = self.angle_to_time(spectra.start_angle + self.half_block)
        self.map.add(spectra.rpm, spectra.magnitude)
        self.parts.append(
            (
                times,
                spectra.rpm,
                np.column_stack([spectra.tracked(o) for o in self.own_orders]),
                np.column_stack([spectra.phase(o) for o in self.own_orders]),
            )
        )

    def reset(self) -> None:
        """The signal has a gap: start the blocks afresh."""
        self.stream.reset()

    def cuts(self) -> dict[float, OrderCut]:
        """Every order's cut over the whole run (empty when no block was complete)."""
        if not self.parts:
            return {}
        t, rpm, magnitude, phase = (np.concatenate(a) for a in zip(*self.parts, strict=True))
        return {
            order: OrderCut(order, t, rpm, magnitude[:, k], phase[:, k])
            for k, order in enumerate(self.orders)
        }

    def map_result(self) -> RpmMapResult | None:
        """The rpm-order map of the whole run (None when no block had a known speed)."""
        if not self.parts or not any(np.isfinite(p[1]).any() for p in self.parts):
            return None
        return self.map.result()


def sweep_curves(
    sweeps: Sequence[Sweep],
    rms: Sequence[RpmCurve | None],
    cuts: dict[float, OrderCut],
    *,
    primary_order: float,
    floor: float = 0.0,
) -> list[SweepCurves]:
    """Each sweep's RMS curve and order cuts, with their resonances (none smaller than
    ``floor``, the measurement's resolution in the channel's unit)."""
    out = []
    for sweep, curve in zip(sweeps, rms, strict=True):
        result = SweepCurves(sweep, curve)
        swept = sweep.direction != "steady"  # a steady run passes through no resonance
        if curve is not None and swept:
            result.peaks = find_resonances(curve.rpm, curve.rms, order=primary_order, floor=floor)
        for order, cut in cuts.items():
            part = cut.within(sweep)
            result.cuts[order] = part
            if not swept:
                result.cut_peaks[order] = []
                continue
            # a coast-down's blocks come in falling speed: peaks want rising speed
            ordering = np.argsort(part.rpm, kind="stable")
            result.cut_peaks[order] = find_resonances(
                part.rpm[ordering], part.magnitude[ordering], order=order, floor=floor
            )
        out.append(result)
    return out
