"""Paths of the checkout that tests read (tests import it)."""

from __future__ import annotations

from pathlib import Path

#: The repository root (the package ``torsionlab``).
REPO = Path(__file__).resolve().parents[2]
#: Example bench configurations and the virtual bench's signal database.
EXAMPLES = REPO / "examples"
#: The virtual bench's CAN database.
DBC = EXAMPLES / "virtual-bench.dbc"
