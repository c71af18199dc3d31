"""Shared fixtures: channel declarations of every kind, synthetic run files, shared data;
and the inputs that tests of a module and of its command share: replay files of three kinds,
a measured/simulated pair of results files, a nonlinear sweep of the paper's model."""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.io.wavfile

from torsionlab.acquisition.channels import (
    CanBus,
    CanSignal,
    EncoderChannel,
    RunInfo,
    SampledChannel,
)
from torsionlab.acquisition.synthetic import write_synthetic_run
from torsionlab.model.description import load_driveline
from torsionlab.model.output import write_sweep
from torsionlab.model.simulate import SweepResult, stepped_sweep

from support.drivelines import TRUE
from support.paths import REPO
from support.resonances import (
    MEASURED_HZ,
    OMEGA,
    RADIUS,
    RPM,
    SIMULATED_HZ,
    accelerometer,
    curve,
    results_file,
    station_result,
    write_curves,
)

# The real recordings: ../shared/data beside the checkout, or where TORSIONLAB_SHARED_DATA says.
SHARED_DATA = Path(os.environ.get("TORSIONLAB_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.fixture
def shared_data() -> Path:
    """../shared/data, or skip when this checkout has none beside it."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared recordings not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture
def every_kind() -> list:
    """One declaration of every kind of channel, with every metadata field set."""
    return [
        SampledChannel(
            name="acc_f32",
            fs=51200.0,
            unit="m/s^2",
            quantity="acceleration",
            station="gearbox",
            sensitivity=10.2,
            sensitivity_unit="mV/(m/s^2)",
            serial="ACC-1234",
        ),
        SampledChannel(
            name="mic_f64", fs=48000.0, unit="Pa", quantity="sound_pressure", dtype="float64"
        ),
        SampledChannel(
            name="tacho_i16", fs=100000.0, unit="V", quantity="pulse_train", dtype="int16"
        ),
        EncoderChannel(
            name="enc_ticks",
            ppr=60,
            station="input",
            timebase_hz=80e6,
            tick_offset=-123,
            missing_teeth=(58, 59),
        ),
        EncoderChannel(
            name="enc_seconds",
            ppr=360,
            station="rear_axle_input",
            speed_ratio=1 / 1.35 / 4.1,
            edge="both",
        ),
        CanBus(
            name="canfd",
            fd=True,
            bitrate=500_000,
            data_bitrate=2_000_000,
            interface="virtual",
            device="vcan0",
            database_name="bench.dbc",
            database_text='VERSION ""\nBO_ 380 SPEED: 8 ECU\n',
            signals=(
                CanSignal(name="SPEED.InputSpeed", unit="rpm"),
                CanSignal(name="SPEED.Torque", unit="N m"),
            ),
        ),
        CanBus(name="can_classic", database_sha256="ab" * 32),
    ]


@pytest.fixture
def run_info() -> RunInfo:
    return RunInfo(
        operator="Ana Tester",
        notes="run-up 1000-3500 rpm, 100 N m, ümlauts",
        bench_config='[run]\nname = "bench A"\n',
        time_origin_utc="2026-12-12T10:00:00.000000Z",
    )


@pytest.fixture(scope="session")
def synthetic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 4 s synthetic run-up (1000 -> 2000 rpm) shared by read-only tests."""
    from torsionlab.acquisition.synthetic import SyntheticRunUp

    path = tmp_path_factory.mktemp("synthetic") / "run.h5"
    return write_synthetic_run(path, params=SyntheticRunUp(duration=4.0, rpm_stop=2000.0))


@pytest.fixture
def three_files(tmp_path):
    """A headerless two-column export, an edge list and a stereo WAV, all at 1 kHz."""
    first = tmp_path / "a.txt"
    first.write_text("".join(f"{k}\t{-k}\n" for k in range(100)))
    second = tmp_path / "b.txt"  # the same column names (none): told apart by the file
    second.write_text("".join(f"{k * 2}\t{k * 3}\n" for k in range(100)))
    edges = tmp_path / "edges.csv"
    edges.write_text("t_edge_s\n" + "".join(f"{0.01 * k + 0.001}\n" for k in range(1, 60)))
    wav = tmp_path / "w.wav"
    scipy.io.wavfile.write(wav, 1000, np.zeros((100, 2), np.int16))
    return first, second, edges, wav


@pytest.fixture
def pair(tmp_path):
    measured = results_file(tmp_path / "measured.h5", "rear_axle_input", "rad", MEASURED_HZ,
                            name="enc_rear_axle_input")  # fmt: skip
    # the model has one more resonance, far from every measured one: left unmatched
    simulated = results_file(tmp_path / "simulated.h5", "rear_axle_input", "rad",
                             [*SIMULATED_HZ, 75.0], kind="simulated")  # fmt: skip
    return measured, simulated


@pytest.fixture
def mixed(tmp_path):
    """A bench with an encoder and a tangential accelerometer (radius 0.05 m) on one station,
    an accelerometer without radius, one on the pinion body's z axis and one without axis
    there, a laser vibrometer's angular velocity, an angle in degrees, a station the model
    lacks; the model (written by write_sweep) with the same modes shifted by the offsets."""
    angle_m, angle_s = curve(RPM, MEASURED_HZ), curve(RPM, [*SIMULATED_HZ, 75.0])
    measured = write_curves(tmp_path / "measured.h5", [
        station_result("enc_transmission_output", "transmission_output", "rad", angle_m),
        station_result("acc_gearbox", "transmission_output", "m/s^2",
                       RADIUS * OMEGA**2 * angle_m, kind="sampled",
                       attributes=accelerometer(radius=RADIUS)),
        station_result("acc_support", "drive_shaft", "m/s^2", OMEGA**2 * angle_m,
                       kind="sampled", attributes=accelerometer()),
        station_result("acc_pinion_z", "pinion_body", "m/s^2", 1e-3 * OMEGA**2 * angle_m,
                       kind="sampled", attributes=accelerometer(axis="z")),
        station_result("acc_pinion", "pinion_body", "m/s^2", 1e-3 * OMEGA**2 * angle_m,
                       kind="sampled", attributes=accelerometer()),
        station_result("lv_input", "input", "rad/s", OMEGA * angle_m, kind="sampled",
                       attributes={"quantity": "angular_velocity"}),
        station_result("angle_input_deg", "input", "deg", np.degrees(angle_m), kind="sampled",
                       attributes={"quantity": "angle"}),
        station_result("acc_housing", "housing", "m/s^2", OMEGA**2 * angle_m, kind="sampled",
                       attributes=accelerometer(radius=RADIUS)),
    ])  # fmt: skip
    stations = ["drive_shaft", "input", "transmission_output"]
    sweep = SweepResult(
        rpm=RPM,
        stations=stations,
        rms=np.column_stack([angle_s] * 3),
        windows=np.full(RPM.size, 2),
        settled=np.ones(RPM.size, bool),
        rhs_evaluations=0,
        wall_s=0.0,
        step_s=np.full(RPM.size, 1e-4),
        velocity_rms=np.column_stack([OMEGA * angle_s] * 3),
        acceleration_rms=np.column_stack([OMEGA**2 * angle_s] * 3),
        body_translations=["pinion_body.x", "pinion_body.y", "pinion_body.z"],
        body_acceleration_rms=np.column_stack([k * 1e-3 * OMEGA**2 * angle_s for k in (3, 2, 1)]),
    )
    simulated, _ = write_sweep(sweep, load_driveline("paper-2020"), tmp_path / "simulated.h5")
    return measured, simulated


@pytest.fixture(scope="session")
def measured(tmp_path_factory):
    """A 'measurement': the full nonlinear stepped sweep of the paper's torsional model (gear
    bodies left out for speed) with k1 x 1.2 and k11 x 0.85, written as a results file."""
    paper = replace(load_driveline("paper-2020"), bodies=())
    truth = replace(
        paper,
        shafts=tuple(
            replace(s, stiffness=s.stiffness * TRUE.get(s.name, 1.0)) for s in paper.shafts
        ),
    )
    sweep = stepped_sweep(truth, np.arange(1000.0, 3500.0 + 1, 10.0))
    path = tmp_path_factory.mktemp("calibrate") / "measured.h5"
    write_sweep(sweep, truth, path)
    return paper, path


@pytest.fixture(scope="session")
def demo_run(tmp_path_factory):
    """The demo end to end, once per session (the model swept every 250 rpm; static figures
    where a browser can render them), and the progress events it gave: tests read its files
    and never write into its folder."""
    from torsionlab._progress import ProgressEvent
    from torsionlab.workflows import run_demo

    steps: list[ProgressEvent] = []
    result = run_demo(
        tmp_path_factory.mktemp("demo") / "demo", sweep_step=250, progress=steps.append
    )
    return result, steps


@pytest.fixture(scope="session")
def demo(demo_run):
    """The session's demo (:func:`demo_run`): its DemoResult."""
    return demo_run[0]
