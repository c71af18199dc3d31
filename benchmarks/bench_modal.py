"""Modal analysis of the built-in paper-2020 model: wall time of load + assemble + modes +
Campbell crossings (median of 20), and of the whole `torsionlab modal --json` command in a fresh
process (interpreter start and imports included). Target: < 1 s.

Usage: python benchmarks/bench_modal.py
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from _report import report

from torsionlab.model.description import load_driveline
from torsionlab.model.modal import campbell, modes


def main() -> None:
    times = []
    for _ in range(20):
        start = time.perf_counter()
        driveline = load_driveline("paper-2020")
        found = modes(driveline)
        campbell(driveline, found)
        times.append(time.perf_counter() - start)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "torsionlab.cli", "modal", "--json"],
        check=True,
        capture_output=True,
    )
    command_s = time.perf_counter() - start
    figures = {
        "modes": len(found),
        "modal_ms_median": round(1e3 * statistics.median(times), 2),
        "command_s": round(command_s, 2),
    }
    report(
        "modal",
        figures,
        headline=f"modal: {figures['modal_ms_median']} ms analysis, {command_s:.2f} s command "
        "(target < 1 s)",
    )


if __name__ == "__main__":
    main()
