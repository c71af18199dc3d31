"""Speed triggers on the virtual bench (run-ups with known crossing times), the pre-trigger
buffer, events from sinks and threads (`Recorder.post`), and `acquire --trigger`."""

from __future__ import annotations

import re
import threading
import time
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.blocks import (
    CountBlock,
    EdgeBlock,
    EventBlock,
    SampledBlock,
)
from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.format import EVENT_LABEL_BYTES
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter, partial_path
from torsionlab.acquisition.trigger import SpeedTrigger, TriggerSpec, trigger_options
from torsionlab.errors import ConfigError, TorsionlabError

from support.bench import config as parse
from support.cli import assert_one_line_error, run_cli
from support.paths import DBC
from support.rrd import column

DURATION = 4.0  # s of the ramp


def bench_text(
    *, rpm_start: float = 1000.0, rpm_stop: float = 3500.0, realtime: bool = False
) -> str:
    """A virtual run-up of DURATION s (input speed linear from rpm_start to rpm_stop), an
    encoder behind a 1.35 gearbox, an accelerometer and the bench's CAN frames."""
    return f"""
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
profile = "runup"
duration = {DURATION}
realtime = {"true" if realtime else "false"}
rpm_start = {rpm_start}
rpm_stop = {rpm_stop}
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
name = "can0"
kind = "can"
database = "{DBC}"
live = {{ source = "bench" }}
"""


def ramp_time(rpm: float, rpm_start: float, rpm_stop: float) -> float:
    """When the virtual bench's ramp passes ``rpm``, s."""
    return DURATION * (rpm - rpm_start) / (rpm_stop - rpm_start)


def event_rpm(label: str) -> float:
    found = re.fullmatch(r"trigger (start|stop) at (\d+) rpm", label)
    assert found, label
    return float(found.group(2))


def input_speed(run, name: str = "enc") -> tuple[np.ndarray, np.ndarray]:
    """Middle of each revolution (s) and the input speed over it (rpm), from the run file."""
    encoder = run.encoders[name]
    spec = encoder.spec
    ends, rpm = spec.revolution_rpm(encoder.read())
    return ends - 30.0 / rpm, rpm / spec.speed_ratio


# -- the run file of a triggered recording ---------------------------------------------------

RAMP_UP, RAMP_DOWN = (1000.0, 3500.0), (3500.0, 1000.0)


@pytest.mark.parametrize(
    ("trigger", "ramp", "start_rpm", "stop_rpm"),
    [
        ("range:1500:3000", RAMP_UP, 1500, 3000),
        ("rising:1500:3000", RAMP_UP, 1500, 3000),
        ("falling:3000:1500", RAMP_DOWN, 3000, 1500),
        ("range:1500:3000", RAMP_DOWN, 3000, 1500),
    ],
)
def test_the_run_spans_pre_s_before_the_opening_to_post_s_after_the_stop(
    tmp_path, trigger, ramp, start_rpm, stop_rpm
):
    """Every channel starts within one sample, edge or frame of the crossing minus pre_s
    and ends at the stop plus post_s; the events and the run's speeds match the ramp."""
    pre_s, post_s = 0.3, 0.2
    spec = TriggerSpec.parse(trigger, pre_s=pre_s, post_s=post_s)
    bench = parse(tmp_path, bench_text(rpm_start=ramp[0], rpm_stop=ramp[1])).with_trigger(spec)
    path, stats = acquire(bench, tmp_path / "run.h5")
    assert stats.trigger == "closed" and stats.dropped == 0
    with open_run(path) as run:
        times, labels = run.events()
        assert [label.split(" at ")[0] for label in labels] == ["trigger start", "trigger stop"]
        # the crossings of the ramp, within a few ms (a revolution is 40 to 60 ms)
        crossings = [ramp_time(start_rpm, *ramp), ramp_time(stop_rpm, *ramp)]
        np.testing.assert_allclose(times, crossings, atol=0.005)
        np.testing.assert_allclose([event_rpm(x) for x in labels], [start_rpm, stop_rpm], atol=3)
        start, end = times[0] - pre_s, times[1] + post_s
        acc = run.sampled["acc"].read()
        assert acc.t0 - start == pytest.approx(0.0, abs=1 / 51200)
        assert acc.t0 + acc.samples.size / 51200 - end == pytest.approx(0.0, abs=1 / 51200)
        assert run.sampled["acc"].n_samples == pytest.approx((end - start) * 51200, abs=300)
        assert len(run.sampled["acc"].segments()) == 1  # no gap where the buffer was released
        edges = run.encoders["enc"].read()
        assert edges[0] - start == pytest.approx(0.0, abs=2e-3)  # an edge is 1 ms or less
        assert end - edges[-1] == pytest.approx(0.0, abs=2e-3)
        frames = run.can["can0"].read_frames()["timestamp"]
        assert start <= frames[0] < start + 0.01 and end - 0.01 <= frames[-1] < end
        # the speeds of the run file are the ramp's, from its first revolution to its last
        mid, rpm = input_speed(run)
        expected = ramp[0] + (ramp[1] - ramp[0]) * mid / DURATION
        np.testing.assert_allclose(rpm, expected, atol=3)
        assert mid[0] - start < 0.05 and end - mid[-1] < 0.05  # half a revolution or less


def test_the_recording_ends_when_the_trigger_closes(tmp_path, capsys):
    """A real-time run of 4 s whose trigger closes at 1.7 s: `acquire` finalizes the run
    then; the status line says "armed (input ... rpm)" until the trigger opens."""
    config = tmp_path / "bench.toml"
    config.write_text(bench_text(realtime=True))
    out = tmp_path / "run.h5"
    began = time.monotonic()
    code, printed, err = run_cli(
        capsys, "acquire", "--config", str(config), "--out", str(out),
        "--trigger", "rising:1800:2000", "--post-trigger", "0.1",
    )  # fmt: skip
    assert code == 0, err
    assert time.monotonic() - began < 3.2  # the ramp reaches 2000 rpm at 1.6 s
    armed = [line for line in err.splitlines() if "armed (input " in line]
    assert armed and all(re.search(r"armed \(input (\d+|-) rpm\)", line) for line in armed)
    assert f"to {out}" in printed
    with open_run(out) as run:
        acc = run.sampled["acc"].read()
        assert acc.t0 == pytest.approx(ramp_time(1800, *RAMP_UP), abs=0.005)
        assert acc.t0 + acc.samples.size / 51200 == pytest.approx(1.7, abs=0.005)


@pytest.mark.parametrize(
    ("trigger", "low", "high"),
    [
        ("range:5000:6000", 1000, 3500),  # the bench never gets there
        ("rising:900", 1000, 3500),  # above it from the start: no crossing
    ],
)
def test_a_trigger_that_never_opens_leaves_no_file(tmp_path, capsys, trigger, low, high):
    config = tmp_path / "bench.toml"
    config.write_text(bench_text())
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(config), "--out", str(out), "--trigger", trigger
    )
    assert_one_line_error(
        code, err, "the trigger never opened (input stayed at ", f"no run file is written ({out})"
    )
    seen = re.search(r"stayed at (\d+)-(\d+) rpm", err)
    assert seen, err
    assert float(seen.group(1)) == pytest.approx(low, abs=50)
    assert float(seen.group(2)) == pytest.approx(high, abs=50)
    assert sorted(tmp_path.iterdir()) == [config]
    assert not partial_path(out).exists()


def test_a_trigger_needs_an_encoder(tmp_path):
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 1.0\nrealtime = false\n'
        '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 1000.0\n'
        'live = { source = "bench" }\n'
    )
    bench = parse(tmp_path, text).with_trigger(TriggerSpec.parse("rising:1500"))
    with pytest.raises(ConfigError, match="needs an encoder or tacho sensor"):
        acquire(bench, tmp_path / "run.h5")
    assert sorted(tmp_path.iterdir()) == []


# -- the gate itself: the pre-trigger buffer ---------------------------------------------------

BLOCK_S, FS = 0.1, 1000.0


def blocks_of(seconds: float, *, speed_up_at: float):
    """0.1 s blocks of a 1-ppr encoder at 600 rpm, then 1200 rpm from ``speed_up_at`` s,
    and of a 1 kHz channel (100 float64 samples a block, 800 bytes)."""
    slow = np.arange(0.0, speed_up_at, 0.1)
    edges = np.concatenate([slow, np.arange(speed_up_at, seconds + 1.0, 0.05)])
    for k in range(round(seconds / BLOCK_S)):
        t0, t1 = k * BLOCK_S, (k + 1) * BLOCK_S
        yield EdgeBlock("enc", edges[(edges >= t0 - 1e-9) & (edges < t1 - 1e-9)])
        yield SampledBlock("acc", t0, FS, np.full(100, float(k)))


def test_the_pre_trigger_buffer_holds_pre_s_of_blocks(tmp_path):
    trigger = SpeedTrigger(
        TriggerSpec.parse("rising:900", pre_s=1.0), EncoderChannel(name="enc", ppr=1)
    )
    largest = 0
    out = []
    for block in blocks_of(20.0, speed_up_at=10.0):
        out += trigger.feed(block)
        if not trigger.opened:
            largest = max(largest, trigger.held_bytes)
    assert not trigger.closed
    # 1 s of samples (800 bytes a block) and edges, plus the blocks of the last revolution
    assert largest <= (1.0 + 0.3) / BLOCK_S * (800 + 16)
    assert trigger.opened_at == pytest.approx((10.025, 1200.0))  # the middle of its revolution
    sampled = [b for b in out if isinstance(b, SampledBlock)]
    assert sampled[0].t0 == pytest.approx(9.025)  # the first sample at or after the start
    times = np.concatenate([b.times() for b in sampled])
    np.testing.assert_allclose(np.diff(times), 1 / FS)  # nothing lost, nothing doubled
    assert [b.label for b in out if isinstance(b, EventBlock)] == ["trigger start at 1200 rpm"]
    assert not any(isinstance(b, CountBlock) for b in out)


def test_a_full_pre_trigger_buffer_drops_its_oldest_blocks_and_counts_them():
    """Room for 5 blocks of a 20-block pre-trigger window: memory stays bounded and the
    samples dropped within the window are counted in the run file's drop counter."""
    room = 5 * 800
    trigger = SpeedTrigger(
        TriggerSpec.parse("rising:900", pre_s=2.0),
        EncoderChannel(name="enc", ppr=1),
        max_held_bytes=room,
    )
    out = []
    for block in blocks_of(12.0, speed_up_at=10.0):
        out += trigger.feed(block)
        assert trigger.held_bytes <= room + 800
    out += trigger.finish()
    written = sum(b.samples.size for b in out if isinstance(b, SampledBlock))
    counts = {(b.channel, b.counter): b.n for b in out if isinstance(b, CountBlock)}
    assert set(counts) <= {("acc", "dropped_samples"), ("enc", "dropped_edges")}
    dropped = counts["acc", "dropped_samples"]
    # the window: 8.025 s to the end at 12 s, 3975 samples; a block either way
    assert written + dropped == pytest.approx(3975, abs=100)
    assert dropped >= 1400 and trigger.dropped == sum(counts.values())


def test_events_wait_for_their_time_and_hold_up_no_data():
    """While open, an event waits until the speed has decided its time; one far after the
    data neither holds up the data nor reaches the run."""
    trigger = SpeedTrigger(
        TriggerSpec.parse("range:900:1500", pre_s=0.5), EncoderChannel(name="enc", ppr=1)
    )
    out = trigger.feed(EventBlock(1e6, "far"))
    for block in blocks_of(12.0, speed_up_at=10.0):
        out += trigger.feed(block)
        out += trigger.feed(EventBlock(block.t0 if isinstance(block, SampledBlock) else 0.0, "at"))
        assert trigger.held_bytes <= 8 * (800 + 16)  # 0.5 s, and the last revolution's blocks
    out += trigger.finish()
    events = [b for b in out if isinstance(b, EventBlock)]
    assert events[0].label == "trigger start at 1200 rpm"
    times = [e.t for e in events[1:]]
    assert all(e.label == "at" for e in events[1:]) and times == sorted(times)
    assert times == pytest.approx(np.arange(96, 120) * BLOCK_S)  # from 10.025 - 0.5 s on
    sampled = [b for b in out if isinstance(b, SampledBlock)]
    assert sampled[0].t0 == pytest.approx(9.525) and sampled[-1].t0 == pytest.approx(11.9)


# -- events: written by the run writer, posted by sinks and other threads ----------------------


def test_the_writer_keeps_events_and_cuts_long_labels(tmp_path):
    path = tmp_path / "run.h5"
    with RunWriter(path, [SampledChannel(name="acc", fs=100.0, unit="m/s^2")]) as writer:
        writer.write(EventBlock(0.5, "limit exceeded: 31 m/s^2", channel="acc"))
        writer.write(EventBlock(1.5, "é" * 300))  # 600 bytes of UTF-8
    with open_run(path) as run:
        times, labels = run.events()
    np.testing.assert_allclose(times, [0.5, 1.5])
    assert labels[0] == "acc: limit exceeded: 31 m/s^2"
    assert labels[1].endswith("…") and set(labels[1][:-1]) == {"é"}
    assert len(labels[1].encode()) <= EVENT_LABEL_BYTES
    with pytest.raises(ValueError, match="t=nan must be a finite number"):
        EventBlock(float("nan"), "x")  # refused where it is made, not in the recording


class Alarms:
    """A sink that posts events: from a thread of its own once bound, and from its own
    `write` at the first accelerometer block from 1.05 s (1.1 s)."""

    def __init__(self) -> None:
        self.recorder = None
        self.received: list[EventBlock] = []
        self.thread: threading.Thread | None = None
        self.alarmed = False

    def bind(self, recorder) -> None:
        assert self.recorder is None  # once
        self.recorder = recorder

        def notes() -> None:
            for i in range(20):
                recorder.post(EventBlock(0.2 * i, f"note {i}"))

        self.thread = threading.Thread(target=notes)
        self.thread.start()

    def write(self, block) -> None:
        if isinstance(block, EventBlock):
            self.received.append(block)
        elif isinstance(block, SampledBlock) and block.t0 >= 1.05 and not self.alarmed:
            self.alarmed = True
            self.recorder.post(EventBlock(block.t0, "limit exceeded", channel=block.channel))


def test_events_posted_by_a_sink_and_a_thread_reach_every_sink_in_order(tmp_path):
    sink = Alarms()
    path, _ = acquire(parse(tmp_path, bench_text()), tmp_path / "run.h5", extra_sinks=[sink])
    sink.thread.join()
    expected = [f"note {i}" for i in range(20)]  # at 0, 0.2, ... 3.8 s
    with open_run(path) as run:
        times, labels = run.events()
    assert [x for x in labels if x.startswith("note")] == expected
    (alarm,) = [t for t, x in zip(times, labels, strict=True) if x == "acc: limit exceeded"]
    assert alarm == pytest.approx(1.1)
    assert [b.label for b in sink.received] == [*expected, "limit exceeded"]
    assert sink.recorder.late_events == 0
    sink.recorder.post(EventBlock(5.0, "too late"))
    assert sink.recorder.late_events == 1
    with pytest.raises(TypeError, match="EventBlock"):
        sink.recorder.post(CountBlock("acc", "dropped_samples"))


def test_posted_events_go_through_the_trigger(tmp_path):
    """Only the events within the run (0.88 s to 3.04 + 0.3 s) are written."""
    sink = Alarms()
    spec = TriggerSpec.parse("range:1550:2900", post_s=0.3)
    path, _ = acquire(
        parse(tmp_path, bench_text()).with_trigger(spec), tmp_path / "run.h5", extra_sinks=[sink]
    )
    sink.thread.join()
    with open_run(path) as run:
        times, labels = run.events()
    by_time = [label for _, label in sorted(zip(times, labels, strict=True))]
    notes = [f"note {i}" for i in range(6, 16)]  # at 1.2 ... 3.0 s
    expected = ["trigger start at 1550 rpm", "note 5", "acc: limit exceeded", *notes]
    assert by_time == [*expected, "trigger stop at 2900 rpm", "note 16"]


@pytest.mark.skipif(find_spec("rerun") is None, reason="rerun-sdk is not installed")
def test_the_live_view_logs_events_as_text(tmp_path, capsys):
    config = tmp_path / "bench.toml"
    config.write_text(bench_text())
    rrd = tmp_path / "live.rrd"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(config), "--out", str(tmp_path / "run.h5"),
        "--rrd", str(rrd), "--trigger", "range:1500:3000",
    )  # fmt: skip
    assert code == 0, err
    texts = [v[0] for v in column(rrd, "/events", "TextLog:text")]
    assert texts == ["trigger start at 1500 rpm", "trigger stop at 3000 rpm"]


# -- configuration: [trigger] and the command line ---------------------------------------------


@pytest.mark.parametrize(
    ("table", "message"),
    [
        (
            'mode = "sideways"',
            "unknown trigger mode 'sideways' (modes: range, rising, falling) (bench.toml: trigger.mode)",
        ),
        ("rpm_low = 1000", "is required (range, rising, falling) (bench.toml: trigger.mode)"),
        (
            'mode = "range"\nrpm_low = 1200',
            "is required for a range trigger (bench.toml: trigger.rpm_high)",
        ),
        (
            'mode = "range"\nrpm_low = 3000\nrpm_high = 1200',
            "must be below rpm_high (3000 >= 1200) (bench.toml: trigger.rpm_low)",
        ),
        (
            'mode = "range"\nrpm_low = 1000\nrpm_high = 2000\nrpm_start = 1500',
            "goes with a rising or falling trigger, not range (bench.toml: trigger.rpm_start)",
        ),
        (
            'mode = "rising"\nrpm_low = 1000',
            "goes with a range trigger, not rising (bench.toml: trigger.rpm_low)",
        ),
        (
            'mode = "falling"\nrpm_start = 1000\nrpm_stop = 2000',
            "must be below rpm_start for a falling trigger (2000 >= 1000) (bench.toml: trigger.rpm_stop)",
        ),
        (
            'mode = "rising"\nrpm_start = "fast"',
            "must be a number, got 'fast' (bench.toml: trigger.rpm_start)",
        ),
        (
            'mode = "rising"\nrpm_start = 1e9',
            "must be at most 100000 rpm (bench.toml: trigger.rpm_start)",
        ),
        (
            'mode = "rising"\nrpm_start = 1500\npre_s = -1',
            "must be 0 ... 1e+06 s, got -1 (bench.toml: trigger.pre_s)",
        ),
        (
            'mode = "rising"\nrpm_start = 1500\nchannel = "acc"',
            "'acc' is not an encoder or tacho sensor (encoders: enc) (bench.toml: trigger.channel)",
        ),
        (
            'mode = "rising"\nrpm_start = 1500\nlevel = 2',
            "unknown key 'level' (allowed: channel, mode, ",
        ),
    ],
)
def test_a_wrong_trigger_table_is_one_line_naming_the_field(tmp_path, table, message):
    with pytest.raises(ConfigError) as info:
        parse(tmp_path, bench_text() + "[trigger]\n" + table + "\n")
    assert message.replace("(bench.toml", f"({tmp_path / 'bench.toml'}") in str(info.value)


def test_the_trigger_table_is_read(tmp_path):
    table = (
        '[trigger]\nmode = "falling"\nrpm_start = 3000\npre_s = 2\npost_s = 1\nchannel = "enc"\n'
    )
    bench = parse(tmp_path, bench_text() + table)
    assert bench.trigger == TriggerSpec("falling", rpm_start=3000, pre_s=2, post_s=1, channel="enc")
    assert bench.trigger.describe() == "falling 3000 rpm"
    assert parse(tmp_path, bench_text()).trigger is None


def test_command_line_options_override_the_table(tmp_path):
    base = TriggerSpec("range", rpm_low=1200, rpm_high=3000, pre_s=2.0, channel="enc")
    spec = trigger_options(base, trigger="rising:1500:3000")
    assert spec == TriggerSpec("rising", rpm_start=1500, rpm_stop=3000, pre_s=2.0, channel="enc")
    assert trigger_options(base, post_s=0.5) == TriggerSpec(
        "range", rpm_low=1200, rpm_high=3000, pre_s=2.0, post_s=0.5, channel="enc"
    )
    assert trigger_options(base, trigger="off") is None
    assert trigger_options(base) is base and trigger_options(None) is None


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            ["--trigger", "range:3000:1200"],
            "range:3000:1200: rpm_low must be below rpm_high (3000 >= 1200) (--trigger)",
        ),
        (
            ["--trigger", "range:1200"],
            "expected range:LOW:HIGH, rising:START[:STOP], falling:START[:STOP] (rpm) or off, got 'range:1200' (--trigger)",
        ),
        (["--trigger", "rising:fast"], "'fast' is not a speed in rpm"),
        (["--trigger", "sideways:1500"], "got 'sideways:1500' (--trigger)"),
        (
            ["--trigger", "rising:1500:1000"],
            "rpm_stop must be above rpm_start for a rising trigger (1000 <= 1500) (--trigger)",
        ),
        (["--trigger", "rising:-5"], "rising:-5: rpm_start=-5.0 must not be negative (--trigger)"),
        (
            ["--trigger", "rising:1500", "--pre-trigger", "-1"],
            "must be 0 ... 1e+06 s, got -1.0 (--pre-trigger)",
        ),
        (
            ["--post-trigger", "1"],
            "needs a trigger (--trigger, or [trigger] in the bench configuration) (--post-trigger)",
        ),
        (["--trigger", "off", "--pre-trigger", "1"], "needs a trigger"),
    ],
)
def test_a_wrong_trigger_option_is_one_line(tmp_path, capsys, options, message):
    config = tmp_path / "bench.toml"
    config.write_text(bench_text())
    out = tmp_path / "run.h5"
    code, _, err = run_cli(capsys, "acquire", "--config", str(config), "--out", str(out), *options)
    assert_one_line_error(code, err, message)
    assert sorted(tmp_path.iterdir()) == [config]


def test_acquire_takes_the_trigger_options(tmp_path, capsys):
    config = tmp_path / "bench.toml"
    config.write_text(bench_text() + '[trigger]\nmode = "rising"\nrpm_start = 2000\npre_s = 0.1\n')
    out = tmp_path / "run.h5"
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(config), "--out", str(out),
        "--trigger", "range:1500:3000", "--post-trigger", "0.2",
    )  # fmt: skip
    assert code == 0, err
    with open_run(out) as run:
        times, labels = run.events()
        acc = run.sampled["acc"].read()
    assert labels == ["trigger start at 1500 rpm", "trigger stop at 3000 rpm"]
    assert acc.t0 == pytest.approx(times[0] - 0.1, abs=0.001)  # the table's pre_s is kept
    assert acc.t0 + acc.samples.size / 51200 == pytest.approx(times[1] + 0.2, abs=0.001)
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(config), "--out", str(out), "--force",
        "--trigger", "off",
    )  # fmt: skip
    assert code == 0, err
    with open_run(out) as run:
        assert run.events()[1] == [] and run.sampled["acc"].read().t0 == 0.0


def test_never_opened_is_a_torsionlab_error(tmp_path):
    bench = parse(tmp_path, bench_text()).with_trigger(TriggerSpec.parse("falling:2000"))
    with pytest.raises(
        TorsionlabError, match=r"never opened \(input stayed at 10\d\d-3\d\d\d rpm\)"
    ):
        acquire(bench, tmp_path / "run.h5")
    assert not Path(tmp_path / "run.h5").exists()
