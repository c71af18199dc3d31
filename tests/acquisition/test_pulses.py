"""Edge detection of sampled pulse trains: accuracy, streaming, hysteresis, resolution check;
and the edges of every real shape of speed pickup, against edge times known analytically.

Each pickup is shaped like the real thing: a once-per-rev optical tacho (+-2 V sine) or
keyphasor notch (5 % TTL pulse) at 1-2 kHz, a clipped input, an inductive gear-tooth
pickup whose amplitude grows with speed, a 60-2 wheel; with noise, DC offset and drift;
starting from and ending at rest. The shaft's speed is linear in time between knots, so
the angle and the time of every tooth are exact (``Profile``, tests/support/pickups.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torsionlab.acquisition.pulses import PulseEdgeDetector
from torsionlab.errors import SourceError

from support.pickups import RPM, TAU, Profile, detect, every, nearest, rms, white


def pickup(t: np.ndarray, phase_of_t, teeth_phase_rad: float = 0.0) -> np.ndarray:
    """A gear-tooth pickup: 0 ... 5 V, steep but smooth flanks."""
    return 2.5 + 2.5 * np.tanh(3.0 * np.sin(phase_of_t(t) + teeth_phase_rad))


def detect_and_flush(x: np.ndarray, fs: float, block: int, **kwargs) -> np.ndarray:
    """Edges of ``x`` in blocks, and what the end of the stream releases."""
    detector = PulseEdgeDetector(fs, **kwargs)
    parts = [detector.process(i / fs, x[i : i + block]) for i in range(0, x.size, block)]
    return np.concatenate([*parts, detector.flush()])


def test_edges_of_an_accelerating_shaft_match_the_truth():
    """A 60-tooth wheel speeding up 1000 -> 3500 rpm in 2 s, sampled at 51.2 kHz."""
    fs, ppr = 51200.0, 60
    t = np.arange(int(2.0 * fs)) / fs

    def phase(t):
        rpm = 1000 + 1250 * t
        angle = 2 * np.pi / 60 * (1000 * t + 625 * t**2)
        return ppr * angle + 0 * rpm

    x = pickup(t, phase)
    edges = detect_and_flush(x, fs, 5120, low=1.5, high=3.5)
    # truth: rising crossings of the middle level 2.5 V, i.e. sin(phase) = 0
    offset = 0.0
    t_fine = np.linspace(0, 2.0, 2_000_001)
    k = np.arange(0, int(phase(np.array([2.0]))[0] / (2 * np.pi)) + 1)
    truth = np.interp(2 * np.pi * k + offset, phase(t_fine), t_fine)
    truth = truth[(truth > 0) & (truth < t[-1])]
    assert edges.size == truth.size
    # linear interpolation at the flank's middle: within 6 % of a sample period at 3500 rpm
    # (15 samples per pulse), far better at low speed
    assert np.abs(edges - truth).max() < 0.06 / fs
    assert np.abs(edges - truth)[truth < 0.2].max() < 0.01 / fs


@settings(max_examples=30, deadline=None)
@given(block=st.integers(1, 5000))
def test_block_boundaries_do_not_matter(block):
    fs = 20000.0
    t = np.arange(20000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 333.3 * t)
    whole = detect_and_flush(x, fs, x.size, low=1.0, high=4.0)
    assert whole.size == 333
    np.testing.assert_allclose(
        detect_and_flush(x, fs, block, low=1.0, high=4.0), whole, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("levels", [{"low": 1.0, "high": 4.0}, {}])
def test_a_long_block_with_many_pulses(levels):
    """25,000 pulses in one block, as in one; the same in blocks of 999 samples."""
    fs = 100_000.0
    t = np.arange(250_000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 10_000 * t, -1.0)
    whole, pieces = (detect_and_flush(x, fs, block, **levels) for block in (x.size, 999))
    assert whole.size == 25_000
    np.testing.assert_allclose(pieces, whole, rtol=0, atol=1e-12)


def test_hysteresis_ignores_noise_smaller_than_the_band():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 50 * t, -np.pi / 2)
    x += np.random.default_rng(0).normal(0, 0.2, t.size)
    edges = detect_and_flush(x, fs, 1000, low=1.5, high=3.5)
    assert edges.size == 50 and np.allclose(np.diff(edges), 0.02, atol=6e-4)  # jitter ~1e-4 s


def test_falling_and_both_edges():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 10 * t, -np.pi / 2)  # starts low, between pulses
    rising = detect_and_flush(x, fs, 777, low=1.0, high=4.0, edge="rising")
    falling = detect_and_flush(x, fs, 777, low=1.0, high=4.0, edge="falling")
    both = detect_and_flush(x, fs, 777, low=1.0, high=4.0, edge="both")
    np.testing.assert_array_equal(both, np.sort(np.concatenate([rising, falling])))
    assert rising.size == falling.size == 10


def test_omitted_levels_follow_the_signal():
    """A small swing on a large offset (the old rule's 30 %/70 % of the first block also did)."""
    fs = 10000.0
    t = np.arange(10000) / fs
    x = 10 - 0.5 * np.cos(2 * np.pi * 20 * t)
    detector = PulseEdgeDetector(fs)
    edges = np.concatenate(
        [detector.process(0.0, x[:5000]), detector.process(0.5, x[5000:]), detector.finish()]
    )
    assert detector.auto and detector.low is None
    np.testing.assert_allclose(edges, 0.0125 + 0.05 * np.arange(20), atol=1e-6)


def test_automatic_edges_wait_for_the_pulse_train_and_the_buffer_is_bounded():
    fs, window = 10000.0, 4096
    t = np.arange(40000) / fs
    x = np.where(t < 3.0, 0.0, 1 - np.cos(2 * np.pi * 50 * (t - 3.0)))
    x += 0.01 * np.sin(2 * np.pi * 0.1 * t)  # drift
    detector = PulseEdgeDetector(fs, window=window)
    held = []
    for i in range(0, 30000, 1000):  # 3 s at rest: nothing comes out, at most a window is held
        assert detector.process(i / fs, x[i : i + 1000]).size == 0
        held.append(sum(chunk.size for chunk in detector._chunks))
    assert max(held) <= window + window // 4
    later = detector.process(3.0, x[30000:])
    np.testing.assert_allclose(later, 3.005 + 0.02 * np.arange(50), atol=1e-5)
    assert detector.flush().size == 0 and detector.finish().size == 0


def test_given_levels_never_crossed_are_refused_at_the_end():
    fs = 1000.0
    detector = PulseEdgeDetector(fs, low=1.0, high=4.0, name="kp")
    assert detector.process(0.0, np.full(5000, 0.2)).size == 0
    with pytest.raises(SourceError, match=r"never crosses threshold_high=4 .*spans 0.2 \.\.\. 0.2"):
        detector.finish()


def test_a_gap_in_the_samples_is_not_bridged():
    """Blocks whose times jump: no flank is interpolated across the gap, times stay right."""
    fs = 1000.0
    t = np.arange(2000) / fs
    x = np.sin(2 * np.pi * 10 * t - 0.5)
    detector = PulseEdgeDetector(fs, low=-0.5, high=0.5)
    first = detector.process(0.0, x[:1000])
    after = detector.process(5.0, x[1000:])  # the second second of signal, 4 s later
    expected = (0.5 / (2 * np.pi) + np.arange(20)) / 10
    np.testing.assert_allclose(first, expected[:10], atol=1e-4)
    np.testing.assert_allclose(after, expected[10:] + 4.0, atol=1e-4)


def test_missing_samples_are_skipped():
    fs = 1000.0
    t = np.arange(3000) / fs
    x = np.sin(2 * np.pi * 10 * t - 0.5)
    x[::97] = np.nan
    detector = PulseEdgeDetector(fs)
    edges = np.concatenate([detector.process(0.0, x), detector.finish()])
    np.testing.assert_allclose(edges, (0.5 / (2 * np.pi) + np.arange(30)) / 10, atol=2e-4)


def test_unresolved_pulse_rates_are_refused():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 3000 * t)  # 3.3 samples per period
    with pytest.raises(SourceError, match="not resolved by fs=10000 Hz") as info:
        detect_and_flush(x, fs, 1000, low=1.0, high=4.0)
    assert info.value.where == "tacho"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"low": 1.0}, "both"),
        ({"low": 2.0, "high": 1.0}, "below"),
        ({"edge": "up"}, "edge='up'"),
        ({"min_peak_to_peak": -1.0}, "min_peak_to_peak=-1.0 must not be negative"),
        ({"window": 10}, "window=10 must be at least 64"),
    ],
)
def test_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PulseEdgeDetector(1000.0, **kwargs)


# -- every real shape of speed pickup (tests/support/pickups.py) -------------------------------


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
