"""A campaign of 8 runs processed on a local Dask cluster of 1 and of 2 workers.

The runs are the paper's bench recorded from the virtual bench at 8 torque fluctuations
(25 ... 200 N m, as fast as it computes; not timed). Then, each on a fresh output folder:

- serial: ``process_run`` + ``write_results`` for each run in this process (the processing's
  own thread pool on every core), the reference of the results;
- ``process_campaign`` on a warmed local cluster of 1 worker and of 2 workers (one thread
  each), ``--repeats`` times on fresh folders: the median and the worst wall time from the
  first task to the summary tables (the cluster's start is reported apart), the client's
  peak memory and its rise during the last campaign;
- the campaign again on the same folder: every run skipped (the resume check's cost).

Every campaign's results are compared with the serial ones, dataset for dataset.
Target: >= 1.8x from 1 to 2 workers on 2 cores.

Usage: python benchmarks/bench_campaign.py [--runs 8] [--repeats 3]
"""

from __future__ import annotations

import argparse
import re
import tempfile
import time
from importlib import resources
from pathlib import Path

import h5py
import numpy as np
from _cluster import PeakRss, warm_cluster
from _report import report

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import load_bench_config, parse_bench_config
from torsionlab.processing.results import write_results
from torsionlab.processing.runprocess import process_run
from torsionlab.workflows.campaign import process_campaign

#: Root attributes that differ between two writings of the same results.
WRITTEN_AT = {"created_utc"}


def record_runs(folder: Path, count: int) -> list[Path]:
    """``count`` runs of the paper's bench at torque fluctuations from 25 to 200 N m."""
    bench = resources.files("torsionlab") / "examples" / "paper-2020-bench.toml"
    with resources.as_file(bench) as path:
        text = load_bench_config(path).text
        runs = []
        for k, torque in enumerate(np.linspace(25.0, 200.0, count)):
            edited = re.sub(r"(?m)^realtime = .*$", "realtime = false", text, count=1)
            edited = re.sub(
                r"(?m)^torque_amplitude = .*$", f"torque_amplitude = {torque:g}", edited, count=1
            )
            edited = edited.replace("[run]", f'[run]\ntags = ["torque={torque:g}Nm"]', 1)
            config = parse_bench_config(edited, path=path)
            run, _ = acquire(config, folder / f"run{k}-{torque:g}Nm.h5")
            runs.append(run)
    return runs


def datasets(path: Path) -> dict[str, object]:
    found: dict[str, object] = {}

    def visit(name: str, item: object) -> None:
        if isinstance(item, h5py.Dataset):
            found[name] = item[()]

    with h5py.File(path, "r") as f:
        found |= {f"@{k}": v for k, v in f.attrs.items() if k not in WRITTEN_AT}
        f.visititems(visit)
    return found


def same_results(a: Path, b: Path) -> bool:
    first, second = datasets(a), datasets(b)
    if first.keys() != second.keys():
        return False
    for key, value in first.items():
        other = second[key]
        if isinstance(value, np.ndarray):
            if not np.array_equal(value, other, equal_nan=value.dtype.kind == "f"):
                return False
        elif key != "@source_file" and value != other:
            return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        runs = record_runs(folder / "runs", args.runs)
        run_mb = sum(r.stat().st_size for r in runs) / 1e6
        serial_dir = folder / "serial"
        serial_dir.mkdir()
        started = time.perf_counter()
        for run in runs:
            write_results(process_run(run), serial_dir / f"{run.stem}.h5")
        serial_s = time.perf_counter() - started

        figures: dict[str, object] = {
            "runs": args.runs,
            "run_files_mb": round(run_mb),
            "serial_s": round(serial_s, 2),
        }
        for workers in (1, 2):
            with warm_cluster(workers) as (client, start_s):
                walls = []
                for repeat in range(args.repeats):
                    out = folder / f"campaign-{workers}-{repeat}"
                    with PeakRss() as memory:
                        started = time.perf_counter()
                        result = process_campaign(runs, out, client=client)
                        walls.append(time.perf_counter() - started)
                wall_s = float(np.median(walls))
                resumed_at = time.perf_counter()
                again = process_campaign(runs, out, client=client)
                resume_s = time.perf_counter() - resumed_at
            assert not result.failed, [r.line() for r in result.failed]
            assert again.count("skipped") == args.runs
            equal = all(
                same_results(serial_dir / f"{r.stem}.h5", out / f"{r.stem}.h5") for r in runs
            )
            figures |= {
                f"workers{workers}_start_s": round(start_s, 2),
                f"workers{workers}_s": round(wall_s, 2),
                f"workers{workers}_worst_s": round(max(walls), 2),
                f"workers{workers}_client_peak_rss_mb": round(memory.peak_mb),
                f"workers{workers}_client_rss_rise_mb": round(memory.rise_mb, 1),
                f"workers{workers}_resume_all_skipped_s": round(resume_s, 2),
                f"workers{workers}_equal_to_serial": equal,
            }
        speed_up = figures["workers1_s"] / figures["workers2_s"]  # type: ignore[operator]
        figures["speed_up_2_workers"] = round(speed_up, 2)
    report(
        f"campaign_{args.runs}runs",
        figures,
        headline=f"campaign of {args.runs} runs: {figures['workers1_s']} s on 1 worker, "
        f"{figures['workers2_s']} s on 2 ({speed_up:.2f}x; target >= 1.8x), serial "
        f"{serial_s:.1f} s; client peak {figures['workers2_client_peak_rss_mb']} MB",
    )


if __name__ == "__main__":
    main()
