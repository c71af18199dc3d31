"""Shared by the benchmarks: print figures, compare with the last run, write JSON."""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def report(name: str, figures: dict[str, Any], *, headline: str) -> None:
    """Print ``figures`` and their change since the last run; save them to results/NAME.json."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    previous = json.loads(path.read_text())["figures"] if path.exists() else {}
    width = max(len(k) for k in figures)
    for key, value in figures.items():
        line = (
            f"  {key:<{width}}  {value:.6g}"
            if isinstance(value, float)
            else f"  {key:<{width}}  {value}"
        )
        old = previous.get(key)
        if isinstance(value, int | float) and isinstance(old, int | float) and old:
            line += f"   (last run {old:.6g}, {100 * (value - old) / old:+.1f} %)"
        print(line)
    print(headline)
    record = {
        "benchmark": name,
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "machine": {
            "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
        },
        "figures": figures,
    }
    path.write_text(json.dumps(record, indent=2) + "\n")
    print(f"written to {path}")
