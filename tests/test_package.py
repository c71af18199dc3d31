"""Packaging: one import package named torsionlab; runnable docstring examples."""

from __future__ import annotations

import doctest
import importlib
import pkgutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import torsionlab

from support.paths import REPO

MODULES = sorted(m.name for m in pkgutil.walk_packages(torsionlab.__path__, "torsionlab."))


def test_every_stage_is_a_subpackage():
    for stage in ("acquisition", "processing", "model", "reports"):
        assert f"torsionlab.{stage}" in MODULES
    assert "torsionlab.cli" in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_wheel_installs_nothing_but_torsionlab(tmp_path):
    """The root is the package: the wheel must not put generic names in site-packages."""
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--quiet",
            "-w",
            str(tmp_path),
            str(REPO),
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("torsionlab-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names}
    assert top == {"torsionlab", f"{wheel.name.split('-')[0]}-{wheel.name.split('-')[1]}.dist-info"}
    # every module of the source tree ships (a sub-package missing from pyproject's list would not)
    for name in MODULES:
        module = importlib.import_module(name)
        relative = Path(module.__file__).resolve().relative_to(REPO)
        assert f"torsionlab/{relative.as_posix()}" in names, f"{name} is not in the wheel"
    for data in (
        "torsionlab/examples/paper-2020-bench.toml",  # the demo's bench ships as package data
        "torsionlab/examples/virtual-bench.dbc",
    ):
        assert data in names
    assert not any(
        n.startswith(("torsionlab/tests/", "torsionlab/benchmarks/", "torsionlab/scripts/"))
        for n in names
    )
