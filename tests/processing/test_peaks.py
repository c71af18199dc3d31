"""Resonances of amplitude-against-speed curves against known answers (single-degree-of-freedom
responses, whose peak and half-power width are known)."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.processing.peaks import curve_noise, find_resonances

RPM = np.arange(1000.0, 3500.0, 10.0)


def sdof(rpm: np.ndarray, f_n: float, zeta: float, order: float = 2.0) -> np.ndarray:
    """|H| of a single-degree-of-freedom mode excited at ``order`` of the speed."""
    r = order * rpm / 60.0 / f_n
    return 1.0 / np.sqrt((1 - r**2) ** 2 + (2 * zeta * r) ** 2)


@pytest.mark.parametrize(("f_n", "zeta"), [(45.0, 0.02), (60.0, 0.05), (90.0, 0.03)])
def test_a_mode_is_found_at_its_peak_frequency_with_its_damping(f_n, zeta):
    (peak,) = find_resonances(RPM, sdof(RPM, f_n, zeta), order=2.0)
    expected_hz = f_n * np.sqrt(1 - 2 * zeta**2)  # the peak of |H|
    assert peak.frequency_hz == pytest.approx(expected_hz, rel=2e-3)
    assert peak.frequency_hz == pytest.approx(2 * peak.rpm / 60)
    assert peak.damping_ratio == pytest.approx(zeta, rel=0.1)
    assert peak.amplitude == pytest.approx(1 / (2 * zeta * np.sqrt(1 - zeta**2)), rel=0.02)
    assert not peak.at_edge


def test_two_modes_come_in_order_of_speed():
    curve = sdof(RPM, 80.0, 0.03) + sdof(RPM, 40.0, 0.03)
    found = find_resonances(RPM, curve, order=2.0)
    assert [round(p.frequency_hz) for p in found] == [40, 80]


def test_the_order_sets_the_frequency_not_the_speed():
    first = find_resonances(RPM, sdof(RPM, 50.0, 0.04, order=1.0), order=1.0)
    fourth = find_resonances(RPM, sdof(RPM, 100.0, 0.04, order=4.0), order=4.0)
    assert first[0].frequency_hz == pytest.approx(50.0, rel=3e-3)
    assert fourth[0].frequency_hz == pytest.approx(100.0, rel=3e-3)


def test_a_curve_of_noise_has_no_resonance():
    noise = 1.0 + 0.01 * np.random.default_rng(7).normal(size=RPM.size)
    assert find_resonances(RPM, noise, order=2.0) == []
    assert curve_noise(noise) == pytest.approx(0.01, rel=0.25)


def test_a_maximum_at_the_end_of_the_sweep_is_an_edge_resonance_without_damping():
    curve = sdof(RPM, 33.0, 0.05)  # 990 rpm: just below the sweep
    (peak,) = find_resonances(RPM, curve, order=2.0)
    assert peak.at_edge and peak.damping_ratio is None and peak.rpm == RPM[0]
    assert find_resonances(RPM, curve, order=2.0, edges=False) == []


def test_a_peak_beside_a_gap_is_an_edge_resonance():
    keep = (RPM < 1500) | (RPM > 1800)  # a recording gap from 1500 to 1800 rpm
    rpm, curve = RPM[keep], sdof(RPM, 60.0, 0.05)[keep]  # the mode's top (~1800 rpm) in it
    found = find_resonances(rpm, curve, order=2.0)
    assert found and all(p.at_edge for p in found if 1400 < p.rpm < 1900)


def test_a_floor_in_the_curves_unit_removes_peaks_below_the_resolution():
    curve = 1e-6 * sdof(RPM, 60.0, 0.05)
    assert len(find_resonances(RPM, curve, order=2.0)) == 1
    assert find_resonances(RPM, curve, order=2.0, floor=1e-3) == []


def test_shapes_and_order_are_checked():
    with pytest.raises(ValueError, match="one length"):
        find_resonances(RPM, RPM[:-1], order=2.0)
    with pytest.raises(ValueError, match="order"):
        find_resonances(RPM, sdof(RPM, 60.0, 0.05), order=0.0)
