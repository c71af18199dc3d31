"""Reading replay files in pieces: a headerless two-column TSV (the form of a run-up exported
by another rig), a stereo 24-bit WAV and a MAT v7.3 matrix, each at two lengths; samples/s
and peak RSS of reading one channel through, each in its own process. Target: memory flat in
file length (the larger file's peak within 10 % of the smaller's), text >= 1 M rows/s.

Usage: python benchmarks/bench_replay_read.py [--rows 2000000]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _report import report

_CHILD = """
import json, resource, sys, time
from torsionlab.acquisition.replay import open_replay
path, name, column = sys.argv[1], sys.argv[2], int(sys.argv[3])
start = time.perf_counter()
file = open_replay(path)
n = sum(p.samples.size for p in file.read_channel(name, sensor="bench", column=column, fs=1302.0))
elapsed = time.perf_counter() - start
print(json.dumps({"samples": n, "s": elapsed,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _write_tsv(path: Path, rows: int) -> None:
    with path.open("w") as f:
        for start in range(0, rows, 1 << 18):
            k = np.arange(start, min(rows, start + (1 << 18)))
            block = np.column_stack([np.sin(k * 0.01) * 0.02, np.sin(k * 0.0483)])
            np.savetxt(f, block, delimiter="\t", fmt="%.10g")


def _write_wav24(path: Path, frames: int) -> None:
    import struct

    channels, rate = 2, 48000
    size = frames * channels * 3
    fmt = struct.pack("<HHIIHH", 1, channels, rate, rate * 3 * channels, 3 * channels, 24)
    with path.open("wb") as f:
        f.write(b"RIFF" + struct.pack("<I", 36 + size) + b"WAVE")
        f.write(b"fmt " + struct.pack("<I", 16) + fmt + b"data" + struct.pack("<I", size))
        for start in range(0, frames, 1 << 20):
            n = min(1 << 20, frames - start)
            values = (np.sin(np.arange(start, start + n) * 0.001) * 8e6).astype("<i4")
            both = np.repeat(values, channels).view(np.uint8).reshape(-1, 4)[:, :3]
            f.write(both.tobytes())


def _write_mat73(path: Path, samples: int) -> None:
    import h5py

    with h5py.File(path, "w", userblock_size=512) as f:
        data = f.create_dataset("data", (4, samples), dtype="f8", chunks=(1, 1 << 18))
        for start in range(0, samples, 1 << 20):
            stop = min(samples, start + (1 << 20))
            data[:, start:stop] = np.sin(np.arange(start, stop) * 0.001)
        data.attrs["MATLAB_class"] = np.bytes_("double")
        fs = f.create_dataset("fs", data=np.array([[51200.0]]))
        fs.attrs["MATLAB_class"] = np.bytes_("double")
    with path.open("r+b") as f:
        f.write(b"MATLAB 7.3 MAT-file, benchmark".ljust(116) + b"\0" * 8 + b"\x00\x02IM")


def _read(path: Path, name: str, column: int) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(path), name, str(column)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rows", type=int, default=2_000_000)
    rows = parser.parse_args().rows
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for form, writer, suffix, name, column in (
            ("tsv", _write_tsv, ".txt", "", 2),
            ("wav24", _write_wav24, ".wav", "", 2),
            ("mat73", _write_mat73, ".mat", "data", 3),
        ):
            scale = 1 if form == "tsv" else 10
            peaks = []
            for factor in (1, 2):
                path = folder / f"{form}{factor}{suffix}"
                writer(path, rows * scale * factor)
                result = _read(path, name, column)
                assert result["samples"] == rows * scale * factor
                path.unlink()
                peaks.append(result["rss_mb"])
                figures[f"{form}_x{factor}_msamples_per_s"] = round(
                    result["samples"] / result["s"] / 1e6, 2
                )
            figures[f"{form}_peak_rss_mb"] = round(peaks[1], 1)
            figures[f"{form}_rss_growth_pct"] = round(100 * (peaks[1] / peaks[0] - 1), 1)
    headline = (
        f"replay read: TSV {figures['tsv_x2_msamples_per_s']} M rows/s, "
        f"WAV {figures['wav24_x2_msamples_per_s']} M, v7.3 {figures['mat73_x2_msamples_per_s']} M "
        f"samples/s; RSS growth at twice the length: TSV {figures['tsv_rss_growth_pct']} %, "
        f"WAV {figures['wav24_rss_growth_pct']} %, v7.3 {figures['mat73_rss_growth_pct']} %"
    )
    report("replay_read", figures, headline=headline)


if __name__ == "__main__":
    main()
