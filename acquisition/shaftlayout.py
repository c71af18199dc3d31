"""The shaft layout: stations joined by gear stages, and each station's speed ratio to the input.

One ``[[gear]]`` table is one gear stage: ``input`` and ``output`` name two stations and
``ratio`` is the input station's speed divided by the output station's. The bench
configuration (its stations are shafts of the bench) and the driveline model description
(its stations are inertias) read the table with :func:`gear_stages`, so both accept the same
keys, documented once in ``docs/bench-config.md``.

:func:`propagate_speed_ratios` is the one propagation of speed ratios along links between
stations: gear stages divide the speed by their ratio; the model description adds its shafts
and U-joints (ratio 1) and its meshes (gear teeth / pinion teeth). :class:`ShaftLayout` is a
bench's layout: the stages form a tree from the station ``input``, whose speed ratio is 1.

Errors are :class:`~torsionlab.errors.ConfigError` naming the file and the field.

Examples
--------
A gearbox of ratio 1.35 and a final drive of 4.1 with a 10-tooth pinion:

>>> layout = ShaftLayout.from_stages(
...     [
...         GearStage("input", "transmission_output", 1.35),
...         GearStage("transmission_output", "half_shaft", 4.1, teeth=10),
...     ]
... )
>>> round(layout.station_ratios["half_shaft"], 5)
0.18067
>>> layout.meshes
{'transmission_output': (10, 0.7407407407407407)}
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from torsionlab._tablecheck import TableChecker

__all__ = [
    "GEAR_KEYS",
    "INPUT_STATION",
    "GearStage",
    "Link",
    "ShaftLayout",
    "gear_stages",
    "propagate_speed_ratios",
]

#: The station whose speed is the input speed (speed ratio 1) in a bench's layout.
INPUT_STATION = "input"

#: The keys of a ``[[gear]]`` table (docs/bench-config.md).
GEAR_KEYS: frozenset[str] = frozenset({"input", "output", "ratio", "teeth", "u_joints", "note"})

#: Two speed ratios closer than this (relative) are the same.
_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Link:
    """Two stations whose speeds are tied: the speed of ``b`` is the speed of ``a`` / ``ratio``.

    ``field`` is the table it comes from (named in errors), ``conflict`` what it means when
    the stations' speed ratios contradict it.
    """

    a: str
    b: str
    ratio: float
    field: str
    conflict: str = "the speeds it links disagree"


@dataclass(frozen=True)
class GearStage:
    """One ``[[gear]]`` table: the ``output`` station turns ``1 / ratio`` times as fast as
    the ``input`` station.

    ``teeth`` (of the driving gear, on the input station) and ``u_joints`` (on the output
    station's shaft) label a bench's excitation lines: a mesh line at teeth x the input
    station's speed, a U-joint line at twice the output station's speed.
    """

    input: str
    output: str
    ratio: float
    teeth: int | None = None
    u_joints: int = 0

    def link(self, field: str) -> Link:
        """The stage as a link of the speed-ratio propagation (``field``: its table)."""
        return Link(self.input, self.output, self.ratio, field)


def gear_stages(value: object, *, source: str = "<bench config>") -> tuple[GearStage, ...]:
    """The validated stages of a ``[[gear]]`` array of tables.

    Parameters
    ----------
    value : object
        The document's ``gear`` entry (a list of tables).
    source : str
        The file named in errors.

    Raises
    ------
    ConfigError
        If a table has an unknown key, a missing or mistyped value, a ratio that is not
        positive, or the same station at both ends.

    Examples
    --------
    >>> gear_stages([{"input": "input", "output": "axle", "ratio": 4.1, "teeth": 10}])
    (GearStage(input='input', output='axle', ratio=4.1, teeth=10, u_joints=0),)
    """
    check = TableChecker(source)
    if not isinstance(value, list):
        raise check.fail("gear", "must be an array of tables ([[gear]])")
    stages = []
    for i, raw in enumerate(value):
        where = f"gear[{i}]"
        table = check.table(raw, where)
        check.keys(table, set(GEAR_KEYS), where)
        ratio = check.number(table, "ratio", where)
        if ratio is None:
            raise check.fail(f"{where}.ratio", "is required")
        stage = GearStage(
            input=check.string(table, "input", where),
            output=check.string(table, "output", where),
            ratio=ratio,
            teeth=check.integer(table, "teeth", where),
            u_joints=check.integer(table, "u_joints", where, minimum=0) or 0,
        )
        if stage.input == stage.output:
            raise check.fail(where, "input and output must be different stations")
        stages.append(stage)
    return tuple(stages)


def propagate_speed_ratios(
    links: Sequence[Link],
    given: Mapping[str, float],
    starts: Iterable[str] = (),
    *,
    source: str = "<bench config>",
) -> dict[str, float]:
    """Every station's speed ratio that follows from the given ones through the links.

    Each given station, then each of ``starts`` not reached yet (at ratio 1), starts a walk
    along the links (both ways: ``b``'s ratio is ``a``'s / ratio, ``a``'s is ``b``'s x
    ratio). A station reached with another ratio than it has (relative difference above
    1e-6) is a contradiction. Stations neither given, nor started, nor linked to either have
    no ratio in the result.

    Parameters
    ----------
    links : sequence of Link
    given : mapping of str to float
        Stations whose speed ratios are fixed in advance.
    starts : iterable of str
        Stations that start a chain at ratio 1 when no given station reaches them.
    source : str
        The file named in errors.

    Raises
    ------
    ConfigError
        If two ratios contradict a link, naming the link's table.

    Examples
    --------
    >>> links = [Link("a", "b", 2.0, "gear[0]"), Link("b", "c", 1.0, "shaft[0]")]
    >>> propagate_speed_ratios(links, {"c": 0.25})
    {'c': 0.25, 'b': 0.25, 'a': 0.5}
    """
    check = TableChecker(source)
    ratios = dict(given)

    def walk(seed: str) -> None:
        frontier = [seed]
        while frontier:
            station = frontier.pop()
            for link in links:
                if station == link.a:
                    there, expected = link.b, ratios[station] / link.ratio
                elif station == link.b:
                    there, expected = link.a, ratios[station] * link.ratio
                else:
                    continue
                if there not in ratios:
                    ratios[there] = expected
                    frontier.append(there)
                elif abs(ratios[there] / expected - 1) > _TOLERANCE:
                    raise check.fail(
                        link.field,
                        f"the speed ratios of {link.a!r} ({ratios[link.a]:.6g}) and {link.b!r} "
                        f"({ratios[link.b]:.6g}) do not fit it: {link.conflict}",
                    )

    for seed in given:  # each: a walk stops at the other given stations
        walk(seed)
    for seed in starts:
        if seed not in ratios:
            ratios[seed] = 1.0
            walk(seed)
    return ratios


@dataclass(frozen=True)
class ShaftLayout:
    """The shaft layout of a bench: speed ratios and where the excitation lines come from.

    Attributes
    ----------
    station_ratios : dict of str to float
        Speed of each station's shaft divided by the input shaft's speed.
    meshes : dict of str to (int, float)
        Gear meshes by the station of their driving gear: (its teeth, that shaft's
        speed ratio); the mesh frequency is teeth times that shaft's speed.
    u_joint_shafts : dict of str to float
        Stations whose shaft runs through U-joints (speed ratio): a line at twice
        its speed.
    """

    station_ratios: dict[str, float]
    meshes: dict[str, tuple[int, float]]
    u_joint_shafts: dict[str, float]

    @classmethod
    def from_stages(
        cls, stages: Sequence[GearStage], *, source: str = "<bench config>"
    ) -> ShaftLayout:
        """The layout of gear stages that form a tree from the station ``input``.

        Every station is driven by one stage at most, ``input`` by none, and every stage
        is reached from ``input``.

        Raises
        ------
        ConfigError
            If a station is driven twice (a duplicate or a cycle), or a stage is not
            connected to ``input`` (field ``gear``).
        """
        check = TableChecker(source)
        driven = {INPUT_STATION}
        for stage in stages:
            if stage.output in driven:
                raise check.fail("gear", f"station {stage.output!r} is reached twice")
            driven.add(stage.output)
        links = [stage.link(f"gear[{i}]") for i, stage in enumerate(stages)]
        ratios = propagate_speed_ratios(links, {INPUT_STATION: 1.0}, source=source)
        pending = [stage.input for stage in stages if stage.input not in ratios]
        if pending:
            names = ", ".join(repr(name) for name in pending)
            raise check.fail("gear", f"stations {names} are not connected to {INPUT_STATION!r}")
        return cls(
            station_ratios=ratios,
            meshes={s.input: (s.teeth, ratios[s.input]) for s in stages if s.teeth},
            u_joint_shafts={s.output: ratios[s.output] for s in stages if s.u_joints},
        )
