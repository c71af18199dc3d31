"""An accelerometer's radius and axis: bench configuration keys, checks, and the run file
(kept in the channel's declaration; files written without them still open)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.channels import SampledChannel
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.errors import ConfigError


def sensor(extra: str, kind: str = "accelerometer") -> str:
    return f"""
[[sensor]]
name = "acc_gearbox"
kind = "{kind}"
station = "transmission_output"
fs = 1000.0
{extra}
"""


@pytest.mark.parametrize(
    ("extra", "radius", "axis"),
    [
        ("", None, ""),
        ("radius = 0.05", 0.05, "tangential"),
        ('radius = 0.05\naxis = "tangential"', 0.05, "tangential"),
        ('axis = "z"', None, "z"),
    ],
)
def test_radius_and_axis(extra, radius, axis):
    (spec,) = parse_bench_config(sensor(extra), path="bench.toml").channel_specs()
    assert isinstance(spec, SampledChannel)
    assert (spec.radius, spec.axis) == (radius, axis)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ("radius = -0.05", "must be positive, got -0.05 (bench.toml: sensor 'acc_gearbox'.radius)"),
        ('radius = "5 cm"', "must be a number"),
        ('axis = "tangential"', "axis='tangential' needs the radius (m)"),
        ('radius = 0.05\naxis = "z"', "is for the tangential axis, not axis='z'"),
        ('axis = "w"', "axis='w' must be one of tangential, x, y, z"),
    ],
)
def test_mistakes_name_the_sensor_and_key(extra, message):
    with pytest.raises(ConfigError) as caught:
        parse_bench_config(sensor(extra), path="bench.toml")
    assert message in str(caught.value)
    assert "acc_gearbox" in str(caught.value)


def test_only_accelerometers_take_them():
    with pytest.raises(ConfigError, match="radius"):
        parse_bench_config(sensor('radius = 0.05\nquantity = "torque"', "analog"), path="b.toml")
    with pytest.raises(ValueError, match="describe an acceleration channel"):
        SampledChannel(name="t", fs=10.0, unit="N m", quantity="torque", radius=0.05)


def test_the_run_file_keeps_them_and_older_files_open(tmp_path):
    specs = [
        SampledChannel(
            name="acc_t",
            fs=100.0,
            unit="m/s^2",
            quantity="acceleration",
            station="gearbox",
            radius=0.05,
        ),
        SampledChannel(name="acc_z", fs=100.0, unit="m/s^2", quantity="acceleration", axis="z"),
    ]
    path = tmp_path / "run.h5"
    with RunWriter(path, specs) as writer:
        for spec in specs:
            writer.append_samples(spec.name, 0.0, np.zeros(100))
    with open_run(path) as run:
        assert run.sampled["acc_t"].spec == specs[0]
        assert (run.sampled["acc_z"].spec.radius, run.sampled["acc_z"].spec.axis) == (None, "z")
    with h5py.File(path, "r+") as f:  # as a writer without the keys left it
        for name in ("acc_t", "acc_z"):
            attrs = f[f"channels/{name}"].attrs
            for key in ("radius", "axis"):
                if key in attrs:
                    del attrs[key]
    with open_run(path) as run:
        old = run.sampled["acc_t"].spec
        assert (old.radius, old.axis, old.quantity) == (None, "", "acceleration")
