"""Equations of motion of a driveline in its group coordinates, compiled.

Every node's frame angle is a function of its group's coordinate q
(:mod:`~torsionlab.model.assembly`): the identity through rigid couplings, the
Cardan function through U-joints, unwrapped:

    u(x) = x + atan2((1 - c) sin y cos y, c cos^2 y + sin^2 y),  y = x - phase, c = cos(alpha)
    u'(x) = c / (1 - s^2 cos^2 y),  u''(x) = -c s^2 sin 2y / (1 - s^2 cos^2 y)^2

applied to the physical angle (the node's speed ratio times its frame angle;
assumption I-20, docs/model.md). With theta_n = Phi_n(q), Lagrange's equations
give for each group g (the same as substituting the paper's eq. 10 into eq. 28)

    (sum_n J_n Phi_n'^2) q'' + (sum_n J_n Phi_n' Phi_n'') q'^2 = sum_n Phi_n' Q_n,

where Q_n are the torques on node n: shafts (spring and damper between
nodes), gear meshes, the input torque and the loads. A mesh acts along its line
of action, x = lever * r_p (theta_p - theta_g) - e(t), with the dead zone
f(x) of half the backlash and F = k(t) f(x) + c dx/dt (eqs. 17-24); its
torques on pinion and gear, -F lever r_p and +F lever r_p, are the derivatives of
x (assumption I-7, docs/model.md): the linear part stays symmetric. The
stiffness and error harmonics run with the pinion's nominal angle (teeth x
angle); the input torque's harmonic with the input node's nominal angle, as the
paper's cos(2 omega_f t).

The loads hold the speed: a constant torque balancing the mean input torque
plus a weak regulator ``c_v (theta_dot - Omega)`` toward the nominal frame speed
Omega(t) (assumption I-12, docs/model.md; time constant ``SPEED_CONTROL_S``).
In a run-up the input torque also carries the torque that accelerates the whole
driveline along the nominal ramp.

The excitations (the input torque's harmonic, the mesh harmonics and the U-joint
angles) ramp in smoothly over ``run[2]`` seconds from the static wind-up, so that
the lightly damped low modes are hardly set ringing.

The right-hand side and a fixed-step RK4 integrator are compiled with numba;
:func:`rhs` can be called from Python (the scipy reference path uses it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.linalg import eigh

from torsionlab.model.assembly import BodyBlock, LinearModel, assemble, body_block, group_nodes
from torsionlab.model.description import Driveline

__all__ = [
    "SPEED_CONTROL_S",
    "Equations",
    "compile_equations",
    "load_regulator",
    "node_state",
    "rhs",
]

#: Time constant (s) of the load regulator that keeps the mean speed on its nominal value.
SPEED_CONTROL_S = 2.0
#: Most U-joints on the path from a group's first node to any of its nodes.
MAX_CHAIN = 8


@dataclass(frozen=True)
class Equations:
    """A driveline packed as arrays for the compiled right-hand side.

    Attributes
    ----------
    n : int
        Coordinates: the torsional groups, then the gear bodies' translations and
        rocking; the state is ``[q (n), q_dot (n)]`` (frame rad, m; rad/s, m/s).
    torsional : int
        The torsional coordinates among them.
    node_names : list of str
    params : tuple of numpy.ndarray
        The packed arrays, in the order :func:`rhs` takes them.
    station_nodes : dict of str to int
        Node index of every station.
    node_ratio : numpy.ndarray
        Each node's speed ratio (physical / frame).
    input_node : int
        The node whose physical speed is the input speed.
    omega_max : float
        Highest natural angular frequency of the linearization, rad/s (sets the step).
    static_q : numpy.ndarray
        The coordinates' static wind-up under the mean torques (rad), the mesh in contact.
    total_inertia : float
        Sum of the inertias, kg m^2 (frame).
    use_damping_matrix : bool
        Modal or Rayleigh damping (a matrix) instead of the shafts' dampers.
    """

    n: int
    torsional: int
    node_names: list[str]
    params: tuple[np.ndarray, ...]
    station_nodes: dict[str, int]
    node_ratio: np.ndarray
    input_node: int
    omega_max: float
    static_q: np.ndarray
    total_inertia: float
    use_damping_matrix: bool = False

    def work_size(self) -> int:
        """Scratch values :func:`rhs` needs."""
        return 5 * len(self.node_names) + 3 * self.torsional + (self.n - self.torsional)

    def run_vector(
        self, omega0: float, alpha: float = 0.0, ramp_s: float = 0.0, scale: float = 1.0
    ) -> np.ndarray:
        """The ``run`` argument of :func:`rhs`: nominal frame speed omega0 (rad/s) and
        acceleration alpha (rad/s^2), excitation ramp (s) and scale."""
        accelerating = self.total_inertia * alpha  # frame torque that follows the ramp
        return np.array(
            [omega0, alpha, ramp_s, accelerating, scale, 1.0 if self.use_damping_matrix else 0.0]
        )


def load_regulator(driveline: Driveline) -> float:
    """Damping (N m s/rad, frame) of each load's speed regulator: together they bring the
    whole driveline's speed back with the time constant ``SPEED_CONTROL_S``."""
    total = sum(n.inertia for n in driveline.inertias)
    return total / SPEED_CONTROL_S / max(len(driveline.loads), 1)


@njit(cache=True)
def _cardan(x: float, c: float, phase: float) -> tuple[float, float, float]:
    """u(x), u'(x), u''(x) of a Cardan joint (see the module notes)."""
    y = x - phase
    sy, cy = math.sin(y), math.cos(y)
    s2 = 1.0 - c * c
    d = 1.0 - s2 * cy * cy
    value = x + math.atan2((1.0 - c) * sy * cy, c * cy * cy + sy * sy)
    return value, c / d, -c * s2 * 2.0 * sy * cy / (d * d)


@njit(cache=True)
def node_state(
    y: np.ndarray,
    node_group: np.ndarray,
    chain_len: np.ndarray,
    chain: np.ndarray,
    theta: np.ndarray,
    rate: np.ndarray,
    d1: np.ndarray,
    d2: np.ndarray,
    share: float = 1.0,
) -> None:
    """Every node's frame angle, rate and the first two derivatives of its angle with
    respect to its group's coordinate, from the state ``y`` (into the arrays given).

    ``share`` scales the U-joint angles (they ramp in with the excitations)."""
    n = y.size // 2
    for i in range(node_group.size):
        g = node_group[i]
        value, first, second = y[g], 1.0, 0.0
        for k in range(chain_len[i]):
            angle, phase, r, forward = (
                chain[i, k, 0],
                chain[i, k, 1],
                chain[i, k, 2],
                chain[i, k, 3],
            )
            c = math.cos(share * angle)
            if forward == 0.0:
                c = 1.0 / c  # from a joint's output to its input: the inverse function
            u, du, ddu = _cardan(r * value, c, phase)
            # compose: value -> u(r value) / r
            second = r * ddu * first * first + du * second
            first = du * first
            value = u / r
        theta[i] = value
        d1[i] = first
        d2[i] = second
        rate[i] = first * y[n + g]


@njit(cache=True)
def rhs(
    t: float,
    y: np.ndarray,
    out: np.ndarray,
    work: np.ndarray,
    node_group: np.ndarray,
    node_j: np.ndarray,
    chain_len: np.ndarray,
    chain: np.ndarray,
    shafts_i: np.ndarray,
    shafts_f: np.ndarray,
    meshes_i: np.ndarray,
    meshes_f: np.ndarray,
    torques_i: np.ndarray,
    torques_f: np.ndarray,
    body_mass: np.ndarray,
    body_k: np.ndarray,
    body_c: np.ndarray,
    mesh_body: np.ndarray,
    damping_matrix: np.ndarray,
    run: np.ndarray,
) -> None:
    """Time derivative of the state ``y`` into ``out`` (``work``: scratch of
    :meth:`Equations.work_size` values).

    ``chain[n, k] = (angle, phase, ratio, forward)`` of the k-th U-joint on node n's path;
    ``shafts_i = (a, b)``, ``shafts_f = (k, c)``; ``meshes_i = (pinion, gear)``,
    ``meshes_f = (lever_r, k, k_amp, e_mean, e_amp, half_backlash, c, teeth_factor,
    phase)``; ``torques_i = (node, kind)`` with kind 0 the input and 1 a load,
    ``torques_f = (mean, amplitude, order_factor, phase, ratio, c_v)``;
    ``body_mass``, ``body_k``, ``body_c``: the gear bodies' coordinates (after the
    torsional ones) and their bearings; ``mesh_body`` (meshes, bodies' coordinates): how
    they move each mesh's line of action; ``damping_matrix`` (all coordinates) acts on
    the coordinates' rates when ``run[5]`` is 1 (modal or Rayleigh damping instead of
    the dampers of the shafts, bearings and meshes);
    ``run = (omega0, alpha, ramp_s, accelerating_torque, amplitude_scale, use_matrix)``.
    """
    total = y.size // 2
    lateral = body_mass.size
    n = total - lateral  # torsional coordinates; the bodies' follow them
    nodes = node_group.size
    omega0, alpha, ramp, accelerating, scale = run[0], run[1], run[2], run[3], run[4]
    ramp_share = 1.0
    if t < ramp:
        ramp_share = 0.5 * (1.0 - math.cos(math.pi * t / ramp))
    ramp_share *= scale
    theta = work[0:nodes]
    rate = work[nodes : 2 * nodes]
    d1 = work[2 * nodes : 3 * nodes]
    d2 = work[3 * nodes : 4 * nodes]
    torque = work[4 * nodes : 5 * nodes]
    inertia = work[5 * nodes : 5 * nodes + n]
    gyro = work[5 * nodes + n : 5 * nodes + 2 * n]
    force = work[5 * nodes + 2 * n : 5 * nodes + 3 * n + lateral]  # bodies' forces at the end
    node_state(y, node_group, chain_len, chain, theta, rate, d1, d2, ramp_share)
    torque[:] = 0.0
    force[:] = 0.0
    for s in range(shafts_i.shape[0]):
        a, b = shafts_i[s, 0], shafts_i[s, 1]
        tau = shafts_f[s, 0] * (theta[a] - theta[b]) + shafts_f[s, 1] * (rate[a] - rate[b])
        torque[a] -= tau
        torque[b] += tau
    nominal = omega0 * t + 0.5 * alpha * t * t  # frame angle of the nominal rotation
    speed = omega0 + alpha * t
    for m in range(meshes_i.shape[0]):
        p, g = meshes_i[m, 0], meshes_i[m, 1]
        lever, km, ka, em, ea, half, cm, teeth, phase = (
            meshes_f[m, 0], meshes_f[m, 1], meshes_f[m, 2], meshes_f[m, 3], meshes_f[m, 4],
            meshes_f[m, 5], meshes_f[m, 6], meshes_f[m, 7], meshes_f[m, 8],
        )  # fmt: skip
        mesh_angle = teeth * nominal + phase
        error = em + ramp_share * ea * math.cos(mesh_angle)
        error_rate = -ramp_share * ea * math.sin(mesh_angle) * teeth * speed
        x = lever * (theta[p] - theta[g]) - error
        x_rate = lever * (rate[p] - rate[g]) - error_rate
        for j in range(lateral):  # the gear bodies' translations and rocking (eq. 22)
            x += mesh_body[m, j] * y[n + j]
            x_rate += mesh_body[m, j] * y[total + n + j]
        k = km + ramp_share * ka * math.cos(mesh_angle)
        if x > half:
            f = x - half
        elif x < -half:
            f = x + half
        else:
            f = 0.0
        mesh_force = k * f + cm * x_rate
        torque[p] -= mesh_force * lever
        torque[g] += mesh_force * lever
        for j in range(lateral):
            force[n + j] -= mesh_force * mesh_body[m, j]
    for e in range(torques_i.shape[0]):
        node, kind = torques_i[e, 0], torques_i[e, 1]
        mean, amplitude, order, phase, ratio, cv = (
            torques_f[e, 0], torques_f[e, 1], torques_f[e, 2], torques_f[e, 3],
            torques_f[e, 4], torques_f[e, 5],
        )  # fmt: skip
        if kind == 0:  # the input: mean, harmonic, and the torque that follows the ramp
            value = mean + ramp_share * amplitude * math.cos(order * nominal + phase)
            torque[node] += ratio * value + accelerating
        else:  # a load: its share of the mean, and the speed regulator
            torque[node] -= ratio * mean + cv * (rate[node] - speed)
    for g in range(total):
        out[g] = y[total + g]
    inertia[:] = 0.0
    gyro[:] = 0.0
    for i in range(nodes):
        g = node_group[i]
        inertia[g] += node_j[i] * d1[i] * d1[i]
        gyro[g] += node_j[i] * d1[i] * d2[i]
        force[g] += d1[i] * torque[i]
    for j in range(lateral):  # the bearings
        for k in range(lateral):
            force[n + j] -= body_k[j, k] * y[n + k] + body_c[j, k] * y[total + n + k]
    if run[5] != 0.0:
        for g in range(total):
            for h in range(total):
                force[g] -= damping_matrix[g, h] * y[total + h]
    for g in range(n):
        out[total + g] = (force[g] - gyro[g] * y[total + g] * y[total + g]) / inertia[g]
    for j in range(lateral):
        out[total + n + j] = force[n + j] / body_mass[j]


def compile_equations(driveline: Driveline) -> Equations:
    """Pack a driveline for :func:`rhs` (see the module notes).

    Raises
    ------
    ConfigError
        As :func:`~torsionlab.model.assembly.group_nodes`; ValueError if a node's path
        has more than ``MAX_CHAIN`` U-joints.
    """
    groups, coupling = group_nodes(driveline)
    names = [n.name for n in driveline.inertias]
    index = {name: i for i, name in enumerate(names)}
    ratio = np.array([n.speed_ratio for n in driveline.inertias])
    node_group = np.array([coupling[name].group for name in names], dtype=np.int64)
    node_j = np.array([n.inertia for n in driveline.inertias])
    chain_len = np.zeros(len(names), dtype=np.int64)
    chain = np.zeros((len(names), MAX_CHAIN, 4))
    for i, name in enumerate(names):
        links = coupling[name].chain
        if len(links) > MAX_CHAIN:
            raise ValueError(f"node {name!r} is behind more than {MAX_CHAIN} U-joints")
        chain_len[i] = len(links)
        for k, (angle, phase, forward, joint_ratio) in enumerate(links):
            chain[i, k] = (angle, phase, joint_ratio, 1.0 if forward else 0.0)
    flexible = [
        s
        for s in driveline.shafts
        if coupling[s.a].group != coupling[s.b].group and s.stiffness < driveline.rigid_above
    ]
    shafts_i = np.array([[index[s.a], index[s.b]] for s in flexible], dtype=np.int64).reshape(-1, 2)
    shafts_f = np.array([[s.stiffness, s.damping] for s in flexible]).reshape(-1, 2)
    meshes_i = np.array(
        [[index[m.pinion], index[m.gear]] for m in driveline.meshes], dtype=np.int64
    ).reshape(-1, 2)
    meshes_f = np.array(
        [
            [
                m.lever * ratio[index[m.pinion]],
                m.stiffness,
                m.stiffness_amplitude,
                m.error_mean,
                m.error_amplitude,
                m.backlash / 2,
                m.damping,
                m.pinion_teeth * ratio[index[m.pinion]],
                m.phase,
            ]
            for m in driveline.meshes
        ]
    ).reshape(-1, 9)
    total = float(node_j.sum())
    torques_i, torques_f = [], []
    excitation = driveline.excitation
    mean_input = 0.0
    if excitation is not None:
        node = index[excitation.node]
        mean_input = ratio[node] * excitation.torque_mean  # frame torque
        torques_i.append([node, 0])
        torques_f.append(
            [
                excitation.torque_mean,
                excitation.torque_amplitude,
                excitation.order * ratio[node],
                excitation.phase,
                ratio[node],
                0.0,
            ]
        )
    loads = driveline.loads
    cv = load_regulator(driveline)
    for load in loads:
        node = index[load.node]
        physical = (
            load.torque
            if load.torque is not None
            else (load.share or 0.0) * mean_input / ratio[node]
        )
        torques_i.append([node, 1])
        torques_f.append([physical, 0.0, 0.0, 0.0, ratio[node], cv])
    torques_i_a = np.array(torques_i, dtype=np.int64).reshape(-1, 2)
    torques_f_a = np.array(torques_f, dtype=np.float64).reshape(-1, 6)
    linear = assemble(driveline)
    bodies = body_block(driveline)
    omega_squared = eigh(linear.stiffness, linear.mass, eigvals_only=True)
    matrix = driveline.damping.model != "shafts"
    body_c = bodies.damping.copy()
    if matrix:  # the matrix replaces the shafts', the bearings' and the meshes' dampers
        shafts_f[:, 1] = 0.0
        meshes_f[:, 6] = 0.0
        body_c[:] = 0.0
    static = _static_windup(
        linear, bodies, meshes_i, meshes_f, torques_i_a, torques_f_a, node_group
    )
    return Equations(
        n=len(groups) + len(bodies.names),
        torsional=len(groups),
        node_names=names,
        params=(
            node_group,
            node_j,
            chain_len,
            chain,
            shafts_i,
            shafts_f,
            meshes_i,
            meshes_f,
            torques_i_a,
            torques_f_a,
            bodies.mass,
            bodies.stiffness,
            body_c,
            bodies.mesh_coefficients,
            linear.damping if matrix else np.zeros((0, 0)),
        ),
        use_damping_matrix=matrix,
        station_nodes={n.station: index[n.name] for n in driveline.inertias if n.station},
        node_ratio=ratio,
        input_node=index[driveline.input_node],
        omega_max=float(np.sqrt(max(omega_squared.max(), 0.0))),
        static_q=static,
        total_inertia=total,
    )


def _static_windup(
    linear: LinearModel,
    bodies: BodyBlock,
    meshes_i: np.ndarray,
    meshes_f: np.ndarray,
    torques_i: np.ndarray,
    torques_f: np.ndarray,
    node_group: np.ndarray,
) -> np.ndarray:
    """Coordinates (rad, m) under the mean torques, each mesh closed on the flank its
    torque loads (the backlash and mean error added as a pre-displacement), input
    coordinate 0."""
    load = np.zeros(linear.mass.shape[0])
    for (node, kind), row in zip(torques_i, torques_f, strict=True):
        load[node_group[node]] += row[4] * row[0] * (1.0 if kind == 0 else -1.0)
    torsional = linear.mass.shape[0] - len(bodies.names)
    unloaded, *_ = np.linalg.lstsq(linear.stiffness, load, rcond=None)
    for m, ((p, g), row) in enumerate(zip(meshes_i, meshes_f, strict=True)):
        lever, k, half, mean_error = row[0], row[1], row[5], row[3]
        a = np.zeros(load.size)  # the mesh's line of action in the coordinates
        a[node_group[p]] += lever
        a[node_group[g]] -= lever
        a[torsional:] += bodies.mesh_coefficients[m]
        # the flank the transmitted torque loads (the drive flank for a positive torque)
        flank = -1.0 if a @ unloaded < 0 else 1.0
        load += k * (flank * half + mean_error) * a  # the pre-displacement that closes the gap
    q, *_ = np.linalg.lstsq(linear.stiffness, load, rcond=None)
    if torques_i.size:  # a rigid rotation: the input coordinate at 0
        q[:torsional] -= q[node_group[torques_i[0, 0]]]
    return q
