"""Reading a results file (docs/results-format.md): everything ``process`` or ``simulate`` wrote.

:func:`read_results` checks the format and version and gives the run's speed, sweeps and
steady-speed spectra, and per station every curve: the RMS per rpm, the order cuts (the
primary order's and every order's over the whole run), the rpm-order map, the per-sweep
curves and the resonances of each; with the file's provenance.

Examples
--------
>>> import tempfile, numpy as np
>>> from pathlib import Path
>>> from torsionlab.processing.parameters import ProcessingParameters
>>> from torsionlab.processing.results import RunResults, StationResult, write_results
>>> from torsionlab.processing.rpmbins import RpmCurve
>>> rpm = np.arange(1000.0, 3500.0, 25.0)
>>> curve = RpmCurve(rpm, np.ones(rpm.size), np.ones(rpm.size, int), np.zeros(rpm.size), 25.0,
...                  "up")
>>> station = StationResult("enc", "torsional", "input", "rad", curve, np.empty(0), np.empty(0))
>>> results = RunResults(Path("run.h5"), "0" * 64, "id", ProcessingParameters(), "enc",
...                      rpm, rpm, [station], [])
>>> read = read_results(write_results(results, Path(tempfile.mkdtemp()) / "r.h5"))
>>> read.format_version, read.reference, read.stations["enc"].quantity
(1, 'enc', 'angle')
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import h5py
import numpy as np

from torsionlab._attrs import attr_text, attr_value
from torsionlab.acquisition.runfile.reader import open_hdf5
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.quantities import station_quantity
from torsionlab.processing.results import layout as lay
from torsionlab.processing.results.data import OrderCut, SteadyResult, SweepCurves
from torsionlab.processing.rpmbins import RpmCurve, RpmMapResult
from torsionlab.processing.spectra import Line, SteadySegment
from torsionlab.processing.sweeps import Sweep

if TYPE_CHECKING:  # xarray and pandas are imported when a labelled view is asked for
    import pandas as pd
    import xarray as xr

__all__ = ["ResultsFile", "StationCurve", "SweepPeak", "read_results"]

_EMPTY = np.empty(0)


@dataclass(frozen=True)
class SweepPeak:
    """A resonance of one sweep's curve: the RMS curve (``curve = "rms"``, frequency for
    the primary order) or an order's cut (``curve = "order_cut"``)."""

    sweep: int
    curve: str
    order: float
    peak: Resonance


@dataclass(frozen=True, repr=False)
class StationCurve:
    """One channel's curves and resonances from a results file.

    ``rpm``, ``rms`` and ``peaks`` are the RMS curve of the primary sweep (``curve`` with
    its counts, spread, bin width and direction); ``order_rpm``, ``order_magnitude``
    (the channel's unit, RMS) and ``order_phase`` (rad) the primary order's cut in that sweep
    with ``order_peaks``; ``cuts`` every order's cut over the whole run; ``order_map`` the
    rpm-order map; ``sweeps`` each sweep's curves and resonances (``order``: the primary
    order, that of the RMS curves' resonance frequencies). ``quantity`` is what the
    curve measures (:mod:`~torsionlab.processing.quantities`); ``radius`` (m) and ``axis``
    tell how an accelerometer sits, where the bench configuration said.
    """

    name: str
    station: str
    kind: str
    unit: str
    rpm: np.ndarray
    rms: np.ndarray
    peaks: list[Resonance]
    quantity: str = ""
    radius: float | None = None
    axis: str = ""
    order: float = 2.0
    curve: RpmCurve | None = None
    order_rpm: np.ndarray = field(default_factory=lambda: _EMPTY)
    order_magnitude: np.ndarray = field(default_factory=lambda: _EMPTY)
    order_phase: np.ndarray = field(default_factory=lambda: _EMPTY)
    order_peaks: list[Resonance] = field(default_factory=list)
    cuts: dict[float, OrderCut] = field(default_factory=dict)
    order_map: RpmMapResult | None = None
    sweeps: tuple[SweepCurves, ...] = ()
    dropouts: int = 0
    double_triggers: int = 0

    @property
    def sweep_peaks(self) -> tuple[SweepPeak, ...]:
        """Every sweep's resonances: of its RMS curve (at the primary ``order``) and of each
        order's cut."""
        return tuple(
            found
            for k, sw in enumerate(self.sweeps)
            for found in (
                *(SweepPeak(k, "rms", self.order, p) for p in sw.peaks),
                *(
                    SweepPeak(k, "order_cut", o, p)
                    for o, peaks in sw.cut_peaks.items()
                    for p in peaks
                ),
            )
        )

    def __repr__(self) -> str:
        span = f"{self.rpm.min():.0f}-{self.rpm.max():.0f} rpm" if self.rpm.size else "no bins"
        return (
            f"<StationCurve {self.name!r} ({self.kind}, {self.quantity or '?'} in {self.unit}) "
            f"at {self.station!r}: {span}, {len(self.peaks)} resonances, "
            f"orders {', '.join(f'{o:g}' for o in self.cuts) or '-'}>"
        )


@dataclass(frozen=True, repr=False)
class ResultsFile:
    """A results file's content and provenance (its root attributes, decoded).

    ``order`` is the primary order; ``speed_t`` (s) and ``speed_rpm`` the input speed;
    ``steady`` the steady stretches' spectra (each channel's in ``units``).

    For notebooks, labelled views with units (:mod:`~torsionlab.processing.results.labelled`,
    which imports xarray and pandas on first use): :meth:`rms`, :meth:`order_cuts`,
    :meth:`order_map`, :meth:`frequency_map`, :meth:`spectra`, :meth:`spectrum`,
    :meth:`peaks` and :meth:`sweep_table`.
    """

    path: Path
    order: float
    stations: dict[str, StationCurve]
    attributes: dict[str, object]
    sweeps: tuple[Sweep, ...] = ()
    format_version: int = lay.FORMAT_VERSION
    parameters: dict[str, Any] = field(default_factory=dict)
    reference: str = ""
    speed_t: np.ndarray = field(default_factory=lambda: _EMPTY)
    speed_rpm: np.ndarray = field(default_factory=lambda: _EMPTY)
    steady: tuple[SteadyResult, ...] = ()
    warnings: tuple[str, ...] = ()
    notes: tuple[str, ...] = ()

    def __repr__(self) -> str:
        names = ", ".join(list(self.stations)[:4]) + (", ..." if len(self.stations) > 4 else "")
        return (
            f"<ResultsFile {str(self.path)!r}: {len(self.stations)} stations ({names}), "
            f"order {self.order:g}, {len(self.sweeps)} sweeps, {len(self.steady)} steady>"
        )

    def rms(self, *, counts: bool = False) -> xr.Dataset:
        """Every channel's RMS per rpm in one dataset over ``rpm``, NaN where a channel has no
        bin (``counts``: with ``<channel>_count``); see
        :func:`~torsionlab.processing.results.labelled.rms`."""
        from torsionlab.processing.results import labelled

        return labelled.rms(self, counts=counts)

    def order_cuts(self, channel: str) -> xr.Dataset:
        """A channel's order cuts: ``magnitude`` and ``phase`` over (``order``, ``block``);
        see :func:`~torsionlab.processing.results.labelled.order_cuts`."""
        from torsionlab.processing.results import labelled

        return labelled.order_cuts(self, channel)

    def order_map(self, channel: str) -> xr.DataArray:
        """A channel's rpm-order map over (``rpm``, ``order``); see
        :func:`~torsionlab.processing.results.labelled.order_map`."""
        from torsionlab.processing.results import labelled

        return labelled.order_map(self, channel)

    def frequency_map(
        self, channel: str, *, resolution_hz: float | None = None, max_hz: float | None = None
    ) -> xr.DataArray:
        """A channel's map over (``rpm``, ``frequency``): the rpm-order map at
        ``f = order * rpm / 60``; see
        :func:`~torsionlab.processing.results.labelled.frequency_map`."""
        from torsionlab.processing.results import labelled

        return labelled.frequency_map(self, channel, resolution_hz=resolution_hz, max_hz=max_hz)

    def spectra(self) -> list[xr.Dataset]:
        """Every steady stretch's spectra over ``frequency``, one dataset each; see
        :func:`~torsionlab.processing.results.labelled.spectrum`."""
        from torsionlab.processing.results import labelled

        return labelled.spectra(self)

    def spectrum(self, k: int = 0) -> xr.Dataset:
        """Steady stretch ``k``'s spectra; see
        :func:`~torsionlab.processing.results.labelled.spectrum`."""
        from torsionlab.processing.results import labelled

        return labelled.spectrum(self, k)

    def peaks(self) -> pd.DataFrame:
        """Every resonance, one row each (the primary curves' with ``sweep`` -1, then each
        sweep's); see :func:`~torsionlab.processing.results.labelled.peaks`."""
        from torsionlab.processing.results import labelled

        return labelled.peaks(self)

    def sweep_table(self) -> pd.DataFrame:
        """The sweeps, one row each; see
        :func:`~torsionlab.processing.results.labelled.sweep_table`."""
        from torsionlab.processing.results import labelled

        return labelled.sweep_table(self)


def read_results(path: str | os.PathLike[str]) -> ResultsFile:
    """Read a results file.

    Raises
    ------
    RunFileError
        If the file is missing, not HDF5, not a torsionlab results file, or of a newer
        format version.
    """
    path = Path(path)
    file, _ = open_hdf5(path)
    with file:
        version = lay.check_format(file, path)
        attributes = {k: attr_value(v) for k, v in file.attrs.items()}
        parameters = json.loads(attr_text(file.attrs.get("parameters", "{}")))
        order = float(parameters.get("order", 2.0))
        sweeps = _sweeps(file[lay.SWEEPS]) if lay.SWEEPS in file else ()
        stations = {
            name: _station(name, group, order, sweeps)
            for name, group in file.get(lay.STATIONS, {}).items()
        }
        speed = file.get(lay.SPEED)
        return ResultsFile(
            path=path,
            order=order,
            stations=stations,
            attributes=attributes,
            sweeps=sweeps,
            format_version=version,
            parameters=parameters,
            reference=attr_text(file.attrs.get("reference", "")),
            speed_t=speed["t"][:] if speed is not None else _EMPTY,
            speed_rpm=speed["rpm"][:] if speed is not None else _EMPTY,
            steady=tuple(_steady(g) for g in file.get(lay.STEADY, {}).values()),
            warnings=tuple(json.loads(attr_text(file.attrs.get("warnings", "[]")))),
            notes=tuple(json.loads(attr_text(file.attrs.get("notes", "[]")))),
        )


def _station(name: str, group: h5py.Group, order: float, sweeps: tuple[Sweep, ...]) -> StationCurve:
    kind, unit = attr_text(group.attrs.get("kind", "")), attr_text(group.attrs.get("unit", ""))
    radius = group.attrs.get("radius")
    curve = _rms(group[lay.RMS])
    cut = group.get(lay.ORDER_CUT)
    cuts = {
        cut.order: cut
        for cut in (
            OrderCut(
                float(g.attrs["order"]), g["t"][:], g["rpm"][:], g["magnitude"][:], g["phase"][:]
            )
            for g in group.get(lay.ORDER_CUTS, {}).values()
        )
    }
    per_sweep = tuple(
        _sweep_curves(sweeps[int(key)], g, cuts) for key, g in group.get(lay.SWEEPS, {}).items()
    )
    return StationCurve(
        name=name,
        station=attr_text(group.attrs.get("station", "")) or name,
        kind=kind,
        unit=unit,
        rpm=curve.rpm,
        rms=curve.rms,
        peaks=_peaks(group[lay.PEAKS]),
        quantity=attr_text(group.attrs.get("quantity", "")) or station_quantity(kind, unit),
        radius=None if radius is None else float(radius),
        axis=attr_text(group.attrs.get("axis", "")),
        order=order,
        curve=curve,
        order_rpm=cut["rpm"][:] if cut is not None else _EMPTY,
        order_magnitude=cut["magnitude"][:] if cut is not None else _EMPTY,
        order_phase=cut["phase"][:] if cut is not None and "phase" in cut else _EMPTY,
        order_peaks=_peaks(group[lay.ORDER_PEAKS]) if lay.ORDER_PEAKS in group else [],
        cuts=cuts,
        order_map=_order_map(group[lay.ORDER_MAP]) if lay.ORDER_MAP in group else None,
        sweeps=per_sweep,
        dropouts=int(group.attrs.get("dropouts", 0)),
        double_triggers=int(group.attrs.get("double_triggers", 0)),
    )


def _rms(group: h5py.Group) -> RpmCurve:
    rpm = group["rpm"][:]
    count = group["count"][:] if "count" in group else np.zeros(rpm.size, np.int64)
    spread = group["spread"][:] if "spread" in group else np.full(rpm.size, np.nan)
    return RpmCurve(
        rpm,
        group["rms"][:],
        count,
        spread,
        float(group.attrs.get("bin_rpm", np.nan)),
        attr_text(group.attrs.get("direction", "up")),
    )


def _order_map(group: h5py.Group) -> RpmMapResult:
    return RpmMapResult(
        group["rpm"][:],
        group["order"][:],
        group["magnitude"][:],
        group["count"][:],
        float(group.attrs.get("bin_rpm", np.nan)),
    )


def _peaks(group: h5py.Group) -> list[Resonance]:
    damping = group["damping_ratio"][:]
    return [
        Resonance(
            rpm=float(group["rpm"][k]),
            frequency_hz=float(group["frequency_hz"][k]),
            amplitude=float(group["amplitude"][k]),
            prominence=float(group["prominence"][k]),
            damping_ratio=None if np.isnan(damping[k]) else float(damping[k]),
            at_edge=bool(group["at_edge"][k]),
        )
        for k in range(group["rpm"].shape[0])
    ]


def _sweep_curves(sweep: Sweep, group: h5py.Group, cuts: dict[float, OrderCut]) -> SweepCurves:
    """One sweep's curves of a station: its RMS curve, each order's cut within the sweep and
    the resonances of both."""
    return SweepCurves(
        sweep=sweep,
        rms=_rms(group[lay.RMS]) if lay.RMS in group else None,
        peaks=_peaks(group[lay.PEAKS]),
        cuts={order: cut.within(sweep) for order, cut in cuts.items()},
        cut_peaks={
            float(g.attrs["order"]): _peaks(g) for g in group.get(lay.ORDER_PEAKS, {}).values()
        },
    )


def _sweeps(group: h5py.Group) -> tuple[Sweep, ...]:
    """The run's sweeps, from the /sweeps table."""
    directions = json.loads(attr_text(group.attrs.get("directions", "[]")))
    columns = [group[c][:] for c in ("t_start", "t_stop", "rpm_start", "rpm_stop")]
    return tuple(Sweep(k, d, *(float(c[k]) for c in columns)) for k, d in enumerate(directions))


def _steady(group: h5py.Group) -> SteadyResult:
    """A steady stretch: its segment, excitation lines and each channel's spectrum."""
    labels = json.loads(attr_text(group.attrs[lay.LINE_LABELS]))
    lines = [
        Line(label, float(hz)) for label, hz in zip(labels, group[lay.LINE_HZ][:], strict=True)
    ]
    channels = {name: g for name, g in group.items() if isinstance(g, h5py.Group)}
    segment = SteadySegment(
        float(group.attrs["t_start"]), float(group.attrs["t_stop"]), float(group.attrs["rpm"])
    )
    return SteadyResult(
        segment,
        lines,
        {name: (g["f_hz"][:], g["amplitude"][:]) for name, g in channels.items()},
        units={name: attr_text(g.attrs.get("unit", "")) for name, g in channels.items()},
    )
