"""The exception tree of torsionlab.

Every error raised on purpose by torsionlab derives from :class:`TorsionlabError`.
Each carries a message (what is wrong) and, where known, ``where``: the file,
sensor or field it concerns. ``str(error)`` reads ``"<what> (<where>)"``, which is
the line the command line prints after ``error:``.

The subclasses also derive from the builtin that fits, so callers that catch
``ValueError`` or ``OSError`` keep working.

Examples
--------
>>> from torsionlab.errors import RunFileError
>>> err = RunFileError("not an HDF5 file", where="notes.txt")
>>> str(err)
'not an HDF5 file (notes.txt)'
>>> isinstance(err, OSError)
True
"""

from __future__ import annotations

import os

__all__ = [
    "ConfigError",
    "ModelError",
    "ProcessingError",
    "RunFileError",
    "SourceError",
    "TorsionlabError",
    "refuse_existing",
]


class TorsionlabError(Exception):
    """Base of every error torsionlab raises on purpose.

    Parameters
    ----------
    message : str
        What is wrong, in one line.
    where : str or os.PathLike, optional
        The file, sensor or field concerned.
    """

    def __init__(self, message: str, *, where: str | os.PathLike[str] | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.where = None if where is None else os.fspath(where)

    def __str__(self) -> str:
        return self.message if self.where is None else f"{self.message} ({self.where})"


class ConfigError(TorsionlabError, ValueError):
    """A bench configuration or model description is invalid."""


class SourceError(TorsionlabError, OSError):
    """A data source (device, bus, replay file) cannot deliver data."""


class RunFileError(TorsionlabError, OSError):
    """A run or results file is missing, unreadable, foreign or of an unsupported version."""


class ProcessingError(TorsionlabError, ValueError):
    """A signal cannot be processed as asked (too short, unresolved, inconsistent)."""


class ModelError(TorsionlabError, ValueError):
    """A driveline model cannot be assembled or solved."""


def refuse_existing(path: str | os.PathLike[str], *, force: bool) -> None:
    """Raise RunFileError if an output ``path`` exists and ``force`` is false.

    The one check behind every "never overwrite without --force".
    """
    if not force and os.path.exists(path):
        raise RunFileError("output exists; use --force to overwrite it", where=path)
