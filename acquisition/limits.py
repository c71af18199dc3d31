"""Limit alarms of a bench: what the live view watches, and above what.

A :class:`Limit` names a live quantity of a channel and the value above which it raises
an alarm: the RMS amplitude of an input order of a channel, or the twist between two
encoder stations. Limits come from a bench configuration's ``[[limit]]`` tables
(docs/bench-config.md) and from ``acquire --limit`` (:func:`parse_limit`); the live
processing (:mod:`torsionlab.processing.live`) compares them with what it computes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from torsionlab.errors import ConfigError

__all__ = ["LIMIT_KEYS", "LIMIT_KINDS", "Limit", "parse_limit"]

#: Kinds of limit: an order's amplitude (RMS, the channel's unit), the twist between two
#: encoder stations (rad of the input shaft, peak).
LIMIT_KINDS = ("order", "twist")
#: Keys of a ``[[limit]]`` table.
LIMIT_KEYS = ("kind", "channel", "above", "order", "other")


@dataclass(frozen=True)
class Limit:
    """A limit alarm on a live quantity.

    Parameters
    ----------
    kind : {"order", "twist"}
        ``order``: the RMS amplitude of input order ``order`` of ``channel`` (its unit;
        rad for an encoder); ``twist``: the peak twist between encoder ``channel`` and
        encoder ``other`` (rad of the input shaft, see
        :func:`~torsionlab.processing.torsional.twist`).
    channel : str
        The channel watched.
    above : float
        The limit: an alarm when the quantity exceeds it.
    order : float, optional
        The input order, for ``order`` limits.
    other : str, optional
        The second encoder, for ``twist`` limits.

    Examples
    --------
    >>> Limit("order", "enc_output", 1e-3, order=2.0).describe()
    'enc_output order 2 above 0.001'
    """

    kind: str
    channel: str
    above: float
    order: float | None = None
    other: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in LIMIT_KINDS:
            raise ValueError(f"limit kind {self.kind!r} is not one of {', '.join(LIMIT_KINDS)}")
        if not (math.isfinite(self.above) and self.above > 0):
            raise ValueError(f"limit above={self.above!r} must be a positive number")
        if self.kind == "order" and (self.order is None or not self.order > 0):
            raise ValueError(f"an order limit needs a positive order, got {self.order!r}")
        if self.kind == "twist" and not self.other:
            raise ValueError("a twist limit needs the other encoder")

    @classmethod
    def from_table(cls, table: Mapping[str, Any]) -> Limit:
        """A ``[[limit]]`` table, validated.

        Raises
        ------
        ConfigError
            Naming the key (for the caller to prefix with the file and the table).

        Examples
        --------
        >>> Limit.from_table({"kind": "order", "channel": "acc", "order": 2, "above": 5.0})
        Limit(kind='order', channel='acc', above=5.0, order=2.0, other=None)
        >>> Limit.from_table({"kind": "order", "channel": "acc", "above": 5.0})
        Traceback (most recent call last):
        ...
        torsionlab.errors.ConfigError: an order limit needs a positive order, got None (order)
        """
        unknown = sorted(set(table) - set(LIMIT_KEYS))
        if unknown:
            raise ConfigError(f"unknown key {unknown[0]!r} (allowed: {', '.join(LIMIT_KEYS)})")
        for key in ("kind", "channel", "above"):
            if key not in table:
                raise ConfigError("is required", where=key)
        for key in ("kind", "channel", "other"):
            if key in table and not (isinstance(table[key], str) and table[key]):
                raise ConfigError(f"must be a name, got {table[key]!r}", where=key)
        for key in ("above", "order"):
            value = table.get(key)
            if key in table and (isinstance(value, bool) or not isinstance(value, int | float)):
                raise ConfigError(f"must be a number, got {value!r}", where=key)
        order = table.get("order")
        try:
            return cls(
                table["kind"], table["channel"], float(table["above"]),
                order=None if order is None else float(order), other=table.get("other"),
            )  # fmt: skip
        except ValueError as exc:
            field = next((k for k in ("kind", "above", "order", "other") if k in str(exc)), "kind")
            raise ConfigError(str(exc), where=field) from None

    def describe(self) -> str:
        """What is watched, as an alarm names it."""
        if self.kind == "order":
            return f"{self.channel} order {self.order:g} above {self.above:g}"
        return f"twist {self.channel}-{self.other} above {self.above:g} rad"


def parse_limit(text: str) -> Limit:
    """A limit from its command-line form: ``order:CHANNEL:ORDER:ABOVE`` or
    ``twist:ENCODER:ENCODER:ABOVE`` (``ABOVE`` in the channel's unit, rad for twist).

    Raises
    ------
    ValueError
        Naming what is wrong.

    Examples
    --------
    >>> parse_limit("order:enc_output:2:1e-3")
    Limit(kind='order', channel='enc_output', above=0.001, order=2.0, other=None)
    >>> parse_limit("twist:enc_input:enc_output:0.01").other
    'enc_output'
    """
    parts = text.split(":")
    forms = "order:CHANNEL:ORDER:ABOVE or twist:ENCODER:ENCODER:ABOVE"
    if len(parts) != 4 or parts[0] not in LIMIT_KINDS or not all(parts):
        raise ValueError(f"must be {forms}, got {text!r}")
    kind, channel, third, above = parts
    try:
        limit_value = float(above)
        order = float(third) if kind == "order" else None
    except ValueError:
        raise ValueError(f"must be {forms} with numbers, got {text!r}") from None
    other = third if kind == "twist" else None
    return Limit(kind, channel, limit_value, order=order, other=other)
