"""Parameter studies of a driveline model: the ``STUDY.toml`` format, its plan and one point.

A study varies values of a base model description (docs/model.md) and sweeps every variant
through the same stepped speed sweep (:func:`~torsionlab.model.simulate.stepped_sweep`).
``docs/study.md`` documents the format::

    [study]
    title = "Torque fluctuation 25-200 N m"
    model = "paper-2020"                 # a built-in name, or a path relative to this file
    [sweep]
    rpm = "1000:3500:10"                 # START:STOP:STEP, rpm
    [sampling]
    method = "grid"                      # grid | list | random (with samples, seed)
    [[parameter]]
    name = "td2"
    target = "excitation.torque_amplitude"
    values = [25, 50, 75, 100]

A *target* addresses a value of the description: ``table.key`` for a single table
(``excitation.torque_amplitude``), ``table[name].key`` for one of an array of tables by its
name (``shaft[k11].k``, ``u_joint["U-joint 1"].angle_deg``). A *variant* is the base
description's TOML document with the point's values set, validated by the ordinary parser,
so every limit of the description applies. :func:`load_study_spec` checks everything before
anything is computed: the targets, the sampling, the speed grid and every planned point.

:func:`plan` gives the points (one row each, one column per parameter, the values as
varied); :func:`evaluate_point` is the work of one point (what a study's task runs): the
variant's modes and its RMS curves per station with their resonance peaks, a
:class:`PointResult` of a few kB.

Examples
--------
>>> spec = parse_study_spec('''
... [study]
... title = "torque"
... model = "paper-2020"
... [sweep]
... rpm = "1500:1600:50"
... [[parameter]]
... name = "td2"
... target = "excitation.torque_amplitude"
... values = [50, 100]
... ''')
>>> plan(spec)["td2"].tolist(), spec.units, spec.rpm.tolist()
([50.0, 100.0], {'td2': 'N m'}, [1500.0, 1550.0, 1600.0])
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import time
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from torsionlab.acquisition.benchconfig import read_text_file
from torsionlab.acquisition.kinematics import MAX_RPM
from torsionlab.errors import ConfigError, ProcessingError, TorsionlabError
from torsionlab.model.description import BUILT_IN, Driveline, _driveline_from_document
from torsionlab.model.modal import modes
from torsionlab.model.output import sweep_resonances
from torsionlab.model.simulate import MAX_SWEEP_POINTS, stepped_sweep
from torsionlab.processing.rpmbins import bin_width

__all__ = [
    "DISTRIBUTIONS",
    "MAX_POINTS",
    "METHODS",
    "QUANTITIES",
    "RIGID_BODY_HZ",
    "Parameter",
    "PointResult",
    "StudySpec",
    "evaluate_point",
    "load_study_spec",
    "natural_frequencies",
    "parse_study_spec",
    "plan",
    "variant",
]

#: Most points a study may plan.
MAX_POINTS = 100_000
#: How the points are drawn.
METHODS = ("grid", "list", "random")
#: The distributions of random sampling and their arguments, in order.
DISTRIBUTIONS = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "lognormal": ("median", "sigma"),
    "triangular": ("low", "mode", "high"),
}
#: Natural frequencies below this are rigid-body rotations (a driveline free at both ends),
#: Hz: a study keeps the elastic modes only.
RIGID_BODY_HZ = 1e-6
#: The station quantities a study keeps (RMS curves per station and rpm) and their units.
QUANTITIES = {"angle": "rad", "angular_velocity": "rad/s", "angular_acceleration": "rad/s^2"}
#: Column names of the sensitivity table that a parameter may not take.
RESERVED_NAMES = ("point", "what", "kind", "station", "f_hz")

_TOP = {"study", "sweep", "sampling", "parameter"}
_STUDY = {"title", "model", "note"}
_SWEEP = {"rpm", "note"}
_SAMPLING = {"method", "samples", "seed", "note"}
_PARAMETER = {
    "name", "target", "values", "start", "stop", "num", "relative", "distribution", "note",
    *{arg for args in DISTRIBUTIONS.values() for arg in args},
}  # fmt: skip
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]*$")
_TARGET = re.compile(r'^([a-z_]+)(?:\[(?:"([^"]+)"|([^\]"]+))\])?\.([a-z_]+)$')
#: The unit of each value a target may address, by table and key (the description's kinds).
_UNITS = {
    "model": {"rigid_above": "N m/rad"},
    "inertia": {"inertia": "kg m^2", "mass": "kg", "speed_ratio": ""},
    "shaft": {
        "k": "N m/rad", "c": "N m s/rad", "shear_modulus": "Pa", "outer_diameter": "m",
        "inner_diameter": "m", "length": "m", "damping_ratio": "",
    },
    "u_joint": {"angle_deg": "deg", "phase_deg": "deg"},
    "mesh": {
        "pinion_teeth": "teeth", "gear_teeth": "teeth", "stiffness": "N/m",
        "stiffness_amplitude": "N/m", "error_mean": "m", "error_amplitude": "m",
        "backlash": "m", "damping_ratio": "", "equivalent_mass": "kg", "lever": "m",
        "pressure_angle_deg": "deg", "spiral_angle_deg": "deg", "pitch_cone_deg": "deg",
        "pinion_radius": "m", "pinion_mass": "kg", "gear_mass": "kg", "phase_deg": "deg",
    },
    "body": {"mass": "kg"},
    "excitation": {
        "torque_mean": "N m", "torque_amplitude": "N m", "order": "per revolution",
        "phase_deg": "deg",
    },
    "load": {"torque": "N m", "share": ""},
    "damping": {"ratio": "", "alpha": "1/s", "beta": "s"},
}  # fmt: skip


@dataclass(frozen=True)
class Parameter:
    """One varied quantity of a study.

    Attributes
    ----------
    name : str
        Its label (a column of the plan).
    targets : tuple of str
        The description values it sets, all to the same value (or factor).
    relative : bool
        The values are factors of each target's base value.
    values : tuple of float
        Grid and list sampling: its values.
    distribution : str
        Random sampling: one of :data:`DISTRIBUTIONS`.
    arguments : tuple of float
        The distribution's arguments, in the order of :data:`DISTRIBUTIONS`.
    unit : str
        Unit of its values ("" for factors).
    """

    name: str
    targets: tuple[str, ...]
    relative: bool = False
    values: tuple[float, ...] = ()
    distribution: str = ""
    arguments: tuple[float, ...] = ()
    unit: str = ""


@dataclass(frozen=True)
class StudySpec:
    """A validated study (see the module documentation).

    Attributes
    ----------
    title : str
    model : str
        The ``model`` as written (a built-in name or a path).
    model_name : str
        The base driveline's name.
    model_source : str
        Where the base description was read from (its path).
    model_text : str
        The base description's text.
    rpm_grid : tuple of float
        START, STOP, STEP of the sweep, rpm.
    method : str
        ``grid``, ``list`` or ``random``.
    samples : int
        Random sampling: the number of points.
    seed : int
        Random sampling: the seed of its generator.
    parameters : tuple of Parameter
    text : str
        The study file's text.
    source : str
        The study file's path ("" for a text).
    """

    title: str
    model: str
    model_name: str
    model_source: str
    model_text: str
    rpm_grid: tuple[float, float, float]
    method: str
    parameters: tuple[Parameter, ...]
    text: str
    source: str = ""
    samples: int = 0
    seed: int = 0
    _document: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def rpm(self) -> np.ndarray:
        """The sweep's speeds, rpm (STOP included when the steps reach it)."""
        start, stop, step = self.rpm_grid
        return np.arange(start, stop + step / 2, step)

    @property
    def units(self) -> dict[str, str]:
        """Unit of each parameter's values, by name."""
        return {p.name: p.unit for p in self.parameters}

    @property
    def points(self) -> int:
        """Number of planned points."""
        if self.method == "random":
            return self.samples
        counts = [len(p.values) for p in self.parameters]
        return math.prod(counts) if self.method == "grid" else counts[0]

    @property
    def task_text(self) -> str:
        """What a task needs to evaluate any point (JSON): the base description's text, the
        sweep and the parameters' targets; no planned values."""
        return json.dumps(
            {
                "model_text": self.model_text,
                "model_source": self.model_source,
                "rpm_grid": list(self.rpm_grid),
                "parameters": [
                    {"name": p.name, "targets": list(p.targets), "relative": p.relative}
                    for p in self.parameters
                ],
            },
            sort_keys=True,
        )

    @property
    def sha256(self) -> str:
        """SHA-256 of the study's content (its parsed tables, canonical JSON, and the base
        description's text): what a resumed study must match."""
        content = json.dumps(self._document, sort_keys=True) + "\n" + self.model_text
        return hashlib.sha256(content.encode("utf-8")).hexdigest()

    @property
    def base_document(self) -> dict[str, Any]:
        """A copy of the base description's TOML document."""
        return copy.deepcopy(tomllib.loads(self.model_text))


def spec_sha256(spec: StudySpec) -> str:
    """The study's :attr:`StudySpec.sha256`."""
    return spec.sha256


@dataclass(frozen=True)
class PointResult:
    """What one point of a study gives (a few kB).

    Attributes
    ----------
    stations : list of str
    rpm : numpy.ndarray
        The sweep's speeds, rpm.
    rms : dict of str to numpy.ndarray
        Per quantity of :data:`QUANTITIES`, the (stations, rpm) RMS curves.
    natural_frequencies : numpy.ndarray
        The variant's natural frequencies, Hz, lowest first (0 for a free rotation).
    peaks : pandas.DataFrame
        One row per resonance peak: station, quantity, rpm, frequency_hz, amplitude,
        at_edge.
    wall_s : float
        Wall time of the point, s.
    """

    stations: list[str]
    rpm: np.ndarray
    rms: dict[str, np.ndarray]
    natural_frequencies: np.ndarray
    peaks: pd.DataFrame
    wall_s: float = 0.0


# -- the study file ---------------------------------------------------------------------


def _fail(where: str, field_name: str, message: str) -> ConfigError:
    return ConfigError(message, where=f"{where}: {field_name}")


def _table(value: object, where: str, name: str, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise _fail(where, name, f"must be a table, got {type(value).__name__}")
    unknown = sorted(set(value) - allowed)
    if unknown:
        raise _fail(
            where, name, f"unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})"
        )
    return value


def _finite(value: object, where: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(where, name, f"must be a finite number, got {value!r}")
    return float(value)


def _count(value: object, where: str, name: str, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
        raise _fail(where, name, f"must be an integer 1 ... {high}, got {value!r}")
    return value


def _rpm_grid(value: object, where: str) -> tuple[float, float, float]:
    """``START:STOP:STEP`` checked as ``simulate --rpm``'s grid."""
    name = "sweep.rpm"
    parts = value.split(":") if isinstance(value, str) else []
    if len(parts) != 3:
        raise _fail(where, name, f"must be START:STOP:STEP in rpm, got {value!r}")
    numbers = []
    for label, part in zip(("START", "STOP", "STEP"), parts, strict=True):
        try:
            number = float(part)
        except ValueError:
            raise _fail(where, name, f"{label} {part.strip()!r} is not a number") from None
        if not 0 < number <= MAX_RPM:
            raise _fail(where, name, f"{label} must be in (0, {MAX_RPM:g}] rpm, got {part!r}")
        numbers.append(number)
    start, stop, step = numbers
    if stop < start:
        raise _fail(where, name, f"STOP {stop:g} is below START {start:g}")
    points = math.floor((stop - start) / step + 0.5) + 1
    if points > MAX_SWEEP_POINTS:
        raise _fail(where, name, f"{points:.3g} speeds, more than {MAX_SWEEP_POINTS}")
    if points > 1:
        try:
            bin_width(step)
        except ProcessingError as exc:
            raise _fail(where, name, f"its step {exc.message}") from None
    return start, stop, step


def _model(table: dict[str, Any], where: str, base: Path) -> tuple[str, str, str]:
    """The ``model`` as written, where it was read from and its text."""
    model = table.get("model")
    if not isinstance(model, str) or not model:
        raise _fail(where, "study.model", f"must be a built-in name or a path, got {model!r}")
    path = BUILT_IN.get(model, base / model)
    if not os.path.lexists(path):
        known = ", ".join(BUILT_IN)
        raise _fail(where, "study.model", f"no such file or built-in model (built-in: {known})")
    return model, str(path), read_text_file(path, what="model description")


def _lookup(document: dict[str, Any], target: str, where: str, at: str) -> tuple[dict, str]:
    """The table of the description a target addresses, and its key."""
    match = _TARGET.match(target) if isinstance(target, str) else None
    if match is None:
        raise _fail(
            where, at, f"target {target!r} must be table.key or table[name].key "
            '(shaft[k11].k, u_joint["U-joint 1"].angle_deg)',
        )  # fmt: skip
    kind, quoted, bare, key = match.groups()
    label = quoted or bare
    if kind not in _UNITS or key not in _UNITS[kind]:
        known = ", ".join(f"{t}.{k}" for t, keys in _UNITS.items() for k in keys)
        raise _fail(where, at, f"target {target!r} is not a value a study can vary ({known})")
    raw = document.get(kind)
    if raw is None:
        raise _fail(where, at, f"target {target!r}: the model has no [{kind}]")
    if isinstance(raw, list):
        if label is None:
            raise _fail(where, at, f"target {target!r}: [[{kind}]] needs a name, {kind}[NAME]")
        named = [t for i, t in enumerate(raw) if _table_name(kind, i, t) == label]
        if not named:
            names = ", ".join(_table_name(kind, i, t) for i, t in enumerate(raw))
            raise _fail(where, at, f"target {target!r}: no {kind} named {label!r} ({names})")
        table = named[0]
    else:
        if label is not None or not isinstance(raw, dict):
            raise _fail(where, at, f"target {target!r}: [{kind}] is one table, {kind}.KEY")
        table = raw
    return table, key


def _table_name(kind: str, i: int, table: object) -> str:
    """The name of an array's table, as the description parser names it."""
    if not isinstance(table, dict):
        return ""
    if "name" in table:
        return str(table["name"])
    between = table.get("between")
    if kind == "shaft" and isinstance(between, list) and len(between) == 2:
        return f"{between[0]}-{between[1]}"
    return f"{kind}{i}"


def _parameter(raw: object, i: int, where: str, method: str, document: dict[str, Any]) -> Parameter:
    at = f"parameter[{i}]"
    table = _table(raw, where, at, _PARAMETER)
    name = table.get("name")
    if not isinstance(name, str) or not _NAME.match(name):
        raise _fail(where, f"{at}.name", f"must be letters, digits, '_', '-' or '.', got {name!r}")
    if name in RESERVED_NAMES:
        raise _fail(where, f"{at}.name", f"{name!r} is reserved ({', '.join(RESERVED_NAMES)})")
    at = f"parameter {name!r}"
    targets = table.get("target")
    targets = [targets] if isinstance(targets, str) else targets
    if not isinstance(targets, list) or not targets or not all(isinstance(t, str) for t in targets):
        raise _fail(where, f"{at}.target", "must be a target or a list of targets")
    if len(set(targets)) < len(targets):
        raise _fail(where, f"{at}.target", "names one target twice")
    relative = table.get("relative", False)
    if not isinstance(relative, bool):
        raise _fail(where, f"{at}.relative", f"must be true or false, got {relative!r}")
    units = set()
    for target in targets:
        found, key = _lookup(document, target, where, f"{at}.target")
        base = found.get(key)
        if relative and (isinstance(base, bool) or not isinstance(base, int | float)):
            raise _fail(
                where, f"{at}.target", f"target {target!r}: relative values need its base "
                f"value in the model, which has {key} = {base!r}",
            )  # fmt: skip
        kind = _TARGET.match(target).group(1)  # type: ignore[union-attr]
        units.add(_UNITS[kind][key])
    if len(units) > 1 and not relative:
        raise _fail(where, f"{at}.target", f"its targets have different units ({sorted(units)})")
    unit = "" if relative else units.pop()
    sampled = {"values", "start", "stop", "num"} & set(table)
    drawn = {"distribution", *(a for args in DISTRIBUTIONS.values() for a in args)} & set(table)
    if method == "random":
        if sampled:
            raise _fail(where, at, f"random sampling draws its values: no {sorted(sampled)[0]}")
        return _random_parameter(table, where, at, name, targets, relative, unit)
    if drawn:
        raise _fail(where, at, f"{sorted(drawn)[0]} is for random sampling, not {method}")
    return Parameter(name, tuple(targets), relative, _values(table, where, at, method), unit=unit)


def _values(table: dict[str, Any], where: str, at: str, method: str) -> tuple[float, ...]:
    """A grid or list parameter's values: ``values``, or ``start``, ``stop``, ``num``."""
    ranged = {"start", "stop", "num"} & set(table)
    if "values" in table:
        if ranged:
            raise _fail(where, at, f"give values or start, stop, num; not both ({min(ranged)})")
        values = table["values"]
        if not isinstance(values, list) or not 1 <= len(values) <= MAX_POINTS:
            raise _fail(where, f"{at}.values", f"must be a list of 1 ... {MAX_POINTS} numbers")
        return tuple(_finite(v, where, f"{at}.values[{k}]") for k, v in enumerate(values))
    if method == "list":
        raise _fail(where, f"{at}.values", "is required for list sampling")
    missing = [key for key in ("start", "stop", "num") if key not in table]
    if missing:
        raise _fail(where, f"{at}.{missing[0]}", "is required (or give values)")
    start = _finite(table["start"], where, f"{at}.start")
    stop = _finite(table["stop"], where, f"{at}.stop")
    num = _count(table["num"], where, f"{at}.num", MAX_POINTS)
    return tuple(float(v) for v in np.linspace(start, stop, num))


def _random_parameter(
    table: dict[str, Any],
    where: str,
    at: str,
    name: str,
    targets: list[str],
    relative: bool,
    unit: str,
) -> Parameter:
    distribution = table.get("distribution")
    if distribution not in DISTRIBUTIONS:
        raise _fail(
            where, f"{at}.distribution",
            f"must be one of {', '.join(DISTRIBUTIONS)}, got {distribution!r}",
        )  # fmt: skip
    names = DISTRIBUTIONS[distribution]
    extra = sorted({a for args in DISTRIBUTIONS.values() for a in args} - set(names) & set(table))
    if extra:
        raise _fail(where, f"{at}.{extra[0]}", f"is not an argument of {distribution}")
    args = []
    for arg in names:
        if arg not in table:
            raise _fail(where, f"{at}.{arg}", f"is required for a {distribution} distribution")
        args.append(_finite(table[arg], where, f"{at}.{arg}"))
    values = dict(zip(names, args, strict=True))
    if distribution in ("uniform", "triangular") and not values["low"] < values["high"]:
        raise _fail(where, f"{at}.high", f"must be above low {values['low']:g}")
    if distribution == "triangular" and not values["low"] <= values["mode"] <= values["high"]:
        raise _fail(where, f"{at}.mode", "must lie within low ... high")
    for arg in ("std", "sigma", "median"):
        if arg in values and not values[arg] > 0:
            raise _fail(where, f"{at}.{arg}", f"must be positive, got {values[arg]:g}")
    return Parameter(
        name, tuple(targets), relative, distribution=distribution, arguments=tuple(args), unit=unit
    )


def parse_study_spec(
    text: str, *, path: str | os.PathLike[str] | None = None, validate: bool = True
) -> StudySpec:
    """Validate the text of a study file (see the module documentation).

    A ``model`` path is relative to the study file's folder (the working folder for a text).
    With ``validate`` every planned point's variant is built and checked (some
    milliseconds per hundred points).

    Raises
    ------
    ConfigError
        On any invalid content, one line naming the file and the field; for a planned
        point refused by the description's checks, the parameter, the point and the target.
    """
    where = str(path) if path is not None else "<study>"
    try:
        document = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", where=where) from None
    _table(document, where, "top level", _TOP)
    study = _table(document.get("study", {}), where, "study", _STUDY)
    title = study.get("title", "")
    if not isinstance(title, str):
        raise _fail(where, "study.title", f"must be a string, got {title!r}")
    base = Path(path).parent if path is not None else Path()
    model, model_source, model_text = _model(study, where, base)
    try:
        model_document = tomllib.loads(model_text)
        base_line = _driveline_from_document(copy.deepcopy(model_document), path=model_source)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", where=model_source) from None
    sweep = _table(document.get("sweep", {}), where, "sweep", _SWEEP)
    if "rpm" not in sweep:
        raise _fail(where, "sweep.rpm", "is required (START:STOP:STEP, rpm)")
    rpm_grid = _rpm_grid(sweep["rpm"], where)
    sampling = _table(document.get("sampling", {}), where, "sampling", _SAMPLING)
    method = sampling.get("method", "grid")
    if method not in METHODS:
        raise _fail(where, "sampling.method", f"must be {', '.join(METHODS)}, got {method!r}")
    samples = seed = 0
    if method == "random":
        for key in ("samples", "seed"):
            if key not in sampling:
                raise _fail(where, f"sampling.{key}", "is required for random sampling")
        samples = _count(sampling["samples"], where, "sampling.samples", MAX_POINTS)
        seed = sampling["seed"]
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise _fail(where, "sampling.seed", f"must be a non-negative integer, got {seed!r}")
    else:
        for key in ("samples", "seed"):
            if key in sampling:
                raise _fail(where, f"sampling.{key}", "is for random sampling only")
    raw = document.get("parameter", [])
    if not isinstance(raw, list) or not raw:
        raise _fail(where, "parameter", "at least one [[parameter]] is required")
    parameters = tuple(_parameter(t, i, where, method, model_document) for i, t in enumerate(raw))
    names = [p.name for p in parameters]
    for name in names:
        if names.count(name) > 1:
            raise _fail(where, f"parameter {name!r}", "is declared twice")
    if method == "list":
        lengths = {len(p.values) for p in parameters}
        if len(lengths) > 1:
            raise _fail(where, "parameter", f"list sampling zips values of one length, got "
                        f"{sorted(lengths)}")  # fmt: skip
    elif method == "grid":
        count = math.prod(len(p.values) for p in parameters)
        if count > MAX_POINTS:
            raise _fail(where, "parameter", f"the grid has {count:,} points, more than "
                        f"{MAX_POINTS:,}")  # fmt: skip
    spec = StudySpec(
        title=title,
        model=model,
        model_name=base_line.name,
        model_source=model_source,
        model_text=model_text,
        rpm_grid=rpm_grid,
        method=method,
        parameters=parameters,
        text=text,
        source=str(path) if path is not None else "",
        samples=samples,
        seed=seed,
        _document=document,
    )
    if validate:
        _validate_points(spec, plan(spec))
    return spec


def load_study_spec(path: str | os.PathLike[str]) -> StudySpec:
    """A study file, validated (:func:`parse_study_spec`).

    Raises
    ------
    ConfigError
        A missing or unreadable file, or invalid content.
    """
    if not os.path.lexists(path):
        raise ConfigError("no such study file", where=os.fspath(path))
    return parse_study_spec(read_text_file(path, what="study file"), path=path)


# -- the plan and its variants ----------------------------------------------------------


def plan(spec: StudySpec) -> pd.DataFrame:
    """The study's points: index ``point`` 0 ... n-1, one column per parameter, its values
    as varied (factors for relative parameters).

    Grid sampling is the cartesian product (the first parameter varies slowest), list
    sampling the values zipped, random sampling draws every parameter's ``samples`` values
    in turn from one :func:`numpy.random.default_rng` of the study's seed (the same plan
    every time).
    """
    names = [p.name for p in spec.parameters]
    if spec.method == "grid":
        rows = np.array(list(itertools.product(*(p.values for p in spec.parameters))))
        columns = {name: rows[:, j] for j, name in enumerate(names)}
    elif spec.method == "list":
        columns = {p.name: np.array(p.values, dtype=float) for p in spec.parameters}
    else:
        rng = np.random.default_rng(spec.seed)
        columns = {p.name: _draw(rng, p, spec.samples) for p in spec.parameters}
    frame = pd.DataFrame(columns, columns=names, dtype=float)
    frame.index.name = "point"
    return frame


def _draw(rng: np.random.Generator, parameter: Parameter, samples: int) -> np.ndarray:
    args = parameter.arguments
    if parameter.distribution == "uniform":
        return rng.uniform(args[0], args[1], samples)
    if parameter.distribution == "normal":
        return rng.normal(args[0], args[1], samples)
    if parameter.distribution == "lognormal":
        return rng.lognormal(math.log(args[0]), args[1], samples)
    return rng.triangular(args[0], args[1], args[2], samples)


def _set(document: dict[str, Any], target: str, value: float, *, relative: bool) -> None:
    table, key = _lookup(document, target, "<model>", target)
    if relative:
        value *= table[key]
    base = table.get(key)
    integral = isinstance(base, int) and not isinstance(base, bool) and float(value).is_integer()
    table[key] = int(value) if integral else float(value)


def _varied(
    document: Mapping[str, Any],
    parameters: Mapping[str, tuple[tuple[str, ...], bool]],
    values: Mapping[str, float],
) -> dict[str, Any]:
    """A copy of the description ``document`` with each parameter's ``values[name]`` set on
    its targets (``parameters[name] = (targets, relative)``)."""
    varied = copy.deepcopy(dict(document))
    for name, (targets, relative) in parameters.items():
        for target in targets:
            _set(varied, target, float(values[name]), relative=relative)
    return varied


def variant(
    model_text: str,
    parameters: Mapping[str, tuple[tuple[str, ...], bool]],
    values: Mapping[str, float],
    *,
    model_source: str = "",
) -> Driveline:
    """The base description ``model_text`` with each parameter's ``values[name]`` set on
    its targets (``parameters[name] = (targets, relative)``), validated by the description's
    parser.

    Raises
    ------
    ConfigError
        The variant is invalid: one line naming the parameter, its value and the target.
    """
    document = _varied(tomllib.loads(model_text), parameters, values)
    try:
        return _driveline_from_document(document, path=model_source or None)
    except ConfigError as exc:
        varied = ", ".join(f"{name} = {float(values[name]):g}" for name in parameters)
        raise ConfigError(f"{varied}: {exc.message}", where=exc.where) from None


def _targets(spec: StudySpec) -> dict[str, tuple[tuple[str, ...], bool]]:
    return {p.name: (p.targets, p.relative) for p in spec.parameters}


def _validate_points(spec: StudySpec, points: pd.DataFrame) -> None:
    """Every planned point's variant, built and checked."""
    parameters = _targets(spec)
    base = tomllib.loads(spec.model_text)
    for point, row in zip(points.index, points.itertuples(index=False), strict=True):
        values = dict(zip(points.columns, row, strict=True))
        try:
            _driveline_from_document(_varied(base, parameters, values), path=spec.model_source)
        except ConfigError as exc:
            culprit = _culprit(spec, values, exc)
            raise ConfigError(
                f"point {point}: parameter {culprit} makes the model invalid: {exc}",
                where=spec.source or "<study>",
            ) from None


def _culprit(spec: StudySpec, values: Mapping[str, float], exc: ConfigError) -> str:
    """``'name' = value (target)``: the parameter whose target the error names (else all)."""
    where = exc.where or ""
    for p in spec.parameters:
        for target in p.targets:
            table, _, key = target.rpartition(".")
            label = _TARGET.match(target).group(2, 3)  # type: ignore[union-attr]
            name = next((x for x in label if x), "")
            if key in where and (not name or name in where or table in where):
                return f"{p.name!r} = {values[p.name]:g} ({target})"
    return ", ".join(f"{p.name!r} = {values[p.name]:g} ({', '.join(p.targets)})"
                     for p in spec.parameters)  # fmt: skip


# -- one point --------------------------------------------------------------------------


def natural_frequencies(driveline: Driveline) -> np.ndarray:
    """The driveline's elastic natural frequencies, Hz, lowest first (rigid-body rotations,
    below :data:`RIGID_BODY_HZ`, left out): a study's modes 1, 2, ..."""
    found = [m.frequency_hz for m in modes(driveline)]
    return np.array([f for f in found if f > RIGID_BODY_HZ], dtype=float)


def evaluate_point(spec: StudySpec | str, values: Mapping[str, float]) -> PointResult:
    """The work of one study point: the variant with ``values`` (parameter name -> value as
    varied), its natural frequencies and its stepped sweep's RMS curves per station of
    :data:`QUANTITIES` with their resonance peaks (found as a results file finds them).

    ``spec`` is the study or its :attr:`StudySpec.task_text` (what a cluster's task gets).
    The sweep runs on one thread (``numba.set_num_threads(1)``): a worker is one core.

    Raises
    ------
    ConfigError, ModelError
        The variant is invalid, or its sweep is refused by the limits of
        :func:`~torsionlab.model.simulate.stepped_sweep`.
    """
    import numba

    start = time.perf_counter()
    task = json.loads(spec.task_text if isinstance(spec, StudySpec) else spec)
    parameters = {p["name"]: (tuple(p["targets"]), p["relative"]) for p in task["parameters"]}
    driveline = variant(task["model_text"], parameters, values, model_source=task["model_source"])
    low, high, step = task["rpm_grid"]
    rpm = np.arange(low, high + step / 2, step)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        sweep = stepped_sweep(driveline, rpm)
    except TorsionlabError as exc:
        varied = ", ".join(f"{name} = {float(values[name]):g}" for name in parameters)
        raise type(exc)(f"{varied}: {exc.message}", where=exc.where) from None
    finally:
        numba.set_num_threads(threads)  # a serial caller's kernels keep every core
    curves = {
        "angle": sweep.rms.T,
        "angular_velocity": sweep.velocity_rms.T,
        "angular_acceleration": sweep.acceleration_rms.T,
    }
    rows = [
        (station, quantity, peak.rpm, peak.frequency_hz, peak.amplitude, peak.at_edge)
        for quantity, values_ in curves.items()
        for station, curve in zip(sweep.stations, values_, strict=True)
        for peak in sweep_resonances(driveline, rpm, curve)
    ]
    peaks = pd.DataFrame(
        rows, columns=["station", "quantity", "rpm", "frequency_hz", "amplitude", "at_edge"]
    )
    frequencies = natural_frequencies(driveline)
    return PointResult(
        stations=list(sweep.stations),
        rpm=rpm,
        rms={q: np.ascontiguousarray(v) for q, v in curves.items()},
        natural_frequencies=frequencies,
        peaks=peaks,
        wall_s=time.perf_counter() - start,
    )


def base_point(spec: StudySpec) -> Driveline:
    """The base description, validated."""
    return _driveline_from_document(spec.base_document, path=spec.model_source)
