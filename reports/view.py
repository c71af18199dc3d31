"""Recorded runs and their results in the Rerun viewer, sent in bulk.

:func:`view` sends a run file or a results file to a spawned viewer, a running
viewer at a URL, and/or an ``.rrd`` file:

* a **run file**: every sampled channel (decimated to at most ``max_rate_hz``),
  every encoder's input-referred speed per revolution and every decoded CAN signal,
  each as whole columns (``send_columns``) on the ``time`` timeline (run time) and
  on an ``rpm`` timeline (the input speed, rounded to whole rpm, from the encoder
  on the input station or closest to it);
* a **results file**: every station's RMS and order cut against speed on the
  ``rpm`` timeline, its rpm-order map as a tensor (speed bins x orders), its
  resonances as text on the rpm timeline, and the steady-speed spectra as bar
  charts (one bar per frequency line) with their excitation lines as text.

No wait is unbounded: a viewer that cannot be reached is refused before anything is
sent (:func:`~torsionlab.acquisition.rerun_sink.viewer_target`), a destination that
takes nothing for :data:`~torsionlab.acquisition.rerun_sink.STALL_TIMEOUT_S` fails
the view, and the end of the stream gets
:data:`~torsionlab.acquisition.rerun_sink.CLOSE_TIMEOUT_S` to get through.
"""

from __future__ import annotations

import os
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
    viewer_target,
)
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.reader import open_hdf5, open_run
from torsionlab.errors import RunFileError, SourceError
from torsionlab.processing.results import is_results_file, read_results

__all__ = ["RPM_TIMELINE", "TIMELINE", "view"]

TIMELINE = "time"
RPM_TIMELINE = "rpm"


def _columns(
    rr: Any,
    stream: RerunStream,
    entity: str,
    values: np.ndarray,
    *,
    t: np.ndarray | None = None,
    rpm: np.ndarray | None = None,
) -> None:
    """One entity's scalars in bulk, on the time and/or rpm timelines."""
    if values.size == 0:
        return
    indexes = []
    if t is not None:
        indexes.append(rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=np.float64)))
    if rpm is not None:
        finite = np.nan_to_num(np.asarray(rpm, dtype=np.float64), nan=0.0)
        indexes.append(rr.TimeColumn(RPM_TIMELINE, sequence=np.rint(finite).astype(np.int64)))
    stream.send(
        partial(
            rr.send_columns, entity, indexes=indexes, columns=rr.Scalars.columns(scalars=values)
        )
    )


def _log_at_rpm(rr: Any, entity: str, rpm: int, entry: Any, *, recording: Any) -> None:
    recording.set_time(RPM_TIMELINE, sequence=rpm)  # the time is per thread: the sender's
    rr.log(entity, entry, recording=recording)


def _send_run(rr: Any, stream: RerunStream, path: Path, max_rate_hz: float) -> int:
    sent = 0
    with open_run(path) as run:
        speed_t = speed_rpm = None
        encoders = list(run.encoders.values())
        encoders.sort(key=lambda e: (e.spec.station != "input", abs(np.log(e.spec.speed_ratio))))
        for k, encoder in enumerate(encoders):
            t, rpm = encoder.spec.revolution_rpm(encoder.read())
            rpm = rpm / encoder.spec.speed_ratio  # referred to the input
            if k == 0:
                speed_t, speed_rpm = t, rpm
            _columns(rr, stream, f"speed/{encoder.spec.name}", rpm, t=t, rpm=rpm)
            sent += rpm.size

        def speed_at(times: np.ndarray) -> np.ndarray | None:
            if speed_t is None or speed_rpm is None or speed_t.size < 2:
                return None
            return np.interp(times, speed_t, speed_rpm)

        for channel in run.sampled.values():
            for block in channel.iter_chunks(1 << 20):
                step = max(1, int(np.ceil(block.fs / max_rate_hz)))
                values = np.asarray(block.samples[::step], dtype=np.float64)
                times = block.t0 + np.arange(values.size) * step / block.fs
                _columns(rr, stream, f"sensors/{channel.spec.name}", values, t=times,
                         rpm=speed_at(times))  # fmt: skip
                sent += values.size
        for bus in run.can.values():
            for signal in bus.spec.signals:
                t, values = bus.signal(signal.name)
                _columns(rr, stream, f"can/{bus.spec.name}/{signal.name}",
                         np.asarray(values, np.float64), t=t, rpm=speed_at(t))  # fmt: skip
                sent += values.size
    return sent


def _send_results(rr: Any, stream: RerunStream, path: Path) -> int:
    sent = 0
    results = read_results(path)
    for name, curve in results.stations.items():
        _columns(rr, stream, f"rms_vs_rpm/{name}", curve.rms, rpm=curve.rpm)
        sent += curve.rms.size
        if curve.order_rpm.size:
            keep = np.isfinite(curve.order_rpm)
            _columns(rr, stream, f"order_cut/{name}", curve.order_magnitude[keep],
                     rpm=curve.order_rpm[keep])  # fmt: skip
        if curve.order_map is not None:
            tensor = rr.Tensor(curve.order_map.magnitude, dim_names=["rpm bin", "order"])
            stream.send(partial(rr.log, f"rpm_order_map/{name}", tensor, static=True))
        for peak in curve.peaks:
            text = rr.TextLog(f"{name}: {peak.frequency_hz:.2f} Hz at {peak.rpm:.0f} rpm")
            stream.send(partial(_log_at_rpm, rr, f"resonances/{name}", round(peak.rpm), text))
    for key, steady in enumerate(results.steady):
        lines = ", ".join(f"{line.label} {line.frequency_hz:.2f} Hz" for line in steady.lines)
        text = rr.TextDocument(f"{steady.segment.rpm:.0f} rpm: {lines}")
        stream.send(partial(rr.log, f"steady/{key}/lines", text, static=True))
        for channel, (_, amplitude) in steady.spectra.items():
            chart = rr.BarChart(amplitude)
            stream.send(partial(rr.log, f"steady/{key}/{channel}", chart, static=True))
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
