"""Shaft angle and speed from edge times: repair, missing-tooth wheels, geometry, tachos."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.pulses import PulseEdgeDetector
from torsionlab.errors import ProcessingError
from torsionlab.processing.encoder import (
    compensate_teeth,
    edge_angles,
    estimate_tooth_errors,
    shaft_speed,
)


def runup_edges(
    ppr: int,
    *,
    seconds: float = 20.0,
    rpm0: float = 1000.0,
    rpm1: float = 3500.0,
    tooth_errors: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Edge times of a shaft ramping rpm0 -> rpm1 (and each edge's tooth count)."""
    rate = (rpm1 - rpm0) / seconds / 60.0  # rev/s^2
    f0 = rpm0 / 60.0
    k = np.arange(int((f0 * seconds + 0.5 * rate * seconds**2) * ppr))
    angle = k / ppr  # revolutions
    if tooth_errors is not None:
        angle = angle + tooth_errors[k % ppr] / (2 * np.pi)
    t = (-f0 + np.sqrt(f0**2 + 2 * rate * angle)) / rate
    return t, k


class TestEdgeAngles:
    def test_missing_tooth_wheel_with_dropouts_and_double_triggers(self):
        rng = np.random.default_rng(7)
        t, k = runup_edges(60)
        present = k % 60 < 58  # a 60-2 wheel
        t, k = t[present], k[present]
        kept = rng.random(t.size) >= 0.002
        doubled = t[kept][rng.random(kept.sum()) < 0.001] + 2e-6
        edges = np.sort(np.concatenate([t[kept], doubled]))
        shaft = edge_angles(edges, ppr=60, missing_teeth=(58, 59))
        assert shaft.referenced
        assert shaft.dropouts == int((~kept).sum()) and shaft.double_triggers == doubled.size
        np.testing.assert_array_equal(shaft.tooth, k[kept] % 60)
        np.testing.assert_allclose(shaft.angle, 2 * np.pi * (k[kept] - k[kept][0]) / 60, atol=1e-9)

    def test_speed_referred_to_the_input(self):
        t, _ = runup_edges(60, seconds=10.0)
        shaft = edge_angles(t, ppr=60)
        t_mid, omega = shaft_speed(shaft, speed_ratio=1 / 1.35)
        rpm_true = 1000 + 250 * t_mid
        np.testing.assert_allclose(omega * 60 / (2 * np.pi), rpm_true * 1.35, rtol=1e-4)

    def test_bad_input(self):
        with pytest.raises(ProcessingError, match="at least 3"):
            edge_angles(np.array([0.0, 1.0]), ppr=60)
        with pytest.raises(ProcessingError, match="go back in time"):
            edge_angles(np.array([0.0, 1.0, 0.5, 2.0]), ppr=60)
        with pytest.raises(ValueError, match="ppr=0"):
            edge_angles(np.arange(10.0), ppr=0)


class TestToothErrors:
    def test_a_tape_butt_joint_is_found_and_removed(self):
        """A zebra tape with 60 stripes whose joint is 0.5 degree wide, plus random stripe errors."""
        rng = np.random.default_rng(3)
        errors = np.concatenate([[0.0], np.cumsum(rng.normal(0, np.deg2rad(0.02), 59))])
        errors[1:] += np.deg2rad(0.5)  # every stripe after the joint sits 0.5 degree late
        errors -= errors.mean()
        t, _ = runup_edges(60, tooth_errors=errors)
        shaft = edge_angles(t, ppr=60)
        estimate = estimate_tooth_errors(shaft)
        truth = errors - errors[0]
        np.testing.assert_allclose(
            estimate - estimate.mean(), truth - truth.mean(), atol=np.deg2rad(0.01)
        )
        true_speed = shaft_speed(edge_angles(runup_edges(60)[0], ppr=60))[1]
        raw = shaft_speed(shaft)[1] / true_speed - 1
        fixed = shaft_speed(compensate_teeth(shaft, estimate))[1] / true_speed - 1
        assert np.abs(raw).max() > 0.08  # the joint pitch is 0.5 degree of 6 (8 %) too long
        assert np.abs(fixed).max() < 1e-4

    def test_synchronous_vibration_is_not_taken_for_geometry(self):
        """A 2nd-order torsional vibration of constant phase would look like a tooth pattern;
        excluding that order keeps it out of the estimate."""
        ppr = 60
        t, k = runup_edges(ppr)
        revs = k / ppr
        t = t + 20e-6 * np.sin(2 * 2 * np.pi * revs)  # edges early/late twice per revolution
        shaft = edge_angles(np.sort(t), ppr=ppr)
        polluted = estimate_tooth_errors(shaft)
        clean = estimate_tooth_errors(shaft, exclude_orders=(2,))
        assert np.ptp(polluted) > 5 * np.ptp(clean)
        assert np.ptp(clean) < np.deg2rad(0.01)

    def test_needs_three_revolutions(self):
        with pytest.raises(ProcessingError, match="3 revolutions"):
            estimate_tooth_errors(edge_angles(np.arange(100) * 1e-3, ppr=60))


def test_a_sampled_tacho_gives_the_speed_of_its_edges():
    """Pulse train made from known edge times, sampled at 51.2 kHz, edges detected back."""
    fs, ppr = 51200.0, 60
    edges, _ = runup_edges(ppr, seconds=4.0, rpm1=2000.0)
    t = np.arange(int(edges[-1] * fs)) / fs
    # phase grows by 2 pi per tooth between the known edges
    phase = 2 * np.pi * np.interp(t, edges, np.arange(edges.size))
    volts = 2.5 - 2.5 * np.cos(phase)
    detector = PulseEdgeDetector(fs, low=1.0, high=4.0)
    found = np.concatenate(
        [detector.process(i / fs, volts[i : i + 5120]) for i in range(0, t.size, 5120)]
    )
    # the pickup's middle crossing is a quarter pitch after each edge
    reference = edge_angles(edges, ppr=ppr)
    measured = edge_angles(found, ppr=ppr)
    rpm_ref = np.interp(measured.t, *shaft_speed(reference)) * 60 / (2 * np.pi)
    rpm = np.interp(measured.t, *shaft_speed(measured)) * 60 / (2 * np.pi)
    inner = slice(ppr, -ppr)
    np.testing.assert_allclose(rpm[inner], rpm_ref[inner], rtol=2e-3)
    per_rev = lambda s: 60 / (s.t[ppr:] - s.t[:-ppr])  # noqa: E731
    np.testing.assert_allclose(
        np.median(per_rev(measured)), np.median(per_rev(reference)), rtol=1e-4
    )
