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

import numpy as np

from torsionlab.errors import ConfigError
from torsionlab.model.assembly import assemble
from torsionlab.model.description import Driveline
from torsionlab.model.equations import load_regulator

__all__ = ["harmonic_response", "response_order"]


def response_order(driveline: Driveline) -> float:
    """The excitation's order counted in revolutions of the input node."""
    e = driveline.excitation
    if e is None:
        raise ConfigError("needs an [excitation] to compute a response", where=driveline.name)
    return e.order * driveline.node(e.node).speed_ratio / driveline.input_speed_ratio


def harmonic_response(driveline: Driveline, rpm: np.ndarray) -> dict[str, np.ndarray]:
    """RMS torsional angle (rad, physical) of every station at each input speed (rpm)."""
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
    stations = [n for n in driveline.inertias if n.station]
    rms = {n.station: np.empty(np.size(rpm)) for n in stations}
    for k, r in enumerate(np.atleast_1d(rpm)):
        omega = order * r * 2 * np.pi / 60
        x = np.linalg.solve(model.stiffness - omega**2 * model.mass + 1j * omega * damping, force)
        for n in stations:
            rms[n.station][k] = n.speed_ratio * abs(x[model.index(n.name)]) / np.sqrt(2)
    return rms
