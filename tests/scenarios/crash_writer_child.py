"""Child process of the crash test: records known data until it is killed.

Usage: python crash_writer_child.py RUN.h5 explicit|background FLUSH_INTERVAL_S

Block k holds samples k*5120 ... (k+1)*5120 - 1 (value = index), 600 encoder ticks
and one CAN FD frame whose 64 data bytes all equal k % 256. In ``explicit`` mode it
flushes after every block and prints ``flushed K`` once K blocks are on disk; in
``background`` mode it appends 25 blocks, prints ``appended 25`` and waits, so only
the writer's background thread can bring the data to disk.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from torsionlab.acquisition.blocks import make_frames
from torsionlab.acquisition.channels import CanBus, EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.writer import RunWriter

BLOCK = 5120
EDGES = 600


def write_block(writer: RunWriter, k: int) -> None:
    writer.append_samples("acc", k * 0.1, np.arange(k * BLOCK, (k + 1) * BLOCK, dtype=np.float64))
    writer.append_edges("enc", np.arange(k * EDGES, (k + 1) * EDGES, dtype=np.int64) * 1000)
    writer.append_frames("can", make_frames([k * 0.1], [k], [bytes([k % 256]) * 64], is_fd=True))
    writer.add_event(k * 0.1, f"block {k}")


def main() -> None:
    path, mode, interval = sys.argv[1], sys.argv[2], float(sys.argv[3])
    specs = [
        SampledChannel(name="acc", fs=51200.0, unit="m/s^2", dtype="float64"),
        EncoderChannel(name="enc", ppr=60, timebase_hz=80e6),
        CanBus(name="can", fd=True),
    ]
    writer = RunWriter(path, specs, flush_interval=interval, background_flush=mode == "background")
    if mode == "explicit":
        k = 0
        while True:
            write_block(writer, k)
            k += 1
            writer.flush()
            print(f"flushed {k}", flush=True)
    else:
        for k in range(25):
            write_block(writer, k)
        print("appended 25", flush=True)
        while True:
            time.sleep(1.0)


if __name__ == "__main__":
    main()
