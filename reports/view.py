"""Recorded runs and their results in the Rerun viewer, sent in bulk.

:func:`view` sends a run file or a results file to a spawned viewer, a running
viewer at a URL, the web viewer, and/or an ``.rrd`` file, in the entity layout of
:mod:`~torsionlab.reports.rerun_layout` and with its blueprint:

* a **run file**: every sampled channel (decimated to at most ``max_rate_hz``, with
  the other channels of its unit), every encoder's input-referred speed per
  revolution, every decoded CAN signal and the run's events, each as whole columns
  (``send_columns``) on the ``time`` timeline (run time) and on an ``rpm`` timeline
  (the input speed, rounded to whole rpm, from the encoder on the input station or
  closest to it); the viewer opens on ``time``;
* a **results file**: every station's RMS per speed bin and its order cuts on the
  ``rpm`` timeline (grouped by unit), its rpm-order map as a colour image with speed
  and order labels and a colour bar, its resonances as text on the rpm timeline, and
  the steady-speed spectra as bar charts over their frequencies (Hz) with the
  excitation lines found; the viewer opens on ``rpm``.

No wait is unbounded: a viewer that cannot be reached is refused before anything is
sent (:func:`~torsionlab.acquisition.rerun_sink.viewer_target`), a destination that
takes nothing for :data:`~torsionlab.acquisition.rerun_sink.STALL_TIMEOUT_S` fails
the view, and the end of the stream gets
:data:`~torsionlab.acquisition.rerun_sink.CLOSE_TIMEOUT_S` to get through.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab._attrs import attr_text
from torsionlab.acquisition.rerun_sink import (
    CLOSE_TIMEOUT_S,
    STALL_TIMEOUT_S,
    RerunStream,
    import_rerun,
    log_at,
    name_part,
    sensor_path,
    speed_path,
    viewer_target,
)
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.reader import open_hdf5, open_run
from torsionlab.errors import RunFileError, SourceError
from torsionlab.processing.reference import reference_spec
from torsionlab.processing.results import is_results_file, read_results
from torsionlab.reports.rerun_layout import (
    RPM,
    TIME,
    blueprint,
    blueprint_module,
    cut_path,
    map_archetypes,
    map_path,
    rms_path,
    send_series,
    spectrum_path,
)

__all__ = ["view"]


def _send_run(rr: Any, stream: RerunStream, path: Path, max_rate_hz: float) -> int:
    sent = 0
    with open_run(path) as run:
        speed_t = speed_rpm = None
        reference = reference_spec(e.spec for e in run.encoders.values())
        encoders = sorted(run.encoders.values(), key=lambda e: e.spec is not reference)
        for k, encoder in enumerate(encoders):
            t, rpm = encoder.spec.revolution_rpm(encoder.read())
            rpm = rpm / encoder.spec.speed_ratio  # referred to the input
            if k == 0:
                speed_t, speed_rpm = t, rpm
            send_series(rr, stream, speed_path(encoder.spec.name), rpm, t=t, rpm=rpm)
            sent += rpm.size

        def speed_at(times: np.ndarray) -> np.ndarray | None:
            if speed_t is None or speed_rpm is None or speed_t.size < 2:
                return None
            return np.interp(times, speed_t, speed_rpm)

        for channel in run.sampled.values():
            entity = sensor_path(channel.spec.unit, channel.spec.name)
            for block in channel.iter_chunks(1 << 20):
                step = max(1, int(np.ceil(block.fs / max_rate_hz)))
                values = np.asarray(block.samples[::step], dtype=np.float64)
                times = block.t0 + np.arange(values.size) * step / block.fs
                send_series(rr, stream, entity, values, t=times, rpm=speed_at(times))
                sent += values.size
        for bus in run.can.values():
            for signal in bus.spec.signals:
                t, values = bus.signal(signal.name)
                send_series(rr, stream, f"can/{name_part(bus.spec.name)}/{name_part(signal.name)}",
                            np.asarray(values, np.float64), t=t, rpm=speed_at(t))  # fmt: skip
                sent += values.size
        times, labels = run.events()
        for t_event, label in zip(times.tolist(), labels, strict=True):
            rpm_event = speed_at(np.array([t_event]))
            at_rpm = None if rpm_event is None else float(rpm_event[0])
            entry = rr.TextLog(label, level=rr.TextLogLevel.INFO)
            stream.send(partial(log_at, rr, "events", entry, t=t_event, rpm=at_rpm))
        layout = blueprint(
            blueprint_module(),
            sensor_units=list(dict.fromkeys(c.spec.unit for c in run.sampled.values())),
            can=bool(run.can),
            timeline=TIME,
        )
    stream.send(partial(rr.send_blueprint, layout))
    return sent


def _send_results(rr: Any, stream: RerunStream, path: Path) -> int:
    sent = 0
    results = read_results(path)
    for name, curve in results.stations.items():
        send_series(rr, stream, rms_path(curve.unit, name), curve.rms, rpm=curve.rpm)
        sent += curve.rms.size
        for order, cut in curve.cuts.items():
            keep = np.isfinite(cut.rpm) & np.isfinite(cut.magnitude)
            send_series(rr, stream, cut_path(curve.unit, name, order), cut.magnitude[keep],
                        t=cut.t[keep], rpm=cut.rpm[keep])  # fmt: skip
            sent += int(keep.sum())
        if curve.order_map is not None and curve.order_map.rpm.size:
            for suffix, parts in map_archetypes(rr, curve.order_map, unit=curve.unit):
                for part in parts if isinstance(parts, list) else [parts]:
                    stream.send(partial(rr.log, f"{map_path(name)}/{suffix}", part, static=True))
        for peak in curve.peaks:
            text = rr.TextLog(f"{name}: {peak.frequency_hz:.2f} Hz at {peak.rpm:.0f} rpm")
            stream.send(partial(log_at, rr, "resonances", text, rpm=peak.rpm))
    lines = []
    for key, steady in enumerate(results.steady):
        found = ", ".join(f"{line.label} {line.frequency_hz:.2f} Hz" for line in steady.lines)
        lines.append(f"stretch {key}, {steady.segment.rpm:.0f} rpm: {found}")
        for channel, (frequency, amplitude) in steady.spectra.items():
            chart = rr.BarChart(amplitude, abscissa=frequency)
            stream.send(partial(rr.log, spectrum_path(key, channel), chart, static=True))
    if lines:
        document = rr.TextDocument("\n".join(lines))
        stream.send(partial(rr.log, "spectra/lines", document, static=True))
    units = list(dict.fromkeys(c.unit for c in results.stations.values()))
    maps = [n for n, c in results.stations.items() if c.order_map is not None]
    layout = blueprint(
        blueprint_module(), units=units, maps=maps, spectra=bool(results.steady), timeline=RPM
    )
    stream.send(partial(rr.send_blueprint, layout))
    return sent


def view(
    path: str | os.PathLike[str],
    *,
    spawn: bool = False,
    url: str | None = None,
    rrd: str | os.PathLike[str] | None = None,
    max_rate_hz: float = 5000.0,
    where: str | None = None,
    stall_s: float = STALL_TIMEOUT_S,
    close_s: float = CLOSE_TIMEOUT_S,
    start_viewer: Callable[[], str] | None = None,
) -> int:
    """Send a run or results file to Rerun; returns the number of scalars sent.

    Parameters
    ----------
    path : str or os.PathLike
        A run file or a results file.
    spawn : bool
        Stream to a viewer spawned on 127.0.0.1 (one already listening there is used).
    url : str, optional
        Stream to a running viewer at this URL instead.
    rrd : path, optional
        Save the stream to this ``.rrd`` file.
    max_rate_hz : float
        Highest rate at which a sampled channel is sent, Hz.
    where : str, optional
        What an error about the viewer names (the option that asked for it).
    stall_s : float
        Seconds a destination may take nothing before the view fails.
    close_s : float
        Seconds the end of the stream gets to reach every destination.
    start_viewer : callable, optional
        Instead of ``spawn`` and ``url``: called once ``path`` is known to be a run or
        results file, it starts a viewer and returns the URL to stream to
        (``torsionlab view --web`` serves the web viewer there,
        :func:`~torsionlab.acquisition.rerun_sink.serve_web`).

    Raises
    ------
    RunFileError
        If the file is neither a run file nor a results file.
    SourceError
        If rerun-sdk is missing; at once when no viewer can be reached; when a
        destination takes nothing for ``stall_s`` or the end of the stream does not
        reach it within ``close_s`` (the destination named).
    """
    path = Path(path)
    file, _ = open_hdf5(path)
    with file:
        kind = attr_text(file.attrs.get("format", ""))
        results = is_results_file(file)
    if not results and kind != fmt.FORMAT_NAME:
        raise RunFileError("neither a torsionlab run file nor a results file", where=path)
    if start_viewer is not None:
        target: str | None = start_viewer()
    else:
        target = viewer_target(spawn=spawn, url=url, where=where) if spawn or url else None
    rr = import_rerun()
    stream = RerunStream(
        rr, "torsionlab", url=target, rrd=rrd, recording_id=path.name, capacity=32, stall_s=stall_s
    )
    try:
        sent = (
            _send_results(rr, stream, path) if results else _send_run(rr, stream, path, max_rate_hz)
        )
    except BaseException:
        stream.close(timeout_s=0.0)  # the error (or Ctrl-C) is what counts: no waiting
        raise
    problems = stream.close(timeout_s=close_s)
    if problems:
        raise SourceError(problems[0])
    return sent
