"""Driveline model description: inertias, shafts, U-joints, gear meshes, torques (TOML).

A driveline is a set of torsional inertias (nodes) joined by shafts (springs
with dampers), U-joints (kinematic couplings with a joint angle) and gear
meshes (a line-of-action spring with time-varying stiffness, transmission error
and backlash), driven by an input torque with a harmonic fluctuation and held by
load torques. ``docs/model.md`` documents the format; ``torsionlab/model/
paper-2020.toml`` is the built-in description of the reference paper's
powertrain.

Values are SI: kg m^2, N m/rad, N m s/rad, N/m, m, N m; angles in degrees only
where a key says ``_deg``. Inertias and stiffnesses may be given as *referred*
values (an equivalent chain at one shaft's speed, as the paper's Table 1): each
inertia's ``speed_ratio`` is then its physical speed divided by the speed of the
frame the values are referred to. Physical torques are converted with it
(virtual work: a torque T on a node of speed ratio r acts as r T in the frame).
Speed ratios not given follow from the links by the propagation a bench's shaft
layout uses, and ``[[gear]]`` stages are read as a bench's are
(:mod:`torsionlab.acquisition.shaftlayout`, ``docs/bench-config.md``).

A shaft's stiffness is ``k``, or ``shear_modulus`` G with outer and inner
diameters D, d and length L (paper eq. 12, k = G pi (D^4 - d^4) / (32 L)); its
damping is ``c``, or a ``damping_ratio`` zeta turned into
c = 2 zeta sqrt(k Ja Jb / (Ja + Jb)) with the end inertias (eq. 12). A
``[damping]`` table may instead give modal damping (one ratio for every mode)
or Rayleigh damping (C = alpha M + beta K) for the linear part.

Every value must lie within the physically plausible decades of its kind (:data:`LIMITS`,
docs/model.md "Limits"), and every inertia must be joined to the input node; the file must
be a regular file of UTF-8 text.

Examples
--------
A hollow shaft from its geometry (eq. 12) between a motor and a load:

>>> line = parse_driveline('''
... [[inertia]]
... name = "motor"
... inertia = 0.05
... [[inertia]]
... name = "load"
... inertia = 0.2
... [[shaft]]
... between = ["motor", "load"]
... shear_modulus = 79e9
... outer_diameter = 0.03
... length = 0.5
... damping_ratio = 0.02
... ''')
>>> round(line.shafts[0].stiffness), round(line.shafts[0].damping, 3)
(12564, 0.897)
"""

from __future__ import annotations

import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from torsionlab._tablecheck import TableChecker
from torsionlab.acquisition.benchconfig import read_text_file
from torsionlab.acquisition.channels import SPEED_RATIO_RANGE
from torsionlab.acquisition.kinematics import MAX_TORQUE_NM
from torsionlab.acquisition.shaftlayout import GearStage, Link, gear_stages, propagate_speed_ratios
from torsionlab.errors import ConfigError

__all__ = [
    "BUILT_IN",
    "LIMITS",
    "Body",
    "Damping",
    "Driveline",
    "Excitation",
    "Inertia",
    "Limit",
    "Load",
    "Mesh",
    "Shaft",
    "Spring",
    "UJoint",
    "load_driveline",
    "parse_driveline",
]

#: Built-in descriptions, by name.
BUILT_IN = {"paper-2020": Path(__file__).with_name("paper-2020.toml")}

#: Couplings at least this stiff (N m/rad) are rigid unless the description says otherwise.
RIGID_ABOVE = 1e11


@dataclass(frozen=True)
class Limit:
    """The physically plausible values of one kind of quantity: ``low`` ... ``high`` in
    ``unit`` (docs/model.md, "Limits")."""

    low: float
    high: float
    unit: str

    def check(self, check: TableChecker, field_name: str, value: float) -> float:
        """``value`` if it lies within the limit, else a ConfigError naming ``field_name``."""
        if not self.low <= value <= self.high:
            raise check.fail(
                field_name, f"must be {self.low:g} ... {self.high:g} {self.unit}, got {value!r}"
            )
        return value


#: The limits of the description's quantities, by kind: values outside them are refused
#: (a typo of a few decades, or a unit mistaken) before any matrix is built.
LIMITS = {
    "inertia": Limit(1e-9, 1e6, "kg m^2"),  # a sensor's rotor ... a ship's propeller
    "mass": Limit(1e-6, 1e6, "kg"),
    "torsional stiffness": Limit(1e-3, 1e15, "N m/rad"),  # rigid couplings are 1e11 and up
    "linear stiffness": Limit(1e-3, 1e15, "N/m"),  # meshes and bearings: 1e7 ... 1e10
    "length": Limit(1e-6, 1e3, "m"),
    "shear modulus": Limit(1e6, 1e12, "Pa"),  # rubber ... diamond
    "tooth displacement": Limit(-1e-2, 1e-2, "m"),  # transmission errors and backlash
    "damping ratio": Limit(0.0, 10.0, ""),
    "torque": Limit(-MAX_TORQUE_NM, MAX_TORQUE_NM, "N m"),
    "speed ratio": Limit(*SPEED_RATIO_RANGE, ""),
    "order": Limit(1e-3, 1e3, "per revolution"),
    "share": Limit(0.0, 1.0, ""),
    "teeth": Limit(1, 10_000, "teeth"),
}


@dataclass(frozen=True)
class Inertia:
    """A torsional node: ``inertia`` in kg m^2 (referred to the frame), ``mass`` in kg
    (informational), ``speed_ratio`` = physical speed / frame speed, and the
    ``station`` a measurement of it is named after."""

    name: str
    inertia: float
    mass: float | None = None
    speed_ratio: float = 1.0
    station: str = ""


@dataclass(frozen=True)
class Shaft:
    """A torsional spring-damper between nodes ``a`` and ``b`` (N m/rad, N m s/rad)."""

    name: str
    a: str
    b: str
    stiffness: float
    damping: float


@dataclass(frozen=True)
class UJoint:
    """A U-joint: the ``output`` node's physical angle is the Cardan function of the
    ``input`` node's, for joint angle ``angle`` (rad) and yoke ``phase`` (rad)."""

    name: str
    input: str
    output: str
    angle: float
    phase: float = 0.0


@dataclass(frozen=True)
class Mesh:
    """A gear mesh along one line of action.

    The relative displacement of the teeth is
    ``x = lever * (theta_pinion - theta_gear_as_pinion) - e(t)`` (m), with the gear's
    frame angle converted to the pinion's speed by the nodes' speed ratios; the
    mesh force is ``k(t) f(x) + c dx/dt`` with the dead zone ``f`` of half the
    backlash (paper eqs. 17-24).

    Attributes
    ----------
    pinion, gear : str
        The nodes of the driving and the driven gear.
    pinion_teeth, gear_teeth : int
        Teeth of the pinion (the mesh frequency is teeth x its physical speed) and of
        the gear; the nodes' speed ratios must agree with them (rolling without slip).
    stiffness, stiffness_amplitude : float
        Mean mesh stiffness and the amplitude of its first harmonic, N/m.
    error_mean, error_amplitude : float
        Static transmission error: mean and first-harmonic amplitude, m.
    backlash : float
        Total backlash 2b, m.
    damping_ratio : float
        Mesh damping c = 2 zeta sqrt(k m_e) (eq. 21) with ``equivalent_mass`` m_e (kg).
    lever : float
        Pinion angle -> line-of-action displacement, m/rad (eps3 R_p for a hypoid pair).
    phase : float
        Phase of the stiffness and error harmonics, rad.
    """

    name: str
    pinion: str
    gear: str
    pinion_teeth: int
    gear_teeth: int
    stiffness: float
    stiffness_amplitude: float
    error_mean: float
    error_amplitude: float
    backlash: float
    damping_ratio: float
    equivalent_mass: float
    lever: float
    phase: float = 0.0

    @property
    def damping(self) -> float:
        """Mesh damping, N s/m (eq. 21)."""
        return 2 * self.damping_ratio * math.sqrt(self.stiffness * self.equivalent_mass)


@dataclass(frozen=True)
class Spring:
    """A bearing (or any support) of a body: stiffness ``k`` (N/m) and damping ``c``
    (N s/m) on the deflection ``sum(coefficient * dof)`` (m), e.g. ``{y = 1, rz = -0.1}``
    for a radial bearing 0.1 m behind the body's reference point."""

    k: float
    c: float
    deflection: dict[str, float]


@dataclass(frozen=True)
class Body:
    """A gear body's translations (x, y, z; ``mass`` in kg) and rocking (rx, ry, rz;
    ``rocking_inertia`` in kg m^2), held by springs and moved by its mesh: the mesh's
    relative displacement gains ``sum(mesh_coefficients[dof] * dof)`` (paper eq. 22,
    m/m and m/rad; a gear's coefficients carry the opposite sign of its pinion's)."""

    name: str
    mesh: str
    mass: float
    rocking_inertia: dict[str, float]
    mesh_coefficients: dict[str, float]
    springs: tuple[Spring, ...]

    @property
    def dofs(self) -> list[str]:
        """Its coordinates: the translations, then the rocking axes it has."""
        return ["x", "y", "z"] + [a for a in ("rx", "ry", "rz") if a in self.rocking_inertia]

    def dof_mass(self, dof: str) -> float:
        return self.mass if dof in ("x", "y", "z") else self.rocking_inertia[dof]


@dataclass(frozen=True)
class Excitation:
    """The input torque T = T_m + T_a cos(order * phi_input + phase) on ``node`` (physical
    N m); ``order`` counts per revolution of that node."""

    node: str
    torque_mean: float
    torque_amplitude: float
    order: float = 2.0
    phase: float = 0.0


@dataclass(frozen=True)
class Load:
    """A load torque on ``node`` (physical N m, opposing the motion): the given value, or
    with ``share`` its part of the torque that balances the mean input."""

    node: str
    torque: float | None = None
    share: float | None = None


@dataclass(frozen=True)
class Damping:
    """Damping of the linear part: ``"shafts"`` (each shaft's c), ``"modal"`` (one
    ``ratio`` in every mode) or ``"rayleigh"`` (C = alpha M + beta K)."""

    model: str = "shafts"
    ratio: float = 0.0
    alpha: float = 0.0
    beta: float = 0.0


@dataclass(frozen=True)
class Driveline:
    """A validated driveline description (see the module documentation).

    ``gears`` are the rigid gear stages (paper eqs. 4-8, the mesh taken as rigid) between
    inertias, read from ``[[gear]]`` tables as a bench's shaft layout is
    (:mod:`torsionlab.acquisition.shaftlayout`); their ``teeth`` and ``u_joints`` labels
    are kept but the model's lines come from its meshes and U-joints.
    """

    name: str
    inertias: tuple[Inertia, ...]
    shafts: tuple[Shaft, ...] = ()
    u_joints: tuple[UJoint, ...] = ()
    gears: tuple[GearStage, ...] = ()
    meshes: tuple[Mesh, ...] = ()
    bodies: tuple[Body, ...] = ()
    excitation: Excitation | None = None
    loads: tuple[Load, ...] = ()
    damping: Damping = field(default_factory=Damping)
    rigid_above: float = RIGID_ABOVE
    input_node: str = ""
    frame: str = ""
    assumptions: tuple[str, ...] = ()
    source: str = ""

    def node(self, name: str) -> Inertia:
        """The inertia called ``name``."""
        for inertia in self.inertias:
            if inertia.name == name:
                return inertia
        raise KeyError(name)

    @property
    def input_speed_ratio(self) -> float:
        """Physical speed of the input node / frame speed."""
        return self.node(self.input_node).speed_ratio if self.input_node else 1.0

    @property
    def station_ratios(self) -> dict[str, float]:
        """Physical speed of each station's node divided by the input node's: the
        station ratios of a bench's shaft layout (``ShaftLayout.station_ratios``)."""
        return {
            n.station: n.speed_ratio / self.input_speed_ratio for n in self.inertias if n.station
        }


_TOP = {
    "model", "inertia", "shaft", "u_joint", "gear", "mesh", "body", "excitation", "load",
    "damping",
}  # fmt: skip
_BODY = {"name", "mesh", "mass", "rocking_inertia", "mesh_coefficients", "spring", "note"}
_SPRING = {"k", "c", "damping_ratio", "deflection", "note"}
_DOFS = ("x", "y", "z", "rx", "ry", "rz")
_STATION = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.\-]*$")
_MODEL = {"name", "frame", "input", "rigid_above", "values", "assumptions"}
_INERTIA = {"name", "inertia", "mass", "speed_ratio", "station", "note"}
_SHAFT = {
    "name", "between", "k", "shear_modulus", "outer_diameter", "inner_diameter", "length",
    "c", "damping_ratio", "note",
}  # fmt: skip
_UJOINT = {"name", "input", "output", "angle_deg", "phase_deg", "note"}
_MESH = {
    "name", "pinion", "gear", "pinion_teeth", "gear_teeth", "stiffness", "stiffness_amplitude",
    "error_mean", "error_amplitude", "backlash", "damping_ratio", "equivalent_mass",
    "lever", "pressure_angle_deg", "spiral_angle_deg", "pitch_cone_deg", "pinion_radius",
    "pinion_mass", "gear_mass", "phase_deg", "note",
}  # fmt: skip
_EXCITATION = {"node", "torque_mean", "torque_amplitude", "order", "phase_deg", "note"}
_LOAD = {"node", "torque", "share", "note"}
_DAMPING = {"model", "ratio", "alpha", "beta", "note"}


def _value(
    check: TableChecker, table: dict[str, Any], key: str, where: str, kind: str
) -> float | None:
    """The number ``key`` of ``table`` within ``LIMITS[kind]``, or None when absent."""
    limit = LIMITS[kind]
    value = check.number(table, key, where, positive=limit.low > 0)
    return None if value is None else limit.check(check, f"{where}.{key}", value)


def _number(check: TableChecker, table: dict[str, Any], key: str, where: str, kind: str) -> float:
    """The required number ``key`` of ``table`` within ``LIMITS[kind]``."""
    value = _value(check, table, key, where, kind)
    if value is None:
        raise check.fail(f"{where}.{key}", "is required")
    return value


def _speed_ratios(
    document: dict[str, Any],
    inertias: dict[str, Inertia],
    gears: tuple[GearStage, ...],
    model: dict[str, Any],
    check: TableChecker,
) -> dict[str, float]:
    """Every node's speed ratio: the given ones, the others from the links (shafts and
    U-joints keep the speed, gear stages and meshes divide it); 1 for the first node of a
    chain with none given (the input node's chain starts from the input)."""
    links: list[Link] = []
    rigid = model.get("rigid_above", RIGID_ABOVE)
    for i, table in enumerate(document.get("shaft", []) or []):
        pair = table.get("between") if isinstance(table, dict) else None
        stiff = isinstance(table, dict) and isinstance(table.get("k"), int | float)
        if stiff and isinstance(rigid, int | float) and table["k"] >= rigid:
            continue  # a rigid coupling of a referred chain may join two speeds (eq. 7)
        if isinstance(pair, list) and len(pair) == 2 and all(p in inertias for p in pair):
            links.append(Link(pair[0], pair[1], 1.0, f"shaft[{i}]"))
    for i, table in enumerate(document.get("u_joint", []) or []):
        if isinstance(table, dict) and {table.get("input"), table.get("output")} <= set(inertias):
            links.append(Link(table["input"], table["output"], 1.0, f"u_joint[{i}]"))
    links += [stage.link(f"gear[{i}]") for i, stage in enumerate(gears)]
    for i, table in enumerate(document.get("mesh", []) or []):
        if not isinstance(table, dict):
            continue
        zp, zg = table.get("pinion_teeth"), table.get("gear_teeth")
        if (
            {table.get("pinion"), table.get("gear")} <= set(inertias)
            and isinstance(zp, int) and isinstance(zg, int) and zp > 0 and zg > 0
        ):  # fmt: skip
            slip = "the teeth could not roll without slip"
            links.append(Link(table["pinion"], table["gear"], zg / zp, f"mesh[{i}]", slip))
    given = {n: node.speed_ratio for n, node in inertias.items() if node.speed_ratio > 0}
    wanted = model.get("input")
    start: str = wanted if isinstance(wanted, str) and wanted in inertias else next(iter(inertias))
    return propagate_speed_ratios(links, given, [start, *inertias], source=check.where)


def _declared(check: TableChecker, inertias: Mapping[str, Inertia], node: str, where: str) -> str:
    """``node``, if it names a declared inertia (else an error naming the field ``where``)."""
    if node not in inertias:
        raise check.fail(where, f"{node!r} is not a declared [[inertia]]")
    return node


def _nonnegative(
    check: TableChecker, table: dict[str, Any], key: str, where: str, kind: str | None = None
) -> float:
    """The number ``key`` (0 when absent), not negative and, with ``kind``, within
    ``LIMITS[kind]``."""
    value = check.number(table, key, where, positive=False) or 0.0
    if value < 0:
        raise check.fail(f"{where}.{key}", f"must not be negative, got {value}")
    return value if kind is None else LIMITS[kind].check(check, f"{where}.{key}", value)


def _shaft(
    table: dict[str, Any],
    i: int,
    check: TableChecker,
    inertias: dict[str, Inertia],
    *,
    physical: bool = False,
) -> Shaft:
    where = f"shaft[{i}]"
    check.keys(table, _SHAFT, where)
    between = table.get("between")
    if not (
        isinstance(between, list) and len(between) == 2 and all(isinstance(n, str) for n in between)
    ):
        raise check.fail(f"{where}.between", "must be a list of two inertia names")
    for node in between:
        _declared(check, inertias, node, f"{where}.between")
    if between[0] == between[1]:
        raise check.fail(f"{where}.between", "must name two different inertias")
    name = check.string(table, "name", where, f"{between[0]}-{between[1]}")
    where = f"shaft {name!r}"
    geometric = [k for k in ("shear_modulus", "outer_diameter", "length") if k in table]
    if "k" in table and geometric:
        raise check.fail(where, "give k or shear_modulus, outer_diameter, length; not both")
    if "k" in table:
        k = _number(check, table, "k", where, "torsional stiffness")
    elif geometric:
        g = _number(check, table, "shear_modulus", where, "shear modulus")
        outer = _number(check, table, "outer_diameter", where, "length")
        inner = check.number(table, "inner_diameter", where, positive=False) or 0.0
        if not 0 <= inner < outer:
            raise check.fail(
                f"{where}.inner_diameter", f"must be in [0, outer_diameter), got {inner}"
            )
        length = _number(check, table, "length", where, "length")
        k = g * math.pi * (outer**4 - inner**4) / (32 * length)  # eq. (12)
        LIMITS["torsional stiffness"].check(check, f"{where} (k from its geometry)", k)
    else:
        raise check.fail(where, "needs k, or shear_modulus, outer_diameter and length")
    if physical:  # referred to the frame: k r^2 (a shaft turns at one speed)
        k *= inertias[between[0]].speed_ratio ** 2
    if "c" in table and "damping_ratio" in table:
        raise check.fail(where, "give c or damping_ratio, not both")
    if "c" in table:
        c = check.number(table, "c", where, positive=False) or 0.0
        if c < 0:
            raise check.fail(f"{where}.c", f"must not be negative, got {c}")
        if physical:
            c *= inertias[between[0]].speed_ratio ** 2
    else:
        zeta = _nonnegative(check, table, "damping_ratio", where, "damping ratio")
        ja, jb = inertias[between[0]].inertia, inertias[between[1]].inertia
        c = 2 * zeta * math.sqrt(k * ja * jb / (ja + jb))  # eq. (12)
    return Shaft(name, between[0], between[1], k, c)


def _mesh(table: dict[str, Any], i: int, check: TableChecker, inertias: dict[str, Inertia]) -> Mesh:
    where = f"mesh[{i}]"
    check.keys(table, _MESH, where)
    name = check.string(table, "name", where, f"mesh{i}")
    where = f"mesh {name!r}"
    pinion, gear = check.string(table, "pinion", where), check.string(table, "gear", where)
    for key, node in (("pinion", pinion), ("gear", gear)):
        _declared(check, inertias, node, f"{where}.{key}")
    if pinion == gear:
        raise check.fail(where, "pinion and gear must be different inertias")
    teeth, gear_teeth = (check.integer(table, key, where) for key in ("pinion_teeth", "gear_teeth"))
    for key, count in (("pinion_teeth", teeth), ("gear_teeth", gear_teeth)):
        if count is None:
            raise check.fail(f"{where}.{key}", "is required")
        LIMITS["teeth"].check(check, f"{where}.{key}", count)
    assert teeth is not None and gear_teeth is not None
    rp, rg = inertias[pinion].speed_ratio, inertias[gear].speed_ratio
    if abs(rg * gear_teeth / (rp * teeth) - 1) > 1e-6:
        raise check.fail(
            where,
            f"the speed ratios of {pinion!r} ({rp:.6g}) and {gear!r} ({rg:.6g}) disagree with "
            f"{teeth}/{gear_teeth} teeth: the teeth could not roll without slip",
        )
    stiffness = _number(check, table, "stiffness", where, "linear stiffness")
    if "lever" in table:
        lever = _number(check, table, "lever", where, "length")
    else:  # a hypoid or bevel pair: eps3 * R_p (eq. 26), from the tooth geometry
        angles = {}
        for key in ("pressure_angle_deg", "spiral_angle_deg"):
            value = check.number(table, key, where, positive=False)
            if value is None or not 0 <= value < 90:
                raise check.fail(f"{where}.{key}", f"must be in [0, 90) degrees, got {value}")
            angles[key] = math.radians(value)
        alpha, beta = angles["pressure_angle_deg"], angles["spiral_angle_deg"]
        radius = _number(check, table, "pinion_radius", where, "length")
        lever = math.cos(alpha) * math.cos(beta) * radius
    if "equivalent_mass" in table:
        m_e = _number(check, table, "equivalent_mass", where, "mass")
    elif "pinion_mass" in table and "gear_mass" in table:
        mp, mg = (
            _number(check, table, "pinion_mass", where, "mass"),
            _number(check, table, "gear_mass", where, "mass"),
        )
        m_e = mp * mg / (mp + mg)  # eq. (19)
    else:
        m_e = 0.0
    zeta = _nonnegative(check, table, "damping_ratio", where, "damping ratio")
    if zeta > 0 and m_e == 0:
        raise check.fail(
            where, "damping_ratio needs equivalent_mass (or pinion_mass and gear_mass)"
        )
    amplitude = _nonnegative(check, table, "stiffness_amplitude", where)
    if amplitude >= stiffness:
        raise check.fail(
            f"{where}.stiffness_amplitude", f"must be below the mean stiffness {stiffness:g}"
        )
    return Mesh(
        name=name,
        pinion=pinion,
        gear=gear,
        pinion_teeth=teeth,
        gear_teeth=gear_teeth,
        stiffness=stiffness,
        stiffness_amplitude=check.number(table, "stiffness_amplitude", where, positive=False)
        or 0.0,
        error_mean=_value(check, table, "error_mean", where, "tooth displacement") or 0.0,
        error_amplitude=_nonnegative(check, table, "error_amplitude", where, "tooth displacement"),
        backlash=_nonnegative(check, table, "backlash", where, "tooth displacement"),
        damping_ratio=zeta,
        equivalent_mass=m_e,
        lever=lever,
        phase=math.radians(check.number(table, "phase_deg", where, positive=False) or 0.0),
    )


def _numbers(
    check: TableChecker, value: object, where: str, allowed: tuple[str, ...], *, kind: str = ""
) -> dict[str, float]:
    """A table of numbers by dof: within ``LIMITS[kind]``, or any finite numbers."""
    table = check.table(value, where)
    check.keys(table, set(allowed), where)
    numbers = {}
    for key in table:
        number = (
            _number(check, table, key, where, kind)
            if kind
            else check.number(table, key, where, positive=False)
        )
        assert number is not None
        numbers[key] = number
    return numbers


def _body(table: dict[str, Any], i: int, check: TableChecker, meshes: tuple[Mesh, ...]) -> Body:
    where = f"body[{i}]"
    check.keys(table, _BODY, where)
    name = check.string(table, "name", where)
    where = f"body {name!r}"
    mesh = check.string(table, "mesh", where)
    if mesh not in {m.name for m in meshes}:
        raise check.fail(f"{where}.mesh", f"{mesh!r} is not a declared [[mesh]]")
    rocking = _numbers(
        check,
        table.get("rocking_inertia", {}),
        f"{where}.rocking_inertia",
        _DOFS[3:],
        kind="inertia",
    )
    body_dofs = ("x", "y", "z", *rocking)
    coefficients = _numbers(
        check, table.get("mesh_coefficients", {}), f"{where}.mesh_coefficients", body_dofs
    )
    mass = _number(check, table, "mass", where, "mass")
    raw = table.get("spring", [])
    if not isinstance(raw, list) or not raw:
        raise check.fail(f"{where}.spring", "needs at least one [[body.spring]] (its bearings)")
    springs = []
    for j, spring_table in enumerate(raw):
        at = f"{where}.spring[{j}]"
        spring = check.table(spring_table, at)
        check.keys(spring, _SPRING, at)
        k = _number(check, spring, "k", at, "linear stiffness")
        deflection = _numbers(check, spring.get("deflection", {}), f"{at}.deflection", body_dofs)
        if not deflection:
            raise check.fail(f"{at}.deflection", "must name at least one of the body's dofs")
        if "c" in spring:
            c = _nonnegative(check, spring, "c", at)
        else:  # eq. (21)'s form: c = 2 zeta sqrt(k m) with the body's mass
            zeta = _nonnegative(check, spring, "damping_ratio", at, "damping ratio")
            c = 2 * zeta * math.sqrt(k * mass)
        springs.append(Spring(k, c, deflection))
    held = {dof for spring in springs for dof in spring.deflection}
    free = [dof for dof in body_dofs if dof not in held]
    if free:
        raise check.fail(f"{where}.spring", f"no spring holds its {', '.join(free)}")
    return Body(name, mesh, mass, rocking, coefficients, tuple(springs))


def _tables(document: dict[str, Any], key: str, check: TableChecker) -> list[dict[str, Any]]:
    """The ``[[key]]`` array of tables."""
    raw = document.get(key, [])
    if not isinstance(raw, list):
        raise check.fail(key, f"must be an array of tables ([[{key}]])")
    return [check.table(t, f"{key}[{i}]") for i, t in enumerate(raw)]


def _inertias(tables: list[dict[str, Any]], check: TableChecker) -> dict[str, Inertia]:
    """The ``[[inertia]]`` nodes by name; a speed ratio not given is 0 (from the links)."""
    inertias: dict[str, Inertia] = {}
    for i, table in enumerate(tables):
        where = f"inertia[{i}]"
        check.keys(table, _INERTIA, where)
        node = check.string(table, "name", where)
        if node in inertias:
            raise check.fail(f"inertia {node!r}", "is declared twice")
        where = f"inertia {node!r}"
        station = check.string(table, "station", where, "")
        if station and not _STATION.match(station):
            raise check.fail(f"{where}.station", "must be letters, digits, '_', '-' or '.'")
        if station and any(n.station == station for n in inertias.values()):
            raise check.fail(f"{where}.station", f"{station!r} is already another inertia's")
        inertias[node] = Inertia(
            name=node,
            inertia=_number(check, table, "inertia", where, "inertia"),
            mass=_value(check, table, "mass", where, "mass"),
            speed_ratio=_value(check, table, "speed_ratio", where, "speed ratio") or 0.0,
            station=station,
        )
    if not inertias:
        raise check.fail("inertia", "at least one [[inertia]] is required")
    return inertias


def _gears(
    document: dict[str, Any], check: TableChecker, inertias: Mapping[str, Inertia]
) -> tuple[GearStage, ...]:
    """The ``[[gear]]`` stages (the shaft layout's tables) between declared inertias."""
    stages = gear_stages(document.get("gear", []), source=check.where)
    for i, stage in enumerate(stages):
        _declared(check, inertias, stage.input, f"gear[{i}].input")
        _declared(check, inertias, stage.output, f"gear[{i}].output")
    return stages


def _referred(
    inertias: dict[str, Inertia], ratios: Mapping[str, float], *, physical: bool
) -> dict[str, Inertia]:
    """The inertias with their speed ratios, physical values referred to the frame (J r^2)."""
    return {
        name: replace(
            node,
            speed_ratio=ratios[name],
            inertia=node.inertia * ratios[name] ** 2 if physical else node.inertia,
        )
        for name, node in inertias.items()
    }


def _u_joint(
    table: dict[str, Any], i: int, check: TableChecker, inertias: Mapping[str, Inertia]
) -> UJoint:
    where = f"u_joint[{i}]"
    check.keys(table, _UJOINT, where)
    joint = UJoint(
        name=check.string(table, "name", where, f"u_joint{i}"),
        input=_declared(check, inertias, check.string(table, "input", where), f"{where}.input"),
        output=_declared(check, inertias, check.string(table, "output", where), f"{where}.output"),
        angle=math.radians(check.number(table, "angle_deg", where, positive=False) or 0.0),
        phase=math.radians(check.number(table, "phase_deg", where, positive=False) or 0.0),
    )
    if joint.input == joint.output:
        raise check.fail(where, "input and output must be different inertias")
    if not 0 <= joint.angle < math.radians(45):
        raise check.fail(f"{where}.angle_deg", "must be in [0, 45) degrees")
    return joint


def _excitation(
    document: dict[str, Any], check: TableChecker, inertias: Mapping[str, Inertia]
) -> Excitation | None:
    """The ``[excitation]`` table, if there is one."""
    if "excitation" not in document:
        return None
    where = "excitation"
    table = check.table(document[where], where)
    check.keys(table, _EXCITATION, where)
    return Excitation(
        node=_declared(check, inertias, check.string(table, "node", where), f"{where}.node"),
        torque_mean=_value(check, table, "torque_mean", where, "torque") or 0.0,
        torque_amplitude=_value(check, table, "torque_amplitude", where, "torque") or 0.0,
        order=_value(check, table, "order", where, "order") or 2.0,
        phase=math.radians(check.number(table, "phase_deg", where, positive=False) or 0.0),
    )


def _load(
    table: dict[str, Any], i: int, check: TableChecker, inertias: Mapping[str, Inertia]
) -> Load:
    where = f"load[{i}]"
    check.keys(table, _LOAD, where)
    node = _declared(check, inertias, check.string(table, "node", where), f"{where}.node")
    if ("torque" in table) == ("share" in table):
        raise check.fail(where, "give torque or share (of the balancing torque), one of them")
    return Load(
        node=node,
        torque=_value(check, table, "torque", where, "torque"),
        share=_positive_share(check, table, where),
    )


def _positive_share(check: TableChecker, table: dict[str, Any], where: str) -> float | None:
    share = check.number(table, "share", where)  # positive
    return None if share is None else LIMITS["share"].check(check, f"{where}.share", share)


def _damping(document: dict[str, Any], check: TableChecker) -> Damping:
    """The ``[damping]`` table (default: each shaft's own damping)."""
    if "damping" not in document:
        return Damping()
    table = check.table(document["damping"], "damping")
    check.keys(table, _DAMPING, "damping")
    kind = check.string(table, "model", "damping", "shafts")
    if kind not in ("shafts", "modal", "rayleigh"):
        raise check.fail("damping.model", f"must be shafts, modal or rayleigh, got {kind!r}")
    return Damping(
        model=kind,
        ratio=_nonnegative(check, table, "ratio", "damping", "damping ratio"),
        alpha=_nonnegative(check, table, "alpha", "damping"),
        beta=_nonnegative(check, table, "beta", "damping"),
    )


def _check_balance(
    excitation: Excitation | None,
    loads: tuple[Load, ...],
    inertias: Mapping[str, Inertia],
    check: TableChecker,
) -> None:
    """The loads must hold the mean input torque (referred to the frame)."""
    if excitation is None or excitation.torque_mean == 0:
        return
    ratio = {n.name: n.speed_ratio for n in inertias.values()}
    driving = ratio[excitation.node] * excitation.torque_mean  # frame torque
    held = sum(
        ratio[load.node] * (load.torque if load.torque is not None else 0.0) for load in loads
    ) + driving * sum(load.share or 0.0 for load in loads)
    if abs(held - driving) > 1e-6 * abs(driving):
        raise check.fail(
            "load",
            f"the loads hold {held:.6g} N m (referred) of the mean input torque's "
            f"{driving:.6g}: the driveline would run away; balance them (shares summing "
            "to 1, or torques)",
        )


def parse_driveline(
    text: str, *, path: str | os.PathLike[str] | None = None, name: str = ""
) -> Driveline:
    """Validate the text of a driveline description (see the module documentation).

    Raises
    ------
    ConfigError
        On any invalid content, naming the file and the field.
    """
    where = str(path) if path is not None else "<model>"
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", where=where) from None
    return _driveline_from_document(document, path=path, name=name)


def _driveline_from_document(
    document: dict[str, Any], *, path: str | os.PathLike[str] | None = None, name: str = ""
) -> Driveline:
    """Validate a parsed description (the tables of its TOML document): what
    :func:`parse_driveline` does after reading the text (a parameter study's variants are
    documents with values set)."""
    check = TableChecker(str(path) if path is not None else "<model>")
    check.keys(document, _TOP, "top level")
    model = check.table(document.get("model", {}), "model")
    check.keys(model, _MODEL, "model")
    inertias = _inertias(_tables(document, "inertia", check), check)
    gears = _gears(document, check, inertias)
    ratios = _speed_ratios(document, inertias, gears, model, check)
    values = check.string(model, "values", "model", "referred")
    if values not in ("referred", "physical"):
        raise check.fail("model.values", f"must be referred or physical, got {values!r}")
    physical = values == "physical"
    inertias = _referred(inertias, ratios, physical=physical)
    shafts = tuple(
        _shaft(t, i, check, inertias, physical=physical)
        for i, t in enumerate(_tables(document, "shaft", check))
    )
    u_joints = tuple(
        _u_joint(t, i, check, inertias) for i, t in enumerate(_tables(document, "u_joint", check))
    )
    meshes = tuple(
        _mesh(t, i, check, inertias) for i, t in enumerate(_tables(document, "mesh", check))
    )
    bodies = tuple(
        _body(t, i, check, meshes) for i, t in enumerate(_tables(document, "body", check))
    )
    if len({b.name for b in bodies}) < len(bodies):
        raise check.fail("body", "two bodies have one name")
    excitation = _excitation(document, check, inertias)
    loads = tuple(
        _load(t, i, check, inertias) for i, t in enumerate(_tables(document, "load", check))
    )
    damping = _damping(document, check)
    _check_balance(excitation, loads, inertias, check)
    input_node = check.string(model, "input", "model", "")
    if input_node:
        _declared(check, inertias, input_node, "model.input")
    else:
        input_node = excitation.node if excitation else next(iter(inertias))
    assumptions = model.get("assumptions", [])
    if not isinstance(assumptions, list) or not all(isinstance(a, str) for a in assumptions):
        raise check.fail("model.assumptions", "must be a list of strings")
    driveline = Driveline(
        name=check.string(model, "name", "model", name or (Path(path).stem if path else "model")),
        inertias=tuple(inertias.values()),
        shafts=shafts,
        u_joints=u_joints,
        gears=gears,
        meshes=meshes,
        bodies=bodies,
        excitation=excitation,
        loads=loads,
        damping=damping,
        rigid_above=_value(check, model, "rigid_above", "model", "torsional stiffness")
        or RIGID_ABOVE,
        input_node=input_node,
        frame=check.string(model, "frame", "model", ""),
        assumptions=tuple(assumptions),
        source=str(path) if path is not None else "",
    )
    _check_connected(driveline, check)
    return driveline


def _check_connected(driveline: Driveline, check: TableChecker) -> None:
    """Every inertia must be joined to the input node through shafts, U-joints, gear stages
    or meshes: a node connected to nothing (or a second, separate chain) is refused."""
    neighbours: dict[str, set[str]] = {n.name: set() for n in driveline.inertias}
    pairs = [(s.a, s.b) for s in driveline.shafts]
    pairs += [(j.input, j.output) for j in driveline.u_joints]
    pairs += [(g.input, g.output) for g in driveline.gears]
    pairs += [(m.pinion, m.gear) for m in driveline.meshes]
    for a, b in pairs:
        neighbours[a].add(b)
        neighbours[b].add(a)
    reached, frontier = {driveline.input_node}, [driveline.input_node]
    while frontier:
        for other in neighbours[frontier.pop()] - reached:
            reached.add(other)
            frontier.append(other)
    for node in neighbours:
        if node in reached:
            continue
        if not neighbours[node]:
            raise check.fail(
                f"inertia {node!r}", "is connected to nothing (no shaft, U-joint, gear or mesh)"
            )
        raise check.fail(
            f"inertia {node!r}",
            f"is not connected to the input {driveline.input_node!r}: the description holds "
            "two separate drivelines",
        )


def load_driveline(model: str | os.PathLike[str]) -> Driveline:
    """A built-in description by name (``"paper-2020"``) or a description file.

    Raises
    ------
    ConfigError
        If the file does not exist, is not a regular file (a folder, a FIFO: never waited
        on), is larger than 16 MiB, is not UTF-8 text, or is invalid.
    """
    name = os.fspath(model)
    path = BUILT_IN.get(name, Path(name))
    if not os.path.lexists(path):
        known = ", ".join(BUILT_IN)
        raise ConfigError(f"no such model file or built-in model (built-in: {known})", where=name)
    return parse_driveline(read_text_file(path, what="model description"), path=path)
