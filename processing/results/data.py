"""What processing finds in a run, as written to a results file: the results data model.

:class:`RunResults` holds a run's speed, sweeps, per-station curves (:class:`StationResult`)
and steady-speed spectra (:class:`SteadyResult`); ``process`` and ``simulate`` build one and
:func:`~torsionlab.processing.results.writer.write_results` stores it
(docs/results-format.md).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.rpmbins import RpmCurve, RpmMapResult
from torsionlab.processing.spectra import Line, SteadySegment
from torsionlab.processing.sweeps import Sweep

__all__ = [
    "OrderCut",
    "RunResults",
    "StationResult",
    "SteadyResult",
    "SweepCurves",
    "order_label",
]


def order_label(order: float) -> str:
    """``"4"``, ``"1.5"``: how an order names its cut (group names, tables)."""
    return f"{order:g}"


@dataclass(frozen=True)
class OrderCut:
    """One order's magnitude and phase against speed, block by block.

    Attributes
    ----------
    order : float
        Order of the input shaft.
    t, rpm : numpy.ndarray
        Mean time (s) and input speed (rpm) of each block.
    magnitude : numpy.ndarray
        RMS magnitude of the order in each block, in the channel's unit.
    phase : numpy.ndarray
        Phase of the order in each block, rad.
    """

    order: float
    t: np.ndarray
    rpm: np.ndarray
    magnitude: np.ndarray
    phase: np.ndarray

    def within(self, sweep: Sweep) -> OrderCut:
        """The blocks inside a sweep's time span."""
        inside = (self.t >= sweep.t_start) & (self.t <= sweep.t_stop) & np.isfinite(self.rpm)
        return OrderCut(
            self.order, self.t[inside], self.rpm[inside], self.magnitude[inside], self.phase[inside]
        )


@dataclass
class SweepCurves:
    """A channel's curves over one sweep.

    Attributes
    ----------
    sweep : Sweep
    rms : RpmCurve or None
        RMS per speed bin (None when no sample of the channel fell in the sweep).
    peaks : list of Resonance
        Resonances of the RMS curve (frequencies for the primary order).
    cuts : dict of float to OrderCut
        Each tracked order's cut within the sweep.
    cut_peaks : dict of float to list of Resonance
        Resonances of each order's cut (frequencies for that order).
    """

    sweep: Sweep
    rms: RpmCurve | None
    peaks: list[Resonance] = field(default_factory=list)
    cuts: dict[float, OrderCut] = field(default_factory=dict)
    cut_peaks: dict[float, list[Resonance]] = field(default_factory=dict)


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
    torsional displacement; ``units`` where read from a file).
    """

    segment: SteadySegment
    lines: list[Line]
    spectra: dict[str, tuple[np.ndarray, np.ndarray]]
    #: each channel's unit, where known apart from its station (as read from a file)
    units: dict[str, str] = field(default_factory=dict)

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
