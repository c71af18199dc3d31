"""Live recording with `torsionlab acquire`: the virtual bench on python-can's virtual bus."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from torsionlab.acquisition import acquire as acquire_module
from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.channels import SampledChannel
from torsionlab.acquisition.runfile import writer as writer_module
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter, partial_path
from torsionlab.cli import main
from torsionlab.errors import ConfigError, SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli
from support.paths import DBC

try:
    import resource
except ImportError:  # pragma: no cover - Windows
    resource = None  # type: ignore[assignment]


def live_config(tmp_path: Path, *, duration: float, channel: str, realtime: bool = True) -> Path:
    """The virtual bench sends its frames on a virtual CAN bus that a CAN source records."""
    text = f"""
[run]
operator = "test"
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
duration = {duration}
realtime = {"true" if realtime else "false"}
send_to = {{ interface = "virtual", channel = "{channel}" }}
[[source]]
name = "bus"
type = "can"
interface = "virtual"
channel = "{channel}"
[[sensor]]
name = "enc"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "out"
fs = 51200.0
live = {{ source = "bench" }}
[[sensor]]
name = "mic"
kind = "analog"
quantity = "sound_pressure"
unit = "Pa"
fs = 25600.0
live = {{ source = "bench" }}
[[sensor]]
name = "can0"
kind = "can"
database = "{DBC}"
live = {{ source = "bus" }}
"""
    path = tmp_path / "bench.toml"
    path.write_text(text)
    return path


def test_live_recording_on_a_virtual_bus_loses_nothing(tmp_path, capsys):
    """20 s recorded through `torsionlab acquire`: every frame and sample arrives, no drops."""
    config = live_config(tmp_path, duration=20.0, channel="tl-live-20s")
    out = tmp_path / "run.h5"
    code = main(["acquire", "--config", str(config), "--out", str(out)])
    _, err = capsys.readouterr()
    assert code == 0, err
    with open_run(out) as run:
        assert run.sampled["acc"].n_samples == 20 * 51200
        assert run.sampled["mic"].n_samples == 20 * 25600
        assert run.can["can0"].n_frames == 2000  # one frame every 10 ms
        t, rpm = run.can["can0"].signal("BENCH_SPEED.InputSpeed")
        assert t.size == 2000
        # python-can stamps frames on arrival: run time within 50 ms of the bench's own clock
        np.testing.assert_allclose(rpm, 1000 + 2500 * np.arange(2000) * 0.01 / 20, atol=0.3 + 6.3)
        assert run.encoders["enc"].n_edges > 20 * 1000 / 1.35  # at least the starting speed
        assert all(v == 0 for counters in run.counters().values() for v in counters.values())
    summary = inspect_run(out)
    assert summary.all_problems == []


def test_fast_recording_matches_the_virtual_bench(tmp_path):
    config = parse_bench_config(
        live_config(tmp_path, duration=3.0, channel="unused", realtime=False)
        .read_text()
        .replace('send_to = { interface = "virtual", channel = "unused" }', "")
        .replace('live = { source = "bus" }', 'live = { source = "bench" }'),
        path=tmp_path / "bench.toml",
    )
    path, stats = acquire(config, tmp_path / "fast.h5")
    assert stats.dropped == 0 and stats.frames == 300
    with open_run(path) as run:
        assert run.sampled["acc"].n_samples == 3 * 51200
        t, torque = run.can["can0"].signal("BENCH_SPEED.InputTorque")
        np.testing.assert_allclose(t, np.arange(300) * 0.01)
        assert torque.min() == pytest.approx(50.0, abs=1) and torque.max() == pytest.approx(
            250.0, abs=1
        )


def test_a_sinks_last_events_reach_the_run_file(tmp_path):
    """A sink that posts once the data are in (a live view's last alarms): the recorder calls
    its finish() before the run file's last events, so they are in the file."""
    from torsionlab.acquisition.blocks import EventBlock

    class LastWords:
        def bind(self, recorder):
            self.recorder = recorder

        def write(self, block):
            pass

        def finish(self):
            self.recorder.post(EventBlock(0.5, "alarm: found in the last results"))

    config = parse_bench_config(
        live_config(tmp_path, duration=1.0, channel="unused", realtime=False)
        .read_text()
        .replace('send_to = { interface = "virtual", channel = "unused" }', "")
        .replace('live = { source = "bus" }', 'live = { source = "bench" }'),
        path=tmp_path / "bench.toml",
    )
    path, _ = acquire(config, tmp_path / "run.h5", extra_sinks=[LastWords()])
    with open_run(path) as run:
        assert run.events()[1] == ["alarm: found in the last results"]


def test_every_sensor_needs_a_live_source(tmp_path):
    text = '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 100.0\n'
    with pytest.raises(ConfigError, match="has no live source") as info:
        acquire(parse_bench_config(text, path=tmp_path / "b.toml"), tmp_path / "r.h5")
    assert "sensor 'acc'" in str(info.value)
    assert not (tmp_path / "r.h5").exists() and not partial_path(tmp_path / "r.h5").exists()


def test_a_bus_that_cannot_open_is_one_clear_line(tmp_path, capsys):
    text = (
        '[[source]]\nname = "bus"\ntype = "can"\ninterface = "no-such-interface"\nchannel = "x"\n'
        '[[sensor]]\nname = "can0"\nkind = "can"\nlive = { source = "bus" }\n'
    )
    config = tmp_path / "b.toml"
    config.write_text(text)
    code = main(["acquire", "--config", str(config), "--out", str(tmp_path / "r.h5")])
    _, err = capsys.readouterr()
    assert code == 2 and err.count("\n") == 1 and "cannot open the CAN bus" in err


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX SIGKILL")
def test_acquire_killed_after_5_s_keeps_at_least_4_s(tmp_path):
    """SIGKILL 5 s after the recording's first progress line (so a slow interpreter start-up
    does not count) leaves >= 4 s of data with the default 1 s flush: a recorder loses at
    most one flush interval plus the block a source was still filling (0.1 s here)."""
    config = live_config(tmp_path, duration=60.0, channel="tl-crash")
    out = tmp_path / "run.h5"
    exe = shutil.which("torsionlab", path=str(Path(sys.executable).parent))
    assert exe is not None
    child = subprocess.Popen(
        [exe, "acquire", "--config", str(config), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    assert child.stderr is not None
    child.stderr.readline()  # the first progress line: recording is under way
    time.sleep(5.0)
    child.send_signal(signal.SIGKILL)
    child.wait(timeout=30)
    assert not out.exists()
    summary = inspect_run(partial_path(out))
    assert not summary.metadata.finalized
    acc = summary.channel("acc")
    assert acc.duration is not None and acc.duration >= 4.0
    assert summary.channel("can0").count >= 400
    assert summary.channel("enc").t_end >= 3.95


def test_a_source_that_cannot_open_leaves_no_file(tmp_path):
    text = (
        '[[source]]\nname = "bus"\ntype = "can"\ninterface = "no-such-interface"\nchannel = "x"\n'
        '[[sensor]]\nname = "can0"\nkind = "can"\nlive = { source = "bus" }\n'
    )
    out = tmp_path / "run.h5"
    with pytest.raises(SourceError, match="cannot open the CAN bus"):
        acquire(config(tmp_path, text), out)
    assert not out.exists() and not partial_path(out).exists()
    with pytest.raises(SourceError):  # and a second try is not blocked by a leftover
        acquire(config(tmp_path, text), out)


def test_a_wrong_database_still_publishes_the_recording(tmp_path):
    wrong = tmp_path / "wrong.dbc"
    wrong.write_text(
        DBC.read_text().replace("BENCH_SPEED: 8", "BENCH_SPEED: 12").replace("0|16@1+", "80|16@1+")
    )
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 1.0\nrealtime = false\n'
        f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{wrong}"\nlive = {{ source = "bench" }}\n'
    )
    path, stats = acquire(config(tmp_path, text), tmp_path / "run.h5")
    assert path.exists() and any("BENCH_SPEED" in w for w in stats.warnings)
    with open_run(path) as run:
        assert run.can["can0"].n_frames == 100


# -- a full disk -------------------------------------------------------------------------------

SMALL_BENCH = """
source = [{{ name = "bench", type = "virtual", duration = 60.0, realtime = {realtime} }}]
sensor = [
    {{ name = "enc", kind = "encoder", ppr = 60, timebase_hz = 80e6, live.source = "bench" }},
    {{ name = "acc", kind = "accelerometer", fs = 51200.0, live.source = "bench" }},
]
"""

STOPPED = re.compile(
    r"^error: disk full: recording stopped at (\S+) s; the run keeps (\S+)-(\S+) s \((.+)\)$"
)


def small_bench(tmp_path: Path, *, realtime: bool = True) -> Path:
    path = tmp_path / "bench.toml"
    path.write_text(SMALL_BENCH.format(realtime="true" if realtime else "false"))
    return path


@pytest.mark.skipif(sys.platform == "win32", reason="needs the POSIX file size limit")
def test_a_recording_the_file_size_limit_cannot_hold_is_refused_at_the_start(tmp_path):
    """`(ulimit -f 2000; torsionlab acquire ...)`: 2 MB hold less than 10 s of this bench
    (0.25 MB/s): one line with the figures, nothing written."""
    out = tmp_path / "run.h5"
    exe = shutil.which("torsionlab", path=str(Path(sys.executable).parent))
    assert exe is not None
    limit = 2000 * 1024
    done = subprocess.run(
        [exe, "acquire", "--config", str(small_bench(tmp_path)), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit)),
    )
    assert_one_line_error(
        done.returncode,
        done.stderr,
        "not enough room to record: 2.03 MB left (file size limit), ",
        "10 s of this run's data (0.253 MB/s) need 3.2 MB",
        f"({out})",
    )
    assert sorted(tmp_path.iterdir()) == [tmp_path / "bench.toml"]


def test_a_full_disk_stops_the_recording_with_a_run_that_opens_and_processes(
    tmp_path, capsys, monkeypatch
):
    """A disk of 2 MB (and a minimum of 1 s instead of 10, to keep the test short): the
    recording stops with one line saying what the finished run keeps, within one flush
    interval of the stop; inspect and process take the run."""
    budget = 2_000_000
    monkeypatch.setattr(
        writer_module, "_room_left", lambda _f, *, size, unwritten: (budget - size, "disk")
    )
    monkeypatch.setattr(acquire_module, "MIN_RECORD_S", 1.0)
    out = tmp_path / "run.h5"
    config = small_bench(tmp_path)
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(config), "--out", str(out), "--flush-interval", "0.2"
    )
    line = err.strip().splitlines()[-1]
    match = STOPPED.match(line)
    assert code == 2 and match, err
    stopped, start, end = (float(x) for x in match.groups()[:3])
    assert match.group(4) == str(out) and not partial_path(out).exists()
    assert stopped > 1.0 and start == 0.0 and end >= stopped - 0.2
    assert out.stat().st_size < budget
    summary = inspect_run(out)
    assert summary.metadata.finalized and summary.all_problems == []
    assert summary.channel("acc").duration >= stopped - 0.2 - 0.1  # a source's block
    assert summary.n_events == 1
    code, _, err = run_cli(capsys, "inspect", str(out))
    assert code == 0, err
    code, _, err = run_cli(capsys, "process", str(out), "--out", str(tmp_path / "res.h5"))
    assert code == 0, err


def test_an_unfinished_recording_in_the_way_is_kept_and_named(tmp_path, capsys):
    out = tmp_path / "run.h5"
    RunWriter(out, [SampledChannel(name="a", fs=10.0, unit="V")]).close(publish=False)
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(small_bench(tmp_path, realtime=False)), "--out", str(out)
    )
    assert_one_line_error(code, err, "unfinished recording is in the way", f"({partial_path(out)})")
    assert partial_path(out).exists() and not out.exists()


def test_an_imports_leftover_in_the_way_is_removed_with_a_warning(tmp_path, capsys):
    out = tmp_path / "run.h5"
    RunWriter(out, [], origin="import").close(publish=False)
    config = small_bench(tmp_path, realtime=False).read_text().replace("60.0", "1.0")
    (tmp_path / "bench.toml").write_text(config)
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(tmp_path / "bench.toml"), "--out", str(out)
    )
    assert code == 0, err
    assert f"warning: removed {partial_path(out)}, left by an import that did not finish" in err
    with open_run(out) as run:
        assert run.sampled["acc"].n_samples == 51200
