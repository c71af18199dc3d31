"""Spectra: at a fixed speed with the driveline's excitation lines labelled, and against speed.

:func:`amplitude_spectrum` is the averaged amplitude spectrum of a steady-speed
segment (Hann windows, 50 % overlap, amplitude-corrected: a sine of amplitude A
shows as A, or A / sqrt(2) with ``scaling="rms"``). :func:`excitation_lines`
lists where the driveline's excitations fall at a speed: orders of the input
(the 2nd order of an engine or a motor's torque ripple), twice the speed of a
shaft behind a U-joint, a gear mesh (teeth times the shaft speed) and its
sidebands. :func:`rpm_frequency_map` is the spectrum of consecutive blocks of a
run-up against their mean speed (a Campbell-type map).

Examples
--------
>>> lines = excitation_lines(1500.0, orders={"2nd order": 2.0},
...                          shafts={"drive shaft": 1 / 1.35}, meshes={"pinion": (10, 1 / 1.35)})
>>> [(line.label, round(line.frequency_hz, 2)) for line in lines]
[('U-joint 2x drive shaft', 37.04), ('2nd order', 50.0), ('pinion mesh', 185.19)]
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from torsionlab._validate import one_of, positive_finite, positive_int
from torsionlab.errors import ProcessingError

__all__ = [
    "Line",
    "SteadySegment",
    "amplitude_spectrum",
    "excitation_lines",
    "rpm_frequency_map",
    "steady_segments",
]


@dataclass(frozen=True)
class Line:
    """An excitation line: where it falls (Hz) and what causes it."""

    label: str
    frequency_hz: float


def excitation_lines(
    rpm: float,
    *,
    orders: Mapping[str, float] | None = None,
    shafts: Mapping[str, float] | None = None,
    meshes: Mapping[str, tuple[int, float]] | None = None,
    sidebands: bool = False,
) -> list[Line]:
    """Excitation frequencies of a driveline at input speed ``rpm``, sorted.

    Parameters
    ----------
    rpm : float
        Input speed, rpm.
    orders : mapping of label to order
        Orders of the input shaft (``{"2nd order": 2}``).
    shafts : mapping of label to speed ratio
        Shafts behind U-joints (speed ratio to the input): a line at twice their speed.
    meshes : mapping of label to (teeth, speed ratio)
        Gears: a line at teeth times the gear shaft's speed.
    sidebands : bool
        Add the mesh lines plus and minus each U-joint line (their modulation).
    """
    f_input = positive_finite("rpm", rpm) / 60.0
    lines = [Line(label, order * f_input) for label, order in (orders or {}).items()]
    joints = [
        Line(f"U-joint 2x {label}", 2 * ratio * f_input) for label, ratio in (shafts or {}).items()
    ]
    gears = [
        Line(f"{label} mesh", teeth * ratio * f_input)
        for label, (teeth, ratio) in (meshes or {}).items()
    ]
    lines += joints + gears
    if sidebands:
        for gear in gears:
            for joint in joints:
                lines.append(
                    Line(f"{gear.label} - {joint.label}", gear.frequency_hz - joint.frequency_hz)
                )
                lines.append(
                    Line(f"{gear.label} + {joint.label}", gear.frequency_hz + joint.frequency_hz)
                )
    return sorted(lines, key=lambda line: line.frequency_hz)


def _segments(x: np.ndarray, n: int) -> np.ndarray:
    hop = n // 2
    starts = np.arange(0, x.size - n + 1, hop)
    return np.lib.stride_tricks.sliding_window_view(x, n)[starts]


def amplitude_spectrum(
    x: np.ndarray, fs: float, *, resolution_hz: float = 0.5, scaling: str = "peak"
) -> tuple[np.ndarray, np.ndarray]:
    """Averaged amplitude spectrum of a steady segment.

    Parameters
    ----------
    x : numpy.ndarray
        Samples (evenly spaced).
    fs : float
        Sample rate, Hz.
    resolution_hz : float
        Frequency resolution (segment length ``fs / resolution_hz`` samples).
    scaling : {"peak", "rms"}
        Amplitudes of sines, or their RMS values.

    Returns
    -------
    (f_hz, amplitude)
    """
    fs = positive_finite("fs", fs)
    n = positive_int("segment length", round(fs / positive_finite("resolution_hz", resolution_hz)))
    one_of("scaling", scaling, ("peak", "rms"))
    x = np.asarray(x, dtype=np.float64)
    if x.size < n:
        raise ProcessingError(f"need {n} samples for {resolution_hz:g} Hz resolution, got {x.size}")
    window = np.hanning(n + 1)[:-1]
    mean = float(x.mean())
    segments = _segments(x, n)  # a view: no copy of the signal per segment
    total = np.zeros(n // 2 + 1)
    batch = max(1, (1 << 22) // n)  # segments transformed at a time: memory stays small
    for first in range(0, segments.shape[0], batch):
        part = (segments[first : first + batch] - mean) * window
        total += np.abs(np.fft.rfft(part, axis=1)).sum(axis=0)
    amplitude = total / segments.shape[0] * 2.0 / window.sum()
    if scaling == "rms":
        amplitude /= np.sqrt(2.0)
    return np.fft.rfftfreq(n, 1 / fs), amplitude


def rpm_frequency_map(
    x: np.ndarray,
    fs: float,
    *,
    rpm: np.ndarray,
    resolution_hz: float = 2.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitude spectra of consecutive half-overlapping blocks against their mean speed.

    Returns
    -------
    (rpm, f_hz, amplitude)
        Block speeds (rpm), frequencies (Hz), and (blocks, frequencies) amplitudes.
    """
    fs = positive_finite("fs", fs)
    n = positive_int("block length", round(fs / positive_finite("resolution_hz", resolution_hz)))
    x = np.asarray(x, dtype=np.float64)
    rpm = np.asarray(rpm, dtype=np.float64)
    if x.shape != rpm.shape or x.size < n:
        raise ProcessingError(f"need x and rpm of one length >= {n}")
    window = np.hanning(n + 1)[:-1]
    blocks = _segments(x, n)
    spectra = np.abs(np.fft.rfft((blocks - blocks.mean(axis=1, keepdims=True)) * window, axis=1))
    speeds = _segments(rpm, n).mean(axis=1)
    return speeds, np.fft.rfftfreq(n, 1 / fs), spectra * 2.0 / window.sum()


@dataclass(frozen=True)
class SteadySegment:
    """A stretch of a run at steady speed.

    Attributes
    ----------
    t_start, t_stop : float
        Its time span, s.
    rpm : float
        Its mean input speed, rpm.
    """

    t_start: float
    t_stop: float
    rpm: float


def steady_segments(
    t: np.ndarray,
    rpm: np.ndarray,
    *,
    tolerance: float = 0.002,
    min_duration: float = 4.0,
) -> list[SteadySegment]:
    """Stretches where the speed stays within a band of ``+- tolerance`` about its middle.

    The profile is looked at in steps of 0.1 s; a stretch ends where the band
    would have to widen, and is kept when it lasts ``min_duration`` s or more.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.linspace(0, 30, 3001)
    >>> rpm = np.interp(t, [0, 10, 20, 30], [1500, 1500, 2500, 2500])  # steady, ramp, steady
    >>> [(round(s.t_start), round(s.t_stop), round(s.rpm)) for s in steady_segments(t, rpm)]
    [(0, 10, 1500), (20, 30, 2500)]
    """
    tolerance = positive_finite("tolerance", tolerance)
    min_duration = positive_finite("min_duration", min_duration)
    t = np.asarray(t, dtype=np.float64)
    rpm = np.asarray(rpm, dtype=np.float64)
    if t.size < 2:
        return []
    grid = np.arange(t[0], t[-1] + 1e-9, 0.1)
    speed = np.interp(grid, t, rpm).tolist()  # plain floats: a fast scan
    spans = []
    start = 0
    low = high = speed[0]
    for i in range(1, len(speed) + 1):
        if i < len(speed):
            new_low, new_high = min(low, speed[i]), max(high, speed[i])
            if new_high - new_low <= tolerance * (new_high + new_low):  # False for NaN
                low, high = new_low, new_high
                continue
        if grid[i - 1] - grid[start] >= min_duration - 1e-9:
            spans.append((float(grid[start]), float(grid[i - 1])))
        if i < len(speed):
            start, low, high = i, speed[i], speed[i]
    segments = []
    for t_start, t_stop in spans:
        lo, hi = np.searchsorted(t, [t_start, t_stop], side="left")
        hi = max(hi, lo + 1)
        segments.append(SteadySegment(t_start, t_stop, float(np.mean(rpm[lo:hi]))))
    return segments
