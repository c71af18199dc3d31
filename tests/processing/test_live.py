"""Live processing (processing/live.py): the same answers as ``process``, as blocks arrive."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.blocks import EdgeBlock, SampledBlock
from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.limits import Limit, parse_limit
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.processing.live import LiveBins, LiveProcessor, LiveReference
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.runprocess import process_run

BENCH = """
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
profile = "runup"
rpm_start = 1000
rpm_stop = 3000
duration = 16.0
realtime = false
[[sensor]]
name = "enc_input"
kind = "encoder"
station = "input"
ppr = 60
live = { source = "bench" }
[[sensor]]
name = "enc_out"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = { source = "bench" }
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "out"
fs = 12800.0
live = { source = "bench" }
"""


@pytest.fixture(scope="module")
def runup(tmp_path_factory):
    """A 16 s run-up of the virtual bench and what ``process`` makes of it."""
    path = tmp_path_factory.mktemp("live") / "run.h5"
    acquire(parse_bench_config(BENCH), path)
    return path, process_run(path)


def replay(path, processor: LiveProcessor, block_s: float = 0.1) -> None:
    """Feed a run file's encoders and sampled channels to ``processor`` as a recorder would:
    in blocks of ``block_s`` s, in time order."""
    with open_run(path) as run:
        duration = max(e.read().max() for e in run.encoders.values())
        for k in range(int(np.ceil(duration / block_s)) + 1):
            a, b = k * block_s, (k + 1) * block_s
            for name, encoder in run.encoders.items():
                edges = encoder.read(t_start=a, t_stop=b)
                if edges.size:
                    processor.add(EdgeBlock(name, edges))
            for name, channel in run.sampled.items():
                for block in channel.segments(a, b):
                    processor.add(SampledBlock(name, block.t0, block.fs, block.samples))


@pytest.fixture(scope="module")
def live(runup):
    path, _ = runup
    with open_run(path) as run:
        specs = [e.spec for e in run.encoders.values()] + [s.spec for s in run.sampled.values()]
    processor = LiveProcessor(
        specs,
        rpm_range=(0.0, 4000.0),
        limits=[
            Limit("order", "acc", 1e-9, order=2.0),
            parse_limit("order:enc_out:4:1e9"),
            Limit("twist", "enc_input", 1e-9, other="enc_out"),
            Limit("twist", "enc_out", 1.0, other="enc_input"),
        ],
    )
    processor.start()
    replay(path, processor)
    processor.close(timeout_s=60.0)
    return processor.take()


@pytest.mark.parametrize("name", ["enc_input", "enc_out", "acc"])
def test_rms_per_rpm_is_what_process_gives(runup, live, name):
    _, results = runup
    station = {s.name: s for s in results.stations}[name]
    rpm, rms, _ = live.rms[name]
    inside = (rpm > 1100) & (rpm < 2900)  # the run-up's ends: partial bins
    assert inside.sum() > 50
    expected = np.interp(rpm[inside], station.rms.rpm, station.rms.rms)
    np.testing.assert_allclose(rms[inside], expected, rtol=0.05)
    assert np.median(np.abs(rms[inside] / expected - 1)) < 0.01


@pytest.mark.parametrize("name", ["enc_input", "enc_out", "acc"])
def test_order_cuts_are_the_blocks_process_gives(runup, live, name):
    _, results = runup
    cut = {s.name: s for s in results.stations}[name].cuts[2.0]
    t, rpm, magnitude = live.cuts[name][2.0]
    assert t.size >= 0.9 * cut.t.size
    # the same blocks: at the same times and speeds
    index = np.abs(cut.t[None, :] - t[:, None]).argmin(axis=1)
    np.testing.assert_allclose(cut.t[index], t, atol=1e-4)
    known = np.isfinite(cut.rpm[index])
    np.testing.assert_allclose(cut.rpm[index][known], rpm[known], rtol=1e-3)
    ok = np.isfinite(magnitude) & (rpm > 1100) & np.isfinite(cut.magnitude[index])
    ratio = magnitude[ok] / cut.magnitude[index][ok]
    assert np.median(np.abs(ratio - 1)) < 0.02


def test_the_map_grows_over_the_speeds_run_through(live):
    result = live.maps["acc"]
    assert result.rpm.min() < 1100 and result.rpm.max() > 2900
    assert result.magnitude.shape == (result.rpm.size, result.axis.size)
    assert 2.0 in result.axis.tolist()


def test_an_order_above_its_limit_raises_one_alarm_per_excursion(live):
    alarms = [a for a in live.alarms if a.limit.channel == "acc"]
    assert alarms, "an order always above 1e-9 must raise an alarm"
    times = np.array([a.t for a in alarms])
    assert np.all(np.diff(times) >= 2.0)  # quiet for ALARM_HOLD_S after each
    assert "alarm: acc order 2 above 1e-09" in alarms[0].label
    assert not [a for a in live.alarms if a.limit.channel == "enc_out"]  # never above 1e9


def test_a_twist_above_its_limit_raises_an_alarm(runup, live):
    """The twist between the two stations, input-referred, as ``twist`` gives it offline."""
    alarms = [a for a in live.alarms if a.limit.kind == "twist"]
    assert alarms and all(a.limit.channel == "enc_input" for a in alarms)  # 1 rad: never
    assert all(1e-6 < a.value < 0.1 and 900 < a.rpm < 3100 for a in alarms)


def test_nothing_was_dropped_or_restarted(live):
    assert live.notes == []
    assert live.lag_s and max(live.lag_s) < 60.0


def test_live_bins_give_one_value_per_pass():
    """A run-up then a coast-down through the same bins: each bin twice, each its RMS."""
    reference = LiveReference("updown")
    t = np.linspace(0.0, 20.0, 20001)
    rpm = np.where(t < 10, 1000 + 200 * t, 5000 - 200 * t)  # up to 3000 rpm and down
    reference.extend(t, rpm, np.cumsum(rpm) * 1e-3)
    bins = LiveBins(reference, bin_rpm=100.0, rpm_range=(0.0, 6000.0))
    x = np.where(t < 10, 1.0, 3.0)
    for part in np.array_split(np.arange(t.size), 37):
        bins.add(x[part], t[part])
    bins.close()
    centres, rms, ends = bins.done()
    assert np.all(np.diff(ends) >= 0)
    up = ends < 10.0
    assert set(np.round(centres[up]).tolist()) >= {1050.0 + 100 * k for k in range(18)}
    np.testing.assert_allclose(rms[up & (centres < 2800)], 1.0)
    np.testing.assert_allclose(rms[~up & (centres < 2800)], 3.0)
    assert (~up & (centres < 2800)).sum() >= 17  # and each bin again on the way down


def test_a_wavering_speed_does_not_end_a_pass():
    reference = LiveReference("wavering")
    t = np.linspace(0.0, 5.0, 5001)
    rpm = 1500.0 + 20.0 * np.sin(2 * np.pi * 3 * t)  # across the 1500 rpm bin edge
    reference.extend(t, rpm, np.cumsum(rpm) * 1e-3)
    bins = LiveBins(reference, bin_rpm=100.0, rpm_range=(0.0, 6000.0))
    bins.add(np.ones(t.size), t)
    assert bins.done()[0].size == 0  # both bins still open
    bins.close()
    assert sorted(bins.done()[0].tolist()) == [1450.0, 1550.0]


def test_a_limit_on_a_channel_not_processed_is_refused():
    specs = [
        EncoderChannel(name="enc", ppr=60, station="input"),
        SampledChannel(name="acc", fs=1000.0, unit="m/s^2", quantity="acceleration"),
    ]
    with pytest.raises(ValueError, match="'nope' is not processed"):
        LiveProcessor(specs, limits=[Limit("order", "nope", 1.0, order=2.0)])
    with pytest.raises(ValueError, match="twist is between two encoders"):
        LiveProcessor(specs, limits=[Limit("twist", "enc", 1.0, other="acc")])


def test_without_an_encoder_nothing_is_processed():
    specs = [SampledChannel(name="acc", fs=1000.0, unit="m/s^2", quantity="acceleration")]
    processor = LiveProcessor(specs)
    assert not processor.active
    processor.start()
    processor.add(SampledBlock("acc", 0.0, 1000.0, np.zeros(100)))
    processor.close()
    assert processor.take().rms == {}


def test_a_keyphasor_rig_with_a_runup_and_a_coast_down(tmp_path):
    """Another rig's shape: a 1-pulse keyphasor (speed only), an accelerometer logged at
    2 kHz, 600 -> 3600 -> 600 rpm. The live order cuts follow the rig's known response
    (single-degree-of-freedom modes) on both sweeps; the RMS bins come once per pass."""
    from support.rigs import Rig

    rig = Rig()
    path = rig.write(tmp_path / "rig.h5", ppr=1)
    with open_run(path) as run:
        specs = [e.spec for e in run.encoders.values()] + [s.spec for s in run.sampled.values()]
    parameters = ProcessingParameters(order=1.0, more_orders=(4.0,))
    processor = LiveProcessor(specs, p=parameters, rpm_range=(500.0, 4000.0))
    assert processor.channels == ["acc"]  # the keyphasor gives the speed only
    with pytest.raises(ValueError, match="'tacho' gives the speed only"):
        LiveProcessor(specs, p=parameters, limits=[Limit("order", "tacho", 1.0, order=1.0)])
    processor.start()
    replay(path, processor)
    processor.close(timeout_s=60.0)
    update = processor.take()
    assert update.notes == [
        "tacho (1 per revolution) resolves torsional vibration of no order (order 4 asked): "
        "no torsional results, speed only"
    ]
    assert "tacho" not in update.rms
    for order in (1.0, 4.0):
        t, _, magnitude = update.cuts["acc"][order]
        expected = np.abs(rig.response(order, rig.rpm(t))) / np.sqrt(2)  # RMS
        for sweep in (t < 40.0, t >= 40.0):
            assert sweep.sum() > 100
            ratio = magnitude[sweep] / expected[sweep]
            assert np.percentile(np.abs(ratio - 1), 95) < 0.03
    _, _, ends = update.rms["acc"]
    assert (ends < 40.0).sum() > 100 and (ends >= 40.0).sum() > 100
