"""Checks of TOML tables that fail with a ConfigError naming the file and the field.

Shared by the bench configuration and the driveline model description.

Examples
--------
>>> check = TableChecker("bench.toml")
>>> check.number({"ratio": 1.35}, "ratio", "gear[0]")
1.35
>>> try:
...     check.number({"ratio": -1}, "ratio", "gear[0]")
... except Exception as exc:
...     print(exc)
must be positive, got -1 (bench.toml: gear[0].ratio)
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from torsionlab.errors import ConfigError

__all__ = ["TableChecker"]


class TableChecker:
    """Type checks that raise ConfigError naming the file and the field."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, field_name: str, message: str) -> ConfigError:
        return ConfigError(message, where=f"{self.where}: {field_name}")

    def table(self, value: object, field_name: str) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(field_name, f"must be a table, got {type(value).__name__}")
        return value

    def keys(self, table: Mapping[str, Any], allowed: set[str], field_name: str) -> None:
        unknown = sorted(set(table) - allowed)
        if unknown:
            raise self.fail(
                field_name, f"unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})"
            )

    def string(
        self, table: Mapping[str, Any], key: str, field_name: str, default: str | None = None
    ) -> str:
        if key not in table:
            if default is None:
                raise self.fail(f"{field_name}.{key}", "is required")
            return default
        value = table[key]
        if not isinstance(value, str):
            raise self.fail(f"{field_name}.{key}", f"must be a string, got {value!r}")
        return value

    def number(
        self, table: Mapping[str, Any], key: str, field_name: str, *, positive: bool = True
    ) -> float | None:
        if key not in table:
            return None
        value = table[key]
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not math.isfinite(value)
        ):
            raise self.fail(f"{field_name}.{key}", f"must be a number, got {value!r}")
        if positive and value <= 0:
            raise self.fail(f"{field_name}.{key}", f"must be positive, got {value!r}")
        return float(value)

    def integer(
        self, table: Mapping[str, Any], key: str, field_name: str, *, minimum: int = 1
    ) -> int | None:
        if key not in table:
            return None
        value = table[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            what = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
            raise self.fail(f"{field_name}.{key}", f"must be {what}, got {value!r}")
        return value
