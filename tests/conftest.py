"""Shared fixtures: channel declarations of every kind, synthetic run files, shared data."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from torsionlab.acquisition.channels import (
    CanBus,
    CanSignal,
    EncoderChannel,
    RunInfo,
    SampledChannel,
)
from torsionlab.acquisition.synthetic import write_synthetic_run

REPO = Path(__file__).resolve().parent.parent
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
