"""Decoding of raw CAN frames into signal series with a signal database (via cantools).

Signals are named ``"<message>.<signal>"`` and keep the database's unit.
Messages of J1939 databases also match frames from other source addresses
(by parameter group number), as J1939 loggers record them. Frames the database
does not know are counted, never dropped from the run (raw frames are always
stored); frames that fail to decode (too short for their message, say) are
counted too, and :meth:`CanDecoder.check` turns a database that never matches
the frame lengths of a message into a clear error.

Examples
--------
>>> import numpy as np
>>> from torsionlab.acquisition.blocks import make_frames
>>> dbc = '''VERSION ""
... BO_ 256 BENCH: 8 Bench
...  SG_ InputSpeed : 0|16@1+ (0.25,0) [0|16383] "rpm" Vector__XXX
... '''
>>> decoder = CanDecoder(dbc, "bench.dbc")
>>> [s.name for s in decoder.signals]
['BENCH.InputSpeed']
>>> frames = make_frames([0.0, 0.01, 0.02], [256, 256, 999], [bytes([160, 15]) + bytes(6)] * 3)
>>> result = decoder.decode(frames)
>>> result.series["BENCH.InputSpeed"][1].tolist(), result.unknown
([1000.0, 1000.0], 1)
"""

from __future__ import annotations

import itertools
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import PurePath
from typing import Any

import cantools
import numpy as np

from torsionlab.acquisition.channels import CanSignal
from torsionlab.errors import ConfigError

__all__ = ["CanDecoder", "DecodeResult", "decode_columns"]

_FORMATS = {".dbc": "dbc", ".kcd": "kcd", ".sym": "sym", ".arxml": "arxml", ".xml": "arxml"}
_MIN_FRAMES_FOR_MISMATCH = 10


def _parse_failure(exc: Exception, database_format: str) -> str:
    """Why cantools could not read a database, without quoting the file: a syntax error
    by its line and column only (cantools quotes the offending line, which may be any
    file's content); other errors (a signal that does not fit its message) by cantools'
    message, cut to 120 characters."""
    cause = getattr(exc, f"e_{database_format}", None) or exc
    line = getattr(cause, "line", None)
    column = getattr(cause, "column", None)
    position = getattr(cause, "position", None)  # XML parse errors: (line, column)
    if line is None and isinstance(position, tuple) and len(position) == 2:
        line, column = position
    if line is not None:
        return f"syntax error at line {line}, column {column}"
    text = " ".join(str(cause).split())
    return text if len(text) <= 120 else text[:117] + "..."


def _vectorizable(message: Any) -> bool:
    """Messages whose signals numpy can decode for all frames at once: up to 8 bytes,
    not multiplexed, integer signals with a linear scaling."""
    return (
        message.length <= 8
        and not message.is_multiplexed()
        and all(not s.is_float and s.length <= 64 for s in message.signals)
    )


def decode_columns(message: Any, data: np.ndarray) -> dict[str, np.ndarray]:
    """Physical values of every signal of ``message`` for frames ``data`` (n, >= length) uint8.

    Equivalent to ``message.decode`` frame by frame (scale and offset applied, choices
    not), for messages :func:`_vectorizable` accepts.
    """
    n = data.shape[0]
    raw = np.zeros((n, 8), np.uint8)
    raw[:, : message.length] = data[:, : message.length]
    little = raw.view("<u8")[:, 0]
    big = raw.view(">u8")[:, 0]
    out = {}
    for signal in message.signals:
        mask = np.uint64((1 << signal.length) - 1) if signal.length < 64 else np.uint64(2**64 - 1)
        if signal.byte_order == "little_endian":
            value = (little >> np.uint64(signal.start)) & mask
        else:
            msb = 8 * (signal.start // 8) + (7 - signal.start % 8)
            lsb = msb + signal.length - 1
            value = (big >> np.uint64(63 - lsb)) & mask
        if signal.is_signed:
            as_signed = value.astype(np.int64)
            if signal.length < 64:
                sign = np.int64(1 << (signal.length - 1))
                as_signed = (as_signed ^ sign) - sign
            numbers = as_signed.astype(np.float64)
        else:
            numbers = value.astype(np.float64)
        out[signal.name] = numbers * float(signal.scale) + float(signal.offset)
    return out


def _pgn(frame_id: int) -> int:
    """J1939 parameter group number of a 29-bit identifier (destination address dropped)."""
    pgn = (frame_id >> 8) & 0x3FFFF
    if (pgn >> 8) & 0xFF < 240:  # PDU1: the low byte is a destination address
        pgn &= 0x3FF00
    return pgn


@dataclass
class DecodeResult:
    """Signals decoded from a batch of frames, and what could not be decoded.

    ``series`` maps a signal name to (times in s, values).
    """

    series: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    unknown: int = 0
    errors: int = 0


class CanDecoder:
    """Decode frames with a signal database.

    Parameters
    ----------
    text : str
        The database file's text.
    name : str
        Its file name or path (named in errors); the extension picks the format (DBC,
        KCD, SYM, ARXML).

    Raises
    ------
    ConfigError
        If the text is not a database of that format: ``not a DBC database: syntax error
        at line 1, column 6`` (the position only: the file's text is never quoted).
    """

    def __init__(self, text: str, name: str) -> None:
        self.name = name
        database_format = _FORMATS.get(PurePath(name).suffix.lower(), "dbc")
        try:
            database = cantools.database.load_string(text, database_format=database_format)
        except Exception as exc:  # cantools raises many kinds of parse errors
            reason = _parse_failure(exc, database_format)
            kind = f"{'an' if database_format == 'arxml' else 'a'} {database_format.upper()}"
            raise ConfigError(f"not {kind} database: {reason}", where=name) from None
        if not isinstance(database, cantools.database.can.Database):
            raise ConfigError("is a diagnostics database, not a CAN signal database", where=name)
        self.database = database
        self._by_id: dict[tuple[int, bool], Any] = {}
        self._by_pgn: dict[int, Any] = {}
        signals = []
        for message in self.database.messages:
            self._by_id[message.frame_id, bool(message.is_extended_frame)] = message
            if message.protocol == "j1939":
                self._by_pgn[_pgn(message.frame_id)] = message
            for signal in message.signals:
                signals.append(
                    CanSignal(name=f"{message.name}.{signal.name}", unit=signal.unit or "")
                )
        self.signals: tuple[CanSignal, ...] = tuple(signals)
        self._frames: dict[str, int] = defaultdict(int)
        self._failures: dict[str, int] = defaultdict(int)
        self._lengths: dict[str, set[int]] = defaultdict(set)

    def _message(self, frame_id: int, extended: bool) -> Any:
        message = self._by_id.get((frame_id, extended))
        if message is None and extended and self._by_pgn:
            message = self._by_pgn.get(_pgn(frame_id))
        return message

    def decode(self, frames: np.ndarray) -> DecodeResult:
        """Decode a :data:`~torsionlab.acquisition.blocks.FRAME_DTYPE` array."""
        result = DecodeResult()
        pieces: dict[str, list[tuple[np.ndarray, np.ndarray]]] = defaultdict(list)
        # Group the data frames by (id, extended) without copying whole records.
        index = np.flatnonzero(~(frames["is_error"] | frames["is_remote"]))
        if index.size == 0:
            return result
        keys = frames["arbitration_id"][index].astype(np.int64) * 2 + frames["is_extended"][index]
        order = np.argsort(keys, kind="stable")
        index, keys = index[order], keys[order]
        bounds = np.concatenate([[0], np.flatnonzero(np.diff(keys)) + 1, [keys.size]])
        for start, stop in itertools.pairwise(bounds.tolist()):
            key = int(keys[start])
            message = self._message(key >> 1, bool(key & 1))
            if message is None:
                result.unknown += stop - start
                continue
            rows = index[start:stop]
            self._frames[message.name] += rows.size
            t, dlc, data = frames["timestamp"][rows], frames["dlc"][rows], frames["data"][rows]
            short = dlc < message.length
            if short.any():
                self._failed(message.name, result, np.unique(dlc[short]).tolist(), int(short.sum()))
            if _vectorizable(message):
                whole = ~short
                for signal, column in decode_columns(message, data[whole]).items():
                    pieces[f"{message.name}.{signal}"].append((t[whole], column))
                continue
            for name, (times, column) in self._decode_each(message, t, dlc, data, result).items():
                pieces[name].append((times, column))
        for name, parts in pieces.items():
            t = np.concatenate([p[0] for p in parts])
            order = np.argsort(t, kind="stable")  # ids matched by J1939 PGN interleave in time
            result.series[name] = (t[order], np.concatenate([p[1] for p in parts])[order])
        return result

    def _failed(self, message: str, result: DecodeResult, lengths: list[int], n: int) -> None:
        result.errors += n
        self._failures[message] += n
        self._lengths[message].update(lengths)

    def _decode_each(
        self, message: Any, t: np.ndarray, dlc: np.ndarray, data: np.ndarray, result: DecodeResult
    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Frame by frame through cantools (multiplexed, float or long messages)."""
        values: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
        for time, length, payload in zip(t.tolist(), dlc.tolist(), data, strict=True):
            if length < message.length:
                continue  # counted as short already
            try:
                decoded = message.decode(payload[:length].tobytes(), decode_choices=False)
            except Exception:  # bad multiplexer value, ...
                self._failed(message.name, result, [length], 1)
                continue
            for signal, value in decoded.items():
                t_list, v_list = values[f"{message.name}.{signal}"]
                t_list.append(time)
                v_list.append(float(value))
        return {k: (np.array(a), np.array(b)) for k, (a, b) in values.items()}

    def check(self) -> None:
        """Raise ConfigError if a message never decoded from the frames seen so far.

        A database whose message length does not match the frames of its id is
        wrong for the recording, which a few bad frames are not.
        """
        for name, failures in self._failures.items():
            seen = self._frames[name]
            if seen >= _MIN_FRAMES_FOR_MISMATCH and failures == seen:
                message = self.database.get_message_by_name(name)
                lengths = ", ".join(str(n) for n in sorted(self._lengths[name]))
                raise ConfigError(
                    f"message {name} (id 0x{message.frame_id:X}) expects {message.length} bytes, "
                    f"but all {seen} of its frames failed to decode (lengths {lengths})",
                    where=self.name,
                )
