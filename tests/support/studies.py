"""Small parameter studies of the two-DOF chain (tests import it): a study file beside the
chain's description, a few points of 20 speeds each (seconds to compute)."""

from __future__ import annotations

from pathlib import Path

from support.drivelines import TWO_DOF

#: 20 speeds about the chain's resonance (58.1 Hz under the 2nd order: 1743 rpm).
RPM = "1000:2900:100"

#: The shaft's stiffness as factors and the torque amplitude: a grid of 3 x 2 points.
GRID = """
[[parameter]]
name = "k"
target = "shaft[a-b].k"
relative = true
values = [0.9, 1.0, 1.1]

[[parameter]]
name = "td2"
target = "excitation.torque_amplitude"
values = [2.0, 5.0]
"""


def study_text(parameters: str = GRID, *, rpm: str = RPM, sampling: str = "") -> str:
    """A study of ``two.toml`` (the two-DOF chain) with these ``[[parameter]]`` tables."""
    return (
        f'[study]\ntitle = "two-dof study"\nmodel = "two.toml"\n[sweep]\nrpm = "{rpm}"\n'
        f"{sampling}\n{parameters}"
    )


def write_study(folder: Path, parameters: str = GRID, **options: str) -> Path:
    """``study.toml`` and ``two.toml`` in ``folder``; the study's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "two.toml").write_text(TWO_DOF, encoding="utf-8")
    path = folder / "study.toml"
    path.write_text(study_text(parameters, **options), encoding="utf-8")
    return path
