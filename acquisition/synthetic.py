"""Synthetic run files with known content, for tests, benchmarks and the demo.

:func:`write_synthetic_run` records a linear run-up of a shaft line through the
run writer, block by block as a live source would deliver it:

* an input-shaft encoder (``enc_input``, integer ticks of an 80 MHz counter) and an
  output-shaft encoder behind a 1.35 transmission ratio (``enc_output``, float
  seconds), whose angle carries a torsional vibration of the 2nd order of the
  input with a single-degree-of-freedom resonance;
* an accelerometer (``acc_gearbox``) seeing the same 2nd-order response plus noise;
* a classic CAN bus (``can0``) carrying the input speed every 10 ms in the
  ``BENCH_SPEED`` frame of ``examples/virtual-bench.dbc``, raw and decoded;
* events marking the start and end of the run-up.

Everything is analytic, so tests know the answer: :attr:`SyntheticRunUp.ramp` and
:func:`vibration_amplitude` give the truth at any time. The speed ramp, the edge times
and the CAN frame come from :mod:`~torsionlab.acquisition.kinematics`. The virtual
bench of the acquisition stage is the realistic successor; this module stays the fixture.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torsionlab.acquisition.channels import (
    CanBus,
    CanSignal,
    ChannelSpec,
    EncoderChannel,
    RunInfo,
    SampledChannel,
)
from torsionlab.acquisition.kinematics import (
    FINE_DT_S,
    SPEED_SIGNAL,
    SpeedRamp,
    decode_speed_frames,
    edge_times,
    speed_frames,
)
from torsionlab.acquisition.runfile.writer import RunWriter

__all__ = ["SyntheticRunUp", "vibration_amplitude", "write_synthetic_run"]


@dataclass(frozen=True, kw_only=True)
class SyntheticRunUp:
    """Parameters of the synthetic run-up (SI units; speeds in rpm as named).

    Attributes
    ----------
    duration : float
        Length of the run in s.
    rpm_start, rpm_stop : float
        Input speed at the start and end of the linear ramp, rpm.
    ppr : int
        Pulses per revolution of both encoders.
    timebase_hz : float
        Counter frequency of the input encoder, Hz.
    transmission_ratio : float
        Input speed over output speed.
    order : float
        Excitation order, relative to the input shaft.
    resonance_hz : float
        Natural frequency of the single torsional mode, Hz.
    damping_ratio : float
        Damping ratio of that mode.
    static_amplitude : float
        Angular amplitude far below resonance, rad.
    fs : float
        Sample rate of the accelerometer, Hz.
    noise_rms : float
        RMS of the accelerometer noise, m/s^2.
    seed : int
        Seed of the noise generator.
    """

    duration: float = 10.0
    rpm_start: float = 1000.0
    rpm_stop: float = 3500.0
    ppr: int = 60
    timebase_hz: float = 80e6
    transmission_ratio: float = 1.35
    order: float = 2.0
    resonance_hz: float = 60.0
    damping_ratio: float = 0.05
    static_amplitude: float = 1e-4
    fs: float = 12800.0
    noise_rms: float = 0.05
    seed: int = 0

    @property
    def ramp(self) -> SpeedRamp:
        """The input shaft's speed ramp: its speed (rpm) and mean rotation (rad) at any time.

        Examples
        --------
        >>> SyntheticRunUp(duration=10.0).ramp.rpm([0.0, 5.0, 10.0]).tolist()
        [1000.0, 2250.0, 3500.0]
        """
        return SpeedRamp(rpm_start=self.rpm_start, rpm_stop=self.rpm_stop, duration=self.duration)


def vibration_amplitude(rpm: np.ndarray, p: SyntheticRunUp) -> np.ndarray:
    """Torsional angle amplitude (rad) of the output shaft at input speed ``rpm``:
    a single mode at ``resonance_hz`` excited by the chosen order."""
    r = p.order * rpm / 60.0 / p.resonance_hz
    return p.static_amplitude / np.sqrt((1 - r**2) ** 2 + (2 * p.damping_ratio * r) ** 2)


def write_synthetic_run(
    path: str | os.PathLike[str],
    *,
    params: SyntheticRunUp | None = None,
    duration: float | None = None,
    block_s: float = 0.1,
    force: bool = False,
    operator: str = "synthetic",
) -> Path:
    """Write a synthetic run-up to a run file and return its path.

    Parameters
    ----------
    path : str or os.PathLike
        Run file to create.
    params : SyntheticRunUp, optional
        Run parameters (defaults: 10 s, 1000 -> 3500 rpm).
    duration : float, optional
        Shortcut overriding ``params.duration``, s.
    block_s : float
        Length of the blocks handed to the writer, s.
    force : bool
        Overwrite an existing file.
    operator : str
        Operator name stored in the run metadata.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from torsionlab.acquisition.runfile.reader import open_run
    >>> path = write_synthetic_run(pathlib.Path(tempfile.mkdtemp()) / "run.h5", duration=1.0)
    >>> with open_run(path) as run:
    ...     sorted(run.channels), run.can["can0"].n_frames
    (['acc_gearbox', 'enc_input', 'enc_output'], 100)
    """
    p = params or SyntheticRunUp()
    if duration is not None:
        p = SyntheticRunUp(**{**p.__dict__, "duration": duration})
    rng = np.random.default_rng(p.seed)
    ramp = p.ramp

    t_fine = np.arange(0.0, p.duration + FINE_DT_S, FINE_DT_S)
    theta_in = ramp.angle(t_fine)
    rpm_fine = ramp.rpm(t_fine)
    amplitude = vibration_amplitude(rpm_fine, p)
    # Phase lag of the mode relative to the excitation, as for a forced SDOF system.
    r = p.order * rpm_fine / 60.0 / p.resonance_hz
    lag = np.arctan2(2 * p.damping_ratio * r, 1 - r**2)
    vibration = amplitude * np.sin(p.order * theta_in - lag)
    theta_out = theta_in / p.transmission_ratio + vibration
    edges_in = edge_times(theta_in, t_fine, ppr=p.ppr)
    edges_out = edge_times(theta_out, t_fine, ppr=p.ppr)
    ticks_in = np.round(edges_in * p.timebase_hz).astype(np.int64)

    t_acc = np.arange(round(p.duration * p.fs)) / p.fs
    omega_exc = p.order * 2 * np.pi * ramp.rpm(t_acc) / 60.0
    theta_acc = np.interp(t_acc, t_fine, p.order * theta_in - lag)
    amp_acc = np.interp(t_acc, t_fine, amplitude)
    acceleration = -(omega_exc**2) * amp_acc * np.sin(theta_acc) * 0.05  # 50 mm lever arm
    acceleration += rng.normal(0.0, p.noise_rms, t_acc.size)

    t_can = np.arange(0.0, p.duration, 0.01)
    frames = speed_frames(t_can, ramp.rpm(t_can), is_rx=True)
    _, rpm_can, _ = decode_speed_frames(frames)  # the speed as the frames carry it

    channels: list[ChannelSpec] = [
        EncoderChannel(name="enc_input", ppr=p.ppr, station="input", timebase_hz=p.timebase_hz),
        EncoderChannel(
            name="enc_output",
            ppr=p.ppr,
            station="transmission_output",
            speed_ratio=1.0 / p.transmission_ratio,
        ),
        SampledChannel(
            name="acc_gearbox",
            fs=p.fs,
            unit="m/s^2",
            quantity="acceleration",
            station="gearbox",
            sensitivity=10.0,
            sensitivity_unit="mV/(m/s^2)",
            serial="SYN-0001",
        ),
        CanBus(
            name="can0",
            bitrate=500_000,
            database_name="virtual-bench.dbc",
            signals=(CanSignal(name=SPEED_SIGNAL, unit="rpm"),),
        ),
    ]
    info = RunInfo(operator=operator, notes=f"synthetic run-up {p}")
    n_blocks = int(np.ceil(p.duration / block_s))
    bounds = np.minimum(np.arange(n_blocks + 1) * block_s, p.duration)
    bounds[-1] = np.inf  # the last block takes everything left

    def split(times: np.ndarray) -> list[tuple[int, int]]:
        cuts = np.searchsorted(times, bounds)
        return list(zip(cuts[:-1].tolist(), cuts[1:].tolist(), strict=True))

    writer = RunWriter(path, channels, info=info, force=force)
    try:
        writer.add_event(0.0, "run-up start")
        pieces = zip(split(t_acc), split(edges_in), split(edges_out), split(t_can), strict=True)
        for (i0, i1), (j0, j1), (k0, k1), (m0, m1) in pieces:
            if i1 > i0:
                writer.append_samples("acc_gearbox", float(t_acc[i0]), acceleration[i0:i1])
            writer.append_edges("enc_input", ticks_in[j0:j1])
            writer.append_edges("enc_output", edges_out[k0:k1])
            if m1 > m0:
                writer.append_frames("can0", frames[m0:m1])
                writer.append_signal("can0", SPEED_SIGNAL, t_can[m0:m1], rpm_can[m0:m1])
        writer.add_event(p.duration, "run-up end")
    except BaseException:
        writer.discard()  # synthetic content can be made again: no partial file is kept
        raise
    writer.close()
    return Path(path)
