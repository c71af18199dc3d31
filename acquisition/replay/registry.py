"""Registries by file suffix: the reader or writer of each kind of file, plug-ins included.

A registry maps a lower-case suffix (``".mf4"``) to an entry: an object, or its
``"module:name"`` imported when that suffix is first asked for, so a format's
optional package is needed only when a file of that kind is read or written.
Other packages add entries in the registry's entry-point group, each named by the
suffix without its dot (``xyz = "mypkg.xyz:XyzFile"``); they are looked up the
first time a suffix is asked for that no entry has (or the suffixes are listed),
and an entry registered in code or built in wins over a plug-in of the same suffix.

Examples
--------
>>> registry = SuffixRegistry("example.group", {".txt": "builtins:open"})
>>> registry.get(".TXT") is open
True
>>> registry.register(".dat", len)
>>> registry.suffixes()
['.dat', '.txt']
>>> registry.get(".xyz") is None
True
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from importlib.metadata import entry_points
from typing import Generic, TypeVar, cast

__all__ = ["SuffixRegistry"]

_T = TypeVar("_T")


class SuffixRegistry(Generic[_T]):
    """Entries by file suffix, with plug-ins from an entry-point group.

    Parameters
    ----------
    group : str
        The entry-point group plug-ins register in (``"torsionlab.replay"``).
    builtins : mapping of str to object or str
        The built-in entries by suffix, an entry given as ``"module:name"`` being
        imported when first asked for.
    """

    def __init__(self, group: str, builtins: Mapping[str, _T | str]) -> None:
        self.group = group
        self._entries: dict[str, _T | str] = {}
        self._plugins_loaded = False
        for suffix, entry in builtins.items():
            self.register(suffix, entry)

    def register(self, suffix: str, entry: _T | str) -> None:
        """Register the entry of a suffix (``".xyz"``), replacing any it had.

        Raises
        ------
        ValueError
            If ``suffix`` is not a dot followed by a name.
        """
        if not suffix.startswith(".") or len(suffix) < 2:
            raise ValueError(f"{suffix=} must be an extension such as '.xyz'")
        self._entries[suffix.lower()] = entry

    def unregister(self, suffix: str) -> None:
        """Remove the entry of a suffix (nothing when it has none)."""
        self._entries.pop(suffix.lower(), None)

    def get(self, suffix: str) -> _T | None:
        """The entry of a suffix (any case), imported if given by name; None when there is
        none, plug-ins included.

        Raises
        ------
        ImportError
            If the entry's module, or a package it needs, cannot be imported.
        """
        suffix = suffix.lower()
        if suffix not in self._entries:
            self._load_plugins()
        entry = self._entries.get(suffix)
        if isinstance(entry, str):
            module, _, name = entry.partition(":")
            entry = cast(_T, getattr(importlib.import_module(module), name))
            self._entries[suffix] = entry
        return entry

    def suffixes(self) -> list[str]:
        """Every registered suffix, plug-ins included, sorted (as error messages list them)."""
        self._load_plugins()
        return sorted(self._entries)

    def _load_plugins(self) -> None:
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for point in entry_points(group=self.group):
            name = point.name.lower().lstrip(".")
            if name:
                self._entries.setdefault(f".{name}", point.value)
