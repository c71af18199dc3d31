"""Labelled views of a results file for notebooks: xarray datasets and pandas tables.

Each function takes a :class:`~torsionlab.processing.results.reader.ResultsFile` and gives
its curves with their axes, units and what they measure attached, so that
``ds.plot()``, ``.sel(rpm=2000, method="nearest")`` or ``df.query("at_edge == False")``
work without knowing the file's layout. :class:`ResultsFile` has a method of the same name
for each (``results.rms()``, ``results.order_map("enc")``, ...); this module, xarray and
pandas are imported only when one is called.

Every data variable and coordinate carries ``units`` (the channel's unit, ``rpm``, ``s``,
``Hz``, ``rad`` or ``1``) and ``long_name``; a channel's variables also carry its
``channel``, ``station``, ``quantity`` and ``kind`` (and an accelerometer's ``radius`` (m)
and ``axis`` where the file has them). A dataset's attributes name the file
(``source``: the results file, ``run_id``, ``reference``, ``primary_order``).

Asking for a channel the file does not hold, or for a curve a channel does not have (no
rpm-order map, no order cuts), or for a steady stretch beyond the file's, raises
:class:`~torsionlab.errors.ProcessingError` naming what was asked and what there is.

Examples
--------
>>> import tempfile, numpy as np
>>> from pathlib import Path
>>> from torsionlab.processing.parameters import ProcessingParameters
>>> from torsionlab.processing.results import (RunResults, StationResult, read_results,
...                                            write_results)
>>> from torsionlab.processing.rpmbins import RpmCurve
>>> def curve(low, high):
...     rpm = np.arange(low, high, 100.0) + 50.0
...     return RpmCurve(rpm, rpm / 1e3, np.ones(rpm.size, int), np.zeros(rpm.size), 100.0, "up")
>>> stations = [StationResult("enc", "torsional", "input", "rad", curve(1000, 1300),
...                           np.empty(0), np.empty(0)),
...             StationResult("acc", "sampled", "gearbox", "m/s^2", curve(1100, 1400),
...                           np.empty(0), np.empty(0))]
>>> results = RunResults(Path("run.h5"), "0" * 64, "id", ProcessingParameters(), "enc",
...                      np.arange(2.0), np.arange(2.0), stations, [])
>>> read = read_results(write_results(results, Path(tempfile.mkdtemp()) / "r.h5"))
>>> ds = rms(read)
>>> ds.rpm.values.tolist(), ds["acc"].values.tolist()  # NaN where acc has no bin
([1050.0, 1150.0, 1250.0, 1350.0], [nan, 1.15, 1.25, 1.35])
>>> ds["acc"].attrs["units"], ds["enc"].attrs["quantity"], ds.rpm.attrs["units"]
('m/s^2', 'angle', 'rpm')
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd
import xarray as xr

from torsionlab.errors import ProcessingError
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.results import layout as lay
from torsionlab.processing.results.data import SteadyResult
from torsionlab.processing.results.reader import ResultsFile, StationCurve
from torsionlab.processing.rpmbins import RpmMapResult
from torsionlab.processing.sweeps import Sweep

__all__ = [
    "PEAK_COLUMNS",
    "SWEEP_COLUMNS",
    "frequency_map",
    "order_cuts",
    "order_map",
    "peaks",
    "rms",
    "spectra",
    "spectrum",
    "sweep_table",
]

#: The columns of :func:`peaks`, with their units (``""``: the channel's, column ``unit``).
PEAK_COLUMNS = {
    "channel": "",
    "station": "",
    "quantity": "",
    "unit": "",
    "curve": "",
    "order": "1",
    "sweep": "1",
    **lay.PEAK_COLUMNS,  # a resonance's own columns, as the results file stores them
}
_NUMBERS = ("order", "rpm", "frequency_hz", "amplitude", "prominence", "damping_ratio")
_PEAK_TYPES = {**{c: float for c in _NUMBERS}, "sweep": np.int64, "at_edge": bool}

#: The columns of :func:`sweep_table`, with their units.
SWEEP_COLUMNS = {
    "index": "1",
    "direction": "",
    "t_start": "s",
    "t_stop": "s",
    "rpm_start": "rpm",
    "rpm_stop": "rpm",
    "rate_rpm_per_s": "rpm/s",
}

_RPM = {"units": "rpm", "long_name": "input speed"}
_ORDER = {"units": "1", "long_name": "order of the input shaft"}


def _file_attrs(results: ResultsFile) -> dict[str, str | float]:
    """What names a results file in a dataset's attributes."""
    return {
        "source": str(results.path),
        "run_id": str(results.attributes.get("source_run_id", "")),
        "reference": results.reference,
        "primary_order": results.order,
    }


def _channel(results: ResultsFile, channel: str) -> StationCurve:
    """A channel of the file, or a ProcessingError naming the channels it has."""
    try:
        return results.stations[channel]
    except KeyError:
        known = ", ".join(results.stations) or "none"
        raise ProcessingError(
            f"no channel {channel!r} in the results file (channels: {known})",
            where=str(results.path),
        ) from None


def _channel_attrs(curve: StationCurve, what: str) -> dict[str, str | float]:
    """A channel variable's attributes: its unit, a long name (``what`` the values are:
    ``"RMS"``, ``"order magnitude"``, ...) and what the channel measures where."""
    attrs: dict[str, str | float] = {
        "units": curve.unit,
        "long_name": f"{curve.quantity} {what} at {curve.station} ({curve.name})",
        "channel": curve.name,
        "station": curve.station,
        "quantity": curve.quantity,
        "kind": curve.kind,
    }
    if curve.radius is not None:
        attrs["radius"] = curve.radius
    if curve.axis:
        attrs["axis"] = curve.axis
    return attrs


def _common_step(axes: Sequence[np.ndarray]) -> float | None:
    """The step every axis takes evenly, the same for all (a spectrum's resolution, Hz),
    else None."""
    steps = set()
    for axis in axes:
        if axis.size < 2:
            continue
        diff = np.diff(axis)
        if not np.allclose(diff, diff[0], rtol=1e-9, atol=0.0):
            return None
        steps.add(float(diff[0]))
    if not steps or max(steps) - min(steps) > 1e-9 * max(steps):
        return None
    return min(steps)


def _joined_axis(
    axes: Sequence[np.ndarray], step: float | None
) -> tuple[np.ndarray, list[np.ndarray]]:
    """The union of several sorted axes, and where each axis's values sit in it.

    Axes on one grid of ``step`` (offset as the first value is) are joined by their
    place on the grid, so that values a rounding error apart meet; otherwise (no step, or
    a value off the grid) on their exact values. The union keeps the values as stored.
    """
    values = [np.asarray(a, dtype=np.float64) for a in axes]
    filled = [a for a in values if a.size]
    if not filled:
        return np.empty(0), [np.empty(0, np.int64) for _ in values]
    keys = None
    if step is not None and math.isfinite(step) and step > 0:
        offset = filled[0][0] / step - round(filled[0][0] / step)
        places = [a / step - offset for a in values]
        keys = [np.round(p) for p in places]
        if not all(np.all(np.abs(p - k) < 1e-6) for p, k in zip(places, keys, strict=True)):
            keys = None  # off the grid: join on the values themselves
    if keys is None:
        keys = values
    grid = np.unique(np.concatenate(keys))
    positions = [np.searchsorted(grid, k) for k in keys]
    union = np.empty(grid.size)
    for axis, where in zip(reversed(values), reversed(positions), strict=True):
        union[where] = axis  # the first axis's value wins where two meet
    return union, positions


def rms(results: ResultsFile, *, counts: bool = False) -> xr.Dataset:
    """Every channel's RMS per speed bin (of the primary sweep) as one dataset.

    Parameters
    ----------
    results : ResultsFile
    counts : bool
        Add ``<channel>_count`` beside each channel: the samples in each bin (0 where
        the channel has no bin).

    Returns
    -------
    xarray.Dataset
        Dimension and coordinate ``rpm`` (bin centres, rpm): the union of the channels'
        bins. One variable per channel (named as the channel): its RMS in its unit, NaN
        where it has no bin; attributes ``units``, ``long_name``, ``channel``, ``station``,
        ``quantity``, ``kind``, ``direction``, ``bin_rpm`` and ``order`` (the primary
        order, that of its resonances' frequencies). The dataset's ``bin_rpm`` is the
        channels' common bin width; channels of different widths are joined on their exact
        bin centres and the dataset has no ``bin_rpm``.
    """
    curves = list(results.stations.values())
    widths = {c.curve.bin_rpm for c in curves if c.curve is not None}
    common = widths.pop() if len(widths) == 1 else None
    width = common if common is not None and math.isfinite(common) else None
    rpm, positions = _joined_axis([c.rpm for c in curves], width)
    variables: dict[str, tuple[str, np.ndarray, dict[str, str | float]]] = {}
    for curve, where in zip(curves, positions, strict=True):
        values = np.full(rpm.size, np.nan)
        values[where] = curve.rms
        attrs = _channel_attrs(curve, "RMS")
        attrs["order"] = curve.order
        if curve.curve is not None:
            attrs.update({"direction": curve.curve.direction, "bin_rpm": curve.curve.bin_rpm})
        variables[curve.name] = ("rpm", values, attrs)
        if counts:
            count = np.zeros(rpm.size, np.int64)
            if curve.curve is not None:
                count[where] = curve.curve.count
            described: dict[str, str | float] = {
                "units": "1",
                "long_name": f"samples per speed bin ({curve.name})",
            }
            variables[f"{curve.name}_count"] = ("rpm", count, described)
    attrs = _file_attrs(results)
    if width is not None:
        attrs["bin_rpm"] = width
    rpm_attrs = {**_RPM, "long_name": "input speed (bin centre)"}
    return xr.Dataset(variables, coords={"rpm": ("rpm", rpm, rpm_attrs)}, attrs=attrs)


def _sweep_of(t: np.ndarray, sweeps: Sequence[Sweep]) -> np.ndarray:
    """The sweep each time (s) falls in, -1 in none (the file's rule: the last that holds it)."""
    index = np.full(t.size, -1, dtype=np.int64)
    for k, sweep in enumerate(sweeps):
        index[(t >= sweep.t_start) & (t <= sweep.t_stop)] = k
    return index


def order_cuts(results: ResultsFile, channel: str) -> xr.Dataset:
    """Every tracked order's cut of a channel over the whole run, block by block.

    Returns
    -------
    xarray.Dataset
        Dimensions ``order`` (orders of the input shaft, rising) and ``block``;
        coordinates ``order``, ``t`` (each block's mean time, s), ``rpm`` (its input speed)
        and ``sweep`` (the sweep it falls in, -1 in none) along ``block``. Variables
        ``magnitude`` (the channel's unit, RMS) and ``phase`` (rad, of
        ``cos(order * angle + phase)``). Processing cuts every order from the same blocks;
        cuts of a file whose orders have different blocks are joined on the blocks' times
        (``block`` then runs over every time of any order) and an order is NaN at the
        blocks it lacks.

    Raises
    ------
    ProcessingError
        If the file has no such channel, or the channel no order cut.
    """
    curve = _channel(results, channel)
    cuts = [curve.cuts[order] for order in sorted(curve.cuts)]
    if not cuts:
        having = ", ".join(name for name, c in results.stations.items() if c.cuts) or "none"
        raise ProcessingError(
            f"channel {channel!r} has no order cuts (channels with cuts: {having})",
            where=str(results.path),
        )
    if all(np.array_equal(cut.t, cuts[0].t) for cut in cuts):
        t = cuts[0].t
        positions = [np.arange(t.size)] * len(cuts)
    else:
        t, positions = _joined_axis([cut.t for cut in cuts], None)
    rpm = np.full(t.size, np.nan)
    magnitude = np.full((len(cuts), t.size), np.nan)
    phase = np.full((len(cuts), t.size), np.nan)
    for k, (cut, where) in enumerate(zip(cuts, positions, strict=True)):
        magnitude[k, where] = cut.magnitude
        phase[k, where] = cut.phase
        rpm[where] = np.where(np.isnan(rpm[where]), cut.rpm, rpm[where])
    coords = {
        "order": ("order", np.array([cut.order for cut in cuts]), _ORDER),
        "t": ("block", t, {"units": "s", "long_name": "mean time of the block"}),
        "rpm": ("block", rpm, {**_RPM, "long_name": "input speed of the block"}),
        "sweep": ("block", _sweep_of(t, results.sweeps), {"units": "1", "long_name": "sweep"}),
    }
    magnitude_attrs = {**_channel_attrs(curve, "order magnitude"), "scaling": "rms"}
    phase_attrs = {**_channel_attrs(curve, "order phase"), "units": "rad"}
    return xr.Dataset(
        {
            "magnitude": (("order", "block"), magnitude, magnitude_attrs),
            "phase": (("order", "block"), phase, phase_attrs),
        },
        coords=coords,
        attrs={**_file_attrs(results), "channel": curve.name},
    )


def _map_of(results: ResultsFile, channel: str) -> tuple[StationCurve, RpmMapResult]:
    curve = _channel(results, channel)
    if curve.order_map is None:
        having = ", ".join(n for n, c in results.stations.items() if c.order_map) or "none"
        raise ProcessingError(
            f"channel {channel!r} has no rpm-order map (channels with one: {having})",
            where=str(results.path),
        )
    return curve, curve.order_map


def _map_array(
    curve: StationCurve,
    result: RpmMapResult,
    axis: tuple[str, dict[str, str]],
    what: str,
    attrs: dict[str, str | float],
) -> xr.DataArray:
    """A map as a DataArray over ``rpm`` and ``axis`` (its name and attributes)."""
    name, axis_attrs = axis
    count_attrs = {"units": "1", "long_name": "blocks per speed bin"}
    return xr.DataArray(
        result.magnitude,
        dims=("rpm", name),
        coords={
            "rpm": ("rpm", result.rpm, {**_RPM, "long_name": "input speed (bin centre)"}),
            name: (name, result.axis, axis_attrs),
            "count": ("rpm", result.count, count_attrs),
        },
        name=curve.name,
        attrs={**_channel_attrs(curve, what), "scaling": "rms", "bin_rpm": result.bin_rpm, **attrs},
    )


def order_map(results: ResultsFile, channel: str) -> xr.DataArray:
    """A channel's rpm-order map: the blocks' order spectra power-averaged per speed bin.

    Returns
    -------
    xarray.DataArray
        Dimensions ``rpm`` (bin centres, rpm) and ``order`` (of the input shaft);
        coordinate ``count`` (blocks in each bin) on ``rpm``; RMS magnitudes in the
        channel's unit; attributes ``units``, ``long_name``, ``bin_rpm`` and the channel's.

    Raises
    ------
    ProcessingError
        If the file has no such channel, or the channel no map.
    """
    curve, result = _map_of(results, channel)
    return _map_array(curve, result, ("order", _ORDER), "order spectrum", {})


def frequency_map(
    results: ResultsFile,
    channel: str,
    *,
    resolution_hz: float | None = None,
    max_hz: float | None = None,
) -> xr.DataArray:
    """A channel's rpm-order map against frequency (``f = order * rpm / 60``): a Campbell
    diagram. See :meth:`~torsionlab.processing.rpmbins.RpmMapResult.to_frequency` for the
    grid (``resolution_hz``, ``max_hz`` and their defaults) and the NaN above each bin's
    highest order.

    Returns
    -------
    xarray.DataArray
        Dimensions ``rpm`` and ``frequency`` (Hz), coordinate ``count`` on ``rpm``;
        attributes as :func:`order_map`'s, with ``resolution_hz``.

    Raises
    ------
    ProcessingError
        If the file has no such channel, the channel no map, or the grid is refused.
    """
    curve, result = _map_of(results, channel)
    hz = result.to_frequency(resolution_hz=resolution_hz, max_hz=max_hz)
    step = float(hz.axis[1] - hz.axis[0]) if hz.axis.size > 1 else resolution_hz or np.nan
    axis = ("frequency", {"units": "Hz", "long_name": "frequency"})
    return _map_array(curve, hz, axis, "spectrum", {"resolution_hz": step})


def _steady_dataset(results: ResultsFile, k: int, steady: SteadyResult) -> xr.Dataset:
    names = list(steady.spectra)
    frequencies = [steady.spectra[name][0] for name in names]
    f, positions = _joined_axis(frequencies, _common_step(frequencies))
    variables = {}
    for name, where in zip(names, positions, strict=True):
        amplitude = np.full(f.size, np.nan)
        amplitude[where] = steady.spectra[name][1]
        curve = results.stations.get(name)
        if curve is not None:
            attrs = _channel_attrs(curve, "amplitude")
        else:  # a spectrum of a channel without curves
            attrs = {"long_name": f"amplitude ({name})", "channel": name}
        attrs["units"] = steady.units.get(name) or (curve.unit if curve is not None else "")
        attrs["scaling"] = "peak"
        variables[name] = ("frequency", amplitude, attrs)
    segment = steady.segment
    return xr.Dataset(
        variables,
        coords={"frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"})},
        attrs={
            **_file_attrs(results),
            "index": k,
            "rpm": segment.rpm,
            "t_start": segment.t_start,
            "t_stop": segment.t_stop,
            "line_labels": [line.label for line in steady.lines],
            "line_hz": np.array([line.frequency_hz for line in steady.lines], dtype=np.float64),
        },
    )


def spectra(results: ResultsFile) -> list[xr.Dataset]:
    """Every steady stretch's fixed-speed spectra, one dataset each (see :func:`spectrum`)."""
    return [_steady_dataset(results, k, s) for k, s in enumerate(results.steady)]


def spectrum(results: ResultsFile, k: int = 0) -> xr.Dataset:
    """The fixed-speed spectra of steady stretch ``k`` (0 first; negative from the end).

    Returns
    -------
    xarray.Dataset
        Coordinate ``frequency`` (Hz; the union of the channels' axes, NaN where a
        channel's ends); one variable per channel: amplitudes of sines (peak) in its unit.
        Attributes ``index``, ``rpm`` (the stretch's mean input speed), ``t_start`` and
        ``t_stop`` (s), and its excitation lines: ``line_labels`` (list of str) and
        ``line_hz`` (their frequencies, Hz, in the same order).

    Raises
    ------
    ProcessingError
        If the file has no steady stretch ``k``.
    """
    n = len(results.steady)
    if not -n <= k < n:
        raise ProcessingError(
            f"no steady stretch {k}: the file has {n}"
            + (f" (0 ... {n - 1})" if n else " (the run never held its speed)"),
            where=str(results.path),
        )
    return _steady_dataset(results, k % n, results.steady[k])


def _peak_rows(
    curve: StationCurve, kind: str, order: float, sweep: int, found: Sequence[Resonance]
) -> list[dict[str, object]]:
    return [
        {
            "channel": curve.name,
            "station": curve.station,
            "quantity": curve.quantity,
            "unit": curve.unit,
            "curve": kind,
            "order": order,
            "sweep": sweep,
            "rpm": p.rpm,
            "frequency_hz": p.frequency_hz,
            "amplitude": p.amplitude,
            "prominence": p.prominence,
            "damping_ratio": np.nan if p.damping_ratio is None else p.damping_ratio,
            "at_edge": p.at_edge,
        }
        for p in found
    ]


def peaks(results: ResultsFile) -> pd.DataFrame:
    """Every resonance the file holds, one row each.

    The rows of a channel: its own curves' resonances (those of the primary sweep: the
    RMS curve's, then the primary order cut's; ``sweep`` -1), then every sweep's (its RMS
    curve's and each order cut's, ``sweep`` its index): the primary sweep's resonances
    thus come twice, once with -1 and once with its index.

    Returns
    -------
    pandas.DataFrame
        Columns (:data:`PEAK_COLUMNS`): ``channel``, ``station``, ``quantity``, ``unit``
        (the channel's unit: that of ``amplitude`` and ``prominence``), ``curve``
        (``"rms"`` or ``"order_cut"``), ``order`` (the order of the input whose frequency
        ``frequency_hz`` is: the primary order for an RMS curve), ``sweep``, ``rpm`` (rpm),
        ``frequency_hz`` (Hz), ``amplitude`` and ``prominence`` (``unit``),
        ``damping_ratio`` (half-power estimate, 1; NaN where the curve does not fall to
        half power on both sides), ``at_edge`` (bool: the maximum is at the first or last
        bin of its sweep).
    """
    rows: list[dict[str, object]] = []
    for curve in results.stations.values():
        rows += _peak_rows(curve, "rms", curve.order, -1, curve.peaks)
        rows += _peak_rows(curve, "order_cut", curve.order, -1, curve.order_peaks)
        for found in curve.sweep_peaks:
            rows += _peak_rows(curve, found.curve, found.order, found.sweep, [found.peak])
    table = pd.DataFrame(rows, columns=list(PEAK_COLUMNS))
    return table.astype(_PEAK_TYPES)  # typed even when empty


def sweep_table(results: ResultsFile) -> pd.DataFrame:
    """The run's sweeps, one row each: columns :data:`SWEEP_COLUMNS` (``index``,
    ``direction`` ``"up"``/``"down"``/``"steady"``, ``t_start`` and ``t_stop`` (s),
    ``rpm_start`` and ``rpm_stop`` (rpm), ``rate_rpm_per_s`` (rpm/s, negative going
    down))."""
    table = pd.DataFrame([s.as_dict() for s in results.sweeps], columns=list(SWEEP_COLUMNS))
    numbers = {c: float for c, unit in SWEEP_COLUMNS.items() if unit not in ("", "1")}
    return table.astype({"index": np.int64, **numbers})
