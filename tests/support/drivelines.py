"""Driveline descriptions with known answers (tests import it): chains of inertias and
shafts, a two-DOF chain whose steady state is analytic, the stiffness factors of the
paper's model that a calibration must recover."""

from __future__ import annotations

import numpy as np

from torsionlab.model.description import parse_driveline


def chain(inertias, stiffnesses):
    text = "".join(f'[[inertia]]\nname = "n{i}"\ninertia = {j!r}\n' for i, j in enumerate(inertias))
    text += "".join(
        f'[[shaft]]\nbetween = ["n{i}", "n{i + 1}"]\nk = {k!r}\n' for i, k in enumerate(stiffnesses)
    )
    return parse_driveline(text)


TWO = "[[inertia]]\nname = 'a'\ninertia = 1\n[[inertia]]\nname = 'b'\ninertia = 1\n"


J_A, J_B, K, ZETA = 0.1, 0.3, 1.0e4, 0.05  # kg m^2, kg m^2, N m/rad, shaft damping ratio
TORQUE_AMPLITUDE = 5.0  # N m, 2nd order of the input
TWO_DOF = f"""
[model]
name = "two-dof"
input = "a"
[[inertia]]
name = "a"
inertia = {J_A}
station = "input"
[[inertia]]
name = "b"
inertia = {J_B}
station = "output"
[[shaft]]
between = ["a", "b"]
k = {K}
damping_ratio = {ZETA}
[excitation]
node = "a"
torque_mean = 10.0
torque_amplitude = {TORQUE_AMPLITUDE}
order = 2.0
[[load]]
node = "b"
share = 1.0
"""
# about the resonance sqrt(K (1/J_A + 1/J_B)) / 2 pi = 58.1 Hz (1743 rpm), below and above it
RPM = np.array([1000.0, 1500.0, 1743.0, 2500.0])


# the paper's model with k1 x 1.2 and k11 x 0.85: the measurement of the `measured` fixture
TRUE = {"k1": 1.2, "k11": 0.85}
