"""Full nonlinear sweep of the built-in paper-2020 model, 1000-3500 rpm in 10 rpm steps
(251 points) to steady state, and the speed-up over the reference path (scipy's adaptive RK45
at rtol 1e-6 on the same equations; tighter changes the RMS by nothing but costs more) measured
on the same points (a subset of --reference-points, both paths
from the same start over the same simulated time).

Targets: sweep <= 60 s wall on this 2-core machine; speed-up >= 50x.

Usage: python benchmarks/bench_sweep.py [--reference-points 4]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _report import report

from torsionlab.model.description import load_driveline
from torsionlab.model.equations import compile_equations
from torsionlab.model.simulate import reference_point, stepped_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference-points", type=int, default=4)
    args = parser.parse_args()
    paper = load_driveline("paper-2020")
    equations = compile_equations(paper)
    stepped_sweep(paper, np.array([1500.0]), equations=equations)  # compile (numba cache)
    rpm = np.arange(1000.0, 3500.0 + 5, 10.0)
    start = time.perf_counter()
    sweep = stepped_sweep(paper, rpm, equations=equations)
    sweep_s = time.perf_counter() - start

    subset = np.linspace(1000.0, 3500.0, args.reference_points).round()
    fast = stepped_sweep(paper, subset, equations=equations, max_windows=2, tolerance=1.0)
    reference_s = 0.0
    reference_nfev = 0
    worst = 0.0
    for i, r in enumerate(subset):
        period = 27 * 60 / r
        duration = np.ceil(1.0 / fast.step_s[i]) * fast.step_s[i] + 2 * period
        result, nfev, wall = reference_point(
            paper, r, duration_s=duration, window_s=period, equations=equations, rtol=1e-6
        )
        reference_s += wall
        reference_nfev += nfev
        for k, station in enumerate(fast.stations):
            worst = max(worst, abs(fast.rms[i, k] / result[station] - 1))
    figures = {
        "points": int(rpm.size),
        "sweep_wall_s": round(sweep_s, 2),
        "sweep_rhs_evaluations": sweep.rhs_evaluations,
        "points_settled": int(sweep.settled.sum()),
        "mean_windows": round(float(sweep.windows.mean()), 2),
        "reference_points": int(subset.size),
        "reference_wall_s": round(reference_s, 2),
        "reference_rhs_evaluations": reference_nfev,
        "fast_wall_same_points_s": round(fast.wall_s, 3),
        "speed_up": round(reference_s / fast.wall_s, 1),
        "worst_rms_difference_pct": round(100 * worst, 4),
    }
    report(
        "sweep",
        figures,
        headline=f"sweep: 251 points in {sweep_s:.1f} s, {reference_s / fast.wall_s:.0f}x the "
        f"scipy RK45 path on {subset.size} points (RMS within {100 * worst:.3f} %) "
        "(targets <= 60 s, >= 50x)",
    )


if __name__ == "__main__":
    main()
