"""Group coordinates: couplings that close a loop are refused."""

from __future__ import annotations

import pytest

from torsionlab.model.description import parse_driveline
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
