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

from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import PurePath
from typing import Any

import cantools
import numpy as np

from torsionlab.acquisition.channels import CanSignal
from torsionlab.errors import ConfigError

__all__ = ["CanDecoder", "DecodeResult"]

_FORMATS = {".dbc": "dbc", ".kcd": "kcd", ".sym": "sym", ".arxml": "arxml", ".xml": "arxml"}
_MIN_FRAMES_FOR_MISMATCH = 10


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
        Its file name; the extension picks the format (DBC, KCD, SYM, ARXML).
    """

    def __init__(self, text: str, name: str) -> None:
        self.name = name
        database_format = _FORMATS.get(PurePath(name).suffix.lower(), "dbc")
        try:
            database = cantools.database.load_string(text, database_format=database_format)
        except Exception as exc:  # cantools raises many kinds of parse errors
            raise ConfigError(f"cannot read the signal database: {exc}", where=name) from None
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
        values: dict[str, tuple[list[float], list[float]]] = defaultdict(lambda: ([], []))
        data_frames = frames[~(frames["is_error"] | frames["is_remote"])]
        keys = data_frames["arbitration_id"].astype(np.int64) * 2 + data_frames["is_extended"]
        for key in np.unique(keys):
            frame_id, extended = int(key) >> 1, bool(key & 1)
            selected = data_frames[keys == key]
            message = self._message(frame_id, extended)
            if message is None:
                result.unknown += selected.size
                continue
            self._frames[message.name] += selected.size
            for frame in selected:
                payload = frame["data"][: frame["dlc"]].tobytes()
                try:
                    decoded = message.decode(payload, decode_choices=False)
                except Exception:  # too short, bad multiplexer value, ...
                    result.errors += 1
                    self._failures[message.name] += 1
                    self._lengths[message.name].add(len(payload))
                    continue
                for signal, value in decoded.items():
                    t_list, v_list = values[f"{message.name}.{signal}"]
                    t_list.append(float(frame["timestamp"]))
                    v_list.append(float(value))
        result.series = {k: (np.array(t), np.array(v)) for k, (t, v) in values.items()}
        return result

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
