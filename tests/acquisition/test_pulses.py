"""Edge detection of sampled pulse trains: accuracy, streaming, hysteresis, resolution check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from torsionlab.acquisition.pulses import PulseEdgeDetector
from torsionlab.errors import SourceError


def pickup(t: np.ndarray, phase_of_t, teeth_phase_rad: float = 0.0) -> np.ndarray:
    """A gear-tooth pickup: 0 ... 5 V, steep but smooth flanks."""
    return 2.5 + 2.5 * np.tanh(3.0 * np.sin(phase_of_t(t) + teeth_phase_rad))


def detect(x: np.ndarray, fs: float, block: int, **kwargs) -> np.ndarray:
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
    edges = detect(x, fs, 5120, low=1.5, high=3.5)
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
    whole = detect(x, fs, x.size, low=1.0, high=4.0)
    assert whole.size == 333
    np.testing.assert_allclose(detect(x, fs, block, low=1.0, high=4.0), whole, rtol=0, atol=1e-12)


@pytest.mark.parametrize("levels", [{"low": 1.0, "high": 4.0}, {}])
def test_a_long_block_with_many_pulses(levels):
    """25,000 pulses in one block, as in one; the same in blocks of 999 samples."""
    fs = 100_000.0
    t = np.arange(250_000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 10_000 * t, -1.0)
    whole, pieces = (detect(x, fs, block, **levels) for block in (x.size, 999))
    assert whole.size == 25_000
    np.testing.assert_allclose(pieces, whole, rtol=0, atol=1e-12)


def test_hysteresis_ignores_noise_smaller_than_the_band():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 50 * t, -np.pi / 2)
    x += np.random.default_rng(0).normal(0, 0.2, t.size)
    edges = detect(x, fs, 1000, low=1.5, high=3.5)
    assert edges.size == 50 and np.allclose(np.diff(edges), 0.02, atol=6e-4)  # jitter ~1e-4 s


def test_falling_and_both_edges():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 10 * t, -np.pi / 2)  # starts low, between pulses
    rising = detect(x, fs, 777, low=1.0, high=4.0, edge="rising")
    falling = detect(x, fs, 777, low=1.0, high=4.0, edge="falling")
    both = detect(x, fs, 777, low=1.0, high=4.0, edge="both")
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
        detect(x, fs, 1000, low=1.0, high=4.0)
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
