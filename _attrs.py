"""Attribute values of HDF5 files: text and plain Python values read back, UTC timestamps.

Run files and results files store text attributes as UTF-8 strings (h5py may hand them back
as ``bytes`` or numpy scalars) and times as ISO 8601 UTC text ending in ``Z``.

Examples
--------
>>> import numpy as np
>>> attr_text(b"rad/s"), attr_value(np.float64(2.5)), attr_value(np.bool_(True))
('rad/s', 2.5, True)
>>> utc_text(0.0)
'1970-01-01T00:00:00.000000Z'
>>> len(utc_now()) == len("2026-12-15T01:50:44.123456Z")
True
"""

from __future__ import annotations

import datetime as dt
from typing import Any

import numpy as np

__all__ = ["attr_text", "attr_value", "epoch_of_utc", "utc_now", "utc_text"]


def attr_text(value: object) -> str:
    """An attribute as text (``bytes`` decoded as UTF-8)."""
    return value.decode() if isinstance(value, bytes) else str(value)


def attr_value(value: Any) -> Any:
    """numpy scalars and bytes of an attribute as plain Python values; others unchanged."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    return value


def utc_text(epoch_s: float) -> str:
    """POSIX time (s) as ISO 8601 UTC text with microseconds and a ``Z``."""
    stamp = dt.datetime.fromtimestamp(epoch_s, dt.UTC).isoformat(timespec="microseconds")
    return stamp.replace("+00:00", "Z")


def utc_now() -> str:
    """The current time as :func:`utc_text` writes it."""
    return utc_text(dt.datetime.now(dt.UTC).timestamp())


def epoch_of_utc(text: str) -> float:
    """POSIX time (s) of ISO 8601 text (a ``Z`` or an offset; naive text is taken as UTC)."""
    stamp = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    if stamp.tzinfo is None:
        stamp = stamp.replace(tzinfo=dt.UTC)
    return stamp.timestamp()
