"""Run files shaped like other rigs' recordings, with a known answer (tests import it).

A speed profile made of linear pieces (run-up, dwell, coast-down, stop), a speed
pickup of any pulse count (edge times from the exact angle, or a sampled pulse
train of a chosen waveform) and an accelerometer whose response to each
excitation order is a sum of single-degree-of-freedom modes: the order-o
component at speed n (rpm) has amplitude ``A * |H_m(o n / 60)|`` summed over
the modes, so a resonance of order o sits at ``60 f_m / o`` rpm.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from torsionlab.acquisition.channels import EncoderChannel, RunInfo, SampledChannel
from torsionlab.acquisition.runfile.writer import RunWriter


@dataclass(frozen=True)
class Rig:
    """A recording: speed ``knots`` (t s, rpm) joined linearly, modes (Hz, damping ratio),
    excited orders with their static amplitudes (m/s^2)."""

    knots: Sequence[tuple[float, float]] = ((0.0, 600.0), (40.0, 3600.0), (80.0, 600.0))
    modes: Sequence[tuple[float, float]] = ((30.0, 0.03), (100.0, 0.03))
    orders: dict[float, float] = field(default_factory=lambda: {1.0: 1.0, 4.0: 0.5})
    fs: float = 2000.0
    noise_rms: float = 0.01
    seed: int = 1

    def rpm(self, t: np.ndarray) -> np.ndarray:
        times, speeds = zip(*self.knots, strict=True)
        return np.interp(t, times, speeds)

    def angle(self, t: np.ndarray) -> np.ndarray:
        """Shaft angle, rad: the exact integral of the piecewise linear speed."""
        times, speeds = (np.asarray(v, dtype=float) for v in zip(*self.knots, strict=True))
        omega = speeds * 2 * np.pi / 60
        knot_angle = np.concatenate(
            [[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(times))]
        )
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
        dt = t - times[k]
        slope = (omega[k + 1] - omega[k]) / (times[k + 1] - times[k])
        return knot_angle[k] + omega[k] * dt + 0.5 * slope * dt**2

    @property
    def duration(self) -> float:
        return float(self.knots[-1][0])

    def response(self, order: float, rpm: np.ndarray) -> np.ndarray:
        """Complex response of the accelerometer to one order at speed ``rpm``."""
        total = np.zeros(np.shape(rpm), complex)
        for f_n, zeta in self.modes:
            r = order * np.asarray(rpm) / 60.0 / f_n
            total += 1.0 / (1.0 - r**2 + 2j * zeta * r)
        return self.orders[order] * total

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        rpm, angle = self.rpm(t), self.angle(t)
        x = np.zeros(t.size)
        for order in self.orders:
            h = self.response(order, rpm)
            x += np.abs(h) * np.cos(order * angle + np.angle(h))
        return x + np.random.default_rng(self.seed).normal(0.0, self.noise_rms, t.size)

    def edges(self, ppr: int) -> np.ndarray:
        """Times (s) at which the shaft passes each of ``ppr`` even positions."""
        t = np.linspace(0.0, self.duration, int(self.duration * 20_000) + 1)
        angle = self.angle(t)
        pitch = 2 * np.pi / ppr
        k = np.arange(np.ceil(angle[0] / pitch + 1e-9), np.floor(angle[-1] / pitch) + 1)
        return np.interp(k * pitch, angle, t)

    def write(self, path: Path, *, ppr: int = 1, edges: np.ndarray | None = None) -> Path:
        """A run file with a ``ppr``-pulse tacho on the input and the accelerometer."""
        t = np.arange(round(self.duration * self.fs)) / self.fs
        channels = [
            EncoderChannel(name="tacho", ppr=ppr, station="input"),
            SampledChannel(name="acc", fs=self.fs, unit="m/s^2", quantity="acceleration"),
        ]
        with RunWriter(path, channels, info=RunInfo(operator="rig")) as writer:
            writer.append_edges("tacho", self.edges(ppr) if edges is None else edges)
            writer.append_samples("acc", 0.0, self.acceleration(t))
        return path


def sine_tacho(rig: Rig, fs: float, *, amplitude: float = 2.0, noise: float = 0.0) -> np.ndarray:
    """A once-per-revolution sine-like tacho (+-amplitude V) sampled at ``fs`` Hz:
    it peaks once per revolution, its rising middle crossing at angle 0 (mod 2 pi)."""
    t = np.arange(round(rig.duration * fs)) / fs
    x = amplitude * np.sin(rig.angle(t))
    return x + np.random.default_rng(rig.seed + 7).normal(0.0, noise, t.size)


def peak_frequency(f_n: float, zeta: float) -> float:
    """Where |H| of one mode peaks, Hz."""
    return f_n * np.sqrt(1 - 2 * zeta**2)
