"""File helpers shared by the package.

>>> import tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "x")
>>> _ = open(path, "wb").write(b"abc")
>>> sha256_file(path)[:16]
'ba7816bf8f01cfea'
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

from torsionlab.errors import RunFileError, refuse_existing

__all__ = ["sha256_file", "write_text_atomic"]


def sha256_file(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_text_atomic(
    path: str | os.PathLike[str], text: str, *, force: bool = False, encoding: str = "utf-8"
) -> Path:
    """Write a text file atomically: a temporary file beside it, then a rename, so a crash
    never leaves half a file where a good one stood.

    Raises
    ------
    RunFileError
        If ``path`` exists and ``force`` is false, or it cannot be written (naming it and
        the system's reason: ``cannot write the output: Permission denied (out/x.toml)``).
    """
    target = Path(path)
    refuse_existing(target, force=force)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, temporary = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=".tmp", dir=target.parent
        )
    except OSError as exc:
        raise _unwritable(target, exc) from None
    try:
        with os.fdopen(handle, "w", encoding=encoding, newline="\n") as f:
            f.write(text)
        os.replace(temporary, target)
    except BaseException as exc:
        Path(temporary).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise _unwritable(target, exc) from None
        raise
    return target


def _unwritable(target: Path, exc: OSError) -> RunFileError:
    """The error for an output the system refuses, with its reason in plain words."""
    folder = next((p for p in target.parents if p.exists()), None)
    if folder is not None and not folder.is_dir():
        reason = f"{folder} is a file, not a folder"
    else:
        reason = exc.strerror or str(exc)
    return RunFileError(f"cannot write the output: {reason}", where=target)
