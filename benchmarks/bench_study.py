"""The paper's torque-fluctuation study (8 values x 251 speeds) on 1 and 2 Dask workers,
and a 1000-point study for the client's memory.

1. ``examples/study-torque.toml``: the ``paper-2020`` model swept over 1000-3500 rpm every
   10 rpm (251 steady states) at 8 torque fluctuations, 25 ... 200 N m, each a task. Run
   with ``run_study`` on a warmed local cluster of 1 worker and of 2 workers (one thread
   each; the cluster's start reported apart): wall time, speed-up, the client's peak memory
   and its rise during the study; the two study files compared value for value. For
   reference, the same 8 sweeps one after the other in this process with the kernel on
   every core (``stepped_sweep`` as ``simulate`` runs it).
2. A study of a two-inertia chain at ``--points`` points (default 1000) of 5 speeds each,
   and at a tenth of them: the client's memory rise must not grow with the number of points
   (results stream into the file as they finish).

Target: >= 1.8x from 1 to 2 workers on 2 cores.

Usage: python benchmarks/bench_study.py [--points 1000] [--skip-torque]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from importlib import resources
from pathlib import Path

import numpy as np
from _cluster import PeakRss, warm_cluster
from _report import report

from torsionlab.model.simulate import stepped_sweep
from torsionlab.model.study import load_study_spec, plan, variant
from torsionlab.model.studyfile import read_study
from torsionlab.workflows.study import run_study

CHAIN = """
[model]
name = "two-inertia chain"
input = "a"
[[inertia]]
name = "a"
inertia = 0.1
[[inertia]]
name = "b"
inertia = 0.3
[[shaft]]
between = ["a", "b"]
k = 1.0e4
damping_ratio = 0.05
[excitation]
node = "a"
torque_mean = 0.0
torque_amplitude = 5.0
order = 2
"""

SCALE_STUDY = """
[study]
title = "memory of a large study"
model = "chain.toml"
[sweep]
rpm = "1500:1900:100"
[sampling]
method = "random"
samples = {points}
seed = 1
[[parameter]]
name = "k"
target = "shaft[a-b].k"
relative = true
distribution = "uniform"
low = 0.8
high = 1.2
"""


def same_study(a: Path, b: Path) -> bool:
    first, second = read_study(a), read_study(b)
    return all(
        np.array_equal(first.rms[q].values, second.rms[q].values, equal_nan=True)
        for q in first.rms.data_vars
    ) and np.array_equal(
        first.natural_frequencies.values, second.natural_frequencies.values, equal_nan=True
    )


def torque_study(folder: Path) -> dict[str, object]:
    example = resources.files("torsionlab") / "examples" / "study-torque.toml"
    with resources.as_file(example) as path:
        spec = load_study_spec(path)
    figures: dict[str, object] = {"torque_points": spec.points, "speeds": spec.rpm.size}
    for workers in (1, 2):
        out = folder / f"torque-{workers}.h5"
        with warm_cluster(workers) as (client, start_s), PeakRss() as memory:
            started = time.perf_counter()
            result = run_study(spec, out, client=client)
            wall_s = time.perf_counter() - started
        assert result.complete and not result.failed
        figures |= {
            f"workers{workers}_start_s": round(start_s, 2),
            f"workers{workers}_s": round(wall_s, 1),
            f"workers{workers}_client_peak_rss_mb": round(memory.peak_mb),
            f"workers{workers}_client_rss_rise_mb": round(memory.rise_mb, 1),
        }
    figures["speed_up_2_workers"] = round(
        figures["workers1_s"] / figures["workers2_s"],  # type: ignore[operator]
        2,
    )
    figures["files_1_and_2_workers_equal"] = same_study(
        folder / "torque-1.h5", folder / "torque-2.h5"
    )
    parameters = {p.name: (p.targets, p.relative) for p in spec.parameters}
    started = time.perf_counter()
    for _, row in plan(spec).iterrows():
        stepped_sweep(variant(spec.model_text, parameters, dict(row)), spec.rpm)
    figures["serial_parallel_kernel_s"] = round(time.perf_counter() - started, 1)
    return figures


def scale_study(folder: Path, points: int) -> dict[str, object]:
    (folder / "chain.toml").write_text(CHAIN, encoding="utf-8")
    figures: dict[str, object] = {}
    with warm_cluster(2) as (client, _):
        for n in (points // 10, points):
            path = folder / f"scale-{n}.toml"
            path.write_text(SCALE_STUDY.format(points=n), encoding="utf-8")
            with PeakRss() as memory:
                started = time.perf_counter()
                result = run_study(path, folder / f"scale-{n}.h5", client=client)
                wall_s = time.perf_counter() - started
            assert result.complete and not result.failed
            figures |= {
                f"scale{n}_points_s": round(wall_s, 1),
                f"scale{n}_points_per_s": round(n / wall_s, 1),
                f"scale{n}_client_rss_rise_mb": round(memory.rise_mb, 1),
            }
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--skip-torque", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        figures = {} if args.skip_torque else torque_study(folder)
        figures |= scale_study(folder, args.points)
    headline = (
        f"{args.points}-point study: client memory rise "
        f"{figures[f'scale{args.points}_client_rss_rise_mb']} MB "
        f"({figures[f'scale{args.points // 10}_client_rss_rise_mb']} MB at a tenth)"
    )
    if not args.skip_torque:
        headline = (
            f"torque study (8 x 251): {figures['workers1_s']} s on 1 worker, "
            f"{figures['workers2_s']} s on 2 ({figures['speed_up_2_workers']}x; target >= "
            f"1.8x), serial with the kernel on every core {figures['serial_parallel_kernel_s']}"
            f" s; client peak {figures['workers2_client_peak_rss_mb']} MB; " + headline
        )
    report("study", figures, headline=headline)


if __name__ == "__main__":
    main()
