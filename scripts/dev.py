#!/usr/bin/env python3
"""Set-up and checks of torsionlab in one place; needs only Python >= 3.11 with venv and pip.

    python3 scripts/dev.py demo   # create .venv if missing, install, run `torsionlab demo`
    python3 scripts/dev.py test   # the same with dev tools, then lint, type check and tests

The virtual environment lives in ``.venv`` at the repository root (``TORSIONLAB_VENV``
overrides it). Installation is repeated only when ``pyproject.toml`` changed.
Extra arguments after ``test`` go to pytest, after ``demo`` to ``torsionlab demo``.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = Path(os.environ.get("TORSIONLAB_VENV", ROOT / ".venv"))
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PYTHON = BIN / ("python.exe" if os.name == "nt" else "python")
PYTEST_NO_TESTS = 5


def run(*command: str | Path, **kwargs: object) -> int:
    print("+", " ".join(str(c) for c in command), flush=True)
    return subprocess.call([str(c) for c in command], cwd=ROOT, **kwargs)  # type: ignore[arg-type]


def ensure_env(extras: str) -> None:
    """Create the virtual environment and install the package (editable) with ``extras``."""
    if not PYTHON.exists():
        print(f"creating virtual environment {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
        if run(PYTHON, "-m", "pip", "install", "--quiet", "--upgrade", "pip"):
            sys.exit("error: could not upgrade pip in the virtual environment")
    stamp = VENV / f".torsionlab-installed-{extras or 'base'}"
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if stamp.exists() and stamp.read_text() == digest:
        return
    target = f"{ROOT}[{extras}]" if extras else str(ROOT)
    if run(PYTHON, "-m", "pip", "install", "--quiet", "--editable", target):
        sys.exit("error: installing torsionlab failed (see pip's messages above)")
    stamp.write_text(digest)


def mypy_source_root() -> Path:
    """A folder in which ``torsionlab`` links to the repository root, so mypy checks the
    package under its import name (the root is the package; see pyproject.toml)."""
    tag = hashlib.sha256(str(ROOT).encode()).hexdigest()[:12]
    root = Path(tempfile.gettempdir()) / f"torsionlab-mypy-{tag}"
    link = root / "torsionlab"
    root.mkdir(exist_ok=True)
    if not link.exists():
        link.symlink_to(ROOT, target_is_directory=True)
    return root


def test(pytest_args: list[str]) -> int:
    ensure_env("dev")
    if run(PYTHON, "-m", "ruff", "check", "."):
        return 1
    if run(PYTHON, "-m", "ruff", "format", "--check", "."):
        print("error: code is not formatted; run: .venv/bin/ruff format .", file=sys.stderr)
        return 1
    env = {**os.environ, "MYPYPATH": str(mypy_source_root())}
    if run(PYTHON, "-m", "mypy", "-p", "torsionlab", env=env):
        return 1
    code = run(PYTHON, "-m", "pytest", *pytest_args)
    if code == PYTEST_NO_TESTS:
        print("error: pytest collected no tests; that is a failure here", file=sys.stderr)
        return 1
    return code


def demo(demo_args: list[str]) -> int:
    ensure_env("")
    args = demo_args or ["--out", "demo-output", "--force"]
    return run(BIN / "torsionlab", "demo", *args)


def main() -> int:
    if sys.version_info < (3, 11):  # noqa: UP036 - this script must explain itself on old Pythons
        print(f"error: torsionlab needs Python >= 3.11, this is {sys.version.split()[0]}")
        return 2
    commands = {"test": test, "demo": demo}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        print(__doc__)
        return 2
    return commands[sys.argv[1]](sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
