"""Layout of the run file format, version 1: names, attributes and their (de)serialization.

The format is described for users in ``docs/run-format.md``; this module is its
single definition in code, shared by the writer and the reader.

Layout::

    /                                  root attributes (FORMAT_NAME, FORMAT_VERSION, run id, ...,
                                       DECLARED: the path of every channel and bus group)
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
from collections.abc import Iterable, Mapping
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

#: Root attribute listing the group of every declared channel and bus (``channels/<name>``,
#: ``can/<bus>``), so that a reader can tell a group that went missing from one never made.
#: Files written before it existed lack it (nothing to check against then).
DECLARED = "declared_channels"

#: Root attribute holding the run's tags (``RunInfo.tags``): an array of text, each a
#: ``channels.checked_tag``. Files written before it existed lack it (read as no tags).
TAGS = "tags"

#: Root attributes every run file has besides ``format`` and ``format_version``.
ROOT_ATTRIBUTES: tuple[str, ...] = (
    "run_id",
    "created_utc",
    "software",
    "software_version",
    "flush_interval_s",
    "operator",
    "notes",
    "bench_config",
    "time_origin_utc",
)

#: Members each kind of group must hold (the append tables' columns and ``rows`` among them).
MEMBERS: dict[str, tuple[str, ...]] = {
    "sampled": ("counters", "samples", "rows", "segments/start", "segments/t0", "segments/rows"),
    "encoder": ("counters", "edges", "rows"),
    "can": (
        "counters",
        *(f"frames/{c}" for c in ("timestamp", "arbitration_id", "flags", "dlc", "data", "rows")),
        "signals",
    ),
}
#: Members of each decoded signal's group ``signals/<message.signal>`` of a CAN bus.
SIGNAL_MEMBERS: tuple[str, ...] = ("t", "value", "rows")
#: Members of the ``events`` group.
EVENT_MEMBERS: tuple[str, ...] = ("t", "label", "rows")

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


def declared_paths(specs: Iterable[SampledChannel | EncoderChannel | CanBus]) -> list[str]:
    """The value of the :data:`DECLARED` attribute for channel declarations ``specs``.

    Examples
    --------
    >>> declared_paths([EncoderChannel(name="enc", ppr=60), CanBus(name="can0")])
    ['channels/enc', 'can/can0']
    """
    return [f"{CAN if isinstance(s, CanBus) else CHANNELS}/{s.name}" for s in specs]


def required_attributes(kind: str) -> tuple[str, ...]:
    """The attributes a group of ``kind`` must have: ``kind`` and every field of its
    declaration without a default (the others read as their default when absent).

    Examples
    --------
    >>> required_attributes("encoder")
    ('kind', 'name', 'ppr')
    """
    missing = dataclasses.MISSING
    fields = dataclasses.fields(SPEC_TYPES[kind])
    return (
        "kind",
        *(f.name for f in fields if f.default is missing and f.default_factory is missing),
    )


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
