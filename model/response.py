"""Steady-state response of the linearized driveline to the input torque's harmonic.

:func:`harmonic_response` solves ``(K - w^2 M + i w C) x = F`` at the excitation
frequency of each input speed (the linear model of
:mod:`~torsionlab.model.assembly`, the loads' speed regulator as a damper on their
nodes, as in the equations of motion): the RMS torsional angle of every station.
It is what a stepped sweep gives when the driveline is linear (tested), and the
calibration's fast stand-in for one.

Examples
--------
>>> import numpy as np
>>> from torsionlab.model.description import load_driveline
>>> rms = harmonic_response(load_driveline("paper-2020"), np.array([1767.0]))
>>> round(float(rms["input"][0]), 3)  # rad, at the 58.9 Hz resonance (the sweep: 0.0827)
0.083
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from torsionlab.errors import ConfigError
from torsionlab.model.assembly import assemble
from torsionlab.model.description import Driveline
from torsionlab.model.equations import load_regulator

__all__ = ["harmonic_response", "response_order", "response_solver"]


def response_order(driveline: Driveline) -> float:
    """The excitation's order counted in revolutions of the input node."""
    e = driveline.excitation
    if e is None:
        raise ConfigError("needs an [excitation] to compute a response", where=driveline.name)
    return e.order * driveline.node(e.node).speed_ratio / driveline.input_speed_ratio


def response_solver(driveline: Driveline) -> Callable[[np.ndarray], dict[str, np.ndarray]]:
    """The linear model assembled once: a function from input speeds (rpm) to the RMS
    torsional angle (rad, physical) of every station, for evaluating many speeds of one
    driveline (a calibration refines its peaks with it)."""
    e = driveline.excitation
    order = response_order(driveline)
    assert e is not None
    model = assemble(driveline)
    damping = model.damping.copy()
    regulator = load_regulator(driveline)
    for load in driveline.loads:
        i = model.index(load.node)
        damping[i, i] += regulator
    ratio_in = driveline.node(e.node).speed_ratio
    force = np.zeros(model.mass.shape[0], complex)
    force[model.index(e.node)] = ratio_in * e.torque_amplitude  # frame torque
    stations = [
        (n.station, model.index(n.name), n.speed_ratio) for n in driveline.inertias if n.station
    ]

    def solve(rpm: np.ndarray) -> dict[str, np.ndarray]:
        omega = order * np.atleast_1d(np.asarray(rpm, dtype=np.float64)) * 2 * np.pi / 60
        w = omega[:, None, None]
        matrices = model.stiffness - w**2 * model.mass + 1j * w * damping
        x = np.linalg.solve(matrices, np.broadcast_to(force, (omega.size, force.size))[..., None])
        return {s: ratio * np.abs(x[:, i, 0]) / np.sqrt(2) for s, i, ratio in stations}

    return solve


def harmonic_response(driveline: Driveline, rpm: np.ndarray) -> dict[str, np.ndarray]:
    """RMS torsional angle (rad, physical) of every station at each input speed (rpm)."""
    return response_solver(driveline)(rpm)
