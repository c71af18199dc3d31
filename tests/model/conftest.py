"""Fixtures of the model tests: the paper's driveline, the two-DOF chain and its sweep."""

from __future__ import annotations

import pytest

from torsionlab.model.description import load_driveline, parse_driveline
from torsionlab.model.simulate import stepped_sweep

from support.drivelines import RPM, TWO_DOF


@pytest.fixture(scope="module")
def paper():
    return load_driveline("paper-2020")


@pytest.fixture(scope="module")
def two_dof():
    driveline = parse_driveline(TWO_DOF, name="two-dof")
    return driveline, stepped_sweep(driveline, RPM)
