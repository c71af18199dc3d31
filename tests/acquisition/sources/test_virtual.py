"""The virtual bench: kinematics, encoder realism, pulse trains, CAN frames, response model."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.blocks import EdgeBlock, FrameBlock, SampledBlock
from torsionlab.acquisition.candecode import CanDecoder
from torsionlab.acquisition.kinematics import SPEED_SIGNAL, TORQUE_SIGNAL
from torsionlab.acquisition.sources import open_source
from torsionlab.acquisition.sources.virtual import ModalStandIn, Mode, VirtualBench
from torsionlab.errors import ConfigError

from support.paths import DBC

SENSORS = """
[[gear]]
input = "input"
output = "out"
ratio = 2.0
[[sensor]]
name = "enc"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = { source = "bench" }
[[sensor]]
name = "wheel"
kind = "encoder"
station = "input"
ppr = 60
missing_teeth = 2
live = { source = "bench" }
[[sensor]]
name = "tacho"
kind = "tacho"
station = "input"
ppr = 36
fs = 51200.0
threshold_low = 1.5
threshold_high = 3.5
live = { source = "bench" }
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "out"
fs = 5000.0
live = { source = "bench" }
[[sensor]]
name = "torque"
kind = "analog"
quantity = "torque"
unit = "N m"
fs = 1000.0
live = { source = "bench" }
[[sensor]]
name = "can0"
kind = "can"
live = { source = "bench" }
"""


def bench(options: str, *, sensors: str = SENSORS) -> VirtualBench:
    pace = "" if "realtime" in options else "realtime = false\n"
    text = f'[[source]]\nname = "bench"\ntype = "virtual"\n{pace}{options}\n{sensors}'
    config = parse_bench_config(text)
    source = open_source(config.sources["bench"], config.sensors)
    assert isinstance(source, VirtualBench)
    return source


def run(source: VirtualBench) -> dict[str, list]:
    source.start(0.0)
    out: dict[str, list] = {}
    while not source.finished:
        for block in source.read(timeout=1.0):
            name = block.bus if isinstance(block, FrameBlock) else block.channel
            out.setdefault(name, []).append(block)
    source.stop()
    return out


def edges(blocks: list) -> np.ndarray:
    return np.concatenate([b.timestamps() for b in blocks])


def test_steady_speed_edges_and_samples():
    blocks = run(
        bench(
            "profile = 'steady'\nrpm = 1500\nduration = 2.0\nstatic_amplitude_rad = 0.0\nnoise_rms = 0.0"
        )
    )
    enc = edges(blocks["enc"])
    # output shaft at 750 rpm: 12.5 rev/s, 750 edges/s, 80 MHz ticks
    assert enc.size == pytest.approx(1500, abs=1)
    np.testing.assert_allclose(np.diff(enc), 1 / 750, atol=1.5 / 80e6)
    assert all(isinstance(b, EdgeBlock) and b.timebase_hz == 80e6 for b in blocks["enc"])
    wheel = edges(blocks["wheel"])
    gaps = np.diff(wheel) / (1 / 1500)
    assert np.sum(np.isclose(gaps, 3.0, atol=0.01)) == pytest.approx(
        50, abs=1
    )  # 60-2: one 3-pitch gap per rev
    acc = np.concatenate([b.samples for b in blocks["acc"]])
    assert acc.size == 10000 and np.allclose(acc, 0.0)
    torque = np.concatenate([b.samples for b in blocks["torque"]])
    t = np.arange(2000) / 1000.0
    np.testing.assert_allclose(torque, 150 + 100 * np.cos(2 * 2 * np.pi * 25 * t), atol=1e-9)
    assert all(isinstance(b, SampledBlock) for b in blocks["tacho"])


def test_runup_speed_and_can_frames():
    blocks = run(bench("rpm_start = 1000\nrpm_stop = 3000\nduration = 4.0"))
    frames = np.concatenate([b.frames for b in blocks["can0"]])
    assert frames.size == 400
    result = CanDecoder(DBC.read_text(), DBC.name).decode(frames)
    assert result.unknown == 0
    t, rpm = result.series[SPEED_SIGNAL]
    np.testing.assert_allclose(rpm, 1000 + 500 * t, atol=0.125)
    t, torque = result.series[TORQUE_SIGNAL]
    np.testing.assert_allclose(
        torque, 150 + 100 * np.cos(2 * np.pi / 30 * (1000 * t + 250 * t**2)), atol=0.05
    )
    enc = edges(blocks["enc"])
    per_rev = enc[60:] - enc[:-60]
    rpm_out = 60 / per_rev
    mid = 0.5 * (enc[60:] + enc[:-60])
    np.testing.assert_allclose(rpm_out, (1000 + 500 * mid) / 2, rtol=2e-3)


def test_tooth_errors_missing_and_extra_pulses():
    options = (
        "profile = 'steady'\nrpm = 1200\nduration = 10.0\nstatic_amplitude_rad = 0.0\n"
        "tooth_error_deg = 0.1\nbutt_joint_deg = 1.0\nmissing_pulse_rate = 0.002\nextra_pulse_rate = 0.001\nseed = 3"
    )
    source = bench(options)
    blocks = run(source)
    enc = edges(blocks["enc"])  # 600 rpm output, 10 s: 6000 edges before errors
    assert 5970 < enc.size < 6010
    doubled = np.sum(np.diff(enc) < 1e-5)
    assert 1 <= doubled <= 15
    errors = source._wheels["enc"].spacing_errors
    assert errors[0] - np.mean(errors[1:]) == pytest.approx(np.deg2rad(1.0), abs=np.deg2rad(0.35))


def test_modal_stand_in_peaks_at_its_modes():
    model = ModalStandIn(modes=(Mode(50.0, 0.02),), order=2.0, static_amplitude=1e-4)
    rpm = np.linspace(1000, 2000, 2001)  # 2nd order sweeps 33 ... 67 Hz
    theta = np.full_like(rpm, np.pi / 4)  # sin(2 theta + phase) at the phase lag of 90 degrees
    amplitude = np.array(
        [abs(model.vibration("x", np.array([0.0, np.pi / 4]), np.array([r, r]))).max() for r in rpm]
    )
    assert rpm[np.argmax(amplitude)] == pytest.approx(1500, abs=1)
    assert amplitude.max() == pytest.approx(1e-4 / (2 * 0.02), rel=1e-3)
    assert theta.size == rpm.size


def test_the_stand_in_response_is_linear_in_the_torque_fluctuation():
    """Half the torque fluctuation, half the vibration (the paper's Figs. 12-13 on the bench)."""
    amplitudes = {}
    for torque in (100.0, 50.0):
        source = bench(f"profile = 'steady'\nrpm = 1500\nduration = 1.0\nnoise_rms = 0.0\n"
                       f"torque_amplitude = {torque}")  # fmt: skip
        samples = np.concatenate([b.samples for b in run(source)["acc"]])
        amplitudes[torque] = np.ptp(samples)
    assert amplitudes[100.0] > 0
    assert amplitudes[50.0] / amplitudes[100.0] == pytest.approx(0.5, rel=1e-9)


def test_real_time_pacing():
    import time

    source = bench("profile = 'steady'\nduration = 0.5\nrealtime = true")
    start = time.monotonic()
    run(source)
    assert time.monotonic() - start >= 0.45


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ("profile = 'sweep'", "must be 'runup' or 'steady'"),
        ("rpm_start = 'fast'", "rpm_start"),
        ("modes = [{ frequency = 3 }]", "frequency_hz"),
        ("rpmm = 5", "unknown option 'rpmm'"),
        ("can_period_s = 0", r"must be in \[1e-05, 10\] s"),
    ],
)
def test_bad_options(options, message):
    with pytest.raises(ConfigError, match=message):
        bench(options)


ENCODER = '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 60\nlive = { source = "bench" }\n'


@pytest.mark.parametrize(
    ("options", "field", "message"),
    [
        ("rpm_stop = nan", "rpm_stop", "rpm_stop=nan must be a finite number"),
        ("rpm_stop = 1e12", "rpm_stop", "must be at most 100000 rpm"),
        ("rpm_start = -1000", "rpm_start", "rpm_start=-1000 must not be negative"),
        ("profile = 'steady'\nrpm = inf", "rpm", "rpm=inf must be a finite number"),
        ("duration = 1e7", "duration", "must be at most 1e+06 s"),
        ("duration = nan", "duration", "duration=nan must be a positive finite number"),
        ("duration = -1.0", "duration", "must be a positive finite number"),
        ("block_s = 0", "block_s", "must be in (0, 10]"),
        ("block_s = 1e9", "block_s", "must be in (0, 10]"),
        ("block_s = nan", "block_s", "must be a finite number"),
        ("can_period_s = 1e-9", "can_period_s", "must be in [1e-05, 10] s"),
        ("filler_frames_per_s = 1e12", "filler_frames_per_s", "must be in [0, 100000]"),
        ("filler_frames_per_s = -1", "filler_frames_per_s", "must be in [0, 100000]"),
        ("torque_mean = inf", "torque_mean", "must be a finite number"),
        ("torque_amplitude = 1e9", "torque_amplitude", "must be in [-1e+07, 1e+07] N m"),
        ("missing_pulse_rate = 2", "missing_pulse_rate", "must be in [0, 1]"),
        ("extra_pulse_rate = -0.1", "extra_pulse_rate", "must be in [0, 1]"),
        ("tooth_error_deg = 1e3", "tooth_error_deg", "must be in [0, 10]"),
        ("butt_joint_deg = -90", "butt_joint_deg", "must be in [-10, 10]"),
        ("noise_rms = -1", "noise_rms", "must be in [0, inf]"),
        ("noise_rms = nan", "noise_rms", "must be a finite number"),
        ("seed = -1", "seed", "must be an integer >= 0"),
        ("seed = 1.5", "seed", "must be an integer >= 0"),
        ("order = 0", "order", "must be in (0, 1000]"),
        ("order = 1e9", "order", "must be in (0, 1000]"),
        ("lever_m = 1e3", "lever_m", "must be in (0, 10]"),
        ("static_amplitude_rad = 10", "static_amplitude_rad", "must be in [0, 1] rad"),
        ("modes = [{ frequency_hz = nan }]", "modes", "frequency_hz must be a finite number"),
        ("modes = [{ frequency_hz = 'fast' }]", "modes", "frequency_hz must be a number"),
        ("modes = [{ frequency_hz = 50, damping_ratio = 0 }]", "modes", "damping_ratio must be"),
        ("modes = [{ frequency_hz = 50, shape = { out = inf } }]", "modes", "out must be a finite"),
        ("rpmm = 5", "", "unknown option 'rpmm'"),
    ],
)
def test_options_beyond_the_limits_name_the_option(options, field, message):
    """docs/bench-config.md, "Limits": refused when the bench opens, before a block is made;
    NaN without a RuntimeWarning first."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ConfigError) as info:
            bench(options, sensors=ENCODER)
    assert info.value.where == "<bench config>: source 'bench'" + (f".{field}" if field else "")
    assert message in info.value.message


@pytest.mark.parametrize(
    ("options", "sensors", "what"),
    [
        (  # a 2**20-line encoder at 100 000 rpm: 1.7e9 edges/s
            "profile = 'steady'\nrpm = 100000\nduration = 1.0",
            ENCODER.replace("ppr = 60", "ppr = 1048576"),
            "edges (ppr 1048576 at 100000 rpm) per block",
        ),
        (
            "block_s = 5.0",
            '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 1e7\nlive = { source = "bench" }\n',
            "5e+07 samples (fs 1e+07 Hz) per block",
        ),
    ],
)
def test_blocks_too_large_are_refused_before_they_are_made(options, sensors, what):
    with pytest.raises(ConfigError) as info:
        bench(options, sensors=sensors)
    assert info.value.where == "<bench config>: source 'bench'.block_s"
    assert what in info.value.message and "more than 1e+07" in info.value.message


def test_the_file_is_named_in_errors(tmp_path):
    path = tmp_path / "bench.toml"
    text = f'[[source]]\nname = "bench"\ntype = "virtual"\nrpm_stop = 1e12\n{ENCODER}'
    config = parse_bench_config(text, path=path)
    with pytest.raises(ConfigError) as info:
        open_source(config.sources["bench"], config.sensors)
    assert info.value.where == f"{path}: source 'bench'.rpm_stop"
