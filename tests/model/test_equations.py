"""The compiled equations of motion: a U-joint behind a speed change, the static wind-up as an
equilibrium on either flank."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from torsionlab.model.description import parse_driveline
from torsionlab.model.equations import compile_equations


def test_u_joint_behind_a_speed_change_uses_its_own_shafts_ratio():
    """A -rigid(referred gear)- B -U-joint- C with B, C at twice A's speed: C's angle is the
    Cardan function of B's physical angle (review finding: the node's own ratio was used)."""
    import math

    from torsionlab.model.equations import compile_equations, node_state

    text = (
        "[[inertia]]\nname = 'a'\ninertia = 1\n"
        "[[inertia]]\nname = 'b'\ninertia = 1\nspeed_ratio = 2\n"
        "[[inertia]]\nname = 'c'\ninertia = 1\nspeed_ratio = 2\n"
        "[[shaft]]\nbetween = ['a', 'b']\nk = 1e12\n"
        "[[u_joint]]\ninput = 'b'\noutput = 'c'\nangle_deg = 30\n"
    )
    e = compile_equations(parse_driveline(text))
    y = np.array([0.4, 0.0])
    nodes = 3
    theta, rate, d1, d2 = (np.empty(nodes) for _ in range(4))
    node_state(y, e.params[0], e.params[2], e.params[3], theta, rate, d1, d2)
    physical_b = 2 * 0.4
    expected = math.atan2(math.tan(physical_b), math.cos(math.radians(30))) / 2
    assert theta[2] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("torque", [150.0, -150.0])
def test_static_windup_is_an_equilibrium_on_either_flank(paper, torque):
    """At the static wind-up, turning at the nominal speed with the harmonics off, nothing
    accelerates; a negative mean torque closes the mesh on its coast flank (review finding)."""
    from torsionlab.model.equations import rhs

    driveline = replace(paper, excitation=replace(paper.excitation, torque_mean=torque))
    equations = compile_equations(driveline)
    omega = 150.0
    y = np.concatenate([equations.static_q, np.zeros(equations.n)])
    y[equations.n : equations.n + equations.torsional] = omega
    out = np.empty_like(y)
    run = equations.run_vector(omega, 0.0, 0.0, scale=0.0)
    rhs(1.0, y, out, np.empty(equations.work_size()), *equations.params, run)
    assert np.abs(out[equations.n :]).max() < 1e-3  # rad/s^2, m/s^2
