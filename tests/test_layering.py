"""The rooms of the package import one way only (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from support.paths import REPO

#: What each room may not import (prefixes of module names inside torsionlab).
FORBIDDEN = {
    "acquisition": ("processing", "model", "reports", "workflows", "cli"),
    "processing": ("model", "reports", "workflows", "cli"),
    # the model writes the same results classes but never runs the processing engine
    "model": (
        "reports",
        "workflows",
        "cli",
        "processing.runprocess",
        "processing.streams",
        "processing.plan",
    ),
    "reports": ("workflows", "cli"),
    "workflows": ("cli",),
    "notebook": ("cli",),
    # a root helper: the Dask client and its task loop know no room's work
    "cluster": ("acquisition", "processing", "model", "reports", "workflows", "cli"),
}


def _sources(room: str) -> list[Path]:
    path = REPO / room
    return (
        [path.with_suffix(".py")]
        if path.with_suffix(".py").exists()
        else sorted(path.rglob("*.py"))
    )


def _imports(source: Path) -> set[str]:
    """Every torsionlab module a source file imports, without the ``torsionlab.`` prefix."""
    found = set()
    for node in ast.walk(ast.parse(source.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found |= {n.removeprefix("torsionlab.") for n in names if n.startswith("torsionlab.")}
    return found


@pytest.mark.parametrize("room", sorted(FORBIDDEN))
def test_a_room_imports_nothing_above_it(room):
    sources = _sources(room)
    assert sources, f"no sources for {room}"
    wrong = [
        f"{source.relative_to(REPO)} imports torsionlab.{name}"
        for source in sources
        for name in sorted(_imports(source))
        if any(name == bad or name.startswith(bad + ".") for bad in FORBIDDEN[room])
    ]
    assert not wrong, "\n".join(wrong)


def test_the_check_sees_both_forms_of_import(tmp_path):
    """The parser finds imports in both forms, nested in functions too (so the rule can fail)."""
    source = tmp_path / "m.py"
    source.write_text(
        "import numpy\nimport torsionlab.model.modal\n"
        "def f():\n    from torsionlab.processing import results\n"
    )
    assert _imports(source) == {"model.modal", "processing", "processing.results"}
