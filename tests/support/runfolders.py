"""Folders of run files in the shapes bench folders have (tests import it): finished runs
with tags and start times, an unfinished recording, a results file, an HDF5 file of
another program, runs without encoders, damaged files and an output's hidden temporary."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import h5py
import numpy as np

from torsionlab.acquisition.channels import (
    CanBus,
    CanSignal,
    EncoderChannel,
    RunInfo,
    SampledChannel,
)
from torsionlab.acquisition.runfile.writer import RunWriter

from support.resonances import MEASURED_HZ, results_file

PPR = 60
FS = 1000.0


def ramp_edges(rpm_start: float, rpm_stop: float, duration: float) -> np.ndarray:
    """Edge times (s) of a 60-tooth wheel whose speed rises linearly from ``rpm_start`` to
    ``rpm_stop`` rpm over ``duration`` s."""
    f0, rate = rpm_start / 60, (rpm_stop - rpm_start) / 60 / duration
    revolutions = f0 * duration + rate * duration**2 / 2
    k = np.arange(1, int(revolutions * PPR)) / PPR
    return (-f0 + np.sqrt(f0**2 + 2 * rate * k)) / rate


def write_run(
    path: Path,
    *,
    start_utc: str = "",
    tags: tuple[str, ...] = (),
    notes: str = "",
    operator: str = "A. Tester",
    title: str = "",
    rpm: tuple[float, float] = (1000.0, 2000.0),
    duration: float = 2.0,
    encoder: bool = True,
    can_speed: bool = False,
    publish: bool = True,
) -> Path:
    """A run of one accelerometer (and an input encoder, and a CAN bus whose signal is the
    input speed in rpm) over a speed ramp; unfinished (``.partial.h5``) without ``publish``."""
    specs: list = [SampledChannel(name="acc", fs=FS, unit="m/s^2", quantity="acceleration")]
    if encoder:
        specs.append(EncoderChannel(name="enc_input", ppr=PPR, station="input"))
    if can_speed:
        specs.append(CanBus(name="can0", signals=(CanSignal(name="BENCH.Speed", unit="rpm"),)))
    bench = f'[run]\ntitle = "{title}"\n' if title else ""
    info = RunInfo(
        operator=operator, notes=notes, tags=tags, time_origin_utc=start_utc, bench_config=bench
    )
    writer = RunWriter(path, specs, info=info)
    writer.append_samples("acc", 0.0, np.zeros(int(duration * FS)))
    if encoder:
        writer.append_edges("enc_input", ramp_edges(*rpm, duration))
    if can_speed:
        t = np.arange(0.0, duration, 0.01)
        writer.append_signal("can0", "BENCH.Speed", t, rpm[0] + (rpm[1] - rpm[0]) * t / duration)
    return writer.close(publish=publish)


def write_killed_recording(path: Path) -> Path:
    """The ``.partial.h5`` of a recorder killed after its first flush (status flag set)."""
    script = textwrap.dedent(
        f"""
        import os, numpy as np
        from torsionlab.acquisition.channels import RunInfo, SampledChannel
        from torsionlab.acquisition.runfile.writer import RunWriter
        spec = SampledChannel(name="acc", fs=1000.0, unit="m/s^2")
        info = RunInfo(time_origin_utc="2026-03-02T09:00:00.000000Z", tags=("killed",))
        writer = RunWriter({str(path)!r}, [spec], info=info, background_flush=False)
        writer.append_samples("acc", 0.0, np.zeros(500))
        writer.flush()
        os._exit(0)
        """
    )
    subprocess.run([sys.executable, "-c", script], check=True, timeout=60)
    return path.with_name(path.name.removesuffix(".h5") + ".partial.h5")


def write_run_folder(folder: Path) -> dict[str, Path]:
    """A bench folder: what each file is, by a short name."""
    folder.mkdir(parents=True, exist_ok=True)
    files = {
        "late": write_run(
            folder / "b_late.h5",
            start_utc="2026-03-02T10:00:00.000000Z",
            tags=("gear3", "hot", "torque=150Nm"),
            notes="second run-up of the morning, oil at 90 C after the warm-up, 150 N m",
            title="bench A",
        ),
        "early": write_run(
            folder / "z_early.h5",
            start_utc="2026-03-02T08:00:00.000000Z",
            tags=("gear3", "torque=100Nm"),
            rpm=(800.0, 3000.0),
        ),
        "no_start": write_run(folder / "a_no_start.h5", tags=("gear2",)),
        "unfinished": write_run(
            folder / "c_unfinished.h5", start_utc="2026-03-02T11:00:00.000000Z", publish=False
        ),
        "can_only": write_run(
            folder / "d_can.h5",
            start_utc="2026-03-02T12:00:00.000000Z",
            encoder=False,
            can_speed=True,
            rpm=(1200.0, 2400.0),
        ),
        "no_speed": write_run(
            folder / "e_no_speed.h5", start_utc="2026-03-02T13:00:00.000000Z", encoder=False
        ),
    }
    files["results"] = results_file(folder / "results.h5", "input", "rad", MEASURED_HZ)
    files["foreign"] = folder / "scope.h5"
    with h5py.File(files["foreign"], "w") as f:
        f["trace"] = np.zeros(10)
    files["text"] = folder / "notes.h5"
    files["text"].write_text("not HDF5 at all")
    files["truncated"] = folder / "f_truncated.h5"
    files["truncated"].write_bytes(files["late"].read_bytes()[:5000])
    files["damaged"] = write_run(folder / "g_damaged.h5", start_utc="2026-03-02T14:00:00.000000Z")
    with h5py.File(files["damaged"], "r+") as f:
        del f["channels/enc_input"].attrs["ppr"]
    files["hidden"] = folder / ".out.h5.abcd1234.tmp.h5"
    files["hidden"].write_bytes(files["late"].read_bytes())
    files["other_suffix"] = folder / "run.hdf5"
    files["other_suffix"].write_bytes(files["late"].read_bytes())
    sub = folder / "day2"
    sub.mkdir()
    files["nested"] = write_run(
        sub / "run.h5", start_utc="2026-03-03T08:00:00.000000Z", tags=("gear3",)
    )
    return files
