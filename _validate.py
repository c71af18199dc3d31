"""Argument checks shared by the whole package.

Each check raises ``ValueError`` naming the argument and its value, in the form
``"ppr=0 must be a positive integer"``, and returns the value converted to the
type the caller works with.
"""

from __future__ import annotations

import math
import numbers
import re

_NAME_PATTERN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")


def positive_int(name: str, value: object) -> int:
    """Return ``value`` as ``int`` if it is an integer > 0, else raise ``ValueError``.

    Examples
    --------
    >>> positive_int("ppr", 60)
    60
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
        raise ValueError(f"{name}={value!r} must be a positive integer")
    return int(value)


def nonnegative_int(name: str, value: object) -> int:
    """Return ``value`` as ``int`` if it is an integer >= 0, else raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise ValueError(f"{name}={value!r} must be a non-negative integer")
    return int(value)


def positive_finite(name: str, value: object) -> float:
    """Return ``value`` as ``float`` if it is a finite number > 0, else raise ``ValueError``.

    Examples
    --------
    >>> positive_finite("fs", 51200)
    51200.0
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}={value!r} must be a positive finite number")
    as_float = float(value)
    if not math.isfinite(as_float) or as_float <= 0:
        raise ValueError(f"{name}={value!r} must be a positive finite number")
    return as_float


def finite(name: str, value: object) -> float:
    """Return ``value`` as ``float`` if it is a finite number, else raise ``ValueError``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name}={value!r} must be a finite number")
    as_float = float(value)
    if not math.isfinite(as_float):
        raise ValueError(f"{name}={value!r} must be a finite number")
    return as_float


def identifier(name: str, value: object) -> str:
    """Return ``value`` if it is a valid channel, bus or signal name, else raise ``ValueError``.

    Valid names are non-empty, start with a letter, digit or underscore and
    contain only letters, digits, ``_``, ``.`` and ``-`` (so they are safe as
    HDF5 group names and in file names).

    Examples
    --------
    >>> identifier("name", "EEC1.EngineSpeed")
    'EEC1.EngineSpeed'
    """
    if not isinstance(value, str) or not _NAME_PATTERN.fullmatch(value):
        raise ValueError(
            f"{name}={value!r} must be a non-empty name of letters, digits, '_', '.' or '-'"
        )
    return value


def one_of(name: str, value: object, choices: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``choices``, else raise ``ValueError``."""
    if value not in choices:
        raise ValueError(f"{name}={value!r} must be one of {', '.join(choices)}")
    return str(value)
