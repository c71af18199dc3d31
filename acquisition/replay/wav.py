"""WAV files (handheld recorders, sound cards): channels by column, the rate from the file.

PCM of 8, 16, 24 or 32 bits and IEEE float of 32 or 64 bits, plain or
WAVE_FORMAT_EXTENSIBLE, RIFF, RIFX or RF64. Channels have no names: channel
``k`` (1-based) is ``replay = { column = k }``. Values are full scale: integer PCM
is scaled to -1 ... 1 (int16 / 32768, 24 bit / 2^23, int32 / 2^31, 8 bit (x - 128) /
128), float is kept as stored; the sensor chain's sensitivity is the user's to give.

The chunk list is walked first. A data chunk whose size is 0xFFFFFFFF (streaming
recorders write it before they know the length) holds everything to the end of the
file. A data chunk longer than what is present (a recorder that lost power) is read
as far as its whole frames go, and the truncation is noted
(:attr:`~torsionlab.acquisition.replay.ReplayFile.notes`: the import reports it, as
``--list`` does); one without a whole frame is refused, naming the byte counts. Samples
are read in pieces of :data:`CHUNK_SAMPLES` frames with plain reads, not a memory
map (``scipy.io.wavfile.read(mmap=True)`` leaves every page it touched resident:
the reader's memory then grows with the file; it cannot map 24 bit either).
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np

from torsionlab.acquisition.replay import CHUNK_SAMPLES, ChannelInfo, ReplayFile, SampledPiece
from torsionlab.errors import SourceError

__all__ = ["WavFile"]

_PCM, _FLOAT, _EXTENSIBLE = 1, 3, 0xFFFE
#: The unit of WAV samples: fractions of full scale.
FULL_SCALE = "FS"


@dataclass(frozen=True)
class _Format:
    code: int  # 1 PCM, 3 float
    channels: int
    rate: int
    bits: int
    data_offset: int
    data_bytes: int  # read: the whole frames present, not more than declared
    endian: str  # "<" or ">"
    declared_bytes: int  # what the data chunk says it holds
    present_bytes: int  # from the data chunk's start to the end of the file

    @property
    def frame_bytes(self) -> int:
        return self.channels * self.bits // 8

    @property
    def frames(self) -> int:
        return self.data_bytes // self.frame_bytes

    @property
    def truncated(self) -> bool:
        """True when the file ends before the data chunk does."""
        return self.declared_bytes > self.present_bytes

    def truncation(self) -> str:
        """The truncation as a note says it."""
        present = self.frames / self.rate
        declared = self.declared_bytes // self.frame_bytes / self.rate
        return (
            f"truncated WAV: the data chunk declares {self.declared_bytes} bytes, "
            f"{self.present_bytes} are present: read {self.frames} whole frames "
            f"({present:.6g} of {declared:.6g} s)"
        )


def _walk(path: Path) -> _Format:
    """The format and the data chunk's place, from the chunk list.

    Raises
    ------
    SourceError
        If the file is not a WAV file, is truncated, or holds a format other than PCM/float.
    """
    size = path.stat().st_size
    with path.open("rb") as f:
        head = f.read(12)
        if len(head) < 12 or head[8:12] != b"WAVE" or head[:4] not in (b"RIFF", b"RIFX", b"RF64"):
            raise SourceError("not a WAV file (no RIFF/WAVE header)", where=path)
        endian = ">" if head[:4] == b"RIFX" else "<"
        big_data: int | None = None
        fmt: tuple[int, ...] | None = None
        position = 12
        while position + 8 <= size:
            f.seek(position)
            chunk_id, chunk_size = struct.unpack(f"{endian}4sI", f.read(8))
            body = position + 8
            if chunk_id == b"ds64":  # RF64: the real sizes
                big_data = struct.unpack("<QQ", f.read(16))[1]
            elif chunk_id == b"fmt ":
                raw = f.read(min(chunk_size, 40))
                if len(raw) < 16:
                    raise SourceError("truncated WAV: the format chunk is cut", where=path)
                fmt = struct.unpack(f"{endian}HHIIHH", raw[:16])
                if fmt[0] == _EXTENSIBLE and len(raw) >= 26:
                    fmt = (struct.unpack(f"{endian}H", raw[24:26])[0], *fmt[1:])
            elif chunk_id == b"data":
                if fmt is None:
                    raise SourceError("WAV data chunk before its format chunk", where=path)
                present = size - body
                if chunk_size != 0xFFFFFFFF:
                    declared = chunk_size
                elif big_data is not None:  # RF64: the size is in the ds64 chunk
                    declared = big_data
                else:  # a streaming recorder's "unknown": to the end of the file
                    declared = present
                code, channels, rate, _, _, bits = fmt
                if code not in (_PCM, _FLOAT) or (code == _PCM and bits not in (8, 16, 24, 32)):
                    raise SourceError(
                        f"WAV format {code:#x} with {bits} bits is not PCM (8/16/24/32 bit) "
                        "or float (32/64 bit)",
                        where=path,
                    )
                if (code == _FLOAT and bits not in (32, 64)) or channels < 1 or rate < 1:
                    raise SourceError(
                        f"unsupported WAV: {channels} channels, {rate} Hz, {bits} bits", where=path
                    )
                frame = channels * bits // 8
                whole = min(declared, present) // frame * frame
                if whole == 0 and declared > 0:
                    raise SourceError(
                        f"truncated WAV: the data chunk declares {declared} bytes, "
                        f"{present} are present: not one whole frame",
                        where=path,
                    )
                return _Format(code, channels, rate, bits, body, whole, endian, declared, present)
            position = body + chunk_size + (chunk_size & 1)
    raise SourceError("truncated WAV: no data chunk", where=path)


class WavFile(ReplayFile):
    """A WAV file."""

    has_channels = True
    by_column = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        self.format = _walk(path)
        if self.format.truncated:
            self.note(self.format.truncation())

    def _frames(self, f: BinaryIO, start: int, count: int) -> np.ndarray:
        """Raw frames ``start:start + count`` as frames x channels (24 bit: x 3 bytes)."""
        fmt = self.format
        width = fmt.bits // 8
        f.seek(fmt.data_offset + start * fmt.channels * width)
        data = f.read(count * fmt.channels * width)
        if fmt.bits == 24:
            return np.frombuffer(data, np.uint8).reshape(-1, fmt.channels, 3)
        kind = "f" if fmt.code == _FLOAT else ("u" if fmt.bits == 8 else "i")
        return np.frombuffer(data, f"{fmt.endian}{kind}{width}").reshape(-1, fmt.channels)

    def _scaled(self, raw: np.ndarray) -> np.ndarray:
        """Raw samples of one channel as float64 in full-scale units."""
        fmt = self.format
        if fmt.bits == 24:
            b = raw.astype(np.int32)
            if fmt.endian == ">":
                b = b[..., ::-1]
            value = b[..., 0] | (b[..., 1] << 8) | (b[..., 2] << 16)
            return ((value << 8) >> 8).astype(np.float64) / 2.0**23
        if fmt.code == _FLOAT:
            return raw.astype(np.float64)
        if fmt.bits == 8:
            return (raw.astype(np.float64) - 128.0) / 128.0
        return raw.astype(np.float64) / 2.0 ** (fmt.bits - 1)

    def holds(self, name: str, column: int | None = None) -> bool:
        return not name and column is not None and 1 <= column <= self.format.channels

    def missing(self, name: str, sensor: str, column: int | None = None) -> SourceError:
        n = self.format.channels
        if column is not None and not name:
            message = f"column {column} of sensor {sensor!r} is out of range (the file has {n})"
        else:
            message = (
                f"WAV channels have no names: bind sensor {sensor!r} by column, "
                f"replay = {{ column = N }} with N in 1-{n}"
            )
        return SourceError(message, where=self.path)

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        if not self.holds(name, column):
            raise self.missing(name, sensor, column)
        assert column is not None
        rate = float(self.format.rate)
        with self.path.open("rb") as f:
            for start in range(0, self.format.frames, CHUNK_SAMPLES):
                raw = self._frames(f, start, min(CHUNK_SAMPLES, self.format.frames - start))
                yield SampledPiece(start / rate, rate, self._scaled(raw[:, column - 1]))

    def list_channels(self) -> list[ChannelInfo]:
        fmt = self.format
        return [
            ChannelInfo("", k + 1, float(fmt.rate), FULL_SCALE, fmt.frames)
            for k in range(fmt.channels)
        ]

    def describe(self) -> str:
        fmt = self.format
        kind = "float" if fmt.code == _FLOAT else "PCM"
        channels = f"{fmt.channels} channel{'s' if fmt.channels != 1 else ''}"
        cut = f"; {fmt.truncation()}" if fmt.truncated else ""
        return f"WAV ({channels}, {fmt.rate} Hz, {fmt.bits}-bit {kind}{cut})"
