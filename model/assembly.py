"""Generalized coordinates of a driveline and its linear matrices.

Nodes joined by rigid couplings (a shaft at least ``rigid_above`` stiff, or a
mesh declared rigid) or by U-joints move together: each such group has one
coordinate, the frame angle of its first node, and every other node's angle is
a function of it (the identity through a rigid coupling, the Cardan function
through a U-joint, paper eq. 10). This is how the paper removes three
coordinates with its U-joints, and how the 1e11 N m/rad couplings stop making
the equations stiff (model notes, 3(b)).

:func:`assemble` gives the groups and, for the linearization about a steady
rotation (U-joints at their mean ratio 1, mesh stiffness at its mean, backlash
closed), the mass, stiffness and damping matrices in those coordinates.

Examples
--------
>>> from torsionlab.model.description import parse_driveline
>>> chain = parse_driveline('''
... [[inertia]]
... name = "a"
... inertia = 1.0
... [[inertia]]
... name = "b"
... inertia = 1.0
... [[inertia]]
... name = "c"
... inertia = 2.0
... [[shaft]]
... between = ["a", "b"]
... k = 1e12
... [[shaft]]
... between = ["b", "c"]
... k = 100.0
... ''')
>>> linear = assemble(chain)
>>> linear.group_names, linear.mass.diagonal().tolist(), linear.stiffness.tolist()
(['a', 'c'], [2.0, 2.0], [[100.0, -100.0], [-100.0, 100.0]])
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from torsionlab.errors import ConfigError
from torsionlab.model.description import Driveline

__all__ = ["Coupling", "LinearModel", "assemble", "group_nodes"]


@dataclass(frozen=True)
class Coupling:
    """How a node follows its group's first node: ``chain`` lists the U-joints on the
    way, each as (joint angle in rad, yoke phase in rad, forward) - backward when the
    path runs from a joint's output to its input (the inverse Cardan function)."""

    group: int
    chain: tuple[tuple[float, float, bool], ...] = ()


def group_nodes(
    driveline: Driveline, *, rigid_meshes: bool = False
) -> tuple[list[list[str]], dict[str, Coupling]]:
    """The groups of nodes that move as one, and each node's coupling to its group.

    Raises
    ------
    ConfigError
        If a U-joint joins nodes of different speed ratios.
    """
    names = [n.name for n in driveline.inertias]
    ratio = {n.name: n.speed_ratio for n in driveline.inertias}
    edges: dict[str, list[tuple[str, tuple[float, float, bool] | None]]] = {n: [] for n in names}
    for shaft in driveline.shafts:
        if shaft.stiffness >= driveline.rigid_above:
            edges[shaft.a].append((shaft.b, None))
            edges[shaft.b].append((shaft.a, None))
    for joint in driveline.u_joints:
        if abs(ratio[joint.input] / ratio[joint.output] - 1) > 1e-9:
            raise ConfigError(
                f"a U-joint does not change the mean speed, but {joint.input!r} and "
                f"{joint.output!r} have speed ratios {ratio[joint.input]:g} and "
                f"{ratio[joint.output]:g}",
                where=f"{driveline.source or driveline.name}: u_joint {joint.name!r}",
            )
        edges[joint.input].append((joint.output, (joint.angle, joint.phase, True)))
        edges[joint.output].append((joint.input, (joint.angle, joint.phase, False)))
    if rigid_meshes:
        for mesh in driveline.meshes:
            edges[mesh.pinion].append((mesh.gear, None))
            edges[mesh.gear].append((mesh.pinion, None))
    groups: list[list[str]] = []
    coupling: dict[str, Coupling] = {}
    for start in names:
        if start in coupling:
            continue
        index = len(groups)
        groups.append([start])
        coupling[start] = Coupling(index)
        frontier = [start]
        while frontier:
            node = frontier.pop()
            for other, link in edges[node]:
                if other in coupling:
                    continue  # reached already (a loop of rigid couplings changes nothing)
                chain = coupling[node].chain + (() if link is None else (link,))
                coupling[other] = Coupling(index, chain)
                groups[index].append(other)
                frontier.append(other)
    return groups, coupling


@dataclass(frozen=True)
class LinearModel:
    """The linearized driveline in group coordinates (frame angles, rad).

    Attributes
    ----------
    group_names : list of str
        Each coordinate's first node.
    groups : list of list of str
        The nodes of each coordinate.
    mass, stiffness, damping : numpy.ndarray
        (n, n) matrices: kg m^2, N m/rad, N m s/rad.
    node_inertia : dict of str to float
        Each node's inertia (for energy shares of mode shapes).
    """

    group_names: list[str]
    groups: list[list[str]]
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    node_inertia: dict[str, float]

    def index(self, node: str) -> int:
        """The coordinate a node belongs to."""
        for i, members in enumerate(self.groups):
            if node in members:
                return i
        raise KeyError(node)


def _add(matrix: np.ndarray, i: int, j: int, value: float) -> None:
    """A spring or damper of ``value`` between coordinates i and j (j < 0: ground)."""
    matrix[i, i] += value
    if j >= 0:
        matrix[j, j] += value
        matrix[i, j] -= value
        matrix[j, i] -= value


def assemble(
    driveline: Driveline, *, rigid_meshes: bool = False, fixed: Sequence[str] = ()
) -> LinearModel:
    """Linear mass, stiffness and damping matrices of a driveline (see the module notes).

    Parameters
    ----------
    driveline : Driveline
    rigid_meshes : bool
        Treat gear meshes as rigid (one coordinate for pinion and gear), as the
        paper's torsional chain checks do; otherwise a mesh is a spring of
        ``k_m * lever**2`` (N m/rad) between them.
    fixed : sequence of str
        Nodes held at rest (their coordinates are removed), e.g. the wheels.

    Raises
    ------
    ConfigError
        If a fixed node is unknown.
    """
    groups, coupling = group_nodes(driveline, rigid_meshes=rigid_meshes)
    inertia = {n.name: n.inertia for n in driveline.inertias}
    for node in fixed:
        if node not in inertia:
            raise ConfigError(f"unknown node {node!r} to fix", where=driveline.name)
    grounded = {coupling[node].group for node in fixed}
    keep = [g for g in range(len(groups)) if g not in grounded]
    position = {g: i for i, g in enumerate(keep)}

    def at(node: str) -> int:
        return position.get(coupling[node].group, -1)

    n = len(keep)
    mass = np.zeros((n, n))
    stiffness = np.zeros((n, n))
    damping = np.zeros((n, n))
    for node, j in inertia.items():
        if at(node) >= 0:
            mass[at(node), at(node)] += j
    for shaft in driveline.shafts:
        i, j = at(shaft.a), at(shaft.b)
        if coupling[shaft.a].group == coupling[shaft.b].group or (i < 0 and j < 0):
            continue  # rigid (or held at both ends)
        if i < 0:
            i, j = j, i
        _add(stiffness, i, j, shaft.stiffness)
        _add(damping, i, j, shaft.damping)
    if not rigid_meshes:
        for mesh in driveline.meshes:
            i, j = at(mesh.pinion), at(mesh.gear)
            if coupling[mesh.pinion].group == coupling[mesh.gear].group or (i < 0 and j < 0):
                continue
            if i < 0:
                i, j = j, i
            _add(stiffness, i, j, mesh.stiffness * mesh.lever**2)
            _add(damping, i, j, mesh.damping * mesh.lever**2)
    if driveline.damping.model == "rayleigh":
        damping = driveline.damping.alpha * mass + driveline.damping.beta * stiffness
    elif driveline.damping.model == "modal":
        damping = _modal_damping(mass, stiffness, driveline.damping.ratio)
    return LinearModel(
        group_names=[groups[g][0] for g in keep],
        groups=[groups[g] for g in keep],
        mass=mass,
        stiffness=stiffness,
        damping=damping,
        node_inertia=inertia,
    )


def _modal_damping(mass: np.ndarray, stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """C = M Phi diag(2 zeta omega) Phi^T M for mass-normalized modes Phi: every mode gets
    the damping ratio ``ratio`` (rigid-body modes none)."""
    from scipy.linalg import eigh

    omega_squared, shapes = eigh(stiffness, mass)
    omega = np.sqrt(np.clip(omega_squared, 0.0, None))
    return mass @ shapes @ np.diag(2 * ratio * omega) @ shapes.T @ mass
