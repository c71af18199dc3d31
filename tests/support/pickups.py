"""Speed pickups with edge times known analytically (tests import it).

The shaft's speed is linear in time between knots, so the angle and the time of every
tooth are exact (``Profile``)."""

from __future__ import annotations

import os

import numpy as np

from torsionlab.acquisition.pulses import PulseEdgeDetector

TAU = 2 * np.pi
RPM = TAU / 60  # rad/s per rpm


class Profile:
    """Shaft speed linear in time between knots ``(t_s, rpm)``; angle and its inverse exact."""

    def __init__(self, *knots: tuple[float, float]) -> None:
        self.t = np.array([k[0] for k in knots], dtype=float)
        self.w = np.array([k[1] for k in knots], dtype=float) * RPM
        self.a = np.diff(self.w) / np.diff(self.t)
        steps = 0.5 * (self.w[1:] + self.w[:-1]) * np.diff(self.t)
        self.theta = np.concatenate([[0.0], np.cumsum(steps)])

    def _segment(self, t: np.ndarray) -> np.ndarray:
        return np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.a.size - 1)

    def angle(self, t: np.ndarray) -> np.ndarray:
        """Shaft angle (rad) at ``t`` (s)."""
        s = self._segment(t)
        tau = t - self.t[s]
        return self.theta[s] + self.w[s] * tau + 0.5 * self.a[s] * tau**2

    def speed(self, t: np.ndarray) -> np.ndarray:
        """Shaft speed (rad/s) at ``t`` (s)."""
        s = self._segment(t)
        return self.w[s] + self.a[s] * (t - self.t[s])

    def times_at(self, angle: np.ndarray) -> np.ndarray:
        """Times (s) the shaft passes ``angle`` (rad), for the angles it reaches."""
        angle = np.asarray(angle, dtype=float)
        angle = np.sort(angle[(angle > self.theta[0]) & (angle < self.theta[-1])])
        s = np.clip(np.searchsorted(self.theta, angle, side="right") - 1, 0, self.a.size - 1)
        d, w, a = angle - self.theta[s], self.w[s], self.a[s]
        return self.t[s] + 2 * d / (w + np.sqrt(w**2 + 2 * a * d))  # stable for a = 0

    def samples(self, fs: float) -> np.ndarray:
        """Sample times (s) over the profile."""
        return np.arange(round(self.t[-1] * fs)) / fs


def detect(x: np.ndarray, fs: float, block: int, **options) -> np.ndarray:
    """Edges of ``x`` streamed in blocks, with what the end of the stream releases."""
    detector = PulseEdgeDetector(fs, **options)
    parts = [detector.process(i / fs, x[i : i + block]) for i in range(0, x.size, block)]
    return np.concatenate([*parts, detector.finish()])


def every(profile: Profile, t_end: float, phase: float, per_rev: int = 1) -> np.ndarray:
    """Times the shaft angle passes ``phase + k 2 pi / per_rev`` before ``t_end``."""
    k = np.arange(int(profile.theta[-1] * per_rev / TAU) + 2)
    times = profile.times_at(phase + k * TAU / per_rev)
    return times[times < t_end]


def rms(error: np.ndarray) -> float:
    return float(np.sqrt(np.mean(error**2)))


def nearest(edges: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each edge, the index of the nearest true edge and the error (s)."""
    j = np.clip(np.searchsorted(truth, edges), 1, truth.size - 1)
    index = np.where(np.abs(edges - truth[j - 1]) < np.abs(edges - truth[j]), j - 1, j)
    return index, edges - truth[index]


SEED = int(os.environ.get("PICKUP_SEED", "20240611"))  # another seed: the bounds hold too


def white(sigma: float, n: int) -> np.ndarray:
    """White noise of RMS ``sigma``, the same in every run (``PICKUP_SEED`` to vary it)."""
    return np.random.default_rng(SEED).normal(0.0, sigma, n)
