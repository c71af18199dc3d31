"""Where torsionlab's data go in Rerun, and the layout (blueprint) that shows them.

One scheme for a recorded run (``torsionlab view RUN``), its results (``view
RESULTS``) and a live session (``acquire --live``), so an operator finds the same
panels in each:

=======================================  =====================================  ==========
entity                                   what                                    timeline
=======================================  =====================================  ==========
``speed/{channel}``                      a station's speed, input-referred rpm   time
``sensors/{unit}/{channel}``             sampled channels, decimated             time, rpm
``can/{bus}/{signal}``                   decoded CAN signals                     time, rpm
``rms/{unit}/{channel}``                 RMS per speed bin                        rpm
``order_cuts/{unit}/{channel}/{order}``  order cuts (RMS of the order)            rpm
``maps/{channel}``                       rpm-order map: a colour image, axes     static
``spectra/{stretch}/{channel}``          steady-speed spectra, abscissa in Hz    static
``events``, ``alarms``, ``resonances``   text logs                               time, rpm
=======================================  =====================================  ==========

The ``{unit}`` part keeps quantities of one unit together: a view never mixes rad with
m/s^2. Views are named with their units. :func:`blueprint` lays them out in tabs:
*Orders* (RMS and cuts against rpm), *Maps*, *Speeds and channels*, *CAN*, *Spectra*
and *Events*; results and live sessions open on the ``rpm`` timeline, runs on ``time``
(Rerun plots every time series against the timeline selected at the bottom).

The map is drawn as a colour image of ``DB_RANGE`` dB below its largest value, orders
across (columns), speed upwards (rows, the highest speed on top), with tick labels in
rpm and orders beside it and a colour bar (:func:`map_archetypes`).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from functools import partial
from typing import Any

import numpy as np

from torsionlab.acquisition.rerun_sink import (
    RPM_TIMELINE,
    TIMELINE,
    RerunStream,
    import_rerun,
    name_part,
    sensor_path,
    speed_path,
    unit_part,
)
from torsionlab.processing.rpmbins import RpmMapResult

__all__ = [
    "DB_RANGE",
    "RPM",
    "TIME",
    "blueprint",
    "blueprint_module",
    "colour_map",
    "cut_path",
    "even_rows",
    "map_archetypes",
    "map_path",
    "rms_path",
    "send_series",
    "sensor_path",
    "spectrum_path",
    "speed_path",
    "unit_part",
]

TIME = TIMELINE
RPM = RPM_TIMELINE
#: Range of the map's colours below its largest value, dB.
DB_RANGE = 60.0
#: Pixels between the map and its tick labels.
_LABEL_GAP = 3.0

# viridis at 9 stops (its published values): dark blue (low) to yellow (high)
_STOPS = np.array(
    [
        [68, 1, 84],
        [71, 44, 122],
        [59, 81, 139],
        [44, 113, 142],
        [33, 144, 141],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ],
    dtype=np.float64,
)


def rms_path(unit: str, channel: str) -> str:
    return f"rms/{unit_part(unit)}/{name_part(channel)}"


def cut_path(unit: str, channel: str, order: float) -> str:
    return f"order_cuts/{unit_part(unit)}/{name_part(channel)}/order_{order:g}"


def map_path(channel: str) -> str:
    return f"maps/{name_part(channel)}"


def spectrum_path(stretch: int, channel: str) -> str:
    return f"spectra/{stretch}/{name_part(channel)}"


def send_series(
    rr: Any,
    stream: RerunStream,
    entity: str,
    values: np.ndarray,
    *,
    t: np.ndarray | None = None,
    rpm: np.ndarray | None = None,
    offer: bool = False,
) -> None:
    """One entity's scalars in bulk (``send_columns``), on the time and/or rpm timelines
    (rpm rounded to whole rpm; an unknown speed at 0). ``offer``: skip it (counted) when
    the stream is full, as live data are, rather than wait."""
    if values.size == 0:
        return
    indexes = []
    if t is not None:
        indexes.append(rr.TimeColumn(TIME, duration=np.asarray(t, dtype=np.float64)))
    if rpm is not None:
        finite = np.nan_to_num(np.asarray(rpm, dtype=np.float64), nan=0.0)
        indexes.append(rr.TimeColumn(RPM, sequence=np.rint(finite).astype(np.int64)))
    call = partial(
        rr.send_columns, entity, indexes=indexes, columns=rr.Scalars.columns(scalars=values)
    )
    (stream.offer if offer else stream.send)(call)


def colour_map(level: np.ndarray) -> np.ndarray:
    """RGB (uint8) of levels from 0 (lowest colour) to 1 (highest); NaN is black.

    Examples
    --------
    >>> colour_map(np.array([0.0, 1.0, np.nan])).tolist()
    [[68, 1, 84], [253, 231, 37], [0, 0, 0]]
    """
    level = np.asarray(level, dtype=np.float64)
    known = np.isfinite(level)
    position = np.clip(np.where(known, level, 0.0), 0.0, 1.0) * (len(_STOPS) - 1)
    low = np.minimum(position.astype(np.int64), len(_STOPS) - 2)
    fraction = (position - low)[..., None]
    rgb = _STOPS[low] * (1 - fraction) + _STOPS[low + 1] * fraction
    rgb[~known] = 0.0
    return np.rint(rgb).astype(np.uint8)


def _ticks(low: float, high: float, count: int = 6) -> np.ndarray:
    """Round tick values within [low, high], about ``count`` of them."""
    if not high > low:
        return np.array([low])
    raw = (high - low) / count
    step = 10 ** np.floor(np.log10(raw))
    step *= next(m for m in (1, 2, 2.5, 5, 10) if m * step >= raw)
    return np.arange(np.ceil(low / step), np.floor(high / step) + 1) * step


def even_rows(result: RpmMapResult) -> tuple[np.ndarray, np.ndarray]:
    """A map's rows at every bin from its lowest speed to its highest, NaN where no block
    fell: the speed axis of an image stays even where the run skipped bins (a fast sweep,
    a stop). Returns the bin centres (rpm) and the magnitudes (bins, axis).

    Examples
    --------
    >>> rpm = np.array([1012.5, 1062.5])  # the bin at 1037.5 rpm has no block
    >>> rpm, magnitude = even_rows(RpmMapResult(rpm, np.arange(2), np.ones((2, 2)), rpm, 25.0))
    >>> rpm.tolist(), magnitude[:, 0].tolist()
    ([1012.5, 1037.5, 1062.5], [1.0, nan, 1.0])
    """
    width = float(result.bin_rpm)
    index = np.rint((np.asarray(result.rpm, dtype=np.float64) - result.rpm[0]) / width)
    index = index.astype(np.int64)
    magnitude = np.full((int(index[-1]) + 1, result.magnitude.shape[1]), np.nan)
    magnitude[index] = result.magnitude
    return result.rpm[0] + width * np.arange(magnitude.shape[0]), magnitude


def map_archetypes(
    rr: Any, result: RpmMapResult, *, unit: str, axis: str = "order"
) -> list[tuple[str, Any]]:
    """What draws a map in a 2D view: ``[(path suffix, archetype or list of them), ...]``.

    The image has a column per order line (or frequency) and a row per speed bin, the
    highest speed on top; colours span :data:`DB_RANGE` dB below the largest value
    (black: no block in that bin). Labels give the speeds (rpm) on the left, the orders
    below and the colour scale on the right.

    Parameters
    ----------
    rr : module
        ``rerun``.
    result : RpmMapResult
        The map.
    unit : str
        The magnitude's unit (for the colour bar's labels).
    axis : str
        What the columns are: ``"order"`` or ``"Hz"``.
    """
    rpm, magnitude = even_rows(result)
    rows, columns = magnitude.shape
    known = np.isfinite(magnitude)
    top = float(np.nanmax(magnitude)) if known.any() else 0.0
    with np.errstate(divide="ignore", invalid="ignore"):
        db = 20 * np.log10(magnitude / top) if top > 0 else np.full(magnitude.shape, np.nan)
    level = np.clip(1 + db / DB_RANGE, 0.0, 1.0)
    level[~np.isfinite(db) & known] = 0.0  # zero magnitude: the lowest colour
    image = colour_map(level[::-1])  # row 0 at the top: the highest speed
    out: list[tuple[str, Any]] = [("image", rr.Image(image, magnification_filter="Nearest"))]
    lines = np.asarray(result.axis, dtype=np.float64)
    # speed ticks on the left, at the row of each round speed
    tick_rpm = _ticks(float(rpm[0]), float(rpm[-1]))
    row = rows - 1 - np.interp(tick_rpm, rpm, np.arange(rows)) + 0.5
    out.append(
        (
            "rpm_axis",
            rr.Points2D(
                np.column_stack([np.full(row.size, -_LABEL_GAP), row]),
                labels=[f"{v:g} rpm" for v in tick_rpm],
                radii=0.5,
            ),
        )
    )
    tick_lines = _ticks(float(lines[0]), float(lines[-1]))
    column = np.interp(tick_lines, lines, np.arange(columns)) + 0.5
    name = "order" if axis == "order" else "Hz"
    out.append(
        (
            f"{name}_axis",
            rr.Points2D(
                np.column_stack([column, np.full(column.size, rows + _LABEL_GAP)]),
                labels=[f"{name} {v:g}" if axis == "order" else f"{v:g} Hz" for v in tick_lines],
                radii=0.5,
            ),
        )
    )
    bar = np.repeat(colour_map(np.linspace(1.0, 0.0, rows)[:, None]), 3, axis=1)
    out.append(  # right of the map; its labels (a child) move with it
        (
            "colour_bar",
            [
                rr.Image(bar, magnification_filter="Nearest"),
                rr.Transform3D(translation=[columns + 4.0, 0.0, 0.0]),
            ],
        )
    )
    out.append(
        (
            "colour_bar/labels",
            rr.Points2D(
                [[5.0, 0.5], [5.0, rows - 0.5]],
                labels=[f"{top:.3g} {unit} (0 dB)", f"-{DB_RANGE:g} dB"],
                radii=0.5,
            ),
        )
    )
    return out


def blueprint_module() -> Any:
    """``rerun.blueprint`` (rerun itself imported first by
    :func:`~torsionlab.acquisition.rerun_sink.import_rerun`, its log silenced)."""
    import_rerun()
    import rerun.blueprint as rrb

    return rrb


def blueprint(
    rrb: Any,
    *,
    units: Sequence[str] = (),
    maps: Iterable[str] = (),
    spectra: bool = False,
    can: bool = False,
    sensor_units: Sequence[str] = (),
    counters: bool = False,
    timeline: str = RPM,
) -> Any:
    """The layout of a run, its results or a live session.

    Parameters
    ----------
    rrb : module
        ``rerun.blueprint``.
    units : sequence of str
        Units of the RMS and order-cut series (one view each).
    maps : iterable of str
        Channels with an rpm-order map.
    spectra : bool
        Whether there are steady-speed spectra.
    can : bool
        Whether there are CAN signals.
    sensor_units : sequence of str
        Units of the sampled channels sent (one view each).
    counters : bool
        Whether drop and error counters are sent (a live session's).
    timeline : str
        The timeline the viewer opens on: ``"rpm"`` or ``"time"``.
    """

    def series(origin: str, name: str) -> Any:  # a time series over all its data, legend aside
        everything = rrb.TimeRange(
            start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite()
        )
        return rrb.TimeSeriesView(
            origin=origin,
            name=name,
            axis_x=rrb.TimeAxis(view_range=everything),
            plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightTop),
        )

    tabs = []
    if units:
        tabs.append(
            rrb.Vertical(
                rrb.Horizontal(
                    *[
                        series(f"rms/{unit_part(u)}", f"RMS vs speed, {u or '1'} (rpm)")
                        for u in units
                    ]
                ),
                rrb.Horizontal(
                    *[
                        series(f"order_cuts/{unit_part(u)}", f"order cuts, {u or '1'} RMS (rpm)")
                        for u in units
                    ]
                ),
                name="Orders",
            )
        )
    maps = list(maps)
    if maps:
        tabs.append(
            rrb.Grid(
                *[rrb.Spatial2DView(origin=map_path(m), name=f"rpm-order map: {m}") for m in maps],
                name="Maps",
            )
        )
    channel_views = [series("speed", "speed referred to the input shaft (rpm)")]
    channel_views += [
        series(f"sensors/{unit_part(u)}", f"channels, {u or '1'}") for u in sensor_units
    ]
    if counters:
        channel_views.append(series("counters", "drops and errors (counts)"))
    tabs.append(rrb.Vertical(*channel_views, name="Speeds and channels"))
    if can:
        tabs.append(series("can", "CAN signals"))
    if spectra:
        tabs.append(rrb.BarChartView(origin="spectra", name="spectra (Hz)"))
    tabs.append(
        rrb.Horizontal(
            rrb.TextLogView(origin="events", name="events"),
            rrb.TextLogView(origin="alarms", name="alarms"),
            rrb.TextLogView(origin="resonances", name="resonances"),
            name="Events",
        )
    )
    return rrb.Blueprint(
        rrb.Tabs(*tabs),
        rrb.TimePanel(timeline=timeline),
        collapse_panels=False,
    )
