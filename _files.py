"""Output files: written atomically, never over an existing file without ``force``.

Every file torsionlab writes (run files excepted: the recorder's crash-safe ``.partial.h5``
has its own rename) goes through :func:`atomic_output`: the content is written to a hidden
temporary file beside the target, given the mode a plain ``open`` would give it (``0o666``
less the umask, so a colleague can read a report), then renamed onto the target. A crash
or an error leaves the old file (or none) and no temporary file.

Examples
--------
>>> import os, tempfile
>>> folder = tempfile.mkdtemp()
>>> path = write_text_atomic(os.path.join(folder, "notes.txt"), "abc")
>>> path.read_text()
'abc'
>>> sha256_file(path)[:16]
'ba7816bf8f01cfea'
>>> sorted(os.listdir(folder))
['notes.txt']
"""

from __future__ import annotations

import glob
import hashlib
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: outputs are not locked (docs/architecture.md)
    fcntl = None  # type: ignore[assignment]

from torsionlab.errors import RunFileError, TorsionlabError, refuse_existing

__all__ = [
    "atomic_folder",
    "atomic_output",
    "check_output",
    "check_output_folder",
    "claim_output",
    "command_scope",
    "output_lock",
    "sha256_file",
    "umask",
    "write_text_atomic",
]


def sha256_file(path: str | os.PathLike[str]) -> str:
    """SHA-256 of a file's bytes (hex), read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def umask() -> int:
    """The process's file-creation mask (e.g. ``0o022``), read without changing it where
    the system allows (Linux ``/proc``), else by setting and restoring it."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def check_output(path: str | os.PathLike[str], *, force: bool) -> Path:
    """The checks before an output is written, as a path.

    Raises
    ------
    RunFileError
        If ``path`` exists and ``force`` is false, or it exists and is not a regular file
        (a folder, a device such as ``/dev/null``, a pipe): those are never replaced.
    """
    target = Path(path)
    if target.exists() and not stat.S_ISREG(target.stat().st_mode):
        what = "a folder" if target.is_dir() else "not a regular file"
        raise RunFileError(f"the output is {what}; give a file name", where=target)
    refuse_existing(target, force=force)
    return target


#: Locks this process holds: lock file -> (descriptor, depth), so that a command that claims
#: its output and then writes it through atomic_output takes the lock once.
_HELD: dict[Path, tuple[int, int]] = {}
#: The scopes of the commands running (see command_scope); claims last until theirs ends.
_SCOPES: list[ExitStack] = []


def _lock_path(target: Path) -> Path:
    return target.with_name(f".{target.name}.lock")


@contextmanager
def output_lock(path: str | os.PathLike[str]) -> Iterator[None]:
    """Hold an exclusive lock on an output while it is made: a second process (torsionlab or
    a notebook) making the same output fails at once instead of silently replacing the first
    one's result. The lock is ``.<name>.lock`` beside the output (``flock``; removed when
    released); re-entrant within a process.

    Raises
    ------
    RunFileError
        If another process holds the lock (naming the output).
    """
    target = Path(path).absolute()
    lock = _lock_path(target)
    if fcntl is None:
        yield
        return
    if lock in _HELD:
        fd, depth = _HELD[lock]
        _HELD[lock] = (fd, depth + 1)
        try:
            yield
        finally:
            fd, depth = _HELD[lock]
            _HELD[lock] = (fd, depth - 1)
        return
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = _acquire(lock, target)
    except OSError as exc:
        if isinstance(exc, TorsionlabError):
            raise
        raise _unwritable(target, exc) from None
    _HELD[lock] = (fd, 1)
    try:
        yield
    finally:
        del _HELD[lock]
        lock.unlink(missing_ok=True)
        os.close(fd)


def _acquire(lock: Path, target: Path) -> int:
    """An open descriptor of ``lock`` holding its exclusive flock (the file at the path, not
    one a releasing process has just unlinked)."""
    assert fcntl is not None
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RunFileError(
                "another process is writing this output; wait for it or choose another name",
                where=target,
            ) from None
        try:
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # locked a file its holder has just removed: try again


@contextmanager
def command_scope() -> Iterator[None]:
    """The lifetime of one command: outputs claimed within it stay locked until it ends."""
    with ExitStack() as stack:
        _SCOPES.append(stack)
        try:
            yield
        finally:
            _SCOPES.pop()


def claim_output(path: str | os.PathLike[str], *, force: bool) -> Path:
    """Check an output before the work (:func:`check_output`) and, within a
    :func:`command_scope`, lock it until the command ends: a concurrent command making the
    same output is refused before it does its work."""
    target = check_output(path, force=force)
    if _SCOPES:
        _SCOPES[-1].enter_context(output_lock(target))
    return target


@contextmanager
def atomic_output(path: str | os.PathLike[str], *, force: bool = False) -> Iterator[Path]:
    """Reserve a temporary file beside ``path``, yield its path to be written, then rename
    it onto ``path``; on any error the temporary file is removed and ``path`` untouched.

    The temporary name ends with the target's suffixes (``.x.asc.gz.k3j2.tmp.asc.gz``), so
    writers that choose the format by extension (python-can, asammdf) choose the right one.

    Parameters
    ----------
    path
        The output file.
    force
        Replace an existing file.

    Raises
    ------
    RunFileError
        As :func:`check_output`, or if the place cannot be written (naming the file and the
        system's reason: ``cannot write the output: Permission denied (out/x.h5)``).

    Examples
    --------
    >>> import os, tempfile
    >>> target = os.path.join(tempfile.mkdtemp(), "table.csv")
    >>> with atomic_output(target) as temporary:
    ...     _ = temporary.write_text("rpm,rms\\n")
    >>> open(target).read()
    'rpm,rms\\n'
    """
    target = check_output(path, force=force)
    with output_lock(target):
        yield from _replace_atomically(target)


def _replace_atomically(target: Path) -> Iterator[Path]:
    """The body of :func:`atomic_output`, with its output locked."""
    _remove_stale(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(
            prefix=f".{target.name}.",
            suffix=".tmp" + "".join(target.suffixes[-2:]),
            dir=target.parent,
        )
        os.close(handle)
    except OSError as exc:
        raise _unwritable(target, exc) from None
    temporary = Path(name)
    try:
        yield temporary
        os.chmod(temporary, 0o666 & ~umask())
        os.replace(temporary, target)
    except BaseException as exc:
        temporary.unlink(missing_ok=True)
        if isinstance(exc, OSError) and not isinstance(exc, TorsionlabError):
            raise _unwritable(target, exc) from None
        raise


def _remove_stale(target: Path) -> None:
    """Temporaries of ``target`` that a killed process left (its lock is ours now, so no
    living process is writing them)."""
    if target.parent.is_dir():
        for stale in target.parent.glob(f".{glob.escape(target.name)}.????????.tmp*"):
            if stale.is_dir():
                shutil.rmtree(stale, ignore_errors=True)
            else:
                stale.unlink(missing_ok=True)


def check_output_folder(path: str | os.PathLike[str], *, force: bool) -> Path:
    """The checks before an output folder is written, as a path: refused if it is a file, or
    a folder that is not empty (unless ``force``)."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise RunFileError("the output folder is a file", where=target)
    if target.is_dir() and any(target.iterdir()) and not force:
        raise RunFileError("output folder exists; use --force to replace it", where=target)
    return target


@contextmanager
def atomic_folder(path: str | os.PathLike[str], *, force: bool = False) -> Iterator[Path]:
    """Reserve a temporary folder beside ``path``, yield it to be filled, then rename it onto
    ``path``: the folder appears whole or not at all, and an error removes what was written.

    A folder that exists and is not empty is refused unless ``force``; with ``force`` it is
    replaced whole once the new one is complete.

    Raises
    ------
    RunFileError
        If ``path`` is a file, a non-empty folder (without ``force``), or cannot be written.

    Examples
    --------
    >>> import os, tempfile
    >>> target = os.path.join(tempfile.mkdtemp(), "figures")
    >>> with atomic_folder(target) as folder:
    ...     _ = (folder / "a.svg").write_text("<svg/>")
    >>> os.listdir(target)
    ['a.svg']
    """
    target = check_output_folder(path, force=force)
    with output_lock(target):
        _remove_stale(target)
        yield from _swap_folder(target)


def _swap_folder(target: Path) -> Iterator[Path]:
    """The body of :func:`atomic_folder`, with its output locked."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        temporary = Path(
            tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
        )
    except OSError as exc:
        raise _unwritable(target, exc) from None
    old = None
    try:
        yield temporary
        os.chmod(temporary, 0o777 & ~umask())
        if target.exists():
            old = target.with_name(f"{temporary.name}.old")
            os.replace(target, old)
        os.replace(temporary, target)
    except BaseException as exc:
        shutil.rmtree(temporary, ignore_errors=True)
        if old is not None and not target.exists():
            os.replace(old, target)  # the earlier folder back
            old = None
        if isinstance(exc, OSError) and not isinstance(exc, TorsionlabError):
            raise _unwritable(target, exc) from None
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def write_text_atomic(
    path: str | os.PathLike[str], text: str, *, force: bool = False, encoding: str = "utf-8"
) -> Path:
    """Write a text file through :func:`atomic_output` (``\\n`` line ends); its path."""
    with (
        atomic_output(path, force=force) as temporary,
        open(temporary, "w", encoding=encoding, newline="\n") as f,
    ):
        f.write(text)
    return Path(path)


def _unwritable(target: Path, exc: OSError) -> RunFileError:
    """The error for an output the system refuses, with its reason in plain words."""
    folder = next((p for p in target.parents if p.exists()), None)
    if folder is not None and not folder.is_dir():
        reason = f"{folder} is a file, not a folder"
    else:
        reason = exc.strerror or str(exc)
    return RunFileError(f"cannot write the output: {reason}", where=target)
