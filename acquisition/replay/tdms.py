"""NI TDMS files through npTDMS: waveform channels named ``group/channel``.

The sample rate comes from the ``wf_increment`` property, the absolute start
from ``wf_start_time`` where present. Channels are read in pieces (the file is
opened lazily, not loaded). :func:`export_tdms` writes a run's sampled channels as
waveforms of the group :data:`TDMS_GROUP`, their start the run's time origin.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from torsionlab._files import atomic_output
from torsionlab.acquisition.replay import (
    CHUNK_SAMPLES,
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    chosen_channels,
    snap_rate,
    time_origin_epoch,
)
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import SourceError

__all__ = ["TDMS_GROUP", "TdmsReplay", "export_tdms"]

#: The group :func:`export_tdms` writes the channels in (read back as ``torsionlab/<name>``).
TDMS_GROUP = "torsionlab"


def _epoch(start: object) -> float | None:
    """POSIX time of a ``wf_start_time``, or None when unset (LabVIEW writes its epoch,
    1904-01-01, for waveforms whose start was never given)."""
    if start is None:
        return None
    seconds = float(np.datetime64(start, "us").astype(np.int64)) / 1e6  # type: ignore[call-overload]
    return seconds if seconds > 1e8 else None


class TdmsReplay(ReplayFile):
    """A TDMS file."""

    has_channels = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        from nptdms import TdmsFile

        try:
            self._file = TdmsFile.open(path)
            self._channels = {
                f"{g.name}/{c.name}": c for g in self._file.groups() for c in g.channels()
            }
        except Exception as exc:
            raise SourceError(
                f"corrupt or truncated TDMS file: {type(exc).__name__}: {exc}", where=path
            ) from None
        starts = [_epoch(c.properties.get("wf_start_time")) for c in self._channels.values()]
        known = [s for s in starts if s is not None]
        if known:
            self.start_epoch = min(known)

    def channels(self) -> list[str]:
        return list(self._channels)

    def _rate(self, name: str) -> float | None:
        increment = self._channels[name].properties.get("wf_increment")
        return snap_rate(1.0 / float(increment)) if increment and increment > 0 else None

    def list_channels(self) -> list[ChannelInfo]:
        return [
            ChannelInfo(
                name,
                fs=self._rate(name),
                unit=str(channel.properties.get("unit_string", "")),
                length=len(channel),
            )
            for name, channel in self._channels.items()
        ]

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        channel = self._channels.get(name)
        if channel is None or column is not None:
            raise self.missing(name, sensor, column)
        rate = self._rate(name)
        if rate is None and fs is None:
            raise SourceError(
                f"channel {name!r} of sensor {sensor!r} has no wf_increment (sample interval) "
                "and the sensor no fs",
                where=self.path,
            )
        fs = rate or fs
        assert fs is not None
        start = _epoch(channel.properties.get("wf_start_time"))
        t0 = float(channel.properties.get("wf_start_offset", 0.0))
        if start is not None and self.start_epoch is not None:
            t0 += start - self.start_epoch
        n = len(channel)
        try:
            for offset in range(0, n, CHUNK_SAMPLES):
                samples = channel.read_data(offset, min(CHUNK_SAMPLES, n - offset))
                yield SampledPiece(t0 + offset / fs, fs, np.asarray(samples, dtype=np.float64))
        except Exception as exc:
            raise SourceError(
                f"cannot read channel {name!r}: {type(exc).__name__}: {exc}", where=self.path
            ) from None

    def close(self) -> None:
        self._file.close()

    def describe(self) -> str:
        return f"TDMS ({len(self._channels)} channels)"


def export_tdms(
    run: RunReader,
    path: str | os.PathLike[str],
    *,
    channels: Sequence[str] | None = None,
    force: bool = False,
) -> Path:
    """Write sampled channels (``channels`` by name, all when None) to a TDMS file as
    waveforms (``wf_increment``, ``wf_start_time``, ``unit_string``) of :data:`TDMS_GROUP`.

    Raises
    ------
    RunFileError
        If a channel is not a sampled channel of the run, ``path`` exists and ``force`` is
        false, or the place cannot be written (see :func:`torsionlab._files.atomic_output`).
    """
    from nptdms import ChannelObject, TdmsWriter

    names = chosen_channels(run.sampled, channels, what="sampled channel", run=run)
    origin = time_origin_epoch(run)
    with atomic_output(path, force=force) as file, TdmsWriter(file) as writer:
        for name in names:
            reader = run.sampled[name]
            block = reader.read()
            start = np.datetime64(round((origin + block.t0) * 1e6), "us")
            properties = {
                "wf_increment": 1.0 / block.fs,
                "wf_start_time": start,
                "wf_start_offset": 0.0,
                "unit_string": reader.spec.unit,
            }
            writer.write_segment(
                [ChannelObject(TDMS_GROUP, name, block.samples, properties=properties)]
            )
    return Path(path)
