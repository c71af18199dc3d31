"""process_run: a missing-tooth wheel gives the order cut of a full one; each station curve
gets its quantity, and an accelerometer its radius and axis from its declaration, in the
results file."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.cli import main
from torsionlab.processing.results import read_results, write_results
from torsionlab.processing.runprocess import process_run


def _record(tmp_path, text, name="run.h5"):
    config = tmp_path / f"{name}.toml"
    config.write_text(text)
    run = tmp_path / name
    assert main(["acquire", "--config", str(config), "--out", str(run)]) == 0
    return run


ENCODER = """
[[source]]
name = "bench"
type = "virtual"
duration = 20.0
realtime = false
butt_joint_deg = 0.5
modes = [{{ frequency_hz = 70.0, damping_ratio = 0.04 }}]
[[sensor]]
name = "enc"
kind = "encoder"
station = "input"
ppr = 60
missing_teeth = {missing}
timebase_hz = 80e6
live = {{ source = "bench" }}
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "input"
fs = 5120.0
live = {{ source = "bench" }}
"""


def test_missing_tooth_wheel_gives_the_same_order_cut(tmp_path, capsys):
    """A 60-2 wheel's edges are not even in angle: the order cut and map are computed on the
    mean rotation's pitch grid, so they match a 60-tooth wheel's (review finding: the order
    axis was scaled by 58/60)."""
    from torsionlab.processing.runprocess import process_run

    full = process_run(_record(tmp_path, ENCODER.format(missing=0), "full.h5"))
    gap = process_run(_record(tmp_path, ENCODER.format(missing=2), "gap.h5"))
    capsys.readouterr()
    a, b = full.stations[0], gap.stations[0]
    assert a.name == b.name == "enc"
    k = int(np.argmax(a.order_magnitude))
    assert b.order_magnitude[k] == pytest.approx(a.order_magnitude[k], rel=0.03)
    assert b.order_map.axis[np.argmax(b.order_map.magnitude.max(axis=0))] == pytest.approx(2.0)
    # the sampled channel's bins count samples (64 per mean-square value)
    acc = next(s for s in full.stations if s.name == "acc")
    covered = full.speed_t[-1] - full.speed_t[0]  # the speed profile's span, s
    assert acc.rms.count.sum() == pytest.approx(covered * 5120.0, rel=0.01)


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
