"""Import of a BLF log of 1e6 frames with DBC decoding, against a bare python-can + cantools loop.

The log is generated first (not timed): ten 8-byte messages of a DBC, four signals each
(both byte orders, signed and unsigned), in a round robin, plus 5 % frames of unknown ids.
The bare loop is what a script would do: ``for m in can.LogReader(path):
db.decode_message(m.arbitration_id, m.data)``. torsionlab's import also stores every raw
frame and every decoded value in a compressed run file. Target: ratio >= 0.8.

Usage: python benchmarks/bench_import_blf.py [--frames 1000000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import can
import cantools
import numpy as np
from _report import report

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.importer import import_files

MESSAGES = 10


def dbc_text() -> str:
    lines = ['VERSION ""', "BU_: ECU", ""]
    for m in range(MESSAGES):
        lines.append(f"BO_ {0x100 + m} MSG{m}: 8 ECU")
        lines.append(f' SG_ Speed{m} : 0|16@1+ (0.25,0) [0|16383] "rpm" Vector__XXX')
        lines.append(f' SG_ Torque{m} : 16|16@1- (0.1,0) [-3276|3276] "N m" Vector__XXX')
        lines.append(f' SG_ Temp{m} : 39|8@0+ (1,-40) [-40|215] "degC" Vector__XXX')
        lines.append(f' SG_ Count{m} : 47|12@0- (1,0) [-2048|2047] "" Vector__XXX')
        lines.append("")
    return "\n".join(lines)


def write_log(path: Path, n: int) -> None:
    rng = np.random.default_rng(0)
    payloads = rng.integers(0, 256, (n, 8), dtype=np.uint8)
    ids = 0x100 + np.arange(n) % MESSAGES
    unknown = rng.random(n) < 0.05
    ids[unknown] = 0x700
    with can.BLFWriter(path) as writer:
        for i in range(n):
            writer.on_message_received(
                can.Message(
                    timestamp=1.7e9 + i * 1.25e-4,
                    arbitration_id=int(ids[i]),
                    is_extended_id=False,
                    data=payloads[i].tobytes(),
                )
            )


def bare_loop(path: Path, dbc: Path) -> tuple[float, int]:
    db = cantools.database.load_file(dbc)
    start = time.perf_counter()
    decoded = 0
    for message in can.LogReader(path):
        try:
            db.decode_message(message.arbitration_id, message.data, decode_choices=False)
            decoded += 1
        except KeyError:
            pass
    return time.perf_counter() - start, decoded


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=1_000_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log, dbc = folder / "bus.blf", folder / "bus.dbc"
        dbc.write_text(dbc_text())
        write_log(log, args.frames)
        config = parse_bench_config(
            f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{dbc}"\n',
            path=folder / "bench.toml",
        )
        bare_s, decoded = bare_loop(log, dbc)
        start = time.perf_counter()
        summary = import_files([log], config, folder / "run.h5")
        ours_s = time.perf_counter() - start
        size = summary.path.stat().st_size
    figures = {
        "frames": args.frames,
        "frames_decoded": decoded,
        "bare_loop_s": round(bare_s, 2),
        "bare_frames_per_s": round(args.frames / bare_s),
        "import_s": round(ours_s, 2),
        "import_frames_per_s": round(args.frames / ours_s),
        "ratio_to_bare": round(bare_s / ours_s, 2),
        "run_file_mb": round(size / 1e6, 1),
    }
    report(
        "import_blf",
        figures,
        headline=f"import: {args.frames / ours_s:,.0f} frames/s, {bare_s / ours_s:.2f}x the bare "
        "python-can + cantools loop (target >= 0.8)",
    )


if __name__ == "__main__":
    main()
