"""Fixed-speed spectra with excitation lines (the paper's Figure 6 lines) and rpm-frequency maps."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.errors import ProcessingError
from torsionlab.processing.spectra import amplitude_spectrum, excitation_lines, rpm_frequency_map


def test_the_papers_lines_at_1500_rpm():
    """Xu, Zhu, Xia (2020), section 3.1 and eq. (35): at 1500 rpm the 2nd order of the input at
    50 Hz, the U-joint line at twice the drive-shaft speed (ratio 1/1.35) at 37.04 Hz and the
    mesh of the 10-tooth pinion on the drive shaft at 185.19 Hz."""
    lines = excitation_lines(
        1500.0,
        orders={"2nd order": 2.0},
        shafts={"drive shaft": 1 / 1.35},
        meshes={"pinion": (10, 1 / 1.35)},
        sidebands=True,
    )
    found = {line.label: line.frequency_hz for line in lines}
    assert found["2nd order"] == pytest.approx(50.0)
    assert found["U-joint 2x drive shaft"] == pytest.approx(37.037, abs=1e-3)
    assert found["pinion mesh"] == pytest.approx(185.185, abs=1e-3)
    assert found["pinion mesh + U-joint 2x drive shaft"] == pytest.approx(222.222, abs=1e-3)
    assert [line.frequency_hz for line in lines] == sorted(found.values())


def test_amplitude_spectrum_shows_each_line_at_its_amplitude():
    fs, seconds = 2048.0, 8.0
    t = np.arange(int(fs * seconds)) / fs
    x = (
        2.0 * np.sin(2 * np.pi * 50 * t)
        + 0.5 * np.sin(2 * np.pi * 37.037 * t)
        + 0.3 * np.sin(2 * np.pi * 185.185 * t)
    )
    f, amplitude = amplitude_spectrum(x, fs, resolution_hz=0.25)
    for frequency, expected in ((50.0, 2.0), (37.037, 0.5), (185.185, 0.3)):
        near = np.abs(f - frequency) <= 0.5
        assert f[near][np.argmax(amplitude[near])] == pytest.approx(frequency, abs=0.25)
        # a Hann window's scalloping loss is at most 15 % between bins
        assert 0.85 * expected <= amplitude[near].max() <= 1.001 * expected
    rms = amplitude_spectrum(x, fs, resolution_hz=0.25, scaling="rms")[1]
    np.testing.assert_allclose(rms, amplitude / np.sqrt(2))
    with pytest.raises(ProcessingError, match="resolution"):
        amplitude_spectrum(x[:100], fs, resolution_hz=0.25)


def test_rpm_frequency_map_follows_the_order():
    fs = 2000.0
    t = np.arange(0, 20, 1 / fs)
    rpm = 1000 + 125 * t
    angle = np.cumsum(rpm / 60 * 2 * np.pi / fs)
    speeds, f, amplitude = rpm_frequency_map(np.sin(2 * angle), fs, rpm=rpm, resolution_hz=2.0)
    ridge = f[np.argmax(amplitude, axis=1)]
    np.testing.assert_allclose(ridge, 2 * speeds / 60, atol=2.0)
