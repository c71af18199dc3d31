"""Full processing of a long run: two encoders and four accelerometers at 51.2 kHz.

The run is recorded first from the virtual bench, as fast as it computes (not
timed), in a separate process. Then, each in a fresh process so that peak memory
is its own: `process_run` + `write_results` (timed), and a bare pass that only
reads the same channels from the file and computes one FFT over each. Reports
throughput as a multiple of real time, the ratio to the bare pass, and peak RSS.
Targets: >= 100x real time, <= 5x the bare pass, peak memory < 1 GB and not
growing with run length (compare --minutes 10 and 60).

Usage: python benchmarks/bench_process.py [--minutes 10]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import report

CONFIG = """
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
duration = {seconds}
realtime = false
[[sensor]]
name = "enc_input"
kind = "encoder"
station = "input"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
[[sensor]]
name = "enc_output"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
"""
ACCELEROMETERS = "".join(
    f'[[sensor]]\nname = "acc{i}"\nkind = "accelerometer"\nstation = "out"\nfs = 51200.0\n'
    'live = { source = "bench" }\n'
    for i in range(4)
)

RECORD = """
import sys
from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
acquire(parse_bench_config(open(sys.argv[1]).read(), path=sys.argv[1]), sys.argv[2])
"""

PROCESS = """
import json, resource, sys, time
from torsionlab.processing.results import write_results
from torsionlab.processing.runprocess import process_run
start = time.perf_counter()
write_results(process_run(sys.argv[1]), sys.argv[2])
print(json.dumps({"s": time.perf_counter() - start,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""

BARE = """
import json, resource, sys, time
import numpy as np
from torsionlab.acquisition.runfile.reader import open_run
start = time.perf_counter()
with open_run(sys.argv[1]) as run:
    for reader in run.sampled.values():
        np.fft.rfft(reader.read().samples)
    for reader in run.encoders.values():
        np.fft.rfft(np.diff(reader.read()))
print(json.dumps({"s": time.perf_counter() - start,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run_python(code: str, *args: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", code, *args], check=True, capture_output=True, text=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1]) if out.stdout.strip() else {}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0)
    args = parser.parse_args()
    seconds = args.minutes * 60
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        config = folder / "bench.toml"
        config.write_text(CONFIG.format(seconds=seconds) + ACCELEROMETERS)
        run = folder / "run.h5"
        start = time.perf_counter()
        run_python(RECORD, str(config), str(run))
        record_s = time.perf_counter() - start
        processed = run_python(PROCESS, str(run), str(folder / "results.h5"))
        bare = run_python(BARE, str(run))
        size = run.stat().st_size
    figures = {
        "run_minutes": args.minutes,
        "record_s": round(record_s, 1),
        "run_file_mb": round(size / 1e6),
        "process_s": round(processed["s"], 2),
        "real_time_ratio": round(seconds / processed["s"], 1),
        "bare_pass_s": round(bare["s"], 2),
        "ratio_to_bare": round(processed["s"] / bare["s"], 2),
        "process_peak_rss_mb": round(processed["rss_mb"]),
        "bare_peak_rss_mb": round(bare["rss_mb"]),
    }
    report(
        f"process_{args.minutes:g}min",
        figures,
        headline=f"process: {seconds / processed['s']:.0f}x real time, "
        f"{processed['s'] / bare['s']:.2f}x the bare read + FFT pass, "
        f"peak RSS {processed['rss_mb']:.0f} MB "
        "(targets >= 100x, <= 5x, < 1 GB)",
    )


if __name__ == "__main__":
    main()
