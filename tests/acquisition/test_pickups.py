"""Edges of every real shape of speed pickup, against edge times known analytically.

Each fixture is shaped like the real thing: a once-per-rev optical tacho (+-2 V sine) or
keyphasor notch (5 % TTL pulse) at 1-2 kHz, a clipped input, an inductive gear-tooth
pickup whose amplitude grows with speed, a 60-2 wheel; with noise, DC offset and drift;
starting from and ending at rest. The shaft's speed is linear in time between knots, so
the angle and the time of every tooth are exact (``Profile``).
"""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.blocks import EdgeBlock, SampledBlock
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.pipeline import SensorPipeline
from torsionlab.acquisition.pulses import PulseEdgeDetector
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError, SourceError

TAU = 2 * np.pi
RPM = TAU / 60  # rad/s per rpm


class Profile:
    """Shaft speed linear in time between knots ``(t_s, rpm)``; angle and its inverse exact."""

    def __init__(self, *knots: tuple[float, float]) -> None:
        self.t = np.array([k[0] for k in knots], dtype=float)
        self.w = np.array([k[1] for k in knots], dtype=float) * RPM
        self.a = np.diff(self.w) / np.diff(self.t)
        steps = 0.5 * (self.w[1:] + self.w[:-1]) * np.diff(self.t)
        self.theta = np.concatenate([[0.0], np.cumsum(steps)])

    def _segment(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.a.size - 1)

    def angle(self, t: np.ndarray) -> np.ndarray:
        """Shaft angle (rad) at ``t`` (s)."""
        s = self._segment(t)
        tau = t - self.t[s]
        return self.theta[s] + self.w[s] * tau + 0.5 * self.a[s] * tau**2

    def speed(self, t: np.ndarray) -> np.ndarray:
        """Shaft speed (rad/s) at ``t`` (s)."""
        s = self._segment(t)
        return self.w[s] + self.a[s] * (t - self.t[s])

    def times_at(self, angle: np.ndarray) -> np.ndarray:
        """Times (s) the shaft passes ``angle`` (rad), for the angles it reaches."""
        angle = np.asarray(angle, dtype=float)
        angle = np.sort(angle[(angle > self.theta[0]) & (angle < self.theta[-1])])
        s = np.clip(np.searchsorted(self.theta, angle, side="right") - 1, 0, self.a.size - 1)
        d, w, a = angle - self.theta[s], self.w[s], self.a[s]
        return self.t[s] + 2 * d / (w + np.sqrt(w**2 + 2 * a * d))  # stable for a = 0

    def samples(self, fs: float) -> np.ndarray:
        """Sample times (s) over the profile."""
        return np.arange(round(self.t[-1] * fs)) / fs


def detect(x: np.ndarray, fs: float, block: int, **options) -> np.ndarray:
    """Edges of ``x`` streamed in blocks, with what the end of the stream releases."""
    detector = PulseEdgeDetector(fs, **options)
    parts = [detector.process(i / fs, x[i : i + block]) for i in range(0, x.size, block)]
    return np.concatenate([*parts, detector.finish()])


def every(profile: Profile, t_end: float, phase: float, per_rev: int = 1) -> np.ndarray:
    """Times the shaft angle passes ``phase + k 2 pi / per_rev`` before ``t_end``."""
    k = np.arange(int(profile.theta[-1] * per_rev / TAU) + 2)
    times = profile.times_at(phase + k * TAU / per_rev)
    return times[times < t_end]


def rms(error: np.ndarray) -> float:
    return float(np.sqrt(np.mean(error**2)))


def nearest(edges: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each edge, the index of the nearest true edge and the error (s)."""
    j = np.clip(np.searchsorted(truth, edges), 1, truth.size - 1)
    index = np.where(np.abs(edges - truth[j - 1]) < np.abs(edges - truth[j]), j - 1, j)
    return index, edges - truth[index]


SEED = int(os.environ.get("PICKUP_SEED", "20240611"))  # another seed: the bounds hold too


def white(sigma: float, n: int) -> np.ndarray:
    """White noise of RMS ``sigma``, the same in every run (``PICKUP_SEED`` to vary it)."""
    return np.random.default_rng(SEED).normal(0.0, sigma, n)


class TestOncePerRevSineTacho:
    """An optical tacho, +-2 V sine-like, 1 PPR at 2 kHz: 600 -> 3600 -> 600 rpm in 10 s."""

    fs = 2000.0
    profile = Profile((0.0, 600.0), (5.0, 3600.0), (10.0, 600.0))
    phase = 1.0  # rad: the signal is 2 sin(angle - phase)

    def signal(self, *, noise: float = 0.0, offset: float = 0.0) -> np.ndarray:
        t = self.profile.samples(self.fs)
        drift = 0.2 * np.sin(TAU * t / 20.0)  # slow baseline drift, 0.2 V
        clean = 2.0 * np.sin(self.profile.angle(t) - self.phase)
        return clean + offset + (drift if offset else 0.0) + white(noise, t.size)

    def truth(self, edge: str) -> np.ndarray:
        t_end = self.profile.samples(self.fs)[-1]
        rising = every(self.profile, t_end, self.phase)
        falling = every(self.profile, t_end, self.phase + np.pi)
        return {"rising": rising, "falling": falling}.get(
            edge, np.sort(np.concatenate([rising, falling]))
        )

    @pytest.mark.parametrize("edge", ["rising", "falling", "both"])
    def test_noise_free_every_edge_to_two_percent_of_a_sample(self, edge):
        edges = detect(self.signal(), self.fs, 500, edge=edge)
        truth = self.truth(edge)
        assert edges.size == truth.size == (350 if edge != "both" else 700)
        error = (edges - truth) * self.fs  # samples
        assert rms(error) < 0.02 and np.abs(error).max() < 0.05

    @pytest.mark.parametrize("edge", ["rising", "falling", "both"])
    def test_noise_offset_and_drift_stay_at_the_noise_limit(self, edge):
        """20 mV noise, 0.3 V offset, 0.2 V drift: timing as good as the noise allows."""
        noise = 0.02
        edges = detect(self.signal(noise=noise, offset=0.3), self.fs, 333, edge=edge)
        truth = self.truth(edge)
        assert edges.size == truth.size
        slope = 2.0 * self.profile.speed(truth) / self.fs  # V per sample at the crossing
        jitter = rms(noise / slope)  # noise-limited timing error, samples
        assert rms((edges - truth) * self.fs) < 1.25 * jitter  # about 0.1 samples


def test_clipped_sine():
    """A saturated input: a 6 V sine clipped at +-2 V, with noise."""
    fs, profile = 2000.0, Profile((0.0, 900.0), (4.0, 3000.0))
    t = profile.samples(fs)
    x = np.clip(6.0 * np.sin(profile.angle(t) - 0.5), -2.0, 2.0) + white(0.02, t.size)
    for edge, phase in (("rising", 0.5), ("falling", 0.5 + np.pi)):
        edges = detect(x, fs, 700, edge=edge)
        truth = every(profile, t[-1], phase)
        assert edges.size == truth.size
        assert rms((edges - truth) * fs) < 0.05  # steep flanks: the noise barely moves them


class TestKeyphasorNotch:
    """A 1 PPR TTL pulse of 5 % duty cycle (0/5 V) at 1 kHz: 300 -> 1200 -> 300 rpm."""

    fs = 1000.0
    profile = Profile((0.0, 300.0), (5.0, 1200.0), (10.0, 300.0))
    duty = 0.05

    def signal(self, *, drift: float = 0.0) -> np.ndarray:
        t = self.profile.samples(self.fs)
        turns = self.profile.angle(t) / TAU
        x = np.where(turns % 1.0 < self.duty, 5.0, 0.0) + white(0.05, t.size)
        return x + drift * np.sin(TAU * t / 10.0)

    @pytest.mark.parametrize("drift", [0.0, 1.0])
    @pytest.mark.parametrize("edge", ["rising", "falling", "both"])
    def test_edges_within_half_a_sample(self, edge, drift):
        """An ideal square sampled: a flank is anywhere between two samples (0.29 RMS)."""
        t_end = self.profile.samples(self.fs)[-1]
        rising = every(self.profile, t_end, 0.0)
        falling = every(self.profile, t_end, TAU * self.duty)
        truth = {"rising": rising, "falling": falling}.get(
            edge, np.sort(np.concatenate([rising, falling]))
        )
        edges = detect(self.signal(drift=drift), self.fs, 256, edge=edge)
        assert edges.size == truth.size
        error = (edges - truth) * self.fs
        assert np.abs(error).max() < 0.55 and rms(error) < 0.35


class TestInductivePickup:
    """60 teeth at 51.2 kHz; the voltage grows with speed (1 V per 1000 rpm, 2 mV noise).

    At rest for 0.2 s, run up to 3000 rpm in 3 s, coast down to rest in 3 s, at rest
    0.3 s; a 50 mV offset and 20 mV of drift. Edges are the zero crossings (rising).
    """

    fs = 51200.0
    noise = 0.002
    profile = Profile((0.0, 0.0), (0.2, 0.0), (3.2, 3000.0), (6.2, 0.0), (6.5, 0.0))

    @pytest.fixture(scope="class")
    @classmethod
    def run(cls):
        t = cls.profile.samples(cls.fs)
        volts_per_rad_s = 1.0 / (1000 * RPM)
        x = volts_per_rad_s * cls.profile.speed(t) * np.sin(60 * cls.profile.angle(t))
        x += 0.05 + 0.02 * np.sin(TAU * t / 13.0) + white(cls.noise, t.size)
        truth = every(cls.profile, t[-1], 0.0, per_rev=60)
        amplitude = volts_per_rad_s * cls.profile.speed(truth)
        return detect(x, cls.fs, 4096), truth, amplitude

    def test_no_edge_added_or_lost_once_the_amplitude_exceeds_noise(self, run):
        edges, truth, amplitude = run
        index, error = nearest(edges, truth)
        pitch = TAU / 60 / self.profile.speed(truth[index]) * self.fs  # samples per tooth
        assert np.unique(index).size == edges.size  # no two edges on one tooth
        assert (np.abs(error * self.fs) < 0.05 * pitch).all()  # no edge off its tooth
        strong = amplitude > 10 * self.noise
        assert np.isin(np.flatnonzero(strong), index).all()  # none lost
        assert edges.size == truth.size == 8999  # here every tooth is above 10 x noise

    def test_timing_at_speed(self, run):
        edges, truth, amplitude = run
        index, error = nearest(edges, truth)
        fast = amplitude[index] > 100 * self.noise  # above 200 rpm
        assert rms(error[fast] * self.fs) < 0.05  # samples; 0.03 measured


class TestSixtyMinusTwo:
    """A 60-2 wheel at 200 rpm sampled at 20 kHz: 100 samples a tooth, a 300-sample gap."""

    fs = 20000.0
    profile = Profile((0.0, 200.0), (3.0, 200.0))
    phase = 0.01  # rad: the wheel's angle at t = 0

    def teeth(self, offset: float) -> np.ndarray:
        """Times the wheel passes ``offset`` (rad) after each present tooth's start."""
        turns = np.arange(12)[:, None] * 60 + np.arange(58)[None, :]  # teeth 58, 59 missing
        times = self.profile.times_at(turns.ravel() * TAU / 60 + offset - self.phase)
        return times[times < self.profile.samples(self.fs)[-1]]

    def wheel(self) -> tuple[np.ndarray, np.ndarray]:
        """Tooth phase, and where the two missing teeth are."""
        t = self.profile.samples(self.fs)
        psi = 60 * (self.profile.angle(t) + self.phase)
        position = (psi / TAU) % 60  # in teeth
        return psi, (position > 57.75) & (position < 59.75)

    @pytest.mark.parametrize("edge", ["rising", "falling", "both"])
    def test_hall_sensor_square_teeth(self, edge):
        psi, gap = self.wheel()
        x = 5.0 * (0.5 + 0.5 * np.where(gap, -np.tanh(4.0), np.tanh(4.0 * np.sin(psi))))
        x += white(0.02, psi.size)
        rising, falling = self.teeth(0.0), self.teeth(np.pi / 60)
        truth = {"rising": rising, "falling": falling}.get(
            edge, np.sort(np.concatenate([rising, falling]))
        )
        edges = detect(x, self.fs, 1000, edge=edge)
        assert edges.size == truth.size  # nothing in the gap, nothing lost beside it
        assert np.abs(edges - truth).max() * self.fs < 0.15

    def test_inductive_sensor_tooth_centres(self):
        """The derivative of the tooth profile: zero for the whole gap, then a large swing."""
        psi, gap = self.wheel()
        x = np.where(gap, 0.0, np.cos(psi) / np.cosh(np.sin(psi)) ** 2) * 0.8
        x += 0.1 + white(0.005, psi.size)
        edges = detect(x, self.fs, 1000, edge="falling")
        truth = self.teeth(np.pi / 2 / 60)  # falling zero crossing: the tooth's centre
        assert edges.size == truth.size
        assert np.abs(edges - truth).max() * self.fs < 1.0  # 5 mV noise on a 0.4 V/rad flank

    def test_the_gap_stays_in_the_edge_times(self):
        edges = detect(
            5.0 * (np.sin(self.wheel()[0]) > 0) * ~self.wheel()[1], self.fs, 1000, edge="rising"
        )
        gaps = np.diff(edges) * self.fs
        assert np.sum(gaps > 250) == 10 and np.allclose(gaps[gaps < 250], 100, atol=0.6)


REST_S = 20.0


@pytest.mark.parametrize(
    ("shape", "options"),
    [
        ("noise around zero (an inductive pickup)", {}),
        ("a TTL input stuck high", {}),
        ("noise and a slow drift", {}),
        ("a random walk", {}),
        ("noise of a 1-bit quantizer", {}),
        ("50 Hz hum", {"min_peak_to_peak": 0.1}),
    ],
)
def test_a_shaft_at_rest_gives_no_edges_and_is_refused_at_the_end(shape, options):
    fs = 51200.0
    n = int(REST_S * fs)
    t = np.arange(n) / fs
    noise = white(0.01, n)
    x = {
        "noise around zero (an inductive pickup)": noise,
        "a TTL input stuck high": 5.0 + noise,
        "noise and a slow drift": 0.3 * np.sin(TAU * t / 7.0) + noise,
        "a random walk": np.cumsum(noise) * 0.1,
        "noise of a 1-bit quantizer": np.round(noise * 30),
        "50 Hz hum": 0.01 * np.sin(TAU * 50 * t) + noise * 0.1,
    }[shape]
    detector = PulseEdgeDetector(fs, name="tacho_front", **options)
    found = [detector.process(i / fs, x[i : i + 10000]) for i in range(0, n, 10000)]
    assert sum(e.size for e in found) == 0
    with pytest.raises(SourceError, match=r"no pulses: .*the shaft never turned") as info:
        detector.finish()
    assert info.value.where == "tacho_front"


def test_hum_alone_is_taken_for_pulses_unless_a_swing_is_required():
    """A periodic signal at rest cannot be told from pulses: ``min_peak_to_peak`` can."""
    fs = 5000.0
    t = np.arange(int(2 * fs)) / fs
    x = 0.01 * np.sin(TAU * 50 * t - 1.0) + white(0.001, t.size)
    assert detect(x, fs, 1000).size == 100
    with pytest.raises(SourceError, match=r"stays below min_peak_to_peak=0\.1"):
        detect(x, fs, 1000, min_peak_to_peak=0.1)


class TestStartFromRest:
    """3 s at rest (wherever the shaft stopped), then 0 -> 1200 rpm in 3 s, 2 s steady; 2 kHz."""

    fs = 2000.0
    profile = Profile((0.0, 0.0), (3.0, 0.0), (6.0, 1200.0), (8.0, 1200.0))

    @pytest.mark.parametrize("rest_angle", [1.0, 2.5, 4.0, 5.5])
    def test_sine_tacho_every_pulse_after_the_start(self, rest_angle):
        t = self.profile.samples(self.fs)
        x = 2.0 * np.sin(self.profile.angle(t) + rest_angle) + 0.2
        x += white(0.01, t.size)
        truth = every(self.profile, t[-1], (-rest_angle) % TAU)
        edges = detect(x, self.fs, 500)
        assert edges.size == truth.size == 70
        slope = 2.0 * self.profile.speed(truth) / self.fs  # V per sample: small at first
        assert (np.abs(edges - truth) * self.fs < 4 * 0.01 / slope + 0.02).all()

    @pytest.mark.parametrize("rest_angle", [0.5, 2.0, 4.0, 6.0])
    @pytest.mark.parametrize("edge", ["rising", "falling"])
    def test_ttl_pulse_every_flank_after_the_start(self, rest_angle, edge):
        t = self.profile.samples(self.fs)
        turns = (self.profile.angle(t) + rest_angle) / TAU
        x = np.where(turns % 1.0 < 0.3, 5.0, 0.0) + white(0.02, t.size)
        offset = 0.0 if edge == "rising" else 0.3 * TAU
        truth = every(self.profile, t[-1], (offset - rest_angle) % TAU)
        edges = detect(x, self.fs, 500, edge=edge)
        assert edges.size == truth.size
        assert np.abs(edges - truth).max() * self.fs < 0.55


class TestResolution:
    def test_a_pulse_train_faster_than_the_samples_is_refused_with_auto_levels(self):
        fs = 10000.0
        t = np.arange(30000) / fs
        x = np.where(t < 1.0, 0.0, np.sin(TAU * 3000 * t)) + white(0.01, t.size)
        with pytest.raises(SourceError, match=r"at t=1.* s is not resolved by fs=10000 Hz"):
            detect(x, fs, 1000)

    def test_noise_at_rest_before_a_start_is_not_mistaken_for_fast_pulses(self):
        """The old rule (levels from the first block) made noise 'pulses' of 2 samples."""
        fs = 10000.0
        profile = Profile((0.0, 0.0), (1.0, 0.0), (2.0, 6000.0))
        t = profile.samples(fs)
        x = 2.5 + 2.5 * np.tanh(3 * np.sin(profile.angle(t) - 0.3)) + white(0.05, t.size)
        edges = detect(x, fs, 512)
        assert edges.size == every(profile, t[-1], 0.3).size == 50


@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(1, 60000), min_size=1, max_size=12))
def test_block_boundaries_do_not_change_automatic_edges(cuts):
    """A start from rest and an inductive-like growing swing, cut anywhere."""
    fs = 20000.0
    profile = Profile((0.0, 0.0), (0.5, 0.0), (3.0, 900.0))
    t = profile.samples(fs)
    x = profile.speed(t) * np.sin(12 * profile.angle(t)) * 0.01
    x += np.random.default_rng(7).normal(0, 0.002, t.size)
    whole = detect(x, fs, x.size)
    bounds = np.unique(np.clip(cuts, 0, x.size))
    detector = PulseEdgeDetector(fs)
    parts = [
        detector.process(a / fs, x[a:b])
        for a, b in zip([0, *bounds], [*bounds, x.size], strict=True)
    ]
    pieces = np.concatenate([*parts, detector.finish()])
    assert whole.size > 200
    np.testing.assert_allclose(pieces, whole, rtol=0, atol=1e-12)


class TestThroughThePipeline:
    """A tacho with automatic levels in a bench configuration, imported and streamed."""

    fs = 5000.0
    profile = Profile((0.0, 0.0), (1.0, 0.0), (3.0, 1500.0), (4.0, 1500.0))
    config_text = (
        '[[sensor]]\nname = "tacho_in"\nkind = "tacho"\nppr = 1\nfs = 5000.0\n'
        'threshold_low = "auto"\nthreshold_high = "auto"\nreplay = { channel = "keyphasor" }\n'
    )

    def signal(self) -> tuple[np.ndarray, np.ndarray]:
        t = self.profile.samples(self.fs)
        x = 2.0 * np.sin(self.profile.angle(t) - 2.0) + 0.4 + white(0.01, t.size)
        return t, x

    def test_csv_import_writes_every_edge(self, tmp_path):
        t, x = self.signal()
        csv = tmp_path / "export.csv"
        csv.write_text(
            "Time [s];keyphasor\n"
            + "\n".join(f"{a:.6f};{b:.5f}" for a, b in zip(t, x, strict=True))
            + "\n"
        )
        config = parse_bench_config(self.config_text, path=tmp_path / "bench.toml")
        summary = import_files([csv], config, tmp_path / "run.h5")
        truth = every(self.profile, t[-1], 2.0)
        assert summary.counts["tacho_in"] == truth.size == 50
        with open_run(summary.path) as run:
            edges = run.encoders["tacho_in"].read()
        slope = 2.0 * self.profile.speed(truth) / self.fs  # V per sample
        assert (np.abs(edges - truth) * self.fs < 4 * 0.01 / slope + 0.02).all()

    def test_streamed_blocks_give_the_detectors_edges(self, tmp_path):
        _, x = self.signal()
        config = parse_bench_config(self.config_text, path=tmp_path / "bench.toml")
        assert config.sensor("tacho_in").threshold_low is None  # automatic
        pipeline = SensorPipeline(config)
        out = []
        for i in range(0, x.size, 777):
            out += pipeline.process(SampledBlock("tacho_in", i / self.fs, self.fs, x[i : i + 777]))
        out += pipeline.flush()
        out += pipeline.finish()
        assert all(isinstance(b, EdgeBlock) and b.channel == "tacho_in" for b in out)
        edges = np.concatenate([b.edges for b in out])
        np.testing.assert_array_equal(edges, detect(x, self.fs, 777))

    def test_a_tacho_at_rest_refuses_the_import_and_leaves_no_file(self, tmp_path):
        csv = tmp_path / "rest.csv"
        rows = white(0.01, 20000)
        csv.write_text(
            "time,keyphasor\n" + "\n".join(f"{i / self.fs:.6f},{v:.5f}" for i, v in enumerate(rows))
        )
        config = parse_bench_config(self.config_text, path=tmp_path / "bench.toml")
        with pytest.raises(SourceError, match=r"no pulses: .* \(tacho_in\)$"):
            import_files([csv], config, tmp_path / "run.h5")
        assert not (tmp_path / "run.h5").exists()


@pytest.mark.parametrize(
    ("keys", "expected"),
    [
        ("", (None, None, 0.0)),
        (
            'threshold_low = "auto"\nthreshold_high = "auto"\nmin_peak_to_peak = 0.2',
            (None, None, 0.2),
        ),
        ("threshold_low = 1.5\nthreshold_high = 3.5", (1.5, 3.5, 0.0)),  # as before
        (
            'threshold_low = 1.5\nthreshold_high = "auto"',
            "threshold_high: cannot be automatic with threshold_low = 1.5",
        ),
        (
            "threshold_high = 3.5",
            "threshold_low: is required for a tacho with threshold_high = 3.5",
        ),
        (
            "threshold_low = 1.5\nthreshold_high = 3.5\nmin_peak_to_peak = 1",
            "min_peak_to_peak: goes with automatic thresholds only",
        ),
        ("min_peak_to_peak = -1", "min_peak_to_peak: must be >= 0"),
        ('threshold_low = "automatic"\nthreshold_high = 2', "threshold_low: must be a number"),
    ],
)
def test_tacho_level_keys(tmp_path, keys, expected):
    text = f'[[sensor]]\nname = "kp"\nkind = "tacho"\nppr = 1\nfs = 1000.0\n{keys}\n'
    if isinstance(expected, str):
        with pytest.raises(ConfigError) as info:
            parse_bench_config(text, path=tmp_path / "bench.toml")
        field, _, what = expected.partition(": ")
        assert what in info.value.message
        assert (info.value.where or "").endswith(f"sensor 'kp'.{field}")
        return
    sensor = parse_bench_config(text, path=tmp_path / "bench.toml").sensor("kp")
    assert (sensor.threshold_low, sensor.threshold_high, sensor.min_peak_to_peak) == expected


def test_a_live_recording_keeps_the_edges_held_back(tmp_path):
    """The virtual bench's tacho, automatic levels: 0.4 s (8000 samples, fewer than the 8192
    after which a start is first looked for), so every edge comes out when the recording ends."""
    from torsionlab.acquisition.acquire import acquire

    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nrealtime = false\nduration = 0.4\n'
        '[[sensor]]\nname = "kp"\nkind = "tacho"\nppr = 1\nfs = 20000.0\nlive = { source = "bench" }\n'
        '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 1\nlive = { source = "bench" }\n'
    )
    path, stats = acquire(parse_bench_config(text, path=tmp_path / "bench.toml"), tmp_path / "r.h5")
    with open_run(path) as run:
        tacho, teeth = run.encoders["kp"].read(), run.encoders["enc"].read()
    assert tacho.size == teeth.size == 15  # 1000 -> 3500 rpm; the encoder gives the truth
    assert np.abs(tacho - teeth).max() * 20000.0 < 1.5  # 20 mV noise on a 0.05 V/sample flank
    assert stats.edges == 30
