"""A writer killed with SIGKILL leaves a file that opens with everything flushed before; a
recorder at the file size limit (a full disk) stops by itself and keeps all but at most the
last flush interval in a finished run.

The repeat count is 3 by default; set TORSIONLAB_CRASH_REPEAT=20 for the reliability loop.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import partial_path
from torsionlab.cli import main

try:
    import resource
except ImportError:  # pragma: no cover - Windows
    resource = None  # type: ignore[assignment]

CHILD = Path(__file__).with_name("crash_writer_child.py")
BLOCK, EDGES = 5120, 600
REPEAT = int(os.environ.get("TORSIONLAB_CRASH_REPEAT", "3"))


pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX SIGKILL")


def start_child(path: Path, mode: str, interval: float) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(CHILD), str(path), mode, str(interval)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def kill(child: subprocess.Popen) -> str:
    child.send_signal(signal.SIGKILL)
    rest, _ = child.communicate(timeout=30)
    assert child.returncode == -signal.SIGKILL
    return rest


def assert_blocks_intact(path: Path, at_least: int) -> int:
    """The killed file opens through the reader with >= at_least whole, correct blocks."""
    with pytest.raises(OSError, match="already open for write"):
        h5py.File(path, "r").close()  # a plain open refuses: the SWMR flag is still set
    with open_run(path) as run:
        assert run.recovered and not run.metadata.finalized
        samples = run.sampled["acc"].read().samples
        edges = run.encoders["enc"].raw()
        frames = run.can["can"].frames()
        _, labels = run.events()
    n_blocks = samples.size // BLOCK
    assert n_blocks >= at_least
    assert samples.size == n_blocks * BLOCK  # blocks are appended whole
    np.testing.assert_array_equal(samples, np.arange(samples.size, dtype=np.float64))
    assert edges.size >= at_least * EDGES
    np.testing.assert_array_equal(edges, np.arange(edges.size, dtype=np.int64) * 1000)
    assert frames.size >= at_least
    np.testing.assert_array_equal(frames["arbitration_id"], np.arange(frames.size))
    assert all((frames["data"][k] == k % 256).all() for k in range(frames.size))
    assert frames["is_fd"].all()
    assert labels == [f"block {k}" for k in range(len(labels))] and len(labels) >= at_least
    summary = inspect_run(path)
    assert any("not finalized" in p for p in summary.problems)
    return n_blocks


@pytest.mark.parametrize("attempt", range(REPEAT))
def test_sigkill_mid_run_keeps_everything_flushed(tmp_path, attempt):
    path = tmp_path / "run.h5"
    child = start_child(path, "explicit", interval=1.0)
    flushed = 0
    wanted = 5 + 7 * attempt % 23  # kill at different points of the run
    try:
        assert child.stdout is not None
        for line in child.stdout:
            flushed = int(line.split()[1])
            if flushed >= wanted:
                break
        time.sleep(0.001 * attempt)  # and at different points of a flush
    finally:
        rest = kill(child)
    flushed = max(
        [flushed, *(int(x.split()[1]) for x in rest.splitlines() if x.startswith("flushed"))]
    )
    assert flushed >= wanted, child.stderr.read() if child.stderr else ""
    assert not path.exists()
    assert_blocks_intact(partial_path(path), at_least=flushed)


def test_background_flush_saves_data_while_no_block_arrives(tmp_path):
    path = tmp_path / "run.h5"
    interval = 0.2
    child = start_child(path, "background", interval=interval)
    try:
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "appended 25"
        time.sleep(3 * interval)
    finally:
        kill(child)
    assert assert_blocks_intact(partial_path(path), at_least=25) == 25


def test_a_reader_follows_a_live_recording(tmp_path):
    """Many readers: open the file while the writer runs, refresh, see more rows."""
    path = tmp_path / "run.h5"
    child = start_child(path, "explicit", interval=1.0)
    try:
        assert child.stdout is not None
        for line in child.stdout:
            if int(line.split()[1]) >= 3:
                break
        with open_run(partial_path(path)) as run:
            assert run.recovered and not run.metadata.finalized
            first = run.sampled["acc"].n_samples
            assert first >= 3 * BLOCK
            for line in child.stdout:
                if int(line.split()[1]) >= first // BLOCK + 5:
                    break
            run.refresh()
            later = run.sampled["acc"].n_samples
            assert later >= first + 5 * BLOCK
            samples = run.sampled["acc"].read().samples
            np.testing.assert_array_equal(samples, np.arange(samples.size, dtype=np.float64))
            assert run.can["can"].n_frames >= first // BLOCK + 5  # refreshed a moment apart
    finally:
        kill(child)


# -- a full disk ---------------------------------------------------------------------------------

FULL_DISK_BENCH = """
run = { operator = "disk-full test" }
source = [{ name = "bench", type = "virtual", duration = 120.0, realtime = true }]
sensor = [
    { name = "acc", kind = "accelerometer", fs = 51200.0, live.source = "bench" },
    { name = "enc", kind = "encoder", ppr = 60, timebase_hz = 80e6, live.source = "bench" },
]
"""


@pytest.mark.skipif(resource is None, reason="needs the POSIX file size limit")
def test_acquire_at_the_file_size_limit_keeps_all_but_the_last_flush_interval(tmp_path, capsys):
    """`torsionlab acquire` under a 4 MB file size limit (`ulimit -f`): the recording stops
    by itself with one line, and the finished run keeps everything up to the last flush: at
    least the recording less one flush interval (and the block a source was filling)."""
    interval, limit = 0.25, 4_000_000
    config = tmp_path / "bench.toml"
    config.write_text(FULL_DISK_BENCH)
    out = tmp_path / "c.h5"
    exe = shutil.which("torsionlab", path=str(Path(sys.executable).parent))
    assert exe is not None
    args = ["acquire", "--config", str(config), "--out", str(out), "--flush-interval", "0.25"]
    done = subprocess.run(
        [exe, *args],
        capture_output=True,
        text=True,
        timeout=180,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)),
    )
    last = done.stderr.strip().splitlines()[-1]
    match = re.match(
        r"^error: disk full: recording stopped at (\S+) s; the run keeps (\S+)-(\S+) s \((.+)\)$",
        last,
    )
    assert done.returncode == 2 and match, done.stderr
    assert "Traceback" not in done.stderr
    stopped, start, end = (float(x) for x in match.groups()[:3])
    assert match.group(4) == str(out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml", "c.h5"]
    size = out.stat().st_size
    assert size <= limit
    assert limit - size < 1_500_000  # stopped at the margin, not needlessly early
    assert stopped > 3.0 and start == 0.0 and end >= stopped - interval
    summary = inspect_run(out)
    assert summary.metadata.finalized and summary.all_problems == []
    assert summary.channel("acc").duration >= end - interval - 0.1  # and a source's block
    assert summary.channel("enc").t_end >= end - interval - 0.1
    code = main(["process", str(out), "--out", str(tmp_path / "res.h5")])
    _, err = capsys.readouterr()
    assert code == 0, err
