"""Group coordinates: couplings that close a loop are refused; masses that are not positive
and matrices that are not positive semi-definite too."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from torsionlab.model.assembly import assemble
from torsionlab.model.description import Damping, parse_driveline
from torsionlab.model.modal import modes

from support.drivelines import TWO


def test_loops_are_refused():
    from torsionlab.errors import ConfigError

    loop = (
        TWO
        + "[[u_joint]]\ninput = 'a'\noutput = 'b'\nangle_deg = 2\n[[shaft]]\nbetween = ['a', 'b']\nk = 100\n"
    )
    with pytest.raises(ConfigError, match="move together"):
        modes(parse_driveline(loop))
    joints = (
        TWO
        + "[[u_joint]]\ninput = 'a'\noutput = 'b'\nangle_deg = 2\n[[u_joint]]\ninput = 'b'\noutput = 'a'\nangle_deg = 3\n"
    )
    with pytest.raises(ConfigError, match="closes a loop"):
        modes(parse_driveline(joints))


def _chain():
    return parse_driveline(TWO + "[[shaft]]\nbetween = ['a', 'b']\nk = 100\n")


@pytest.mark.parametrize(
    ("change", "field", "message"),
    [
        (lambda d: _replace_node(d, inertia=-1.0), "inertia 'a'", "positive finite mass"),
        (lambda d: _replace_node(d, inertia=0.0), "inertia 'a'", "positive finite mass"),
        (lambda d: _replace_node(d, inertia=float("nan")), "inertia 'a'", "got nan"),
        (lambda d: _replace_shaft(d, stiffness=-100.0), "shaft 'a-b' stiffness", "not negative"),
        (lambda d: _replace_shaft(d, stiffness=float("inf")), "shaft 'a-b' stiffness", "finite"),
        (lambda d: _replace_shaft(d, damping=-1.0), "shaft 'a-b' damping", "not negative"),
        (
            lambda d: replace(d, damping=Damping(model="rayleigh", alpha=-5.0)),
            "damping",
            "the damping matrix is not positive semi-definite",
        ),
    ],
)
def test_matrices_that_are_not_physical_are_refused(change, field, message):
    """A description read from TOML cannot hold them; one built in code can (docs/model.md,
    "Limits"): masses positive, stiffness and damping positive semi-definite."""
    from torsionlab.errors import ModelError

    with pytest.raises(ModelError) as info:
        assemble(change(_chain()))
    assert info.value.where == f"model: {field}" and message in info.value.message


def _replace_node(driveline, **values):
    return replace(
        driveline, inertias=(replace(driveline.inertias[0], **values), *driveline.inertias[1:])
    )


def _replace_shaft(driveline, **values):
    return replace(driveline, shafts=(replace(driveline.shafts[0], **values),))


def test_a_stiffness_matrix_that_is_not_semidefinite_is_refused():
    from torsionlab.errors import ModelError
    from torsionlab.model.assembly import _check_semidefinite

    _check_semidefinite(np.array([[1.0, -1.0], [-1.0, 1.0]]), "stiffness", "m")  # a free chain
    with pytest.raises(ModelError) as info:
        _check_semidefinite(np.array([[1.0, 2.0], [2.0, 1.0]]), "stiffness", "m")
    assert info.value.where == "m: stiffness" and "eigenvalue -1" in info.value.message
    with pytest.raises(ModelError, match="not finite and symmetric"):
        _check_semidefinite(np.array([[1.0, 2.0], [0.0, 1.0]]), "stiffness", "m")
