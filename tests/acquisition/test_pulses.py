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
    detector = PulseEdgeDetector(fs, **kwargs)
    return np.concatenate(
        [detector.process(i / fs, x[i : i + block]) for i in range(0, x.size, block)]
    )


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


def test_levels_default_to_the_first_blocks_range():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = 10 - 0.5 * np.cos(2 * np.pi * 20 * t)
    detector = PulseEdgeDetector(fs)
    edges = np.concatenate([detector.process(0.0, x[:5000]), detector.process(0.5, x[5000:])])
    assert edges.size == 20
    assert detector.low == pytest.approx(10 - 0.5 + 0.3) and detector.high == pytest.approx(
        10 - 0.5 + 0.7
    )


def test_unresolved_pulse_rates_are_refused():
    fs = 10000.0
    t = np.arange(10000) / fs
    x = pickup(t, lambda t: 2 * np.pi * 3000 * t)  # 3.3 samples per period
    with pytest.raises(SourceError, match="not resolved by fs=10000 Hz") as info:
        detect(x, fs, 1000, low=1.0, high=4.0)
    assert info.value.where == "tacho"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"low": 1.0}, "both"), ({"low": 2.0, "high": 1.0}, "below"), ({"edge": "up"}, "edge='up'")],
)
def test_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PulseEdgeDetector(1000.0, **kwargs)
