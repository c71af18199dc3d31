"""Live view of a recording in Rerun: a sink beside the run writer.

Sampled channels go as columns per block (``send_columns``), decimated to at
most ``max_rate_hz`` per channel so a viewer keeps up with 51.2 kHz channels;
encoders as the input-referred speed (rpm) of each block; decoded CAN signals
as scalars; drops as counters. Everything is on the ``time`` timeline (run
time, s).

The stream goes to a spawned viewer, an existing viewer at a URL
(``rerun+http://127.0.0.1:9876/proxy``), and/or an ``.rrd`` file. torsionlab
itself opens no listening socket; a spawned viewer listens on 127.0.0.1.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.acquisition.blocks import Block, CountBlock, EdgeBlock, SampledBlock, SignalBlock
from torsionlab.acquisition.channels import EncoderChannel
from torsionlab.errors import SourceError

__all__ = ["TIMELINE", "RerunSink", "open_stream", "spawn_viewer"]

TIMELINE = "time"


VIEWER_PORT = 9876


def spawn_viewer(port: int = VIEWER_PORT) -> str:
    """Start a Rerun viewer that listens on 127.0.0.1 only; returns the URL to stream to.

    (``rerun.spawn`` would bind the viewer's server to every interface.)
    """
    subprocess.Popen(
        [sys.executable, "-m", "rerun", "--port", str(port), "--bind", "127.0.0.1"],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # the viewer stays open after the recording ends
    )
    return f"rerun+http://127.0.0.1:{port}/proxy"


def open_stream(
    rr: Any,
    application_id: str,
    *,
    spawn: bool = False,
    url: str | None = None,
    rrd: str | os.PathLike[str] | None = None,
    recording_id: str | None = None,
) -> Any:
    """A Rerun recording stream to an ``.rrd`` file and/or a viewer (at ``url``, or one
    spawned on 127.0.0.1)."""
    recording = rr.RecordingStream(application_id, recording_id=recording_id)
    sinks: list[Any] = []
    if rrd is not None:
        sinks.append(rr.FileSink(str(Path(rrd))))
    if url is not None:
        sinks.append(rr.GrpcSink(url))
    elif spawn:
        sinks.append(rr.GrpcSink(spawn_viewer()))
    if not sinks:
        raise ValueError("give spawn=True, a url or an rrd file")
    recording.set_sinks(*sinks)
    return recording


class RerunSink:
    """Send recorded blocks to Rerun.

    Parameters
    ----------
    encoders : mapping of str to EncoderChannel
        Encoder declarations (pulses per revolution and speed ratio give the rpm).
    spawn : bool
        Start a local viewer and stream to it.
    url : str, optional
        Stream to a running viewer at this URL instead.
    rrd : path, optional
        Also save the stream to this file.
    max_rate_hz : float
        Highest rate at which a sampled channel is sent (samples are decimated by
        keeping every k-th one).
    """

    def __init__(
        self,
        encoders: Mapping[str, EncoderChannel],
        *,
        spawn: bool = False,
        url: str | None = None,
        rrd: str | os.PathLike[str] | None = None,
        max_rate_hz: float = 2000.0,
        application_id: str = "torsionlab",
    ) -> None:
        try:
            import rerun as rr
        except ImportError:
            raise SourceError(
                "the live view needs rerun-sdk: pip install 'torsionlab[view]'"
            ) from None
        self.rr = rr
        self.encoders = dict(encoders)
        self.max_rate_hz = max_rate_hz
        self.recording = open_stream(rr, application_id, spawn=spawn, url=url, rrd=rrd)
        self._drops: dict[str, int] = {}
        self._last_t = 0.0
        self._edge_tail: dict[str, np.ndarray] = {}

    def write(self, block: Block) -> None:
        """Send one block."""
        rr = self.rr
        if isinstance(block, SampledBlock):
            step = max(1, int(np.ceil(block.fs / self.max_rate_hz)))
            values = np.asarray(block.samples[::step], dtype=np.float64)
            times = block.t0 + np.arange(values.size) * step / block.fs
            self._columns(f"sensors/{block.channel}", times, values)
        elif isinstance(block, EdgeBlock):
            spec = self.encoders.get(block.channel)
            if spec is None:
                return
            # the last revolution's edges carry over, so slow shafts show a speed too
            edges = np.concatenate(
                [self._edge_tail.get(block.channel, np.empty(0)), block.timestamps()]
            )
            self._edge_tail[block.channel] = edges[-spec.pulses_per_rev :]
            times, rpm = spec.revolution_rpm(edges)
            step = max(1, rpm.size // 50)  # about 50 speed points per block
            self._columns(f"speed/{block.channel}", times[::step], rpm[::step] / spec.speed_ratio)
        elif isinstance(block, SignalBlock):
            self._columns(
                f"can/{block.bus}/{block.signal}", block.t, np.asarray(block.values, np.float64)
            )
        elif isinstance(block, CountBlock):  # live data: set_time + log at the latest time seen
            key = f"{block.channel}/{block.counter}"
            self._drops[key] = self._drops.get(key, 0) + block.n
            self.recording.set_time(TIMELINE, duration=self._last_t)
            rr.log(f"counters/{key}", rr.Scalars(float(self._drops[key])), recording=self.recording)

    def _columns(self, entity: str, times: np.ndarray, values: np.ndarray) -> None:
        if values.size == 0:
            return
        self._last_t = max(self._last_t, float(times[-1]))
        rr = self.rr
        rr.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=times)],
            columns=rr.Scalars.columns(scalars=values),
            recording=self.recording,
        )

    def close(self) -> None:
        """Flush the stream and close it."""
        self.recording.flush()
        self.recording.disconnect()
