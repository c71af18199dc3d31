"""Processing writes each station curve's quantity, and an accelerometer's radius and axis from
its declaration, into the results file."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.processing.quantities import station_quantity
from torsionlab.processing.results import read_results, write_results
from torsionlab.processing.runprocess import process_run

PPR = 60
FS = 2000.0  # Hz
DURATION = 4.0  # s, 1000 -> 2000 rpm


def _run(path):
    """An input encoder on a linear run-up and two accelerometers: one tangential at 0.05 m
    on the input, one along a gear body's z axis."""
    rate = (2000.0 - 1000.0) / DURATION / 60  # rev/s^2
    revolutions = 1000.0 / 60 * DURATION + 0.5 * rate * DURATION**2
    positions = np.arange(1, int(revolutions * PPR)) / PPR  # revolutions at each edge
    speed = 1000.0 / 60
    edges = (-speed + np.sqrt(speed**2 + 2 * rate * positions)) / rate  # s
    t = np.arange(int(DURATION * FS)) / FS
    angle = 2 * np.pi * (speed * t + 0.5 * rate * t**2)
    specs = [
        EncoderChannel(name="enc_input", ppr=PPR, station="input"),
        SampledChannel(
            name="acc_t", fs=FS, unit="m/s^2", quantity="acceleration", station="input", radius=0.05
        ),
        SampledChannel(
            name="acc_z",
            fs=FS,
            unit="m/s^2",
            quantity="acceleration",
            station="pinion_body",
            axis="z",
        ),
    ]
    with RunWriter(path, specs) as writer:
        writer.append_edges("enc_input", edges)
        writer.append_samples("acc_t", 0.0, np.sin(2 * angle))
        writer.append_samples("acc_z", 0.0, 0.5 * np.sin(2 * angle))
    return path


def test_quantity_radius_and_axis_reach_the_results(tmp_path):
    results = process_run(_run(tmp_path / "run.h5"))
    path = write_results(results, tmp_path / "results.h5")
    curves = read_results(path).stations
    got = {name: (c.quantity, c.radius, c.axis) for name, c in curves.items()}
    assert got == {
        "enc_input": ("angle", None, ""),
        "acc_t": ("acceleration", 0.05, "tangential"),
        "acc_z": ("acceleration", None, "z"),
    }
    # the accelerometer's RMS: a unit sine's (its level is what the pairing scales against)
    assert np.nanmedian(curves["acc_t"].rms) == pytest.approx(np.sqrt(0.5), rel=0.02)


@pytest.mark.parametrize(
    ("kind", "unit", "quantity"),
    [
        ("torsional", "rad", "angle"),
        ("simulated", "rad", "angle"),
        ("simulated", "rad/s", "angular_velocity"),
        ("simulated", "rad/s^2", "angular_acceleration"),
        ("sampled", "m/s^2", "acceleration"),
        ("sampled", "g", "other"),
        ("sampled", "N m", "other"),
    ],
)
def test_quantity_of_older_files(kind, unit, quantity):
    assert station_quantity(kind, unit) == quantity
