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

from torsionlab.errors import refuse_existing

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
        If ``path`` exists and ``force`` is false.
    """
    target = Path(path)
    refuse_existing(target, force=force)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(
        prefix=f".{target.name}.", suffix=".tmp", dir=target.parent
    )
    try:
        with os.fdopen(handle, "w", encoding=encoding, newline="\n") as f:
            f.write(text)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target
