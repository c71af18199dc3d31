"""The live Rerun view: `torsionlab acquire --rrd` streams the recording, read back from the
file; and nothing hangs: a viewer that cannot be reached is refused at once (no display, no
program, a URL nobody listens on), one that never answers holds up neither the recording nor
the close, and Rerun's own log never reaches the terminal."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from importlib.util import find_spec

import numpy as np
import pytest

from torsionlab.acquisition import rerun_sink
from torsionlab.acquisition.blocks import SampledBlock
from torsionlab.cli import main
from torsionlab.errors import SourceError

from support.paths import DBC
from support.rrd import rrd_rows
from support.viewers import (
    bounded,
    free_port,
    listening,
    rerun_program,
    rerun_server,
    silent_listener,
    stop,
    url,
    viewer_program,
)

if find_spec("rerun") is None:
    pytest.skip("rerun-sdk is not installed", allow_module_level=True)
rr = rerun_sink.import_rerun()  # its Rust log silenced, as torsionlab imports it


def test_acquire_streams_to_an_rrd_file(tmp_path, capsys):
    config = tmp_path / "bench.toml"
    config.write_text(
        f"""
[[gear]]
input = "input"
output = "out"
ratio = 2.0
[[source]]
name = "bench"
type = "virtual"
duration = 2.0
realtime = false
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "out"
fs = 51200.0
live = {{ source = "bench" }}
[[sensor]]
name = "enc"
kind = "encoder"
station = "out"
ppr = 60
live = {{ source = "bench" }}
[[sensor]]
name = "can0"
kind = "can"
database = "{DBC}"
live = {{ source = "bench" }}
"""
    )
    rrd = tmp_path / "live.rrd"
    code = main(
        ["acquire", "--config", str(config), "--out", str(tmp_path / "run.h5"), "--rrd", str(rrd)]
    )
    _, err = capsys.readouterr()
    assert code == 0, err
    rows = rrd_rows(rrd)
    # 51.2 kHz decimated to at most 2 kHz: every 26th sample of each 0.1 s block
    assert rows["/sensors/m_s2/acc"] == 20 * int(np.ceil(5120 / 26))
    assert rows["/can/can0/BENCH_SPEED.InputSpeed"] == 200
    assert 20 * 25 <= rows["/speed/enc"] <= 20 * 100  # 50 to 100 speed points per block
    code = main(
        ["acquire", "--config", str(config), "--out", str(tmp_path / "other.h5"), "--rrd", str(rrd)]
    )
    _, err = capsys.readouterr()
    assert code == 2 and "output exists" in err


def test_speed_in_the_view_is_the_input_speed(tmp_path):
    from torsionlab.acquisition.blocks import EdgeBlock
    from torsionlab.acquisition.channels import EncoderChannel
    from torsionlab.acquisition.rerun_sink import RerunSink

    rrd = tmp_path / "speed.rrd"
    sink = RerunSink({"enc": EncoderChannel(name="enc", ppr=10, speed_ratio=0.5)}, rrd=rrd)
    edges = (
        np.arange(200) * 0.01
    )  # 10 edges/s / 10 ppr = 1 rev/s on a shaft at half the input speed
    sink.write(EdgeBlock("enc", edges))
    sink.close()
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        from rerun.experimental import RrdReader  # type: ignore[no-redef]
    values = []
    for chunk in RrdReader(rrd).stream().to_chunks():
        if str(chunk.entity_path) == "/speed/enc":
            batch = chunk.to_record_batch()
            column = batch.column(batch.schema.names.index("Scalars:scalars"))
            values += [v[0] for v in column.to_pylist()]
    np.testing.assert_allclose(values, 1200.0)


# -- nothing hangs: the viewer reached or refused at once, every wait bounded -----------------

posix_only = pytest.mark.skipif(sys.platform.startswith("win"), reason="POSIX shell viewers")


@pytest.fixture
def no_viewer_yet(monkeypatch):
    """The spawned viewer's port is a free one, so no viewer of this machine is used."""
    port = free_port()
    monkeypatch.setattr(rerun_sink, "VIEWER_PORT", port)
    return port


@pytest.fixture
def display(monkeypatch, no_viewer_yet):
    """A display as far as the viewer check can tell."""
    monkeypatch.setenv("DISPLAY", ":99")
    return no_viewer_yet


def test_a_url_nobody_listens_on_is_refused_at_once():
    target = url(free_port())
    with pytest.raises(SourceError) as info:
        bounded(lambda: rerun_sink.check_viewer_url(target, where="--viewer-url"), 10)
    assert str(info.value) == (
        f"no Rerun viewer answers at {target!r}: connection refused (--viewer-url)"
    )


@pytest.mark.parametrize(
    "bad",
    [
        "http://127.0.0.1:9876/proxy",  # not a Rerun scheme
        "rerun+http://127.0.0.1:9876",  # no /proxy
        "rerun+http://127.0.0.1:99999/proxy",  # no such port
        "rerun+http:///proxy",  # no host
        "127.0.0.1:9876",
        "",
    ],
)
def test_a_url_that_is_no_viewer_url_is_refused(bad):
    with pytest.raises(SourceError, match="not a Rerun viewer URL") as info:
        rerun_sink.check_viewer_url(bad, where="--viewer-url")
    assert info.value.where == "--viewer-url" and repr(bad) in str(info.value)


def test_a_url_whose_host_is_unknown_is_refused():
    with pytest.raises(SourceError, match="no Rerun viewer answers at") as info:
        bounded(lambda: rerun_sink.check_viewer_url("rerun+http://no-such-host.invalid/proxy"))
    assert info.value.where is None


def test_a_listening_url_passes_the_check():
    with silent_listener() as target:
        assert rerun_sink.viewer_target(url=target) == target


@pytest.mark.skipif(sys.platform.startswith(("win", "darwin")), reason="X11/Wayland only")
def test_no_display_is_refused_at_once_before_any_viewer_starts(monkeypatch, no_viewer_yet):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    with pytest.raises(SourceError) as info:
        rerun_sink.spawn_viewer(where="--live")
    assert str(info.value) == (
        "no Rerun viewer can start here (no display); use --web to serve the web viewer, "
        "--rrd FILE to record, or --viewer-url URL for a running viewer (--live)"
    )
    assert not listening(no_viewer_yet)


def test_no_viewer_program_is_refused_at_once(monkeypatch, display, tmp_path):
    monkeypatch.setenv("RERUN_CLI_PATH", str(tmp_path / "no-such-rerun"))
    with pytest.raises(SourceError, match=r"no Rerun viewer program") as info:
        rerun_sink.check_viewer(spawn=True, where="--live")
    assert info.value.where == "--live"


@posix_only
def test_a_viewer_that_stops_at_start_says_why(monkeypatch, display, tmp_path):
    program = viewer_program(
        tmp_path, 'echo "Error: winit EventLoopError: os error at x.rs:1: no X server" >&2; exit 1'
    )
    monkeypatch.setenv("RERUN_CLI_PATH", str(program))
    with pytest.raises(SourceError) as info:
        bounded(lambda: rerun_sink.spawn_viewer(where="--live"))
    assert str(info.value).startswith(
        "the Rerun viewer stopped at start (exit 1: no X server); use --web to serve"
    )
    assert info.value.where == "--live"


@posix_only
def test_a_viewer_that_never_listens_is_stopped(monkeypatch, display, tmp_path):
    monkeypatch.setenv("RERUN_CLI_PATH", str(viewer_program(tmp_path, "exec sleep 60")))
    monkeypatch.setattr(rerun_sink, "VIEWER_START_S", 0.5)
    with pytest.raises(SourceError, match=r"did not start within 0\.5 s") as info:
        bounded(lambda: rerun_sink.spawn_viewer(where="--live"))
    assert info.value.where == "--live"
    pid = int((tmp_path / "pid").read_text())
    with pytest.raises(ProcessLookupError):  # killed and reaped
        os.kill(pid, 0)


@posix_only
def test_a_spawned_viewer_gets_the_stream(monkeypatch, display, tmp_path):
    headless = f'exec "{rerun_program()}" --serve-grpc "$@"'  # a viewer without a window
    monkeypatch.setenv("RERUN_CLI_PATH", str(viewer_program(tmp_path, headless)))
    try:
        sink = bounded(lambda: rerun_sink.RerunSink({}, spawn=True, where="--live"))
        sink.write(SampledBlock("acc", 0.0, 1000.0, np.ones(100)))
        assert bounded(sink.close) == []
        assert listening(display)  # the viewer stays open after the stream
    finally:
        stop(int((tmp_path / "pid").read_text()))


def test_a_viewer_already_listening_is_used_not_spawned(monkeypatch, tmp_path):
    with rerun_server() as target:
        port = int(target.rsplit(":", 1)[1].split("/")[0])
        monkeypatch.setattr(rerun_sink, "VIEWER_PORT", port)
        monkeypatch.setenv("RERUN_CLI_PATH", str(tmp_path / "no-such-rerun"))
        assert rerun_sink.viewer_target(spawn=True) == target


def test_a_viewer_that_never_answers_holds_up_nothing(tmp_path):
    """A viewer accepting the connection and never speaking gRPC: every write returns at
    once (what it cannot take is skipped and counted), the close gives up in time, and the
    .rrd beside it is complete."""
    rrd = tmp_path / "beside.rrd"
    with silent_listener() as target:
        sink = rerun_sink.RerunSink({}, url=target, rrd=rrd)
        sink.stream._destinations[1]._queue.maxsize = 8  # the viewer's queue fills soon
        for k in range(400):
            bounded(lambda k=k: sink.write(SampledBlock("acc", k * 0.1, 1000.0, np.ones(100))), 5)
        problems = bounded(lambda: sink.stream.close(timeout_s=1.0), 10)
    assert any(
        p.startswith("the live view skipped") and p.endswith(f"({target})") for p in problems
    )
    assert any("did not get through in time" in p and target in p for p in problems)
    assert rrd_rows(rrd)["/sensors/1/acc"] == 400 * 100


def test_a_bulk_stream_that_stalls_fails_naming_the_viewer():
    rr = rerun_sink.import_rerun()
    with silent_listener() as target:
        stream = rerun_sink.RerunStream(rr, "t", url=target, capacity=2, stall_s=0.2)
        stuck = threading.Event()
        stream._destinations[0]._queue.put(lambda recording: stuck.wait(30))  # a sender stuck
        with pytest.raises(SourceError, match=r"took nothing for 0\.2 s") as info:
            bounded(lambda: [stream.send(lambda recording: None) for _ in range(5)], 10)
        assert info.value.where == target
        stuck.set()
        stream.close(timeout_s=0.5)


def test_rerun_log_lines_never_reach_the_terminal():
    """The SDK's Rust log is silenced: a disconnect from a viewer that never came logs a
    warning and two errors to stderr otherwise."""
    code = (
        "from torsionlab.acquisition.rerun_sink import import_rerun\n"
        "rr = import_rerun()\n"
        "recording = rr.RecordingStream('t')\n"
        f"recording.set_sinks(rr.GrpcSink({url(free_port())!r}))\n"
        "recording.log('x', rr.Scalars(1.0))\n"
        "recording.disconnect()\n"
        "print('done')\n"
    )
    done = subprocess.run(
        ["timeout", "60", sys.executable, "-c", code], capture_output=True, text=True, timeout=90
    )
    assert done.returncode == 0 and done.stdout == "done\n", done.stderr
    assert done.stderr == ""
