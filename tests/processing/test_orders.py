"""Computed order tracking against the MathWorks documentation examples: order magnitudes
within 1 %.

Source: MathWorks, Signal Processing Toolbox documentation, examples of ``ordertrack``,
``orderwaveform`` and ``rpmordermap`` (magnitudes reported as RMS, amplitude / sqrt(2)).
"""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.errors import ProcessingError
from torsionlab.processing.orders import angle_from_rpm, angle_resample, order_spectra


def tracked(x, fs, t, rpm, *, max_order, revolutions=8):
    t_angle, angle = angle_from_rpm(t, rpm)
    theta, y = angle_resample(x, fs, t_angle=t_angle, angle=angle, max_order=max_order)
    spr = round(2 * np.pi / (theta[1] - theta[0]))
    speed = np.interp(np.interp(theta, angle, t_angle), t, rpm)
    return order_spectra(y, samples_per_rev=spr, revolutions=revolutions, rpm=speed)


def test_four_orders_of_a_run_up():
    """Example 1: fs = 600 Hz, 5 s, 10 -> 40 rev/s, orders 0.5, 1, 4, 6 with amplitudes
    0.5, 1, sqrt(2), 2."""
    fs = 600.0
    t = np.arange(0, 5, 1 / fs)
    rpm = (10 + 6 * t) * 60
    _, angle = angle_from_rpm(t, rpm)
    orders, amplitudes = (0.5, 1.0, 4.0, 6.0), (0.5, 1.0, np.sqrt(2), 2.0)
    x = sum(a * np.sin(o * angle) for o, a in zip(orders, amplitudes, strict=True))
    spectra = tracked(x, fs, t, rpm, max_order=8)
    for order, amplitude in zip(orders, amplitudes, strict=True):
        np.testing.assert_allclose(spectra.cut(order), amplitude / np.sqrt(2), rtol=0.01)


def test_crossing_orders_of_two_motors():
    """Example 2: fs = 300 Hz, 3 s; motor 1 runs 10 -> 100 rev/s with order 1.2 of amplitude
    2 sqrt(2), motor 2 50 -> 70 rev/s with order 0.8 of amplitude 4 sqrt(2). Each order,
    tracked against its own motor, away from where the two cross."""
    fs = 300.0
    t = np.arange(0, 3, 1 / fs)
    rpm1, rpm2 = (10 + 30 * t) * 60, (50 + 20 / 3 * t) * 60
    angle1, angle2 = angle_from_rpm(t, rpm1)[1], angle_from_rpm(t, rpm2)[1]
    x = 2 * np.sqrt(2) * np.sin(1.2 * angle1) + 4 * np.sqrt(2) * np.sin(0.8 * angle2)
    for rpm, order, rms, other in (
        (rpm1, 1.2, 2.0, rpm2 * 0.8 / 1.2),
        (rpm2, 0.8, 4.0, rpm1 * 1.2 / 0.8),
    ):
        spectra = tracked(x, fs, t, rpm, max_order=2, revolutions=10)
        # blocks whose frequency band stays clear of the other motor's line
        other_at_block = np.interp(spectra.rpm, rpm, other)
        clear = np.abs(other_at_block - spectra.rpm) > 0.5 * spectra.rpm
        assert clear.sum() >= 5
        np.testing.assert_allclose(spectra.cut(order)[clear], rms, rtol=0.01)


def test_peak_scaling_and_bad_input():
    fs = 1000.0
    t = np.arange(0, 3, 1 / fs)
    rpm = np.full(t.size, 600.0)
    t_angle, angle = angle_from_rpm(t, rpm)
    theta, y = angle_resample(np.cos(3 * angle), fs, t_angle=t_angle, angle=angle, max_order=5)
    spr = round(2 * np.pi / (theta[1] - theta[0]))
    peak = order_spectra(y, samples_per_rev=spr, revolutions=4, scaling="peak")
    np.testing.assert_allclose(peak.cut(3.0), 1.0, rtol=1e-3)
    with pytest.raises(ValueError, match="alias"):
        angle_resample(
            np.zeros(t.size),
            fs,
            t_angle=t,
            angle=angle_from_rpm(t, (1 + t) * 600)[1],
            max_order=10,
            samples_per_rev=16,
        )
    with pytest.raises(ProcessingError, match="at least 4 revolutions"):
        order_spectra(y[: spr * 3], samples_per_rev=spr, revolutions=4)


def test_an_order_between_the_lines_keeps_its_amplitude_and_a_steady_phase():
    """The input's order 2 seen on a shaft turning 1/1.35 as fast is order 2.7 of that shaft,
    between the lines 2.625 and 2.75 of 8-revolution blocks: evaluated at 2.7 itself it keeps
    its whole amplitude and a phase held to the shaft angle; the nearest line loses to the
    window's scalloping and its phase turns from block to block."""
    spr, order, amplitude, phase = 64, 2.7, 1e-3, 0.6
    angle = 2 * np.pi * np.arange(spr * 200) / spr  # 200 revolutions
    y = amplitude * np.cos(order * angle + phase)
    found = order_spectra(y, samples_per_rev=spr, revolutions=8, angle=angle,
                          phase_orders=[order])  # fmt: skip
    np.testing.assert_allclose(found.tracked(order), amplitude / np.sqrt(2), rtol=1e-3)
    np.testing.assert_allclose(found.phase(order), phase, atol=2e-3)
    # the line's view of it: about 1 dB short (Hann, 0.4 of a line off), a drifting phase
    line = found.cut(order)
    assert np.all(line < 0.92 * amplitude / np.sqrt(2))
    every_line = order_spectra(y, samples_per_rev=spr, revolutions=8, angle=angle)
    assert np.ptp(np.unwrap(every_line.phase(2.75))) > 2 * np.pi


def test_tracked_orders_on_the_lines_are_the_fft_bins():
    spr = 32
    angle = 2 * np.pi * np.arange(spr * 64) / spr
    y = np.cos(2 * angle + 0.3) + 0.5 * np.cos(4 * angle - 1.0)
    exact = order_spectra(y, samples_per_rev=spr, revolutions=8, angle=angle,
                          phase_orders=[2.0, 4.0])  # fmt: skip
    lines = order_spectra(y, samples_per_rev=spr, revolutions=8, angle=angle)
    for o in (2.0, 4.0):
        np.testing.assert_allclose(exact.tracked(o), lines.cut(o), rtol=1e-9)
        np.testing.assert_allclose(exact.phase(o), lines.phase(o), atol=1e-9)
    with pytest.raises(ValueError, match="no phase kept for order 3"):
        exact.phase(3.0)
