"""NI TDMS files through npTDMS: waveform channels named ``group/channel``.

The sample rate comes from the ``wf_increment`` property, the absolute start
from ``wf_start_time`` where present. Channels are read in pieces (the file is
opened lazily, not loaded). :func:`export_tdms` writes a run's sampled channels as
waveforms of the group :data:`TDMS_GROUP`, their start the run's time origin.

A file cut short (a copy that stopped, a full disk) is found from the segments' lead-ins
(each says how long its segment is): one whose first segment is incomplete is refused,
one cut later is read as far as it goes with a note giving the bytes declared and
present. npTDMS's own log lines become a counted note too, never printed.
"""

from __future__ import annotations

import os
import struct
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
    library_reports,
    snap_rate,
    time_origin_epoch,
)
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import SourceError

__all__ = ["TDMS_GROUP", "TdmsReplay", "export_tdms"]

#: The group :func:`export_tdms` writes the channels in (read back as ``torsionlab/<name>``).
TDMS_GROUP = "torsionlab"

_LEAD_IN = 28  # bytes: tag, table of contents, version, next segment offset, raw data offset
_BIG_ENDIAN = 1 << 6  # kTocBigEndian of the table of contents
_UNKNOWN_LENGTH = 0xFFFF_FFFF_FFFF_FFFF  # a segment whose writer stopped before its end


def _cut(path: Path) -> tuple[str, bool] | None:
    """How a TDMS file is cut short, from its segments' lead-ins, and whether any of it is
    readable (its first segment's metadata whole); None when every segment is whole."""
    size = path.stat().st_size
    position, k = 0, 0
    with path.open("rb") as f:
        while position < size:
            k += 1
            f.seek(position)
            lead = f.read(_LEAD_IN)
            if len(lead) < _LEAD_IN:
                return f"truncated TDMS file: it ends inside the lead-in of segment {k}", k > 1
            if lead[:4] != b"TDSm":
                return None  # not a segment: npTDMS says what is wrong
            (toc,) = struct.unpack("<I", lead[4:8])
            order = ">" if toc & _BIG_ENDIAN else "<"
            _, following, raw = struct.unpack(f"{order}iQQ", lead[8:28])
            data = position + _LEAD_IN + raw
            if data > size:
                return f"truncated TDMS file: it ends inside the metadata of segment {k}", k > 1
            if following == _UNKNOWN_LENGTH:
                what = f"unfinished TDMS file: segment {k} has no length (its writer stopped)"
                return f"{what}: read to the end of the file", True
            end = position + _LEAD_IN + following
            if end > size:
                declared, present = following - raw, size - data
                return (
                    f"truncated TDMS file: segment {k} declares {declared} bytes of data, "
                    f"{present} are present ({100 * present / max(declared, 1):.3g} %): "
                    "its channels are read as far as they go",
                    True,
                )
            position = end
    return None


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

        cut = _cut(path)
        if cut is not None and not cut[1]:
            raise SourceError(f"{cut[0]}: nothing to read", where=path)
        self._cut = cut is not None
        try:
            with library_reports("nptdms") as reports:
                self._file = TdmsFile.open(path)
                self._channels = {
                    f"{g.name}/{c.name}": c for g in self._file.groups() for c in g.channels()
                }
        except Exception as exc:
            raise SourceError(
                f"corrupt or truncated TDMS file: {type(exc).__name__}: {exc}", where=path
            ) from None
        if cut is not None:
            self.note(cut[0])  # says what npTDMS's reports of the cut say, with the figures
        else:
            self.note_reports("npTDMS", reports)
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
                with library_reports("nptdms") as reports:
                    samples = channel.read_data(offset, min(CHUNK_SAMPLES, n - offset))
                if not self._cut:
                    self.note_reports("npTDMS", reports)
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
