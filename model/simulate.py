"""Simulated sweeps of a driveline: stepped (steady state at each speed) and run-up.

**Stepped** (:func:`stepped_sweep`): every speed point starts from the static
wind-up at the nominal speed, the excitations (input torque harmonic, mesh
stiffness and error harmonics) ramp in smoothly over ``ramp_s``, and the RMS of
each station's torsional angle (physical angle about its nominal rotation,
linear trend removed) is taken over whole common periods of the excitations
(the least common multiple of their periods: T0 = 27 input revolutions for the
paper's ratios), window after window until two consecutive ones agree within ``tolerance``. The same
windows give each station's RMS angular velocity and acceleration about the
nominal rotation (velocities are states; accelerations come from the equations
of motion at each step, no finite differences) and every gear body's RMS
translation acceleration along x, y and z. All points
are integrated at once by a compiled fixed-step RK4 (numba, in parallel over
the points); the step is the smaller of ``2 / omega_max`` of the linearization
(RK4 stays stable below 2.8) and 40 steps per period of the fastest excitation
line. :func:`reference_point` integrates one point with scipy's adaptive RK45
on the same equations (the paper's method), for checks.

**Run-up** (:func:`runup`): one continuous ramp of the nominal speed, the
station angles sampled evenly in time (for virtual encoders).

Speeds are input rpm at the edges, rad/s inside.

**Progress** (``progress=``, :mod:`torsionlab._progress`): a stepped sweep counts its speeds
done (its points integrated in batches of a few per thread, each point exactly as alone), a
run-up its simulated seconds (integrated in stretches that continue one another exactly).

**Limits** (docs/model.md, "Limits"): every speed is 0 ... 100 000 rpm
(:data:`~torsionlab.acquisition.kinematics.MAX_RPM`), every duration at most
:data:`~torsionlab.acquisition.kinematics.MAX_DURATION_S`; a stepped sweep has at most
:data:`MAX_SWEEP_POINTS` points and may need at most :data:`MAX_SWEEP_STEPS` RK4 steps (its
worst case: every point integrating all its windows), a run-up :data:`MAX_RUNUP_STEPS` steps
and :data:`MAX_RUNUP_VALUES` samples. Each is checked before anything is allocated or
integrated, and refused with a :class:`~torsionlab.errors.ModelError` whose ``where`` names
the argument (``rpm``, ``duration_s``, ...).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from fractions import Fraction
from types import FrameType

import numba
import numpy as np
from numba import njit, prange

from torsionlab._progress import Progress, track
from torsionlab.acquisition.channels import MAX_FS_HZ
from torsionlab.acquisition.kinematics import MAX_RPM, checked_duration, checked_rpm
from torsionlab.errors import ModelError
from torsionlab.model.assembly import body_block
from torsionlab.model.description import Driveline
from torsionlab.model.equations import Equations, compile_equations, node_state, rhs
from torsionlab.model.modal import excitation_orders

__all__ = [
    "MAX_RUNUP_STEPS",
    "MAX_RUNUP_VALUES",
    "MAX_SWEEP_POINTS",
    "MAX_SWEEP_STEPS",
    "RunupResult",
    "SweepResult",
    "common_period_revolutions",
    "reference_point",
    "runup",
    "steady_spectra",
    "stepped_sweep",
]

#: Steps per period of twice the fastest excitation line (its first harmonic resolved).
STEPS_PER_PERIOD = 20

#: Most speed points of a stepped sweep: the states of all points are held at once.
MAX_SWEEP_POINTS = 100_000
#: Most RK4 steps a stepped sweep may need in the worst case (every point integrating all
#: its windows), all points together: up to an hour on two cores for the paper's
#: 29-coordinate model, whose default 251-point sweep needs 4e7 at worst (1.7e7 in fact).
MAX_SWEEP_STEPS = 1e9
#: Most RK4 steps of a run-up.
MAX_RUNUP_STEPS = 1e9
#: Most values (time samples x stations) a run-up returns: 800 MB of float64.
MAX_RUNUP_VALUES = 1e8
#: Most windows per point of a stepped sweep, and most periods of a steady spectrum.
MAX_WINDOWS = 100
#: A stepped sweep's points are integrated in about this many batches, and a run-up in
#: this many stretches: what their progress counts (a few calls of a compiled kernel more).
PROGRESS_STEPS = 100


def _batches(points: int) -> Iterator[slice]:
    """The points of a stepped sweep in batches of a multiple of the kernel's threads (none
    idles in a batch), about :data:`PROGRESS_STEPS` of them."""
    threads = max(1, numba.get_num_threads())
    size = threads * max(1, math.ceil(points / (threads * PROGRESS_STEPS)))
    return (slice(lo, min(lo + size, points)) for lo in range(0, points, size))


@contextmanager
def _signals_held() -> Iterator[None]:
    """Ctrl-C and SIGTERM held while a compiled kernel runs, acted on when it returns.

    numba hands a kernel's results back through Python, so a signal's Python handler would
    run there and leave its exception behind (a ``SystemError``, at worst a crash). Held, the
    handler runs once the kernel is back: a sweep or a run-up stops after its current batch
    or stretch. (Handlers are set in the main thread only: elsewhere this holds nothing.)
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[tuple[int, FrameType | None]] = []
    previous = {
        signum: handler
        for signum in (signal.SIGINT, signal.SIGTERM)
        if (handler := signal.getsignal(signum)) is not None
    }

    def hold(signum: int, frame: FrameType | None) -> None:
        caught.append((signum, frame))

    for held in previous:
        signal.signal(held, hold)
    try:
        yield
    finally:
        for held, handler in previous.items():
            signal.signal(held, handler)
        for signum, frame in caught[:1]:
            handler = previous[signal.Signals(signum)]
            if callable(handler):
                handler(signum, frame)  # Ctrl-C: KeyboardInterrupt; the CLI's SIGTERM: its own
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)  # what it would have done (SIGTERM ends the process)


def _rpm(name: str, value: object, *, zero: bool = False) -> float:
    """A speed argument (rpm) within the kinematics' limits, else a ModelError naming it."""
    try:
        return checked_rpm(name, value, zero=zero)
    except ValueError as exc:
        raise ModelError(str(exc), where=name) from None


def _duration(name: str, value: object) -> float:
    """A duration argument (s) within the kinematics' limits, else a ModelError naming it."""
    try:
        return checked_duration(name, value)
    except ValueError as exc:
        raise ModelError(str(exc), where=name) from None


def _count(name: str, value: object, high: int) -> int:
    """An integer argument 1 ... ``high``, else a ModelError naming it."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or not 1 <= value <= high:
        raise ModelError(f"{name}={value!r} must be an integer 1 ... {high}", where=name)
    return int(value)


def _refuse_work(what: str, needed: float, bound: float, name: str, hint: str) -> None:
    """Refuse a simulation that needs more than ``bound`` of ``what``, naming ``name``."""
    if not needed <= bound:  # NaN too
        raise ModelError(
            f"the simulation needs {needed:.3g} {what}, more than {bound:.0e}: {hint}",
            where=name,
        )


def common_period_revolutions(orders: list[float], *, max_denominator: int = 100) -> int:
    """Input revolutions after which all excitation lines repeat (the orders as fractions
    of small denominators; their common denominator).

    >>> common_period_revolutions([2.0, 2 / 1.35, 10 / 1.35])
    27
    """
    denominator = 1
    for order in orders:
        fraction = Fraction(order).limit_denominator(max_denominator)
        denominator = (
            denominator * fraction.denominator // math.gcd(denominator, fraction.denominator)
        )
    return denominator


@dataclass(frozen=True)
class SweepResult:
    """RMS per station over a stepped sweep.

    Attributes
    ----------
    rpm : numpy.ndarray
        Input speeds, rpm.
    stations : list of str
    rms : numpy.ndarray
        (points, stations) RMS torsional angle, rad (physical angle of each station).
    velocity_rms, acceleration_rms : numpy.ndarray
        (points, stations) RMS angular velocity (rad/s) and acceleration (rad/s^2) of
        each station's physical angle about its nominal rotation, over the same windows.
    body_translations : list of str
        ``"body.x"``, ``"body.y"``, ``"body.z"`` of every gear body.
    body_acceleration_rms : numpy.ndarray
        (points, translations) RMS translation acceleration of the bodies, m/s^2.
    windows : numpy.ndarray
        Common periods integrated per point before the RMS settled.
    settled : numpy.ndarray
        Whether two consecutive windows agreed within the tolerance.
    rhs_evaluations : int
        Right-hand-side evaluations, all points.
    wall_s : float
        Wall time of the integration, s.
    step_s : numpy.ndarray
        Time step per point, s.
    """

    rpm: np.ndarray
    stations: list[str]
    rms: np.ndarray
    windows: np.ndarray
    settled: np.ndarray
    rhs_evaluations: int
    wall_s: float
    step_s: np.ndarray
    velocity_rms: np.ndarray
    acceleration_rms: np.ndarray
    body_translations: list[str]
    body_acceleration_rms: np.ndarray


@njit(cache=True)
def _spread(total: float, squares: float, n: float) -> float:
    """RMS about the mean of ``n`` samples of sum ``total`` and sum of squares ``squares``."""
    mean = total / n
    return math.sqrt(max(squares / n - mean * mean, 0.0))


@njit(cache=True)
def _window_rms(sums: np.ndarray) -> float:
    """RMS about the least-squares line of samples summed as (N, St, Stt, Sx, Sxt, Sxx)."""
    n, st, stt, sx, sxt, sxx = sums[0], sums[1], sums[2], sums[3], sums[4], sums[5]
    var_t = stt - st * st / n
    cov = sxt - sx * st / n
    var_x = sxx - sx * sx / n
    residual = var_x - (cov * cov / var_t if var_t > 0 else 0.0)
    return math.sqrt(max(residual, 0.0) / n)


@njit(cache=True)
def _scratch(states: int, nodes: int, work_size: int):  # type: ignore[no-untyped-def]
    """The integrators' scratch: four RK4 stages and a state, the RHS's work, node states."""
    return (
        np.empty(states), np.empty(states), np.empty(states), np.empty(states),
        np.empty(states), np.empty(work_size), np.empty(nodes), np.empty(nodes),
        np.empty(nodes), np.empty(nodes),
    )  # fmt: skip


@njit(cache=True)
def _rk4_step(t, y, h, k1, k2, k3, k4, tmp, work, params):
    (ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run) = params
    rhs(t, y, k1, work, ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run)
    for i in range(y.size):
        tmp[i] = y[i] + 0.5 * h * k1[i]
    rhs(t + 0.5 * h, tmp, k2, work, ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run)
    for i in range(y.size):
        tmp[i] = y[i] + 0.5 * h * k2[i]
    rhs(t + 0.5 * h, tmp, k3, work, ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run)
    for i in range(y.size):
        tmp[i] = y[i] + h * k3[i]
    rhs(t + h, tmp, k4, work, ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run)
    for i in range(y.size):
        y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, parallel=True)
def _sweep_kernel(
    y0, steps_settle, steps_window, h, runs, max_windows, tolerance, station_nodes,
    station_ratio, body_coordinates, work_size, ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm,
    bk, bc, mb, dm,
):  # fmt: skip
    points = y0.shape[0]
    stations = station_nodes.size
    translations = body_coordinates.size
    rms = np.zeros((points, stations))
    velocity = np.zeros((points, stations))
    acceleration = np.zeros((points, stations))
    body_acceleration = np.zeros((points, translations))
    windows = np.zeros(points, dtype=np.int64)
    settled = np.zeros(points, dtype=np.bool_)
    for p in prange(points):
        y = y0[p].copy()
        total = y.size // 2
        first_body = total - bm.size  # the bodies' coordinates follow the torsional ones
        k1, k2, k3, k4, tmp, work, theta, rate, d1, d2 = _scratch(y.size, ng.size, work_size)
        run = runs[p]
        params = (ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run)
        t = 0.0
        for _ in range(steps_settle[p]):
            _rk4_step(t, y, h[p], k1, k2, k3, k4, tmp, work, params)
            t += h[p]
        previous = np.full(stations, -1.0)
        current = np.zeros(stations)
        offset = np.zeros(stations)
        rate_offset = np.zeros(stations)
        for w in range(max_windows):
            sums = np.zeros((stations, 6))
            # sums and sums of squares: angular velocity, angular acceleration; bodies
            moments = np.zeros((stations, 4))
            body_moments = np.zeros((translations, 2))
            t_start = t
            # each station's angle and rate about its nominal rotation at the window's start:
            # the sums then hold small numbers (a static wind-up of 0.1 rad would drown 1e-7 rad)
            node_state(y, ng, cl, ch, theta, rate, d1, d2, run[4])
            nominal = run[0] * t + 0.5 * run[1] * t * t
            speed = run[0] + run[1] * t
            for s in range(stations):
                offset[s] = station_ratio[s] * (theta[station_nodes[s]] - nominal)
                rate_offset[s] = station_ratio[s] * (rate[station_nodes[s]] - speed)
            for _ in range(steps_window[p]):
                # every sample at a step's start: the step's first stage k1 is the state's
                # derivative there (k1[g] = q', k1[total + g] = q'' of coordinate g)
                node_state(y, ng, cl, ch, theta, rate, d1, d2, run[4])
                _rk4_step(t, y, h[p], k1, k2, k3, k4, tmp, work, params)
                nominal = run[0] * t + 0.5 * run[1] * t * t
                speed = run[0] + run[1] * t
                tau = t - t_start
                for s in range(stations):
                    node = station_nodes[s]
                    g = ng[node]
                    x = station_ratio[s] * (theta[node] - nominal) - offset[s]
                    sums[s, 0] += 1.0
                    sums[s, 1] += tau
                    sums[s, 2] += tau * tau
                    sums[s, 3] += x
                    sums[s, 4] += x * tau
                    sums[s, 5] += x * x
                    v = station_ratio[s] * (rate[node] - speed) - rate_offset[s]
                    # theta'' = Phi'' q'^2 + Phi' q'' (the node's angle through its U-joints)
                    a = station_ratio[s] * (
                        d2[node] * k1[g] * k1[g] + d1[node] * k1[total + g] - run[1]
                    )
                    moments[s, 0] += v
                    moments[s, 1] += v * v
                    moments[s, 2] += a
                    moments[s, 3] += a * a
                for b in range(translations):
                    a = k1[total + first_body + body_coordinates[b]]
                    body_moments[b, 0] += a
                    body_moments[b, 1] += a * a
                t += h[p]
            n_samples = float(steps_window[p])
            for s in range(stations):
                current[s] = _window_rms(sums[s])
                velocity[p, s] = _spread(moments[s, 0], moments[s, 1], n_samples)
                acceleration[p, s] = _spread(moments[s, 2], moments[s, 3], n_samples)
            for b in range(translations):
                body_acceleration[p, b] = _spread(body_moments[b, 0], body_moments[b, 1], n_samples)
            windows[p] = w + 1
            done = w > 0
            largest = 0.0
            for s in range(stations):
                largest = max(largest, current[s])
            for s in range(stations):
                # a station below a thousandth of the largest does not hold the point back
                if current[s] >= 1e-3 * largest and abs(current[s] - previous[s]) > tolerance * max(
                    current[s], 1e-300
                ):
                    done = False
                previous[s] = current[s]
            if done:
                settled[p] = True
                break
        for s in range(stations):
            rms[p, s] = current[s]
    return rms, velocity, acceleration, body_acceleration, windows, settled


def _frame_speed(equations: Equations, rpm: float) -> float:
    """Nominal frame speed (rad/s) at input speed ``rpm``."""
    return rpm * 2 * math.pi / 60.0 / equations.node_ratio[equations.input_node]


def _initial_state(equations: Equations, omega: float) -> np.ndarray:
    """The static wind-up, every torsional coordinate turning at ``omega``, bodies at rest."""
    rates = np.zeros(equations.n)
    rates[: equations.torsional] = omega
    return np.concatenate([equations.static_q, rates])


def _step(equations: Equations, driveline: Driveline, rpm: float) -> float:
    fastest = max(excitation_orders(driveline).values(), default=1.0) * rpm / 60.0
    by_accuracy = 1.0 / (STEPS_PER_PERIOD * 2 * fastest)  # 2x the fastest line resolved
    by_stability = 2.0 / max(equations.omega_max, 1e-9)
    return min(by_accuracy, by_stability)


def stepped_sweep(
    driveline: Driveline,
    rpm: np.ndarray,
    *,
    ramp_s: float = 0.5,
    settle_s: float = 1.0,
    tolerance: float = 0.005,
    max_windows: int = 6,
    equations: Equations | None = None,
    progress: Progress | None = None,
) -> SweepResult:
    """RMS torsional angle, angular velocity and acceleration of every station and the gear
    bodies' translation accelerations at each input speed, at steady state.

    Parameters
    ----------
    driveline : Driveline
    rpm : numpy.ndarray
        Input speeds, rpm.
    ramp_s : float
        Time over which the excitations ramp in, s.
    settle_s : float
        Time integrated before the first window (at least ``ramp_s``), s.
    tolerance : float
        Two consecutive windows' RMS agreeing this closely (relative) end a point;
        stations below a thousandth of the largest station's RMS do not hold a point
        back (their values may still carry a trace of the slow transients).
    max_windows : int
        Windows at most per point.
    equations : Equations, optional
        The driveline's compiled equations (compiled here when not given).
    progress : Progress, optional
        Receives the speeds done (task ``simulate: stepped sweep``).

    Raises
    ------
    ModelError
        A speed or duration out of its limits, more than :data:`MAX_SWEEP_POINTS` points,
        or a sweep that may need more than :data:`MAX_SWEEP_STEPS` steps; ``where`` names
        the argument.
    """
    rpm = np.atleast_1d(np.asarray(rpm, dtype=np.float64))
    if rpm.ndim != 1 or not 1 <= rpm.size <= MAX_SWEEP_POINTS:
        raise ModelError(f"must be 1 ... {MAX_SWEEP_POINTS} speeds, got {rpm.size}", where="rpm")
    for speed in rpm[~(np.isfinite(rpm) & (rpm > 0) & (rpm <= MAX_RPM))][:1]:
        _rpm("rpm", float(speed))
    ramp_s, settle_s = _duration("ramp_s", ramp_s), _duration("settle_s", settle_s)
    if not 0 < tolerance < math.inf:
        raise ModelError(f"tolerance={tolerance!r} must be positive and finite", where="tolerance")
    max_windows = _count("max_windows", max_windows, MAX_WINDOWS)
    equations = equations or compile_equations(driveline)
    revolutions = common_period_revolutions(list(excitation_orders(driveline).values()))
    stations = sorted(equations.station_nodes)
    station_nodes = np.array([equations.station_nodes[s] for s in stations], dtype=np.int64)
    station_ratio = equations.node_ratio[station_nodes]
    y0 = np.array([_initial_state(equations, _frame_speed(equations, r)) for r in rpm])
    h = np.array([_step(equations, driveline, r) for r in rpm])
    period = revolutions * 60.0 / rpm
    # a window of whole common periods, at least 0.2 s
    window_s = period * np.maximum(1, np.ceil(0.2 / period))
    worst = float(np.sum(np.ceil(max(settle_s, ramp_s) / h) + max_windows * (window_s / h + 1)))
    _refuse_work(
        "RK4 steps at worst", worst, MAX_SWEEP_STEPS, "rpm",
        f"{rpm.size} points of up to {max_windows} windows of {window_s.max():.3g} s, "
        f"steps down to {h.min():.3g} s for the model's highest natural frequency "
        f"{equations.omega_max / (2 * np.pi):.4g} Hz; sweep fewer or faster speeds, or make "
        "its stiffest couplings rigid (model.rigid_above)",
    )  # fmt: skip
    steps_window = np.ceil(window_s / h).astype(np.int64)
    h = window_s / steps_window  # whole periods exactly
    steps_settle = np.ceil(max(settle_s, ramp_s) / h).astype(np.int64)
    runs = np.array([equations.run_vector(_frame_speed(equations, r), 0.0, ramp_s) for r in rpm])
    bodies = body_block(driveline).names  # "body.dof", in the order of their coordinates
    translations = [name for name in bodies if name.rsplit(".", 1)[1] in ("x", "y", "z")]
    body_coordinates = np.array([bodies.index(name) for name in translations], dtype=np.int64)
    start = time.perf_counter()
    parts = []
    with track(progress, "simulate: stepped sweep", total=rpm.size, unit="speeds") as task:
        for batch in _batches(rpm.size):  # each point on its own: the same numbers in batches
            with _signals_held():
                parts.append(_sweep_kernel(
                    y0[batch], steps_settle[batch], steps_window[batch], h[batch], runs[batch],
                    max_windows, tolerance, station_nodes, station_ratio, body_coordinates,
                    equations.work_size(), *equations.params,
                ))  # fmt: skip
            task.advance(batch.stop - batch.start)
    wall = time.perf_counter() - start
    rms, velocity, acceleration, body_acceleration, windows, settled = (
        np.concatenate(part) for part in zip(*parts, strict=True)
    )
    evaluations = int(4 * np.sum(steps_settle + windows * steps_window))
    return SweepResult(
        rpm, stations, rms, windows, settled, evaluations, wall, h, velocity, acceleration,
        translations, body_acceleration,
    )  # fmt: skip


def reference_point(
    driveline: Driveline,
    rpm: float,
    *,
    duration_s: float,
    window_s: float,
    ramp_s: float = 0.5,
    rtol: float = 1e-8,
    equations: Equations | None = None,
) -> tuple[dict[str, float], int, float]:
    """One speed point with scipy's adaptive RK45 on the same equations (the paper's
    method): RMS per station over the last ``window_s`` of ``duration_s`` (detrended as
    :func:`stepped_sweep` does), the RHS evaluations and the wall time (s)."""
    from scipy.integrate import solve_ivp

    equations = equations or compile_equations(driveline)
    omega = _frame_speed(equations, rpm)
    run = equations.run_vector(omega, 0.0, ramp_s)
    out = np.empty(2 * equations.n)
    work = np.empty(equations.work_size())

    def f(t: float, y: np.ndarray) -> np.ndarray:
        rhs(t, y, out, work, *equations.params, run)  # type: ignore[call-arg]
        return out.copy()

    h = _step(equations, driveline, rpm)
    t_eval = np.arange(duration_s - window_s, duration_s + h / 2, h)
    t_eval = t_eval[t_eval <= duration_s]
    start = time.perf_counter()
    solution = solve_ivp(
        f, (0.0, duration_s), _initial_state(equations, omega), method="RK45", rtol=rtol,
        atol=1e-12, t_eval=t_eval,
    )  # fmt: skip
    wall = time.perf_counter() - start
    nodes = len(equations.node_names)
    theta, rate, d1, d2 = (np.empty(nodes) for _ in range(4))
    group, chain_len, chain = equations.params[0], equations.params[2], equations.params[3]
    angles = np.empty((t_eval.size, nodes))
    for k in range(t_eval.size):
        node_state(solution.y[:, k], group, chain_len, chain, theta, rate, d1, d2)
        angles[k] = theta
    result = {}
    for station, node in sorted(equations.station_nodes.items()):
        x = equations.node_ratio[node] * (angles[:, node] - omega * t_eval)
        trend = np.polyval(np.polyfit(t_eval - t_eval[0], x, 1), t_eval - t_eval[0])
        result[station] = float(np.sqrt(np.mean((x - trend) ** 2)))
    return result, int(solution.nfev), wall


@dataclass(frozen=True)
class RunupResult:
    """A simulated run-up: station angles sampled evenly in time.

    Attributes
    ----------
    t : numpy.ndarray
        Times, s.
    rpm : numpy.ndarray
        Nominal input speed at those times, rpm.
    angles : dict of str to numpy.ndarray
        Physical angle of each station, rad (from 0 at t = 0).
    input_torque : numpy.ndarray
        The input torque, N m (physical).
    rhs_evaluations : int
    wall_s : float
    """

    t: np.ndarray
    rpm: np.ndarray
    angles: dict[str, np.ndarray]
    input_torque: np.ndarray
    rhs_evaluations: int
    wall_s: float


@njit(cache=True)
def _runup_kernel(
    y,
    t,
    first,
    last,
    h,
    every,
    run,
    station_nodes,
    out,
    k,
    work_size,
    ng,
    nj,
    cl,
    ch,
    si,
    sf,
    mi,
    mf,
    ti,
    tf,
    bm,
    bk,
    bc,
    mb,
    dm,
):
    """Steps ``first + 1`` ... ``last`` of a run-up from state ``y`` at time ``t``, the
    stations' angles every ``every`` steps into ``out`` from row ``k`` (and the start's, when
    ``first`` is 0); returns the time and row reached, so a stretch continues exactly."""
    k1, k2, k3, k4, tmp, work, theta, rate, d1, d2 = _scratch(y.size, ng.size, work_size)
    params = (ng, nj, cl, ch, si, sf, mi, mf, ti, tf, bm, bk, bc, mb, dm, run)
    if first == 0:
        node_state(y, ng, cl, ch, theta, rate, d1, d2, 0.0)
        for s in range(station_nodes.size):
            out[0, s] = theta[station_nodes[s]]
        k = 1
    for step in range(first + 1, last + 1):
        _rk4_step(t, y, h, k1, k2, k3, k4, tmp, work, params)
        t += h
        if step % every == 0:
            share = run[4]  # the U-joint angles as the dynamics have them at this time
            if t < run[2]:
                share *= 0.5 * (1.0 - math.cos(math.pi * t / run[2]))
            node_state(y, ng, cl, ch, theta, rate, d1, d2, share)
            for s in range(station_nodes.size):
                out[k, s] = theta[station_nodes[s]]
            k += 1
    return t, k


def runup(
    driveline: Driveline,
    *,
    rpm_start: float,
    rpm_stop: float,
    duration_s: float,
    sample_rate: float = 10_000.0,
    ramp_s: float = 0.5,
    equations: Equations | None = None,
    progress: Progress | None = None,
) -> RunupResult:
    """A continuous run-up (or coast-down) of the nominal input speed from ``rpm_start``
    to ``rpm_stop`` over ``duration_s``, station angles at ``sample_rate`` Hz; ``progress``
    receives the seconds simulated (task ``simulate: run-up``).

    Raises
    ------
    ModelError
        A speed, duration or rate out of its limits, or a run-up that would need more than
        :data:`MAX_RUNUP_STEPS` steps or :data:`MAX_RUNUP_VALUES` samples; ``where`` names
        the argument.
    """
    return _runup(
        driveline, rpm_start=rpm_start, rpm_stop=rpm_stop, duration_s=duration_s,
        sample_rate=sample_rate, ramp_s=ramp_s, equations=equations, progress=progress,
        task="simulate: run-up",
    )  # fmt: skip


def _runup(
    driveline: Driveline,
    *,
    rpm_start: float,
    rpm_stop: float,
    duration_s: float,
    sample_rate: float,
    ramp_s: float,
    equations: Equations | None,
    progress: Progress | None,
    task: str,
) -> RunupResult:
    """The work of :func:`runup`, its progress reported as the task named ``task``."""
    rpm_start = _rpm("rpm_start", rpm_start, zero=True)
    rpm_stop = _rpm("rpm_stop", rpm_stop, zero=rpm_start > 0)
    duration_s, ramp_s = _duration("duration_s", duration_s), _duration("ramp_s", ramp_s)
    if not 0 < sample_rate <= MAX_FS_HZ:
        raise ModelError(
            f"sample_rate={sample_rate!r} must be in (0, {MAX_FS_HZ:g}] Hz", where="sample_rate"
        )
    equations = equations or compile_equations(driveline)
    omega0 = _frame_speed(equations, rpm_start)
    alpha = (_frame_speed(equations, rpm_stop) - omega0) / duration_s
    h_needed = min(_step(equations, driveline, max(rpm_start, rpm_stop)), 1.0 / sample_rate)
    every = max(1, math.ceil(1.0 / sample_rate / h_needed))
    h = 1.0 / sample_rate / every
    hint = (
        "a shorter or less finely sampled run-up (for spectra: a faster speed), or a model "
        "without such stiff couplings"
    )
    _refuse_work("RK4 steps", duration_s / h, MAX_RUNUP_STEPS, "duration_s", hint)
    steps = round(duration_s / h)
    stations = sorted(equations.station_nodes)
    values = (steps // every + 1) * max(len(stations), 1)
    _refuse_work("samples (times x stations)", values, MAX_RUNUP_VALUES, "duration_s", hint)
    station_nodes = np.array([equations.station_nodes[s] for s in stations], dtype=np.int64)
    run = equations.run_vector(omega0, alpha, ramp_s)
    start = time.perf_counter()
    y, t_reached, rows = _initial_state(equations, omega0), 0.0, 0
    frames = np.empty((steps // every + 1, station_nodes.size))
    stretch = max(1, math.ceil(steps / PROGRESS_STEPS))
    with track(progress, task, total=steps * h, unit="s simulated") as counted:
        for first in range(0, max(steps, 1), stretch):  # a run-up of no steps: its start
            last = min(first + stretch, steps)
            with _signals_held():
                t_reached, rows = _runup_kernel(
                    y, t_reached, first, last, h, every, run, station_nodes, frames, rows,
                    equations.work_size(), *equations.params,
                )  # fmt: skip
            counted.update(done=last * h)
    frames = frames[:rows]
    wall = time.perf_counter() - start
    t = np.arange(frames.shape[0]) * every * h
    input_rpm = rpm_start + (rpm_stop - rpm_start) * t / duration_s
    angles = {
        s: equations.node_ratio[node] * frames[:, k]
        for k, (s, node) in enumerate(zip(stations, station_nodes, strict=True))
    }
    torque = np.zeros(t.size)
    if driveline.excitation is not None:
        e = driveline.excitation
        ramp_share = np.where(t < ramp_s, 0.5 * (1 - np.cos(np.pi * t / max(ramp_s, 1e-12))), 1.0)
        nominal = omega0 * t + 0.5 * alpha * t**2
        ratio = equations.node_ratio[equations.node_names.index(e.node)]
        torque = (
            e.torque_mean
            + ramp_share * e.torque_amplitude * np.cos(e.order * ratio * nominal + e.phase)
            + equations.total_inertia * alpha / ratio  # what follows the ramp
        )
    return RunupResult(t, input_rpm, angles, torque, 4 * steps, wall)


def steady_spectra(
    driveline: Driveline,
    rpm: float,
    *,
    periods: int = 3,
    sample_rate: float | None = None,
    settle_s: float = 1.0,
    equations: Equations | None = None,
    progress: Progress | None = None,
) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], float]:
    """Amplitude spectra (peak, rad) of every station's torsional angle at a steady input
    speed, over ``periods`` common periods after ``settle_s``: resolution 1 / period, so
    that every excitation line falls on a bin. Also returns the window
    length, s. ``progress`` receives the seconds simulated (task ``simulate: spectra at
    <rpm> rpm``)."""
    from torsionlab.processing.spectra import amplitude_spectrum

    rpm = _rpm("rpm", rpm)
    periods = _count("periods", periods, MAX_WINDOWS)
    orders = excitation_orders(driveline)
    period = common_period_revolutions(list(orders.values())) * 60.0 / rpm
    fastest = max(orders.values(), default=2.0) * rpm / 60.0
    # a whole number of samples per common period: every line exactly on a bin
    rate = sample_rate or math.ceil(8 * fastest * period) / period
    window = periods * period
    result = _runup(
        driveline, rpm_start=rpm, rpm_stop=rpm, duration_s=settle_s + window,
        sample_rate=rate, ramp_s=0.5, equations=equations, progress=progress,
        task=f"simulate: spectra at {rpm:g} rpm",
    )  # fmt: skip
    keep = result.t >= result.t[-1] - window
    t = result.t[keep] - result.t[keep][0]
    spectra = {}
    for station, angle in result.angles.items():
        vibration = angle[keep]
        vibration = vibration - np.polyval(np.polyfit(t, vibration, 1), t)
        spectra[station] = amplitude_spectrum(vibration, rate, resolution_hz=1.0 / period)
    return spectra, window
