"""Torsional vibration about the mean rotation, and twist between stations."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import edge_angles
from torsionlab.processing.torsional import torsional_vibration, twist, velocity_fluctuation


def shaft_edges(
    rev_per_s: float, amplitude: float, order: float, revolutions: int = 60
) -> np.ndarray:
    """Edges of a 60-tooth shaft at constant speed carrying one torsional order (rad)."""
    k = np.arange(60 * revolutions)
    vibration = amplitude * np.sin(order * 2 * np.pi * k / 60)
    return (k / 60 - vibration / (2 * np.pi)) / rev_per_s  # ahead of the mean: early teeth


def test_run_up_vibration_at_a_non_integer_order():
    """Order 2.7 of a shaft ramping 1000 -> 3500 rpm: RMS kept within 0.1 %."""
    f0, rate = 1000 / 60, 2500 / 60 / 20
    revs = np.arange(int((f0 * 20 + 0.5 * rate * 400) * 60)) / 60
    vibration = 1e-3 * np.sin(2.7 * 2 * np.pi * revs)
    edges = (-f0 + np.sqrt(f0**2 + 2 * rate * (revs - vibration / (2 * np.pi)))) / rate
    t, theta = torsional_vibration(edge_angles(edges, ppr=60))
    truth = np.interp(t, edges, vibration)
    assert np.sqrt(np.mean(theta**2)) == pytest.approx(np.sqrt(np.mean(truth**2)), rel=1e-3)


def test_twist_refers_both_stations_to_the_input():
    """Station b turns at half the input speed and moves with the input exactly (its 4th
    order is the input's 2nd): referred to the input the two agree and the twist vanishes."""
    a = torsional_vibration(edge_angles(shaft_edges(25.0, 2e-3, 2.0), ppr=60))
    b = torsional_vibration(edge_angles(shaft_edges(12.5, 1e-3, 4.0), ppr=60))
    t, angle = twist(a, b, ratio_a=1.0, ratio_b=0.5)
    # to within the linear interpolation of b between its edges (15 per period here: 2.2 %)
    assert np.abs(angle).max() < 0.03 * 2e-3
    _, not_referred = twist(a, b, ratio_a=1.0, ratio_b=1.0)  # without the ratio: half is left
    assert np.abs(not_referred).max() == pytest.approx(1e-3, rel=0.05)
    assert t[0] >= max(a[0][0], b[0][0]) and t[-1] <= min(a[0][-1], b[0][-1])
    with pytest.raises(ValueError, match="ratio_b=0"):
        twist(a, b, ratio_a=1.0, ratio_b=0)


def test_too_short_a_record():
    with pytest.raises(ProcessingError, match="revolutions"):
        torsional_vibration(edge_angles(shaft_edges(25.0, 0.0, 2.0, revolutions=10), ppr=60))


def test_velocity_fluctuation_of_a_known_order():
    """theta = A sin(2 pi * order * revs) at n rev/s has velocity A * 2 pi order n cos(...).
    The speed over an edge interval is its mean over the pitch: the line is seen smaller by
    sinc(order / ppr) (0.41 % at order 3 on 60 teeth), and otherwise exactly."""
    amplitude, order, rev_per_s = 1e-3, 3.0, 30.0
    edges = shaft_edges(rev_per_s, amplitude, order)
    t, omega = velocity_fluctuation(edge_angles(edges, ppr=60))
    phase = order * 2 * np.pi * np.interp(t, edges, np.arange(edges.size) / 60)
    truth = amplitude * order * 2 * np.pi * rev_per_s * np.cos(phase) * np.sinc(order / 60)
    rms = np.sqrt(np.mean(omega**2))
    assert rms == pytest.approx(np.sqrt(np.mean(truth**2)), rel=1e-3)
    np.testing.assert_allclose(omega, truth, atol=0.005 * np.abs(truth).max())
