"""process_run: a missing-tooth wheel gives the order cut of a full one; each station curve
gets its quantity, and an accelerometer its radius and axis from its declaration, in the
results file; a run with structural problems is refused naming the file and the member,
and every processing error names the run."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.channels import EncoderChannel, SampledChannel
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter
from torsionlab.cli import main
from torsionlab.errors import ProcessingError, RunFileError
from torsionlab.processing.results import read_results, write_results
from torsionlab.processing.runprocess import process_run

from support.cli import assert_one_line_error, run_cli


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


def _declared_copy(tmp_path, run, damage):
    """A copy of ``run`` with the groups its writer declared (as the writer records them),
    damaged by ``damage(file)``."""
    path = tmp_path / "damaged.h5"
    path.write_bytes(run.read_bytes())
    with open_run(run) as reader:
        specs = reader.specs
    with h5py.File(path, "r+") as f:
        f.attrs[fmt.DECLARED] = fmt.declared_paths(specs)
        damage(f)
    return path


@pytest.mark.parametrize(
    ("damage", "member", "what"),
    [
        (lambda f: f.__delitem__("channels"), "/channels", "group is missing (3 declared: "),
        (
            lambda f: f["channels/acc_gearbox/samples"].resize((100,)),
            "/channels/acc_gearbox/samples",
            "holds 100 rows, the table declares 51200 (rows)",
        ),
        (
            lambda f: f["channels/enc_input"].attrs.__delitem__("ppr"),
            "/channels/enc_input",
            "attribute 'ppr' is missing",
        ),
        (
            lambda f: f["channels/enc_input/edges"].resize((10,)),
            "/channels/enc_input/edges",
            "holds 10 rows, the table declares ",
        ),
        (lambda f: f.__delitem__("events"), "/events", "group is missing"),
    ],
)
def test_a_run_with_structural_problems_is_refused(tmp_path, synthetic_run, damage, member, what):
    """Not processed on what is left (a run whose channels are gone, on the CAN speed)."""
    path = _declared_copy(tmp_path, synthetic_run, damage)
    with pytest.raises(RunFileError) as info:
        process_run(path)
    assert info.value.where == f"{path}: {member}"
    assert info.value.message.startswith(f"corrupt run file: {what}")


def test_the_command_refuses_it_in_one_line(capsys, tmp_path, synthetic_run):
    path = _declared_copy(tmp_path, synthetic_run, lambda f: f.__delitem__("channels"))
    out = tmp_path / "results.h5"
    code, _, err = run_cli(capsys, "process", str(path), "--out", str(out))
    assert_one_line_error(
        code,
        err,
        "error: corrupt run file: group is missing (3 declared: ",
        f"({path}: /channels)",
    )
    assert not out.exists()


def test_a_processing_error_names_the_run(tmp_path, synthetic_run, monkeypatch):
    """Errors raised without a place (the plan's, say) get the run file's."""
    import torsionlab.processing.runprocess as runprocess

    def fail(*args, **kwargs):
        raise ProcessingError("need more than 17 revolutions to separate vibration")

    monkeypatch.setattr(runprocess, "plan_run", fail)
    with pytest.raises(ProcessingError) as info:
        process_run(synthetic_run)
    assert info.value.where == str(synthetic_run)
    assert str(info.value) == (
        f"need more than 17 revolutions to separate vibration ({synthetic_run})"
    )


def test_a_processing_error_keeps_the_place_it_names(tmp_path):
    """A run too short for its reference encoder: the run and the channel are named."""
    from torsionlab.acquisition.synthetic import SyntheticRunUp, write_synthetic_run

    path = write_synthetic_run(tmp_path / "short.h5", params=SyntheticRunUp(duration=0.1, ppr=1))
    with pytest.raises(ProcessingError) as info:
        process_run(path)
    assert info.value.where == f"{path}: channel 'enc_input'"
    assert info.value.message.startswith("need more than 17 revolutions")
