"""Modal analysis of a linearized driveline, and its Campbell diagram.

:func:`modes` solves the damped eigenproblem of the linear model of
:mod:`~torsionlab.model.assembly`: natural frequencies (undamped, Hz), damping
ratios, mode shapes per node, and the nodes each mode moves most (by their
share of the mode's kinetic energy). :func:`campbell` lists where the
excitation lines of the driveline (the input order, twice the speed of each
U-joint's shaft, each mesh) cross the natural frequencies within a speed range.

Examples
--------
Friswell et al. (2010), 2-DOF free chain: 0 and 176.1 Hz.

>>> from torsionlab.model.description import parse_driveline
>>> chain = parse_driveline('''
... [[inertia]]
... name = "a"
... inertia = 211.4
... [[inertia]]
... name = "b"
... inertia = 8.3
... [[shaft]]
... between = ["a", "b"]
... k = 9.775e6
... ''')
>>> [round(m.frequency_hz, 1) for m in modes(chain)]
[0.0, 176.1]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import eig, eigh

from torsionlab.acquisition.kinematics import checked_rpm
from torsionlab.model.assembly import LinearModel, assemble
from torsionlab.model.description import Driveline

__all__ = ["Crossing", "Mode", "campbell", "excitation_orders", "modes"]

#: A node is named among a mode's dominant ones from this share of its kinetic energy.
DOMINANT_SHARE = 0.1


@dataclass(frozen=True)
class Mode:
    """One mode of the linearized driveline.

    Attributes
    ----------
    frequency_hz : float
        Undamped natural frequency, Hz (0 for the rigid-body rotation).
    damping_ratio : float
        From the damped eigenvalue (``-Re(lambda) / |lambda|``).
    shape : dict of str to float
        Frame angle of every node, normalized to 1 at the largest.
    energy_share : dict of str to float
        Each node's share of the mode's kinetic energy.
    dominant_stations : list of str
        Nodes with at least ``DOMINANT_SHARE`` of the energy, largest first (named
        by their station where they have one).
    """

    frequency_hz: float
    damping_ratio: float
    shape: dict[str, float]
    energy_share: dict[str, float]
    dominant_stations: list[str]

    def as_dict(self) -> dict[str, object]:
        return {
            "frequency_hz": self.frequency_hz,
            "damping_ratio": self.damping_ratio,
            "dominant_stations": self.dominant_stations,
            "shape": self.shape,
        }


def _damping_ratios(linear: LinearModel, omega: np.ndarray) -> np.ndarray:
    """Damping ratio of each undamped mode, matched to the damped eigenvalues by frequency."""
    n = linear.mass.shape[0]
    if not np.any(linear.damping):
        return np.zeros(omega.size)
    minv = np.linalg.inv(linear.mass)
    state = np.block(
        [[np.zeros((n, n)), np.eye(n)], [-minv @ linear.stiffness, -minv @ linear.damping]]
    )
    eigenvalues = eig(state, right=False)
    oscillating = eigenvalues[eigenvalues.imag > 1e-9]
    magnitude = np.abs(oscillating)
    ratios = np.zeros(omega.size)
    for k, w in enumerate(omega):
        if w <= 1e-6 * max(omega.max(), 1.0) or oscillating.size == 0:
            continue
        nearest = int(np.argmin(np.abs(magnitude - w)))
        ratios[k] = float(-oscillating[nearest].real / magnitude[nearest])
    return ratios


def modes(
    driveline: Driveline,
    *,
    rigid_meshes: bool = False,
    fixed: Sequence[str] = (),
    linear: LinearModel | None = None,
) -> list[Mode]:
    """Modes of the linearized driveline, lowest first.

    Parameters
    ----------
    driveline : Driveline
    rigid_meshes, fixed
        As for :func:`~torsionlab.model.assembly.assemble`.
    linear : LinearModel, optional
        An assembled model to use instead of assembling one.
    """
    linear = linear or assemble(driveline, rigid_meshes=rigid_meshes, fixed=fixed)
    omega_squared, shapes = eigh(linear.stiffness, linear.mass)
    # rigid-body modes come out as round-off of the size of the largest eigenvalue
    noise = 100 * np.finfo(np.float64).eps * max(float(np.max(np.abs(omega_squared))), 1.0)
    omega = np.sqrt(np.where(np.abs(omega_squared) < noise, 0.0, omega_squared).clip(0))
    ratios = _damping_ratios(linear, omega)
    stations = {n.name: n.station or n.name for n in driveline.inertias}
    stations |= {name: name for name in linear.group_names if name not in stations}
    result = []
    for k in range(omega.size):
        vector = shapes[:, k]
        node_angle = {
            node: float(vector[g]) for g, members in enumerate(linear.groups) for node in members
        }
        largest = max(node_angle.values(), key=abs)
        shape = {node: value / largest for node, value in node_angle.items()}
        energy = {node: linear.node_inertia[node] * value**2 for node, value in shape.items()}
        total = sum(energy.values())
        share = {node: e / total for node, e in energy.items()}
        ranked = sorted(share, key=share.__getitem__, reverse=True)
        dominant = [stations[n] for n in ranked if share[n] >= DOMINANT_SHARE] or [
            stations[ranked[0]]
        ]
        result.append(
            Mode(
                frequency_hz=float(omega[k] / (2 * np.pi)),
                damping_ratio=float(ratios[k]),
                shape=shape,
                energy_share=share,
                dominant_stations=list(dict.fromkeys(dominant)),
            )
        )
    return result


def excitation_orders(driveline: Driveline) -> dict[str, float]:
    """The driveline's excitation lines as orders of the input node's speed.

    The input torque's order; twice the speed of the shaft of each U-joint group
    (one line per distinct shaft speed); each mesh (teeth x pinion speed).
    """
    input_ratio = driveline.input_speed_ratio
    ratio = {n.name: n.speed_ratio for n in driveline.inertias}
    station = {n.name: n.station or n.name for n in driveline.inertias}
    orders: dict[str, float] = {}
    if driveline.excitation is not None:
        node_order = driveline.excitation.order * ratio[driveline.excitation.node] / input_ratio
        orders[f"order {driveline.excitation.order:g}"] = node_order
    seen: set[float] = set()
    for joint in driveline.u_joints:
        shaft_order = round(2 * ratio[joint.input] / input_ratio, 12)
        if joint.angle > 0 and shaft_order not in seen:
            seen.add(shaft_order)
            orders[f"U-joint 2x {station[joint.output]}"] = shaft_order
    for mesh in driveline.meshes:
        orders[f"{mesh.name} mesh"] = mesh.pinion_teeth * ratio[mesh.pinion] / input_ratio
    return orders


@dataclass(frozen=True)
class Crossing:
    """An excitation line meeting a natural frequency: at ``rpm`` of the input."""

    line: str
    order: float
    frequency_hz: float
    rpm: float


def campbell(
    driveline: Driveline,
    found: Sequence[Mode],
    *,
    rpm_range: tuple[float, float] = (1000.0, 3500.0),
) -> list[Crossing]:
    """Where each excitation line crosses each (non-zero) natural frequency within
    ``rpm_range`` (input rpm, 0 < low < high <= 100 000), sorted by speed.

    Raises
    ------
    ValueError
        A speed of ``rpm_range`` out of its limits, or the range empty.
    """
    low, high = (checked_rpm("rpm_range", speed, zero=False) for speed in rpm_range)
    if not low < high:
        raise ValueError(f"rpm_range={rpm_range!r} must run from a lower to a higher speed")
    crossings = []
    for line, order in excitation_orders(driveline).items():
        for mode in found:
            if mode.frequency_hz <= 0:
                continue
            rpm = 60.0 * mode.frequency_hz / order
            if low <= rpm <= high:
                crossings.append(Crossing(line, order, mode.frequency_hz, rpm))
    return sorted(crossings, key=lambda c: c.rpm)
