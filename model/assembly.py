"""Generalized coordinates of a driveline and its linear matrices.

Nodes joined by rigid couplings (a shaft at least ``rigid_above`` stiff, or a
mesh declared rigid) or by U-joints move together: each such group has one
coordinate, the frame angle of its first node, and every other node's angle is
a function of it (the identity through a rigid coupling, the Cardan function
through a U-joint, paper eq. 10). This is how the paper removes three
coordinates with its U-joints, and how the 1e11 N m/rad couplings stop making
the equations stiff (a 1e11 N m/rad spring between inertias of about 1e-2 kg m^2 rings
at some 500 kHz).

:func:`assemble` gives the groups and, for the linearization about a steady
rotation (U-joints at their mean ratio 1, mesh stiffness at its mean, backlash
closed), the mass, stiffness and damping matrices in those coordinates. It refuses a model
whose masses are not positive or whose stiffness or damping matrix is not positive
semi-definite (a description read from TOML cannot have them, a driveline built in code
can), naming the element.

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

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from torsionlab.errors import ConfigError, ModelError
from torsionlab.model.description import Driveline

__all__ = ["BodyBlock", "Coupling", "LinearModel", "assemble", "body_block", "group_nodes"]


@dataclass(frozen=True)
class Coupling:
    """How a node follows its group's first node: ``chain`` lists the U-joints on the
    way, each as (joint angle in rad, yoke phase in rad, forward, speed ratio of the
    joint's shafts) - backward when the path runs from a joint's output to its input
    (the inverse Cardan function)."""

    group: int
    chain: tuple[tuple[float, float, bool, float], ...] = ()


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
    edges: dict[str, list[tuple[str, tuple[float, float, bool, float] | None]]] = {
        n: [] for n in names
    }
    for shaft in driveline.shafts:
        if shaft.stiffness >= driveline.rigid_above:
            edges[shaft.a].append((shaft.b, None))
            edges[shaft.b].append((shaft.a, None))
    for stage in driveline.gears:  # rigid gear stages: one coordinate (frame angles equal)
        edges[stage.input].append((stage.output, None))
        edges[stage.output].append((stage.input, None))
    for joint in driveline.u_joints:
        if abs(ratio[joint.input] / ratio[joint.output] - 1) > 1e-9:
            raise ConfigError(
                f"a U-joint does not change the mean speed, but {joint.input!r} and "
                f"{joint.output!r} have speed ratios {ratio[joint.input]:g} and "
                f"{ratio[joint.output]:g}",
                where=f"{driveline.source or driveline.name}: u_joint {joint.name!r}",
            )
        r = ratio[joint.input]
        edges[joint.input].append((joint.output, (joint.angle, joint.phase, True, r)))
        edges[joint.output].append((joint.input, (joint.angle, joint.phase, False, r)))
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
    for index, members in enumerate(groups):
        links = sum(len(edges[node]) for node in members) // 2  # each link seen from both ends
        joints = [j for j in driveline.u_joints if coupling[j.input].group == index]
        if links > len(members) - 1 and joints:
            raise ConfigError(
                f"U-joint {joints[0].name!r} closes a loop of couplings: the nodes' angles "
                "would be over-determined",
                where=driveline.source or driveline.name,
            )
    for shaft in driveline.shafts:
        if (
            shaft.stiffness < driveline.rigid_above
            and coupling[shaft.a].group == coupling[shaft.b].group
        ):
            raise ConfigError(
                f"shaft {shaft.name!r} joins nodes that already move together (through rigid "
                "couplings or U-joints): a loop the model cannot take",
                where=driveline.source or driveline.name,
            )
    return groups, coupling


@dataclass(frozen=True)
class BodyBlock:
    """The gear bodies' translations and rocking as linear coordinates.

    Attributes
    ----------
    names : list of str
        ``"body.dof"`` of each coordinate (m or rad).
    mass : numpy.ndarray
        Mass or rocking inertia of each, kg or kg m^2.
    stiffness, damping : numpy.ndarray
        (n, n) matrices of the bodies' springs (bearings).
    mesh_coefficients : numpy.ndarray
        (meshes, n): how each coordinate moves each mesh's line of action.
    """

    names: list[str]
    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    mesh_coefficients: np.ndarray


def body_block(driveline: Driveline) -> BodyBlock:
    """The linear block of the gear bodies (empty without ``[[body]]`` tables)."""
    names = [f"{b.name}.{dof}" for b in driveline.bodies for dof in b.dofs]
    index = {name: i for i, name in enumerate(names)}
    n = len(names)
    mass = np.array([b.dof_mass(dof) for b in driveline.bodies for dof in b.dofs])
    stiffness = np.zeros((n, n))
    damping = np.zeros((n, n))
    meshes = [m.name for m in driveline.meshes]
    coefficients = np.zeros((len(meshes), n))
    for body in driveline.bodies:
        for spring in body.springs:
            d = np.zeros(n)
            for dof, value in spring.deflection.items():
                d[index[f"{body.name}.{dof}"]] += value
            stiffness += spring.k * np.outer(d, d)  # U = k (d . u)^2 / 2
            damping += spring.c * np.outer(d, d)
        for dof, value in body.mesh_coefficients.items():
            coefficients[meshes.index(body.mesh), index[f"{body.name}.{dof}"]] += value
    return BodyBlock(names, mass, stiffness, damping, coefficients)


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
        Treat gear meshes as rigid (one coordinate for pinion and gear, the gear
        bodies left out), as the paper's torsional chain checks do; otherwise a
        mesh is a spring ``k_m`` on its line-of-action displacement, a linear form
        of the pinion and gear angles (``lever * r_p`` each) and of the gear bodies'
        translations and rocking (their mesh coefficients, eq. 22).
    fixed : sequence of str
        Nodes held at rest (their coordinates are removed), e.g. the wheels.

    Raises
    ------
    ConfigError
        If a fixed node is unknown.
    ModelError
        If a mass or inertia is not positive, a stiffness or damping is negative or not
        finite, or the stiffness or damping matrix is not positive semi-definite.
    """
    _check_elements(driveline)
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

    bodies = body_block(driveline) if not rigid_meshes else body_block(_without_bodies(driveline))
    torsional = len(keep)
    n = torsional + len(bodies.names)
    mass = np.zeros((n, n))
    stiffness = np.zeros((n, n))
    damping = np.zeros((n, n))
    for node, j in inertia.items():
        if at(node) >= 0:
            mass[at(node), at(node)] += j
    lateral = slice(torsional, n)
    mass[lateral, lateral] = np.diag(bodies.mass)
    stiffness[lateral, lateral] = bodies.stiffness
    damping[lateral, lateral] = bodies.damping
    for shaft in driveline.shafts:
        i, j = at(shaft.a), at(shaft.b)
        if coupling[shaft.a].group == coupling[shaft.b].group or (i < 0 and j < 0):
            continue  # rigid (or held at both ends)
        if i < 0:
            i, j = j, i
        _add(stiffness, i, j, shaft.stiffness)
        _add(damping, i, j, shaft.damping)
    if not rigid_meshes:
        ratio = {node.name: node.speed_ratio for node in driveline.inertias}
        for m, mesh in enumerate(driveline.meshes):
            # the mesh's line-of-action displacement as a linear form of the coordinates
            a = np.zeros(n)
            lever = mesh.lever * ratio[mesh.pinion]
            if at(mesh.pinion) >= 0:
                a[at(mesh.pinion)] += lever
            if at(mesh.gear) >= 0:
                a[at(mesh.gear)] -= lever
            a[lateral] += bodies.mesh_coefficients[m]
            stiffness += mesh.stiffness * np.outer(a, a)
            damping += mesh.damping * np.outer(a, a)
    if driveline.damping.model == "rayleigh":
        damping = driveline.damping.alpha * mass + driveline.damping.beta * stiffness
    elif driveline.damping.model == "modal":
        damping = _modal_damping(mass, stiffness, driveline.damping.ratio)
    where = driveline.source or driveline.name
    _check_semidefinite(stiffness, "stiffness", where)
    _check_semidefinite(damping, "damping", where)
    return LinearModel(
        group_names=[groups[g][0] for g in keep] + bodies.names,
        groups=[groups[g] for g in keep] + [[name] for name in bodies.names],
        mass=mass,
        stiffness=stiffness,
        damping=damping,
        node_inertia=inertia | dict(zip(bodies.names, bodies.mass.tolist(), strict=True)),
    )


def _check_elements(driveline: Driveline) -> None:
    """Masses and inertias positive, stiffnesses and dampings finite and not negative."""
    where = driveline.source or driveline.name
    masses = [(f"inertia {n.name!r}", n.inertia) for n in driveline.inertias]
    springs = []
    for shaft in driveline.shafts:
        springs += [(f"shaft {shaft.name!r} stiffness", shaft.stiffness)]
        springs += [(f"shaft {shaft.name!r} damping", shaft.damping)]
    for mesh in driveline.meshes:
        springs += [(f"mesh {mesh.name!r} stiffness", mesh.stiffness)]
        springs += [(f"mesh {mesh.name!r} damping", mesh.damping)]
    for body in driveline.bodies:
        masses += [(f"body {body.name!r} {dof}", body.dof_mass(dof)) for dof in body.dofs]
        for j, spring in enumerate(body.springs):
            springs += [(f"body {body.name!r} spring[{j}] k", spring.k)]
            springs += [(f"body {body.name!r} spring[{j}] c", spring.c)]
    for what, value in masses:
        if not (math.isfinite(value) and value > 0):
            raise ModelError(
                f"must have a positive finite mass, got {value!r}", where=f"{where}: {what}"
            )
    for what, value in springs:
        if not (math.isfinite(value) and value >= 0):
            raise ModelError(
                f"must be finite and not negative, got {value!r}", where=f"{where}: {what}"
            )


def _check_semidefinite(matrix: np.ndarray, name: str, where: str) -> None:
    """Refuse a matrix that is not finite, symmetric and positive semi-definite (within
    round-off of its largest eigenvalue)."""
    if not np.all(np.isfinite(matrix)) or not np.allclose(matrix, matrix.T, rtol=1e-9, atol=0):
        raise ModelError(f"the {name} matrix is not finite and symmetric", where=f"{where}: {name}")
    if matrix.size == 0:
        return
    eigenvalues = np.linalg.eigvalsh(matrix)
    if eigenvalues[0] < -1e-9 * max(abs(eigenvalues[-1]), abs(eigenvalues[0])):
        raise ModelError(
            f"the {name} matrix is not positive semi-definite (eigenvalue "
            f"{eigenvalues[0]:.3g}): an element stores energy it does not have",
            where=f"{where}: {name}",
        )


def _without_bodies(driveline: Driveline) -> Driveline:
    from dataclasses import replace

    return replace(driveline, bodies=())


def _modal_damping(mass: np.ndarray, stiffness: np.ndarray, ratio: float) -> np.ndarray:
    """C = M Phi diag(2 zeta omega) Phi^T M for mass-normalized modes Phi: every mode gets
    the damping ratio ``ratio`` (rigid-body modes none)."""
    from scipy.linalg import eigh

    omega_squared, shapes = eigh(stiffness, mass)
    omega = np.sqrt(np.clip(omega_squared, 0.0, None))
    return mass @ shapes @ np.diag(2 * ratio * omega) @ shapes.T @ mass
