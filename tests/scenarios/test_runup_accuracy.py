"""Accuracy of the whole chain on a known answer: a run-up 1000 -> 3500 rpm of a known 3-mode
torsional system excited by the 2nd order, recorded through a 60-PPR encoder with an 80 MHz
counter (the virtual bench), processed to RMS per 25 rpm and resonances; clean, and with 0.2 %
missing pulses, 0.1 % double pulses and a 0.5 degree tape butt joint. The resonances lie within
0.5 % of the steady-state truth's, the RMS at them within 3 %, the first mode's damping within
15 %."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.sources import open_source
from torsionlab.acquisition.sources.virtual import ModalStandIn, Mode
from torsionlab.processing.encoder import compensate_teeth, edge_angles, estimate_tooth_errors
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.rpmbins import rms_per_rpm
from torsionlab.processing.torsional import mean_rotation, torsional_vibration

MODES = ((40.0, 0.04), (65.0, 0.03), (100.0, 0.03))  # Hz, damping ratio
STATIC = 2e-4  # rad
ORDER = 2.0


def record(defects: str) -> np.ndarray:
    """Edge times (s) of the input shaft over the run-up."""
    modes = ", ".join(f"{{ frequency_hz = {f}, damping_ratio = {z} }}" for f, z in MODES)
    text = f"""
[[source]]
name = "bench"
type = "virtual"
duration = 60.0
realtime = false
static_amplitude_rad = {STATIC}
modes = [{modes}]
{defects}
[[sensor]]
name = "enc"
kind = "encoder"
station = "input"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
"""
    config = parse_bench_config(text)
    bench = open_source(config.sources["bench"], config.sensors)
    bench.start(0.0)
    edges = []
    while not bench.finished:
        edges += [b.timestamps() for b in bench.read(timeout=1.0)]
    return np.concatenate(edges)


def truth(rpm: np.ndarray) -> np.ndarray:
    """RMS torsional angle of the input shaft at steady speed, rad."""
    model = ModalStandIn(tuple(Mode(f, z) for f, z in MODES), ORDER, STATIC)
    total = np.zeros(rpm.shape, complex)
    for mode in model.modes:
        r = ORDER * rpm / 60.0 / mode.frequency_hz
        total += 1.0 / (1.0 - r**2 + 2j * mode.damping_ratio * r)
    return STATIC * np.abs(total) / np.sqrt(2.0)


def process(edges: np.ndarray, *, compensate: bool):
    shaft = edge_angles(edges, ppr=60)
    if compensate:
        # the 2nd order is what we measure: keep it out of the geometry estimate
        shaft = compensate_teeth(shaft, estimate_tooth_errors(shaft, exclude_orders=(2, 4)))
    t, theta = torsional_vibration(shaft)
    grid, smooth_t = mean_rotation(shaft)
    rpm = np.interp(t, smooth_t, np.gradient(grid, smooth_t)) * 60 / (2 * np.pi)
    return shaft, rms_per_rpm(theta, t, rpm=rpm, bin_rpm=25.0, rpm_min=1000.0, rpm_max=3500.0)


@pytest.fixture(scope="module")
def fine_truth():
    rpm = np.linspace(1000, 3500, 250_001)
    return rpm, truth(rpm)


@pytest.mark.parametrize(
    "defects",
    ["", "missing_pulse_rate = 0.002\nextra_pulse_rate = 0.001\nbutt_joint_deg = 0.5\nseed = 11"],
    ids=["clean", "defects"],
)
def test_resonances_and_rms_of_a_runup(defects, fine_truth):
    edges = record(defects)
    shaft, curve = process(edges, compensate=bool(defects))
    if defects:
        assert shaft.dropouts > 0 and shaft.double_triggers > 0
    peaks = [p for p in find_resonances(curve.rpm, curve.rms, order=ORDER) if not p.at_edge]
    rpm_fine, rms_fine = fine_truth
    true_peaks = find_resonances(rpm_fine, rms_fine, order=ORDER)
    assert len(peaks) == len(true_peaks) == 3
    for found, expected in zip(peaks, true_peaks, strict=True):
        assert found.frequency_hz == pytest.approx(expected.frequency_hz, rel=0.005)
        # the RMS curve at the peak bins, against the steady-state truth at those speeds
        k = int(np.argmin(np.abs(curve.rpm - found.rpm)))
        assert curve.rms[k] == pytest.approx(truth(curve.rpm[k : k + 1])[0], rel=0.03)
    # and the damping of the clearest mode, from the half-power width
    assert peaks[0].damping_ratio == pytest.approx(true_peaks[0].damping_ratio, rel=0.15)
