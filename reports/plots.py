"""The report's figures for a notebook: ``results.plot.<figure>(...)`` returns the same Plotly
figure the report draws (:mod:`torsionlab.reports.figures`), to show, restyle or export.

:class:`Results` is a :class:`~torsionlab.processing.results.ResultsFile` with a ``plot``
attribute; :func:`torsionlab.read_results` gives one.

Examples
--------
>>> import torsionlab
>>> results = torsionlab.read_results("demo-output/results.h5")  # doctest: +SKIP
>>> results.plot.order_map("enc_rear_axle_input", model="paper-2020").show()  # doctest: +SKIP
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any

from torsionlab.errors import TorsionlabError
from torsionlab.model.description import Driveline, load_driveline
from torsionlab.model.modal import Mode, campbell, excitation_orders, modes
from torsionlab.processing.results import ResultsFile, StationCurve
from torsionlab.reports.compare import TOLERANCE, compare
from torsionlab.reports.figures import curves, cuts, maps, spectra
from torsionlab.reports.figures.style import Palette, Scale

__all__ = ["Plots", "Results", "speed_range"]


def _model(model: Driveline | str | None) -> Driveline | None:
    return load_driveline(model) if isinstance(model, str) else model


def _vibrating(driveline: Driveline) -> list[Mode]:
    """A driveline's modes of non-zero frequency."""
    return [m for m in modes(driveline) if m.frequency_hz > 0]


def speed_range(results: ResultsFile) -> tuple[float, float]:
    """The input speeds (rpm) a results file's curves cover; 1000-3500 rpm without a curve."""
    speeds = [c.rpm for c in results.stations.values() if c.rpm.size]
    if not speeds:
        return 1000.0, 3500.0
    return min(float(r.min()) for r in speeds), max(float(r.max()) for r in speeds)


class Plots:
    """The report's figures of one results file.

    Parameters
    ----------
    results : ResultsFile
    model : Driveline or str, optional
        The model (a description or a built-in name) whose excitation orders and natural
        frequencies the maps and Campbell diagram draw; each method also takes ``model``.
    scale : str
        ``"log"``, ``"linear"`` or ``"db"``.
    db_reference : float
        Reference of the dB scale, in each curve's unit.
    palette : Palette, optional
        The stations' colours (by default in the order of the results' stations).
    """

    def __init__(self, results: ResultsFile, *, model: Driveline | str | None = None,
                 scale: str = "log", db_reference: float = 1.0,
                 palette: Palette | None = None) -> None:  # fmt: skip
        self.results = results
        self.model = _model(model)
        self.scale = Scale(scale, db_reference)
        self.palette = palette or Palette(sorted({c.station for c in results.stations.values()}))
        self._modes: list[Mode] | None = None

    def __repr__(self) -> str:
        names = [n for n in dir(self) if not n.startswith("_") and callable(getattr(self, n))]
        return f"<Plots of {self.results.path.name}: {', '.join(names)}>"

    def with_scale(self, scale: str, db_reference: float = 1.0) -> Plots:
        """The same figures on another amplitude scale."""
        return Plots(self.results, model=self.model, scale=scale, db_reference=db_reference,
                     palette=self.palette)  # fmt: skip

    def _channel(self, channel: str) -> StationCurve:
        found = self.results.stations.get(channel)
        if found is None:
            known = ", ".join(self.results.stations) or "none"
            raise TorsionlabError(
                f"no channel {channel!r} in the results (its channels: {known})",
                where=str(self.results.path),
            )
        return found

    def _driveline(self, model: Driveline | str | None) -> Driveline | None:
        return self.model if model is None else _model(model)

    def lines(self, channel: str, model: Driveline | str | None = None) -> dict[str, float]:
        """The orders drawn over a channel's maps (label -> order of the input): its tracked
        orders, then the model's excitation orders."""
        tracked = {f"order {o:g} (tracked)": o for o in self._channel(channel).cuts}
        driveline = self._driveline(model)
        if driveline is None:
            return tracked
        others = excitation_orders(driveline)
        return {**tracked, **{k: v for k, v in others.items() if v not in tracked.values()}}

    def modes(self, model: Driveline | str | None = None) -> list[Mode]:
        """The model's modes of non-zero frequency (none without a model); those of the model
        given at construction are computed once."""
        if model is None and self.model is not None:
            if self._modes is None:
                self._modes = _vibrating(self.model)
            return self._modes
        driveline = self._driveline(model)
        return [] if driveline is None else _vibrating(driveline)

    def natural_hz(self, model: Driveline | str | None = None) -> list[float]:
        """The model's non-zero natural frequencies, Hz (none without a model)."""
        return [m.frequency_hz for m in self.modes(model)]

    def speed(self) -> Any:
        """The input speed against time with the sweeps."""
        return curves.speed_profile(self.results)

    def rms(self) -> Any:
        """Every channel's RMS against input speed, one panel per quantity (Fig. 10)."""
        return curves.measured_rms(self.results, self.scale, self.palette)

    def overlay(self, simulated: ResultsFile, *, tolerance: float = TOLERANCE) -> Any:
        """This measurement against a model's results, one panel per station (Fig. 11)."""
        return curves.overlay(
            compare(self.results, simulated, tolerance=tolerance), self.scale, self.palette
        )

    def model_rms(self, quantity: str = "angle") -> Any:
        """A simulated file's RMS of ``quantity`` at every station (Fig. 7)."""
        return curves.model_rms(self.results, self.scale, self.palette, quantity=quantity)

    def family(self, others: Sequence[ResultsFile], station: str) -> Any:
        """One station's curves in this and further runs (Figs. 12-13)."""
        runs = [self.results, *others]
        known = sorted({c.station for run in runs for c in run.stations.values()})
        if station not in known:
            raise TorsionlabError(
                f"station {station!r} is in none of the runs (their stations: "
                f"{', '.join(known) or 'none'})",
                where=str(self.results.path),
            )
        return curves.family([self.results, *others], station, self.scale)

    def _map(self, channel: str) -> tuple[StationCurve, Any]:
        curve = self._channel(channel)
        if curve.order_map is None or not curve.order_map.rpm.size:
            having = [n for n, c in self.results.stations.items()
                      if c.order_map is not None and c.order_map.rpm.size]  # fmt: skip
            raise TorsionlabError(
                f"channel {channel!r} has no rpm-order map (channels with one: "
                f"{', '.join(having) or 'none'})",
                where=str(self.results.path),
            )
        return curve, curve.order_map

    def order_map(self, channel: str, *, model: Driveline | str | None = None) -> Any:
        """A channel's rpm-order colour map; with a ``model`` (a description or a built-in
        name) its excitation orders and natural frequencies over it."""
        curve, found = self._map(channel)
        return maps.order_map(found, channel, curve.unit, self.scale,
                              orders=self.lines(channel, model),
                              natural_hz=self.natural_hz(model))  # fmt: skip

    def frequency_map(self, channel: str, *, model: Driveline | str | None = None) -> Any:
        """A channel's rpm-frequency colour map (the measured Campbell diagram)."""
        curve, found = self._map(channel)
        return maps.frequency_map(found.to_frequency(), channel, curve.unit, self.scale,
                                  orders=self.lines(channel, model),
                                  natural_hz=self.natural_hz(model))  # fmt: skip

    def waterfall(self, channel: str) -> Any:
        """A channel's order spectra stacked by speed."""
        curve, found = self._map(channel)
        return maps.waterfall(found, channel, curve.unit, self.scale, orders=self.lines(channel))

    def bode(self, channel: str) -> Any:
        """A channel's order cuts: magnitude and phase against speed."""
        return cuts.bode(self._channel(channel), self.scale)

    def nyquist(self, channel: str) -> Any:
        """A channel's primary order around each of its resonances."""
        return cuts.nyquist(self._channel(channel))

    def spectrum(self, k: int = 0) -> Any:
        """The spectra of steady stretch ``k`` with its lines labelled (Fig. 6)."""
        if not 0 <= k < len(self.results.steady):
            raise TorsionlabError(
                f"no steady stretch {k} (the results hold {len(self.results.steady)})",
                where=str(self.results.path),
            )
        steady = self.results.steady[k]
        stations = {c.name: c.station for c in self.results.stations.values()}
        title = f"Spectra at {steady.segment.rpm:.0f} rpm (counterpart of the paper's Fig. 6)"
        return spectra.spectrum(steady, title, self.scale, self.palette, stations)

    def campbell(self, model: Driveline | str | None = None, *, measured: bool = True) -> Any:
        """The model's Campbell diagram over this file's speed range; with ``measured``, this
        file's resonances (of every channel's RMS curve, not at a sweep's edge) over it."""
        driveline = self._driveline(model)
        if driveline is None:
            raise TorsionlabError("a Campbell diagram needs a model (model=...)")
        found = self.modes() if model is None else _vibrating(driveline)
        span = speed_range(self.results)
        crossings = campbell(driveline, found, rpm_range=span)
        points = sorted({(round(p.rpm), round(p.frequency_hz, 1))
                         for c in self.results.stations.values() for p in c.peaks
                         if not p.at_edge}) if measured else []  # fmt: skip
        return maps.campbell(excitation_orders(driveline), [m.frequency_hz for m in found],
                             crossings, span, measured=points)  # fmt: skip


class Results(ResultsFile):
    """A results file with the report's figures at hand: ``results.plot.<figure>()``."""

    @classmethod
    def of(cls, results: ResultsFile) -> Results:
        """The same content as ``results``, with ``plot``."""
        return cls(**{f.name: getattr(results, f.name) for f in fields(results)})

    @property
    def plot(self) -> Plots:
        """The report's figures of these results, on a log amplitude scale
        (``results.plot.with_scale("db")`` for another)."""
        return Plots(self)
