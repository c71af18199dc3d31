"""Computed order tracking: signals resampled at even shaft angles, order spectra and order cuts.

:func:`angle_resample` takes a signal sampled in time and the shaft angle as a
function of time (from an encoder's mean rotation, or :func:`angle_from_rpm`)
and returns it at ``samples_per_rev`` even steps per revolution:

1. an anti-alias low-pass (8th-order Butterworth, zero phase) at
   ``0.4 * samples_per_rev * f_min`` where ``f_min`` is the lowest shaft speed
   (rev/s), so no order above ``0.4 * samples_per_rev`` aliases even at the
   slowest speed; it must not cut below ``max_order * f_max``, which sets the
   default ``samples_per_rev`` to the next power of two of
   ``2.5 * max_order * f_max / f_min``;
2. band-limited upsampling (polyphase) until the fastest content is sampled at
   least 32 times per period, then linear interpolation at the even angles
   (amplitude error below 0.2 %).

:func:`order_spectra` cuts the angle-domain signal into blocks of whole
revolutions (Hann window, amplitude-corrected) and gives the spectrum of each
against order; order magnitudes are RMS values (amplitude / sqrt(2)), as
MATLAB's ``ordertrack`` reports them; ``scaling="peak"`` gives amplitudes. An
order cut is one order's magnitude against the blocks' speed.

Examples
--------
>>> import numpy as np
>>> fs = 2000.0
>>> t = np.arange(0, 4.0, 1 / fs)
>>> t_angle, angle = angle_from_rpm(t, np.full(t.size, 1200.0))  # 20 rev/s
>>> x = 3.0 * np.cos(2 * angle)  # order 2, amplitude 3
>>> theta, y = angle_resample(x, fs, t_angle=t_angle, angle=angle, max_order=4)
>>> spectra = order_spectra(y, samples_per_rev=round(2 * np.pi / (theta[1] - theta[0])),
...                         revolutions=8, rpm=np.full(y.size, 1200.0))
>>> round(float(spectra.cut(2.0).max()), 2)  # RMS: 3 / sqrt(2)
2.12
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, resample_poly, sosfiltfilt

from torsionlab._validate import one_of, positive_finite, positive_int
from torsionlab.errors import ProcessingError

__all__ = [
    "OrderSpectra",
    "OrderSpectraStream",
    "angle_from_rpm",
    "angle_resample",
    "order_spectra",
]

_OVERSAMPLING = 32  # samples per period of the fastest content before linear interpolation


def angle_from_rpm(t: np.ndarray, rpm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shaft angle (rad, 0 at ``t[0]``) from a speed profile in rpm (trapezoidal integral)."""
    t = np.asarray(t, dtype=np.float64)
    omega = np.asarray(rpm, dtype=np.float64) * 2 * np.pi / 60.0
    angle = np.concatenate([[0.0], np.cumsum(0.5 * (omega[1:] + omega[:-1]) * np.diff(t))])
    return t, angle


def angle_resample(
    x: np.ndarray,
    fs: float,
    *,
    t_angle: np.ndarray,
    angle: np.ndarray,
    t0: float = 0.0,
    max_order: float = 20.0,
    samples_per_rev: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a time signal at even shaft angles.

    Parameters
    ----------
    x : numpy.ndarray
        Samples, evenly spaced at ``fs``.
    fs : float
        Sample rate, Hz.
    t_angle, angle : numpy.ndarray
        Shaft angle (rad, increasing) at times ``t_angle`` (s).
    t0 : float
        Time of ``x[0]``, s.
    max_order : float
        Highest order to keep.
    samples_per_rev : int, optional
        Angle-domain samples per revolution (see the module notes for the default).

    Returns
    -------
    theta : numpy.ndarray
        Even shaft angles, rad (within the time span both inputs cover).
    y : numpy.ndarray
        The signal at those angles.
    """
    fs = positive_finite("fs", fs)
    max_order = positive_finite("max_order", max_order)
    x = np.asarray(x, dtype=np.float64)
    t_angle = np.asarray(t_angle, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    t_end = t0 + (x.size - 1) / fs
    inside = (t_angle >= t0) & (t_angle <= t_end)
    if inside.sum() < 2 or np.any(np.diff(angle) <= 0):
        raise ProcessingError("the shaft angle must increase over the signal's time span")
    rev_per_s = np.diff(angle[inside]) / np.diff(t_angle[inside]) / (2 * np.pi)
    f_min, f_max = float(rev_per_s.min()), float(rev_per_s.max())
    if samples_per_rev is None:
        samples_per_rev = 1 << int(np.ceil(np.log2(2.5 * max_order * f_max / f_min)))
    samples_per_rev = positive_int("samples_per_rev", samples_per_rev)
    content = max_order * f_max  # Hz, the fastest content kept
    cutoff = 0.4 * samples_per_rev * f_min
    if cutoff < content:
        raise ValueError(
            f"{samples_per_rev=} lets order {max_order:g} alias at the lowest speed "
            f"({f_min:.4g} rev/s); use at least {2.5 * max_order * f_max / f_min:.0f}"
        )
    if cutoff < 0.45 * fs:
        x = sosfiltfilt(butter(8, cutoff, fs=fs, output="sos"), x)
    factor = max(1, int(np.ceil(_OVERSAMPLING * content / fs)))
    if factor > 1:
        x = resample_poly(x, factor, 1)[: (x.size - 1) * factor + 1]
    step = 2 * np.pi / samples_per_rev
    start, stop = np.interp([t0, t_end], t_angle, angle)
    theta = np.arange(np.ceil(start / step), np.floor(stop / step) + 1) * step
    # linear interpolation on the even time grid: position in samples, then the two around it
    position = np.clip((np.interp(theta, angle, t_angle) - t0) * (fs * factor), 0, x.size - 1)
    index = np.minimum(position.astype(np.int64), x.size - 2)
    fraction = position - index
    return theta, x[index] + fraction * (x[index + 1] - x[index])


@dataclass(frozen=True)
class OrderSpectra:
    """Order spectra of consecutive blocks of whole revolutions.

    Attributes
    ----------
    orders : numpy.ndarray
        Order axis (orders of the shaft the angle came from).
    rpm : numpy.ndarray
        Mean speed of each block, rpm.
    magnitude : numpy.ndarray
        (blocks, orders) magnitudes, RMS or peak as ``scaling`` says.
    scaling : str
        ``"rms"`` or ``"peak"``.
    t : numpy.ndarray or None
        Time of each block's middle sample, s (when the samples' times were given).
    start_angle : numpy.ndarray or None
        Shaft angle of each block's first sample, rad (when the samples' angles were
        given): what :meth:`phase` refers to.
    tracked_orders : numpy.ndarray
        The orders evaluated exactly in every block (see :meth:`phase`, :meth:`tracked`).
    phases : numpy.ndarray or None
        (blocks, tracked_orders) phases, rad.
    tracked_magnitude : numpy.ndarray or None
        (blocks, tracked_orders) magnitudes, scaled as ``magnitude``.
    """

    orders: np.ndarray
    rpm: np.ndarray
    magnitude: np.ndarray
    scaling: str
    t: np.ndarray | None = None
    start_angle: np.ndarray | None = None
    tracked_orders: np.ndarray = field(default_factory=lambda: np.empty(0))
    phases: np.ndarray | None = field(default=None, repr=False)
    tracked_magnitude: np.ndarray | None = field(default=None, repr=False)

    def _tracked(self, order: float) -> int:
        kept = np.flatnonzero(np.isclose(self.tracked_orders, order, rtol=0, atol=1e-9))
        if self.phases is None or not kept.size:
            raise ValueError(
                f"no phase kept for order {order:g} (order_spectra(angle=, phase_orders=))"
            )
        return int(kept[0])

    def phase(self, order: float) -> np.ndarray:
        """Phase of one order in every block, rad in (-pi, pi]: the block's order ``o``
        component is ``cos(o * angle + phase)`` against the shaft angle the signal was
        resampled in.

        Raises
        ------
        ValueError
            If the spectra were made without the samples' angles, or without this order
            among ``phase_orders`` (every line of the spectra when those were not given).
        """
        return self.phases[:, self._tracked(order)]  # type: ignore[index]

    def tracked(self, order: float) -> np.ndarray:
        """Magnitude of one of the ``phase_orders`` in every block, evaluated at that very
        order (not the nearest line: no scalloping loss for an order between the lines)."""
        index = self._tracked(order)
        assert self.tracked_magnitude is not None
        return self.tracked_magnitude[:, index]

    def line(self, order: float) -> int:
        """Index of the order line nearest ``order``."""
        return int(np.argmin(np.abs(self.orders - order)))

    def cut(self, order: float) -> np.ndarray:
        """Magnitude of one order in every block (the nearest order line)."""
        return self.magnitude[:, self.line(order)]


def order_spectra(
    y: np.ndarray,
    *,
    samples_per_rev: int,
    revolutions: int = 8,
    overlap: float = 0.5,
    rpm: np.ndarray | None = None,
    scaling: str = "rms",
    t: np.ndarray | None = None,
    angle: np.ndarray | None = None,
    phase_orders: Sequence[float] = (),
) -> OrderSpectra:
    """Spectra against order of an angle-domain signal, block by block.

    Parameters
    ----------
    y : numpy.ndarray
        Signal at even angles (``samples_per_rev`` per revolution).
    samples_per_rev : int
        Its angular sample rate.
    revolutions : int
        Block length in revolutions (order resolution ``1 / revolutions``).
    overlap : float
        Overlap of consecutive blocks, 0 ... < 1.
    rpm : numpy.ndarray, optional
        Speed at each sample (rpm); the blocks' mean speeds.
    scaling : {"rms", "peak"}
        Magnitudes as RMS (amplitude / sqrt 2) or as amplitudes.
    t : numpy.ndarray, optional
        Time of each sample (s); the blocks' times (of their middle samples).
    angle : numpy.ndarray, optional
        Shaft angle of each sample (rad); the phase of the ``phase_orders`` (every order
        line when empty) in every block.
    phase_orders : sequence of float
        The orders whose phase and magnitude are kept, each evaluated at that very order
        (the windowed block's Fourier sum there): an order between the lines, such as the
        input's order 2 on a shaft turning 1/1.35 as fast (order 2.7, between 2.625 and
        2.75 of 8-revolution blocks), keeps its whole amplitude and a phase held to the
        shaft angle.
    """
    samples_per_rev = positive_int("samples_per_rev", samples_per_rev)
    revolutions = positive_int("revolutions", revolutions)
    one_of("scaling", scaling, ("rms", "peak"))
    if not 0 <= overlap < 1:
        raise ValueError(f"{overlap=} must be in [0, 1)")
    n = samples_per_rev * revolutions
    y = np.asarray(y, dtype=np.float64)
    if y.size < n:
        raise ProcessingError(
            f"need at least {revolutions} revolutions, got {y.size / samples_per_rev:.3g}"
        )
    hop = max(1, round(n * (1 - overlap)))
    starts = np.arange(0, y.size - n + 1, hop)
    window = np.hanning(n + 1)[:-1]  # periodic Hann: exact on whole-revolution blocks
    blocks = np.lib.stride_tricks.sliding_window_view(y, n)[starts] * window
    complex_spectrum = np.fft.rfft(blocks, axis=1)
    spectrum = np.abs(complex_spectrum) * (2.0 / window.sum())
    spectrum[:, 0] /= 2.0
    if scaling == "rms":
        spectrum[:, 1:] /= np.sqrt(2.0)
    orders = np.arange(spectrum.shape[1]) / revolutions
    start_angle = phases = tracked_magnitude = None
    tracked_orders = np.empty(0)
    if angle is not None:
        start_angle = np.asarray(angle, dtype=np.float64)[starts]
        if phase_orders:  # the Fourier sum of each windowed block at each order itself
            tracked_orders = np.asarray(phase_orders, dtype=np.float64)
            values = _fourier_sums(blocks, complex_spectrum, tracked_orders, revolutions)
            tracked_magnitude = np.abs(values) * (2.0 / window.sum())
            tracked_magnitude[:, tracked_orders == 0] /= 2.0
            if scaling == "rms":
                tracked_magnitude[:, tracked_orders != 0] /= np.sqrt(2.0)
        else:  # every line: the FFT's bins are those sums
            tracked_orders, values, tracked_magnitude = orders, complex_spectrum, spectrum
        # the sum at order o of a block starting at angle a0 holds exp(i (o a0 + phase))
        phases = np.angle(values * np.exp(-1j * np.outer(start_angle, tracked_orders)))
    return OrderSpectra(
        orders,
        _block_means(rpm, starts, n),
        spectrum,
        scaling,
        t=None if t is None else np.asarray(t, dtype=np.float64)[starts + n // 2],
        start_angle=start_angle,
        tracked_orders=tracked_orders,
        phases=phases,
        tracked_magnitude=tracked_magnitude,
    )


def _fourier_sums(
    blocks: np.ndarray, spectrum: np.ndarray, orders: np.ndarray, revolutions: int
) -> np.ndarray:
    """(blocks, orders) Fourier sums of the windowed ``blocks`` at ``orders`` (of the shaft;
    ``revolutions`` per block): an order on a line is that bin of their FFT ``spectrum``, one
    between the lines the sum itself (two real matrix products)."""
    values = np.empty((blocks.shape[0], orders.size), complex)
    bins = orders * revolutions
    on_line = np.abs(bins - np.round(bins)) < 1e-9
    values[:, on_line] = spectrum[:, np.round(bins[on_line]).astype(np.int64)]
    if not on_line.all():
        # exp(-i 2 pi k m / n) at a fractional bin k over the block's samples m
        phase = 2 * np.pi * np.outer(np.arange(blocks.shape[1]) / blocks.shape[1], bins[~on_line])
        values[:, ~on_line] = blocks @ np.cos(phase) - 1j * (blocks @ np.sin(phase))
    return values


def _block_means(values: np.ndarray | None, starts: np.ndarray, n: int) -> np.ndarray:
    """Mean of ``values`` over each block of ``n`` samples from ``starts`` (NaN for a block
    holding an unknown value, or when ``values`` is None)."""
    if values is None:
        return np.full(starts.size, np.nan)
    values = np.asarray(values, dtype=np.float64)
    unknown = ~np.isfinite(values)
    cumulative = np.concatenate([[0.0], np.cumsum(np.where(unknown, 0.0, values))])
    missing = np.concatenate([[0], np.cumsum(unknown)])
    means = (cumulative[starts + n] - cumulative[starts]) / n
    means[missing[starts + n] > missing[starts]] = np.nan
    return means


class OrderSpectraStream:
    """:func:`order_spectra` of an angle-domain signal that arrives in consecutive pieces.

    Samples not yet filling a block are kept for the next piece, so the blocks
    (and the spectra) are the same as for the whole signal; :meth:`reset` starts
    afresh after a gap.

    Examples
    --------
    >>> import numpy as np
    >>> y = np.cos(2 * 2 * np.pi * np.arange(64 * 40) / 64)  # order 2, 40 revolutions
    >>> stream = OrderSpectraStream(samples_per_rev=64, revolutions=8)
    >>> parts = [stream.add(piece, np.full(piece.size, 1500.0)) for piece in np.array_split(y, 7)]
    >>> cut = np.concatenate([p.cut(2.0) for p in parts if p is not None])
    >>> whole = order_spectra(y, samples_per_rev=64, revolutions=8).cut(2.0)
    >>> bool(np.allclose(cut, whole))
    True
    """

    def __init__(
        self,
        *,
        samples_per_rev: int,
        revolutions: int = 8,
        overlap: float = 0.5,
        scaling: str = "rms",
        phase_orders: Sequence[float] = (),
    ) -> None:
        self.phase_orders = tuple(phase_orders)
        self.samples_per_rev = positive_int("samples_per_rev", samples_per_rev)
        self.revolutions = positive_int("revolutions", revolutions)
        if not 0 <= overlap < 1:
            raise ValueError(f"{overlap=} must be in [0, 1)")
        self.overlap = overlap
        self.scaling = one_of("scaling", scaling, ("rms", "peak"))
        self.block = self.samples_per_rev * self.revolutions
        self.hop = max(1, round(self.block * (1 - overlap)))
        self.reset()

    def reset(self) -> None:
        """Forget the samples kept from the last piece (the signal has a gap)."""
        self._kept: tuple[np.ndarray, ...] = ()
        self._given: tuple[bool, bool] = (False, False)  # which of t and angle the pieces carry

    def add(
        self,
        y: np.ndarray,
        rpm: np.ndarray,
        *,
        t: np.ndarray | None = None,
        angle: np.ndarray | None = None,
    ) -> OrderSpectra | None:
        """Spectra of the blocks this piece completes (None if it completes none).

        ``y`` continues the signal of the previous piece; ``rpm`` is the speed at
        each sample; ``t`` (s) and ``angle`` (rad) of each sample, when given to every
        piece, give the blocks' times and phases (see :func:`order_spectra`).
        """
        given = (t is not None, angle is not None)
        if self._kept and given != self._given:
            raise ValueError("give t and angle with every piece or with none")
        self._given = given
        arrays = [np.asarray(a, dtype=np.float64) for a in (y, rpm, t, angle) if a is not None]
        if self._kept:
            arrays = [np.concatenate([k, a]) for k, a in zip(self._kept, arrays, strict=True)]
        if arrays[0].size < self.block:
            self._kept = tuple(arrays)
            return None
        y, rpm, *rest = arrays
        t_all = rest.pop(0) if t is not None else None
        angle_all = rest.pop(0) if angle is not None else None
        spectra = order_spectra(
            y,
            samples_per_rev=self.samples_per_rev,
            revolutions=self.revolutions,
            overlap=self.overlap,
            rpm=rpm,
            scaling=self.scaling,
            t=t_all,
            angle=angle_all,
            phase_orders=self.phase_orders,
        )
        next_start = ((y.size - self.block) // self.hop + 1) * self.hop
        self._kept = tuple(a[next_start:] for a in arrays)
        return spectra
