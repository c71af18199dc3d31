"""The openDAQ source on the SDK's reference devices: a recording whose rate, unit and times
come from the device, the configured sine and pulse train as known answers, edges from the
reference trigger block over the native protocol, each refusal in one line, a device lost
mid-run, and bounded reads and stops. The counter arithmetic is checked on constructed arrays
(no reference device counts edges)."""

from __future__ import annotations

import re
import sys
import threading
import time
from fractions import Fraction
from types import SimpleNamespace

import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire, live_sources
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import partial_path
from torsionlab.acquisition.sources import opendaq as daq_source
from torsionlab.acquisition.sources.opendaq import (
    MISSING_PACKAGE,
    TickClock,
    edges_from_counts,
    level_edges,
    origin_posix,
    signal_layout,
)
from torsionlab.errors import ConfigError, SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli
from support.paths import EXAMPLES
from support.viewers import bounded, free_port

NO_SDK = "the openDAQ SDK is not installed (pip install 'torsionlab[daq]')"

SINE_HZ, SINE_V, SQUARE_HZ = 13.0, 2.0, 20.0


@pytest.fixture(scope="module")
def sdk():
    return pytest.importorskip("opendaq", reason=NO_SDK)


def bench(source: str, *sensors: str) -> str:
    """A bench configuration with one ``[[source]]`` (its option lines) and ``sensors``."""
    return '[[source]]\nname = "daq"\ntype = "opendaq"\n' + source + "".join(sensors)


def analog(channel: str = "RefCh0", *, fs: float = 1000.0, unit: str = "V", name="ai0") -> str:
    return (
        f'[[sensor]]\nname = "{name}"\nkind = "analog"\nfs = {fs}\nunit = "{unit}"\n'
        f'live = {{ source = "daq", channel = "{channel}" }}\n'
    )


def encoder(channel: str, *, name: str, edge: str = "rising", timebase: str = "") -> str:
    return (
        f'[[sensor]]\nname = "{name}"\nkind = "encoder"\nppr = 1\nedge = "{edge}"\n{timebase}'
        f'live = {{ source = "daq", channel = "{channel}" }}\n'
    )


REFERENCE = 'connection = "daqref://device0"\n'


def opened(tmp_path, text: str):
    """The one source of a configuration, made (not started)."""
    (source,) = live_sources(config(tmp_path, text))
    return source


def refused(tmp_path, text: str, error=ConfigError) -> str:
    """The one line starting the source of ``text`` gives (the source stopped after)."""
    source = opened(tmp_path, text)
    try:
        with pytest.raises(error) as info:
            bounded(lambda: source.start(time.time()), 30)
    finally:
        source.stop()
    assert source.device is None and source.instance is None
    message = str(info.value)
    assert "\n" not in message
    return message


# -- a recording from the reference device -------------------------------------------------


@pytest.fixture(scope="module")
def recording(sdk, tmp_path_factory):
    """2 s of RefCh0 (a 13 Hz, 2 V sine, as analog) and RefCh1 (a 20 Hz square wave, as a
    tacho) at 2000 Hz, the device's rate set by ``sample_rate``."""
    tmp = tmp_path_factory.mktemp("opendaq")
    text = bench(
        REFERENCE
        + "sample_rate = 2000\n"
        + "channel_properties = { "
        + f'RefCh0 = {{ Waveform = "Sine", Frequency = {SINE_HZ}, Amplitude = {SINE_V} }}, '
        + f'RefCh1 = {{ Waveform = "Rect", Frequency = {SQUARE_HZ}, Amplitude = 2.5, DC = 2.5 }}'
        + " }\n",
        analog(fs=2000.0),
        '[[sensor]]\nname = "tacho"\nkind = "tacho"\nppr = 1\nfs = 2000.0\n'
        'threshold_low = 1.5\nthreshold_high = 3.5\nlive = { source = "daq", channel = "RefCh1" }\n',
    )
    started = time.time()
    path, stats = acquire(config(tmp, text), tmp / "run.h5", duration=2.0)
    return path, stats, time.time() - started


def test_rate_and_unit_in_the_run_file_are_the_devices(recording):
    path, stats, _ = recording
    with open_run(path) as run:
        ai0 = run.sampled["ai0"]
        assert (ai0.spec.fs, ai0.spec.unit) == (2000.0, "V")
        starts, _ = ai0.segment_table()
        assert starts.tolist() == [0]  # the device's ticks are contiguous: one segment
    assert stats.dropped == 0


def test_samples_cover_the_recording_at_the_devices_rate(recording):
    """Run time from the device's ticks: the first sample comes once the device is open (run
    time 0 is before it opens; the duration counts from when it is open), the last about 2 s
    later; none is missing in between (one segment, above)."""
    path, _, _ = recording
    with open_run(path) as run:
        block = run.sampled["ai0"].read()
    first, n = block.t0, block.samples.size
    assert 0.0 < first < 1.5
    assert block.t_end - first == pytest.approx(2.0, abs=0.25)
    assert n == pytest.approx(2.0 * 2000.0, rel=0.1)


def test_the_sine_is_the_configured_one(recording):
    path, _, _ = recording
    with open_run(path) as run:
        block = run.sampled["ai0"].read()
    t, v = block.times(), block.samples.astype(np.float64)
    spectrum = np.abs(np.fft.rfft(v * np.hanning(v.size), 16 * v.size))
    peak_hz = np.fft.rfftfreq(16 * v.size, 1 / block.fs)[np.argmax(spectrum)]
    assert peak_hz == pytest.approx(SINE_HZ, abs=0.05)
    basis = np.column_stack([np.sin(2 * np.pi * SINE_HZ * t), np.cos(2 * np.pi * SINE_HZ * t)])
    coefficients, *_ = np.linalg.lstsq(basis, v, rcond=None)
    assert np.hypot(*coefficients) == pytest.approx(SINE_V, rel=0.01)


def test_the_tacho_gives_edges_at_the_square_waves_frequency(recording):
    path, _, _ = recording
    with open_run(path) as run:
        edges = run.encoders["tacho"].read()
    periods = np.diff(edges)
    assert edges.size >= 0.9 * 2.0 * SQUARE_HZ
    assert np.median(periods) == pytest.approx(1 / SQUARE_HZ, rel=0.01)
    assert periods.max() < 1.1 / SQUARE_HZ  # no pulse lost


def test_the_example_configuration_records(sdk, tmp_path, capsys):
    out = tmp_path / "r.h5"
    code, _, err = run_cli(
        capsys,
        "acquire",
        "--config",
        str(EXAMPLES / "opendaq-reference.toml"),
        "--out",
        str(out),
        "--duration",
        "1.5",
    )
    assert code == 0, err
    with open_run(out) as run:
        assert run.sampled["ai0"].n_samples > 500 and run.encoders["tacho"].n_edges > 5


# -- reads, clocks and stops on the reference device ----------------------------------------


@pytest.fixture
def running(sdk, tmp_path):
    """A started source reading RefCh0, stopped at the end."""
    sources = []

    def start(options: str = "", sensors: str = "", origin: float | None = None):
        source = opened(tmp_path, bench(REFERENCE + options, sensors or analog()))
        sources.append(source)
        bounded(lambda: source.start(time.time() if origin is None else origin), 30)
        return source

    yield start
    for source in sources:
        source.stop()


def first_samples(source, seconds: float = 3.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        blocks = source.read(0.1)
        if blocks:
            return blocks
    pytest.fail("no samples")


def test_reads_wait_at_most_their_timeout(running):
    source = running(sensors=analog())
    for _ in range(5):
        started = time.monotonic()
        source.read(0.05)
        assert time.monotonic() - started < 0.5


def test_times_are_the_devices_clock_or_the_hosts(running):
    for clock in ("device", "host"):
        source = running(f'clock = "{clock}"\n')
        origin = source.origin_epoch
        (block, *_) = first_samples(source)
        now = time.time() - origin
        assert now - 1.0 < block.t0 <= now + 0.01, clock


def test_a_device_clock_far_off_the_computers_is_refused(running, monkeypatch):
    monkeypatch.setattr(daq_source, "origin_posix", lambda origin: 3600.0)  # an hour ahead
    with pytest.raises(SourceError, match=r"the device clock is \+3600.\d s off") as info:
        first_samples(running())
    assert 'set clock = "host"' in str(info.value)
    assert first_samples(running('clock = "host"\n'))


def test_stop_releases_the_device_and_is_safe_twice(running):
    source = running()
    instance = source.instance
    assert len(list(instance.devices)) == 1
    source.stop()
    assert len(list(instance.devices)) == 0 and source.device is None
    source.stop()
    with pytest.raises(SourceError, match="not running"):
        source.read(0.1)


def test_a_rate_changed_mid_run_stops_the_recording(running):
    source = running(sensors=analog(fs=1000.0))
    first_samples(source)
    source.device.set_property_value("GlobalSampleRate", 2000.0)
    with pytest.raises(SourceError) as info:
        for _ in range(50):
            source.read(0.1)
    assert "the device changed channel 'RefCh0' mid-run: sample rate 1000 Hz -> 2000 Hz" in str(
        info.value
    )


def test_a_device_that_stops_sending_is_an_error(running):
    source = running("stall_timeout_s = 0.5\n")
    first_samples(source)
    source.instance.remove_device(source.device)  # gone behind the source's back
    with pytest.raises(SourceError, match=r"no data from channel 'RefCh0' for 0.5 s"):
        bounded(lambda: [source.read(0.1) for _ in range(30)], 10)


# -- refusals, one line each ------------------------------------------------------------------


def test_a_missing_sdk_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "opendaq", None)  # import opendaq raises ImportError
    with pytest.raises(SourceError) as info:
        opened(tmp_path, bench(REFERENCE, analog()))
    assert str(info.value) == f"{MISSING_PACKAGE} ({tmp_path / 'bench.toml'}: source 'daq')"


def test_unknown_connection_kind_via_the_command_line(sdk, tmp_path, capsys):
    path = tmp_path / "bench.toml"
    path.write_text(bench('connection = "nosuch://x"\n', analog()))
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(path), "--out", str(tmp_path / "r.h5")
    )
    assert_one_line_error(
        code, err, "unknown kind of connection 'nosuch://x'", "daqref://", "source 'daq'.connection"
    )
    assert not (tmp_path / "r.h5").exists()


def test_a_device_that_is_not_there(sdk, tmp_path, capsys):
    path = tmp_path / "bench.toml"
    path.write_text(bench('connection = "daqref://device7"\n', analog()))
    code, _, err = run_cli(
        capsys, "acquire", "--config", str(path), "--out", str(tmp_path / "r.h5")
    )
    assert_one_line_error(
        code, err, "cannot open the openDAQ device 'daqref://device7'", "source 'daq'.connection"
    )
    message = refused(
        tmp_path, bench(f'connection = "daq.nd://127.0.0.1:{free_port()}"\n', analog()), SourceError
    )
    assert "cannot open the openDAQ device 'daq.nd://127.0.0.1:" in message


def test_a_device_that_never_answers_is_refused_in_time(sdk, tmp_path):
    """A port that accepts the connection and never says a word: refused after
    open_timeout_s, not after openDAQ's own 10 s request timeout."""
    import socket

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    port = listener.getsockname()[1]
    try:
        text = bench(f'connection = "daq.nd://127.0.0.1:{port}"\nopen_timeout_s = 0.5\n', analog())
        started = time.monotonic()
        message = refused(tmp_path, text, SourceError)
        assert time.monotonic() - started < 5.0
    finally:
        listener.close()
    assert message.startswith(
        f"cannot open the openDAQ device 'daq.nd://127.0.0.1:{port}': no answer within 0.5 s"
    )


@pytest.mark.parametrize(
    ("options", "sensors", "expected"),
    [
        (
            "",
            analog("RefCh9"),
            "'RefCh9' is neither a channel nor a signal of daqref://device0 "
            "(channels: RefCh0, RefCh1; signals: AI0, AI1) "
            "({path}: sensor 'ai0'.live.channel, source 'daq')",
        ),
        (
            "",
            analog(fs=2000.0),
            "the device samples channel 'RefCh0' at 1000 Hz, the sensor's fs is 2000 Hz "
            "(set fs = 1000, or sample_rate = 2000 on the source) "
            "({path}: sensor 'ai0'.fs, source 'daq')",
        ),
        (
            "",
            analog(unit="mV"),
            "the device gives channel 'RefCh0' in 'V', the sensor's unit is 'mV' "
            "({path}: sensor 'ai0'.unit, source 'daq')",
        ),
        (
            "properties = { EnableCANChannel = true }\n",
            analog("refcanch"),
            "channel 'refcanch' holds Struct samples, not numbers "
            "({path}: sensor 'ai0'.live.channel, source 'daq')",
        ),
        (
            "sample_rate = 5e6\n",
            analog(),
            "the device set GlobalSampleRate to 1000000.0, not 5000000.0; it takes 1 ... "
            "1e+06 ({path}: source 'daq'.sample_rate)",
        ),
        (
            "properties = { NoSuch = 1 }\n",
            analog(),
            "the device has no property 'NoSuch' (it has: NumberOfChannels, GlobalSampleRate, ",
        ),
        (
            'channel_properties = { RefCh1 = { Waveform = "Triangle" } }\n',
            analog(),
            "Waveform must be one of Sine, Rect, None, Counter, Constant, got 'Triangle' "
            "({path}: source 'daq'.channel_properties.RefCh1.Waveform)",
        ),
        (
            "channel_properties = { RefCh0 = { TestReadOnly = false } }\n",
            analog(),
            "TestReadOnly is read-only on channel 'RefCh0' "
            "({path}: source 'daq'.channel_properties.RefCh0.TestReadOnly)",
        ),
        (
            "channel_properties = { RefCh5 = { Frequency = 1.0 } }\n",
            analog(),
            "'RefCh5' is not a channel of daqref://device0 (channels: RefCh0, RefCh1) "
            "({path}: source 'daq'.channel_properties.RefCh5)",
        ),
        (
            "",
            encoder("RefCh0", name="enc", timebase="timebase_hz = 80e6\n"),
            "the device stamps channel 'RefCh0' with ticks at 1e+06 Hz, the sensor's "
            "timebase_hz is 8e+07 (set timebase_hz = 1e+06, or leave it out for edge times in "
            "s) ({path}: sensor 'enc'.timebase_hz, source 'daq')",
        ),
    ],
    ids=[
        "no-channel",
        "fs",
        "unit",
        "struct",
        "clamped-rate",
        "no-property",
        "selection",
        "read-only",
        "no-channel-for-properties",
        "timebase",
    ],
)
def test_each_mistake_is_one_line_naming_source_and_field(
    sdk, tmp_path, options, sensors, expected
):
    message = refused(tmp_path, bench(REFERENCE + options, sensors))
    assert message.startswith(expected.format(path=tmp_path / "bench.toml")), message


@pytest.mark.parametrize(
    ("options", "sensors", "expected"),
    [
        ("", analog(), "is required (: source 'daq'.connection)"),
        (REFERENCE + "rate = 3\n", analog(), "unknown key 'rate'"),
        (REFERENCE + 'clock = "gps"\n', analog(), "must be 'device' or 'host', got 'gps'"),
        (REFERENCE + "open_timeout_s = 0\n", analog(), "must be positive"),
        (REFERENCE + "stall_timeout_s = 1e9\n", analog(), "must be at most 600 s"),
        (REFERENCE + "sample_rate = 1e9\n", analog(), "sample_rate=1e+09 must be at most"),
        (REFERENCE + "properties = { A = [1] }\n", analog(), "properties.A"),
        (REFERENCE, analog(channel=""), "sensor 'ai0'.live.channel"),
    ],
)
def test_options_are_checked_before_anything_opens(sdk, tmp_path, options, sensors, expected):
    with pytest.raises(ConfigError) as info:
        opened(tmp_path, bench(options, sensors))
    message = str(info.value).replace(str(tmp_path / "bench.toml"), "")
    assert expected in message, message
    assert "\n" not in message


# -- edges over the native protocol, and a device lost mid-run -------------------------------


class TriggerServer:
    """An openDAQ instance serving a reference device over the native protocol, RefCh1 a
    20 Hz square wave fed to the reference trigger block (edge events, explicit domain)."""

    def __init__(self, sdk) -> None:
        builder = sdk.InstanceBuilder()
        builder.global_log_level = sdk.LogLevel.Off
        self.instance = sdk.InstanceFromBuilder(builder)
        self.instance.set_root_device("daqref://device0")
        channel = self.instance.channels_recursive[1]
        channel.set_property_value("Waveform", 1)  # Rect
        channel.set_property_value("Frequency", SQUARE_HZ)
        trigger = self.instance.add_function_block("RefFBModuleTrigger")
        trigger.input_ports[0].connect(channel.signals_recursive[0])
        server_type = sdk.IServerType.cast_from(
            self.instance.available_server_types["OpenDAQNativeStreaming"]
        )
        settings = server_type.create_default_config()
        self.port = free_port()
        settings.set_property_value("NativeStreamingPort", self.port)
        self.server = self.instance.add_server("OpenDAQNativeStreaming", settings)

    @property
    def connection(self) -> str:
        return f"daq.nd://127.0.0.1:{self.port}"

    def close(self) -> None:
        if self.server is not None:
            self.instance.remove_server(self.server)
            self.server = None


@pytest.fixture
def server(sdk):
    served = TriggerServer(sdk)
    yield served
    served.close()


def test_edges_of_the_trigger_block_over_the_network(server, tmp_path):
    """Rising edges (levels 1) of the events signal, and every edge as device ticks from its
    domain signal (values in s), both at the square wave's frequency."""
    text = bench(
        f'connection = "{server.connection}"\n',
        analog(),
        encoder("RefFBModuleTrigger_1/Sig/output", name="rising"),
        encoder("output_domain", name="ticks", timebase="timebase_hz = 1e6\n"),
    )
    path, stats = acquire(config(tmp_path, text), tmp_path / "run.h5", duration=2.5)
    with open_run(path) as run:
        rising = run.encoders["rising"].read()
        ticks = run.encoders["ticks"]
        raw = ticks.raw()
        assert ticks.spec.timebase_hz == 1e6 and raw.dtype == np.int64
        every = ticks.read()
        samples = run.sampled["ai0"].read()
    assert rising.size >= 10 and every.size >= 2 * rising.size - 2
    assert np.median(np.diff(rising)) == pytest.approx(1 / SQUARE_HZ, rel=0.01)
    assert np.median(np.diff(every)) == pytest.approx(0.5 / SQUARE_HZ, rel=0.01)
    assert np.isin(np.rint(rising * 1e6), raw).all()  # the same edges, from the same clock
    assert samples.t0 < rising[0] < samples.t_end  # and the samples' clock too
    assert stats.dropped == 0


def test_a_device_lost_mid_run_keeps_what_arrived(server, tmp_path):
    text = bench(f'connection = "{server.connection}"\n', analog())
    out = tmp_path / "run.h5"
    timer = threading.Timer(1.5, server.close)
    timer.start()
    try:
        with pytest.raises(SourceError) as info:
            bounded(lambda: acquire(config(tmp_path, text), out, duration=15.0), 30)
    finally:
        timer.cancel()
    assert re.match(
        rf"lost the openDAQ device '{re.escape(server.connection)}': \w+ is Reconnecting",
        str(info.value),
    ), str(info.value)
    with open_run(partial_path(out)) as run:
        assert run.sampled["ai0"].n_samples > 300


# -- the arithmetic, on constructed arrays -----------------------------------------------------


def test_counts_spread_evenly_over_each_interval():
    ticks = np.arange(0, 50, 10)
    counts = np.array([7, 7, 10, 10, 11])
    edges, last = edges_from_counts(ticks, counts)
    assert edges.tolist() == [13, 16, 20, 40] and last == (40, 11)
    more, _ = edges_from_counts(np.array([50]), np.array([12]), last)
    assert more.tolist() == [50]


def test_counts_in_pieces_equal_counts_at_once():
    rng = np.random.default_rng(3)
    ticks = np.cumsum(rng.integers(1, 1000, 500))
    counts = np.cumsum(rng.integers(0, 5, 500))
    whole, _ = edges_from_counts(ticks, counts)
    pieces, last = [], None
    for part in np.array_split(np.arange(500), 7):
        edges, last = edges_from_counts(ticks[part], counts[part], last)
        pieces.append(edges)
    np.testing.assert_array_equal(np.concatenate(pieces), whole)
    assert whole.size == counts[-1] - counts[0] and (np.diff(whole) >= 0).all()


def test_a_counter_wraps_or_restarts():
    ticks = np.array([0, 10, 20])
    assert edges_from_counts(ticks, np.array([254, 255, 1]), modulus=256)[0].tolist() == [
        10,
        15,
        20,
    ]
    assert edges_from_counts(ticks, np.array([50, 52, 1]))[0].tolist() == [5, 10, 20]


def test_a_counter_jump_beyond_reason_is_refused():
    with pytest.raises(ValueError, match="jumped by"):
        edges_from_counts(np.array([0, 1]), np.array([0, 10**12]))


def test_levels_pick_the_flanks():
    ticks, levels = np.array([1, 2, 3, 4]), np.array([1, 0, 1, 0])
    assert level_edges(ticks, levels, "rising").tolist() == [1, 3]
    assert level_edges(ticks, levels, "falling").tolist() == [2, 4]
    assert level_edges(ticks, levels, "both").tolist() == [1, 2, 3, 4]


def test_origins_and_clocks():
    assert origin_posix("1970-01-01T00:00:00Z") == 0.0
    assert origin_posix("2000-01-01T00:00:00") == 946684800.0  # no zone: UTC
    assert origin_posix("") is None
    resolution = Fraction(1, 80_000_000)
    clock = TickClock.from_origin(resolution, device_origin=10.0, run_origin=12.5)
    assert clock.origin_tick == 200_000_000
    assert clock.run_ticks(np.array([200_000_080])).tolist() == [80]
    assert clock.seconds(np.array([200_000_080]))[0] == pytest.approx(1e-6)


def descriptor(sample_type="Float64", unit="V", rule=None, resolution=None, span=None, origin=""):
    """A stand-in for an openDAQ data descriptor (the attributes the layout reads)."""
    return SimpleNamespace(
        sample_type=SimpleNamespace(name=sample_type),
        dimensions=[],
        unit=SimpleNamespace(symbol=unit),
        rule=rule,
        tick_resolution=(
            None if resolution is None else SimpleNamespace(numerator=1, denominator=resolution)
        ),
        value_range=None
        if span is None
        else SimpleNamespace(low_value=span[0], high_value=span[1]),
        origin=origin,
    )


def domain(rule_type: str, delta: int | None = None):
    rule = SimpleNamespace(type=SimpleNamespace(name=rule_type), parameters={"delta": delta})
    return descriptor("Int64", "s", rule, 1_000_000, origin="1970-01-01T00:00:00Z")


def test_the_layout_of_each_kind_of_signal():
    samples = signal_layout("analog", descriptor(), domain("Linear", 500))
    assert (samples.kind, samples.fs, samples.unit) == ("samples", 2000.0, "V")
    counts = signal_layout(
        "encoder", descriptor("UInt32", "", span=(0, 2**32 - 1)), domain("Linear", 1000)
    )
    assert (counts.kind, counts.modulus) == ("counts", 2**32)
    events = signal_layout("encoder", descriptor("UInt8", "", span=(0, 1)), domain("Explicit"))
    assert (events.kind, events.levels) == ("events", True)
    times = signal_layout("encoder", descriptor("Int64", "s", resolution=10**6), None)
    assert (times.kind, times.resolution) == ("times", Fraction(1, 10**6))


@pytest.mark.parametrize(
    ("kind", "value", "time_domain", "expected"),
    [
        ("analog", descriptor("Struct"), domain("Linear", 1), "holds Struct samples, not numbers"),
        ("analog", descriptor("ComplexFloat64"), domain("Linear", 1), "holds ComplexFloat64"),
        ("analog", descriptor(), domain("Explicit"), "is not sampled at a constant rate"),
        ("tacho", descriptor(), None, "has no time domain"),
        ("encoder", descriptor(unit="s"), domain("Linear", 1), "(periods?), not edges"),
        ("encoder", descriptor(unit="V"), None, "its values are in 'V', not in s"),
    ],
)
def test_signals_that_do_not_fit_their_sensor(kind, value, time_domain, expected):
    with pytest.raises(ValueError, match=re.escape(expected)):
        signal_layout(kind, value, time_domain)


def test_the_module_imports_without_the_sdk():
    assert daq_source.OpenDaqSource.type_name == "opendaq"
