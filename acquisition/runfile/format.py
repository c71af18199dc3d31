"""Layout of the run file format, version 1: names, attributes and their (de)serialization.

The format is described for users in ``docs/run-format.md``; this module is its
single definition in code, shared by the writer and the reader.

Layout::

    /                                  root attributes (FORMAT_NAME, FORMAT_VERSION, run id, ...)
    /finished_utc                      fixed-length string, written at a clean close
    /channels/<name>                   sampled channel or encoder (attribute ``kind``)
        samples  (sampled)             append table column, unit of the channel
        segments/{start, t0}           append table: one row per contiguous stretch
        edges    (encoder)             float64 s, or int64 ticks with ``timebase_hz``
        rows                           committed row count of the table in this group
        counters                       int64 per counter name (attribute ``names``)
    /can/<bus>
        frames/{timestamp, arbitration_id, flags, dlc, data}
        signals/<message.signal>/{t, value}
        counters
    /events/{t, label}
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from torsionlab._attrs import attr_value
from torsionlab.acquisition.blocks import FRAME_FLAGS
from torsionlab.acquisition.channels import CanBus, CanSignal, EncoderChannel, SampledChannel

FORMAT_NAME = "torsionlab-run"
FORMAT_VERSION = 1

CHANNELS = "channels"
CAN = "can"
EVENTS = "events"
FRAMES = "frames"
SIGNALS = "signals"
SEGMENTS = "segments"
COUNTERS = "counters"
FINISHED_UTC = "finished_utc"

#: Length of the fixed-length ``finished_utc`` timestamp (ISO 8601 with microseconds and Z).
TIMESTAMP_BYTES = 27

#: Longest event label in UTF-8 bytes (fixed-length strings: SWMR cannot append
#: variable-length data).
EVENT_LABEL_BYTES = 256

#: Bits of the ``flags`` column of CAN frames, bit 0 first (part of format version 1).
FRAME_FLAG_BITS: tuple[str, ...] = FRAME_FLAGS

#: Counters kept for each kind of channel.
COUNTER_NAMES: dict[str, tuple[str, ...]] = {
    "sampled": ("dropped_samples", "rejected_samples"),
    "encoder": ("dropped_edges", "rejected_edges"),
    "can": (
        "dropped_frames",
        "rejected_frames",
        "error_frames",
        "bus_errors",
        "unknown_frames",
        "decode_errors",
    ),
}

SPEC_TYPES: dict[str, type] = {
    "sampled": SampledChannel,
    "encoder": EncoderChannel,
    "can": CanBus,
}


def spec_attributes(spec: SampledChannel | EncoderChannel | CanBus) -> dict[str, Any]:
    """HDF5 attributes that describe a channel declaration (``None`` fields are left out)."""
    attrs: dict[str, Any] = {"kind": spec.kind}
    for f in dataclasses.fields(spec):
        value = getattr(spec, f.name)
        if value is None or f.name == "signals":
            continue
        if f.name == "missing_teeth":
            value = np.asarray(value, dtype=np.int64)
        attrs[f.name] = value
    return attrs


def spec_from_attributes(
    attrs: Mapping[str, Any], signals: tuple[CanSignal, ...] = ()
) -> SampledChannel | EncoderChannel | CanBus:
    """Rebuild a channel declaration from its HDF5 attributes."""
    kind = str(attrs["kind"])
    spec_type = SPEC_TYPES[kind]
    values: dict[str, Any] = {}
    for f in dataclasses.fields(spec_type):
        if f.name not in attrs:
            continue
        values[f.name] = attr_value(attrs[f.name])
    if "missing_teeth" in values:
        values["missing_teeth"] = tuple(int(t) for t in np.atleast_1d(attrs["missing_teeth"]))
    if kind == "can":
        values["signals"] = signals
    spec: SampledChannel | EncoderChannel | CanBus = spec_type(**values)
    return spec
