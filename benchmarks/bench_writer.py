"""Append throughput of the run writer: 8 sampled channels at 51.2 kHz, blocks of 0.1 s.

Real time for this load is 8 x 51,200 = 409,600 samples/s; the target of the
foundation issue is >= 50x real time with compression on. Data are float32
accelerometer-like signals (harmonics plus noise, 24-bit ADC resolution),
generated before the clock starts; the time covers creating the file,
appending every block, the periodic flushes (every 1 s of wall time, the
default) and the final close, so it is what a recorder pays.

Usage: python benchmarks/bench_writer.py [--seconds 120] [--level 1]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import report

from torsionlab.acquisition.channels import SampledChannel
from torsionlab.acquisition.runfile.writer import RunWriter

FS = 51_200.0
CHANNELS = 8
BLOCK = 5_120  # 0.1 s
REAL_TIME = CHANNELS * FS


def signals(n_patterns: int = 10) -> list[list[np.ndarray]]:
    """Per channel, a few distinct 0.1 s blocks of realistic data, cycled during the run."""
    rng = np.random.default_rng(1)
    t = np.arange(BLOCK * n_patterns) / FS
    out = []
    for c in range(CHANNELS):
        x = sum(np.sin(2 * np.pi * (40 + 13 * c) * k * t + k) / k for k in range(1, 6))
        x = x + 0.02 * rng.standard_normal(t.size)
        x = np.round(x * 2**21) / 2**21  # 24-bit ADC over +-4 units
        out.append(np.split(x.astype(np.float32), n_patterns))
    return out


def record(
    path: Path,
    specs: list[SampledChannel],
    data: list[list[np.ndarray]],
    n_blocks: int,
    level: int | None,
) -> float:
    """Record ``n_blocks`` blocks per channel; return the wall time in s."""
    start = time.perf_counter()
    writer = RunWriter(path, specs, compression_level=level)
    for b in range(n_blocks):
        t0 = b * BLOCK / FS
        for c in range(CHANNELS):
            writer.append_samples(f"acc{c}", t0, data[c][b % len(data[c])])
    writer.close()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="run time to record, s")
    parser.add_argument("--level", type=int, default=1, help="deflate level (0: no compression)")
    parser.add_argument("--repeat", type=int, default=5, help="recordings; the median counts")
    args = parser.parse_args()
    data = signals()
    specs = [
        SampledChannel(name=f"acc{c}", fs=FS, unit="m/s^2", quantity="acceleration")
        for c in range(CHANNELS)
    ]
    n_blocks = int(args.seconds * 10)
    times = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            path = Path(tmp) / f"bench{k}.h5"
            times.append(record(path, specs, data, n_blocks, args.level or None))
            size = path.stat().st_size
            path.unlink()
    samples = n_blocks * BLOCK * CHANNELS
    elapsed = float(np.median(times))
    rate = samples / elapsed
    figures = {
        "run_time_s": args.seconds,
        "compression_level": args.level,
        "repeats": args.repeat,
        "wall_time_median_s": round(elapsed, 3),
        "wall_time_min_s": round(min(times), 3),
        "wall_time_max_s": round(max(times), 3),
        "samples_per_s": round(rate),
        "real_time_ratio": round(rate / REAL_TIME, 1),
        "real_time_ratio_worst": round(samples / max(times) / REAL_TIME, 1),
        "file_mb": round(size / 1e6, 1),
        "compression_ratio": round(size / (samples * 4), 3),
    }
    name = "writer_throughput" if args.level == 1 else f"writer_throughput_level{args.level}"
    report(
        name,
        figures,
        headline=f"writer: {rate / 1e6:.1f} M samples/s = {rate / REAL_TIME:.0f}x real time "
        f"(median of {args.repeat}; worst {samples / max(times) / REAL_TIME:.0f}x; target >= 50x)",
    )


if __name__ == "__main__":
    main()
