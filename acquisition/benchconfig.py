"""Bench configuration: one TOML file that declares a run's metadata, shaft layout and sensors.

The same file drives live acquisition (each sensor names the live source it
comes from) and import (each sensor names the channel or column it has in the
replay files), so a bench keeps one file. The format is documented in
``docs/bench-config.md``; examples are in ``examples/``.

Everything is validated when the file is loaded: unknown keys, wrong types,
missing values, unknown sensor kinds, stations absent from the shaft layout
(the ``[[gear]]`` stages, read by :mod:`torsionlab.acquisition.shaftlayout`),
sources that are not declared, a configuration without sensors, values beyond the
documented limits (docs/bench-config.md, "Limits": ``ppr``, ``fs``, ``timebase_hz``...)
and a file or database that is missing, not a regular file, too large or not UTF-8 text
each raise :class:`~torsionlab.errors.ConfigError` naming the file and the field.

Examples
--------
>>> import pathlib, tempfile
>>> path = pathlib.Path(tempfile.mkdtemp()) / "bench.toml"
>>> _ = path.write_text('''
... [run]
... operator = "A. Tester"
... [[gear]]
... input = "input"
... output = "transmission_output"
... ratio = 1.35
... [[sensor]]
... name = "enc_out"
... kind = "encoder"
... station = "transmission_output"
... ppr = 60
... ''')
>>> config = load_bench_config(path)
>>> spec = config.channel_specs()[0]
>>> spec.name, round(spec.speed_ratio, 4)
('enc_out', 0.7407)
"""

from __future__ import annotations

import hashlib
import os
import stat
import tomllib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from torsionlab._tablecheck import TableChecker as _Checker
from torsionlab.acquisition.channels import (
    MAX_BITRATE,
    MAX_FS_HZ,
    MAX_RADIUS_M,
    MAX_TIMEBASE_HZ,
    QUANTITIES,
    SAMPLE_DTYPES,
    CanBus,
    ChannelSpec,
    EncoderChannel,
    RunInfo,
    SampledChannel,
    at_most,
    checked_ppr,
    checked_speed_ratio,
    checked_tag,
)
from torsionlab.acquisition.limits import Limit
from torsionlab.acquisition.shaftlayout import ShaftLayout, gear_stages
from torsionlab.acquisition.trigger import TriggerSpec, trigger_encoder
from torsionlab.errors import ConfigError

__all__ = [
    "MAX_FILE_BYTES",
    "SENSOR_KINDS",
    "BenchConfig",
    "Binding",
    "SensorConfig",
    "SourceConfig",
    "check_limit",
    "load_bench_config",
    "parse_bench_config",
    "parse_shaft_layout",
    "read_file",
    "read_text_file",
]

#: Largest bench configuration, CAN database or model description read, bytes (16 MiB): the
#: largest DBC files of whole vehicles are a few MiB; a file is read whole into memory.
MAX_FILE_BYTES = 16 * 2**20

#: The kinds of sensor a bench configuration may declare.
SENSOR_KINDS: tuple[str, ...] = ("encoder", "tacho", "accelerometer", "analog", "can")

_RUN_KEYS = {"operator", "notes", "title", "tags"}
_SOURCE_KEYS = {"name", "type"}  # plus options of the source type
_BINDING_KEYS = {"source", "channel", "column", "file"}
_COMMON_KEYS = {"name", "kind", "station", "speed_ratio", "live", "replay"}
_SENSOR_KEYS: dict[str, set[str]] = {
    "encoder": _COMMON_KEYS | {"ppr", "missing_teeth", "timebase_hz", "edge"},
    "tacho": _COMMON_KEYS
    | {"ppr", "missing_teeth", "edge", "fs", "unit", "serial"}
    | {"threshold_low", "threshold_high", "min_peak_to_peak"},
    "accelerometer": _COMMON_KEYS
    | {"fs", "unit", "sensitivity", "sensitivity_unit", "serial", "dtype", "radius", "axis"},
    "analog": _COMMON_KEYS
    | {"fs", "unit", "quantity", "sensitivity", "sensitivity_unit", "serial", "dtype"},
    "can": {"name", "kind", "live", "replay", "database", "fd", "bitrate", "data_bitrate"},
}


@dataclass(frozen=True)
class Binding:
    """Where a sensor's data come from.

    ``source`` names a live source (``[[source]]``); ``channel`` is the channel in
    that source or in the replay file (MDF4 channel, TDMS ``group/channel``, CSV
    column name, MATLAB variable, UFF record name; for a CAN log the logger's bus);
    ``column`` the 1-based column of a replay file that addresses channels by
    position (text column, WAV channel, UFF record, column of a MATLAB matrix);
    ``file`` a glob that picks the replay file among the import sources.
    """

    source: str = ""
    channel: str = ""
    file: str = ""
    column: int | None = None


@dataclass(frozen=True)
class SourceConfig:
    """A live source: a registered source type and its options (``[[source]]``)."""

    name: str
    type: str
    options: Mapping[str, Any] = field(default_factory=dict)
    #: The file it was declared in, for errors (``"<bench config>"`` for text).
    origin: str = "<bench config>"

    def where(self, key: str = "") -> str:
        """Where an option is declared, for errors: ``"bench.toml: source 'bench'.rpm_stop"``."""
        return f"{self.origin}: source {self.name!r}" + (f".{key}" if key else "")


@dataclass(frozen=True)
class SensorConfig:
    """One ``[[sensor]]`` entry after validation.

    ``spec`` is what the run file records for it; a tacho is recorded as an
    encoder (its edges detected from the sampled pulse train), with the pulse
    train's sample rate and hysteresis levels kept here (``None``: automatic
    levels, no smaller than ``min_peak_to_peak`` allows).
    """

    name: str
    kind: str
    spec: ChannelSpec
    live: Binding | None = None
    replay: Binding | None = None
    fs: float | None = None
    threshold_low: float | None = None
    threshold_high: float | None = None
    min_peak_to_peak: float = 0.0
    database_path: Path | None = None


@dataclass(frozen=True)
class BenchConfig:
    """A validated bench configuration.

    Attributes
    ----------
    path : Path or None
        The file it came from.
    text : str
        Its text (stored in every run file it produces).
    info : RunInfo
        Operator, notes and tags for the run file.
    title : str
        Name of the bench or run.
    shaft_layout : ShaftLayout
        The ``[[gear]]`` stages: each station's speed ratio to the input shaft, the meshes
        and the U-joints.
    sensors : tuple of SensorConfig
    sources : dict of str to SourceConfig
    trigger : TriggerSpec or None
        The speed trigger of live recordings (``[trigger]``), None without one.
    limits : tuple of Limit
        The limit alarms the live view watches (``[[limit]]``).
    """

    path: Path | None
    text: str
    info: RunInfo
    title: str
    shaft_layout: ShaftLayout
    sensors: tuple[SensorConfig, ...]
    sources: dict[str, SourceConfig]
    trigger: TriggerSpec | None = None
    limits: tuple[Limit, ...] = ()

    def channel_specs(self) -> list[ChannelSpec]:
        """The channel declarations for a run file, in configuration order."""
        return [s.spec for s in self.sensors]

    def annotated(self, *, notes: Iterable[str] = (), tags: Iterable[str] = ()) -> BenchConfig:
        """This configuration with more notes and tags for the runs it makes (what
        ``acquire`` and ``import`` get as ``--note`` and ``--tag``), added to its ``[run]``
        ones (:meth:`~torsionlab.acquisition.channels.RunInfo.annotated`).

        Raises
        ------
        ValueError
            If a tag is not a :func:`~torsionlab.acquisition.channels.checked_tag`.
        """
        return replace(self, info=self.info.annotated(notes=notes, tags=tags))

    def with_trigger(self, trigger: TriggerSpec | None) -> BenchConfig:
        """This configuration with another speed trigger (None: without one), such as
        ``acquire --trigger`` gives (:func:`~torsionlab.acquisition.trigger.trigger_options`).
        """
        return replace(self, trigger=trigger)

    def with_limits(self, limits: Iterable[Limit], *, where: str = "--limit") -> BenchConfig:
        """This configuration with more limit alarms (``acquire --limit``), each checked
        against its sensors (:func:`check_limit`; errors name ``where``)."""
        added = tuple(limits)
        for limit in added:
            check_limit(limit, self.sensors, where=where)
        return replace(self, limits=self.limits + added)

    def sensor(self, name: str) -> SensorConfig:
        """The sensor called ``name``."""
        for sensor in self.sensors:
            if sensor.name == name:
                return sensor
        raise KeyError(name)


def _missing_teeth(value: object, ppr: int, check: _Checker, field_name: str) -> tuple[int, ...]:
    """``missing_teeth``: a count of consecutive missing teeth at the end of the
    wheel (``2`` for 60-2) or a list of positions."""
    if isinstance(value, bool):
        raise check.fail(field_name, f"must be a count or a list of positions, got {value!r}")
    if isinstance(value, int):
        if not 0 <= value < ppr:
            raise check.fail(field_name, f"must be 0 ... {ppr - 1}, got {value}")
        return tuple(range(ppr - value, ppr))
    if isinstance(value, list) and all(
        isinstance(v, int) and not isinstance(v, bool) for v in value
    ):
        return tuple(value)
    raise check.fail(field_name, f"must be a count or a list of positions, got {value!r}")


def _run_tags(run: Mapping[str, Any], check: _Checker) -> tuple[str, ...]:
    """``[run] tags``: a list of tags (:func:`~torsionlab.acquisition.channels.checked_tag`)."""
    tags = run.get("tags", [])
    if not isinstance(tags, list):
        raise check.fail("run.tags", f'must be a list of tags (tags = ["gear3"]), got {tags!r}')
    for i, tag in enumerate(tags):
        try:
            checked_tag("tag", tag)
        except ValueError as exc:
            raise check.fail(f"run.tags[{i}]", str(exc)) from None
    return tuple(tags)


def _document(text: str, check: _Checker) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"invalid TOML: {exc}", where=check.where) from None


def parse_shaft_layout(text: str, *, path: str | os.PathLike[str] | None = None) -> ShaftLayout:
    """The shaft layout (``[[gear]]`` stages) of a bench configuration's text, without
    checking its sources and sensors (as for the configuration stored in a run file).

    Raises
    ------
    ConfigError
        If the text is not TOML or a stage is invalid.
    """
    check = _Checker(str(path) if path is not None else "<bench config>")
    return _shaft_layout(_document(text, check), check)


def _shaft_layout(document: Mapping[str, Any], check: _Checker) -> ShaftLayout:
    stages = gear_stages(document.get("gear", []), source=check.where)
    return ShaftLayout.from_stages(stages, source=check.where)


def _binding(value: object, check: _Checker, field_name: str) -> Binding:
    table = check.table(value, field_name)
    check.keys(table, _BINDING_KEYS, field_name)
    return Binding(
        source=check.string(table, "source", field_name, ""),
        channel=check.string(table, "channel", field_name, ""),
        file=check.string(table, "file", field_name, ""),
        column=check.integer(table, "column", field_name),
    )


def _sensor(
    table: dict[str, Any],
    index: int,
    check: _Checker,
    ratios: dict[str, float],
    base: Path,
) -> SensorConfig:
    where = f"sensor[{index}]"
    name = check.string(table, "name", where)
    where = f"sensor {name!r}"
    kind = check.string(table, "kind", where)
    if kind not in SENSOR_KINDS:
        raise check.fail(
            f"{where}.kind", f"unknown sensor kind {kind!r} (known: {', '.join(SENSOR_KINDS)})"
        )
    check.keys(table, _SENSOR_KEYS[kind], where)
    live = _binding(table["live"], check, f"{where}.live") if "live" in table else None
    replay = _binding(table["replay"], check, f"{where}.replay") if "replay" in table else None
    try:
        return _build_sensor(table, name, kind, where, check, ratios, base, live, replay)
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise check.fail(where, str(exc)) from None


def _tacho_levels(
    table: Mapping[str, Any], check: _Checker, where: str
) -> tuple[float | None, float | None]:
    """A tacho's hysteresis levels: two numbers, or ``(None, None)`` for automatic levels.

    Automatic: both ``"auto"``, or both omitted (see docs/bench-config.md).
    """
    keys = ("threshold_low", "threshold_high")
    auto = [key for key in keys if table.get(key, "auto") == "auto"]
    if len(auto) == 2:
        return None, None
    if len(auto) == 1:
        (missing,) = auto
        (given,) = set(keys) - {missing}
        what = "is required for a tacho" if missing not in table else "cannot be automatic"
        raise check.fail(
            f"{where}.{missing}",
            f'{what} with {given} = {table[given]!r} (give both levels, or set both to "auto")',
        )
    low = check.number(table, "threshold_low", where, positive=False)
    high = check.number(table, "threshold_high", where, positive=False)
    assert low is not None and high is not None
    if not low < high:
        raise check.fail(
            f"{where}.threshold_low", f"must be below threshold_high ({low} >= {high})"
        )
    return low, high


def _bounded(
    check: _Checker,
    where: str,
    key: str,
    table: Mapping[str, Any],
    bound: Callable[[str, float], Any],
) -> Any:
    """A number of ``table`` through the limit check ``bound(key, value)`` (None when
    absent); a value beyond it fails naming the field ``{where}.{key}``."""
    value = check.number(table, key, where)
    if value is None:
        return None
    try:
        return bound(key, table[key])
    except ValueError as exc:
        raise check.fail(f"{where}.{key}", str(exc)) from None


def _sample_rate(key: str, value: float) -> float:
    return at_most(key, float(value), MAX_FS_HZ, "Hz")


def _timebase(key: str, value: float) -> float:
    return at_most(key, float(value), MAX_TIMEBASE_HZ, "Hz")


def _bitrate(key: str, value: float) -> float:
    return at_most(key, float(value), MAX_BITRATE, "bit/s")


def _radius(key: str, value: float) -> float:
    return at_most(key, float(value), MAX_RADIUS_M, "m")


def _build_sensor(
    table: dict[str, Any],
    name: str,
    kind: str,
    where: str,
    check: _Checker,
    ratios: dict[str, float],
    base: Path,
    live: Binding | None,
    replay: Binding | None,
) -> SensorConfig:
    if kind == "can":
        database_path, text = None, ""
        if "database" in table:
            database_path = (base / check.string(table, "database", where)).resolve()
            try:
                raw = read_file(database_path, what="CAN database")
            except ConfigError as exc:
                raise check.fail(
                    f"{where}.database", f"cannot read {database_path}: {exc.message}"
                ) from None
            text = raw.decode("utf-8", errors="replace")
        fd = table.get("fd", False)
        if not isinstance(fd, bool):
            raise check.fail(f"{where}.fd", f"must be true or false, got {fd!r}")
        bitrate, data_bitrate = (
            check.integer(table, key, where) for key in ("bitrate", "data_bitrate")
        )
        for key in ("bitrate", "data_bitrate"):
            _bounded(check, where, key, table, _bitrate)
        # imported here: cantools brings python-can's file formats (asammdf, ...) along
        from torsionlab.acquisition.candecode import CanDecoder

        signals = CanDecoder(text, str(database_path)).signals if database_path else ()
        spec: ChannelSpec = CanBus(
            name=name,
            fd=fd,
            signals=signals,
            bitrate=bitrate,
            data_bitrate=data_bitrate,
            database_name=database_path.name if database_path else "",
            database_text=text,
            database_sha256=hashlib.sha256(raw).hexdigest() if database_path else "",
        )
        return SensorConfig(name, kind, spec, live, replay, database_path=database_path)

    station = check.string(table, "station", where, "")
    ratio = _bounded(check, where, "speed_ratio", table, checked_speed_ratio)
    if ratio is None:
        if station and station not in ratios and kind in ("encoder", "tacho"):
            known = ", ".join(sorted(ratios))
            raise check.fail(
                f"{where}.station", f"{station!r} is not in the shaft layout (stations: {known})"
            )
        ratio = ratios.get(station, 1.0)
    if kind in ("encoder", "tacho"):
        ppr = check.integer(table, "ppr", where)
        if ppr is None:
            raise check.fail(f"{where}.ppr", "is required")
        _bounded(check, where, "ppr", table, lambda _, value: checked_ppr(value))
        missing = _missing_teeth(
            table.get("missing_teeth", 0), ppr, check, f"{where}.missing_teeth"
        )
        timebase = _bounded(check, where, "timebase_hz", table, _timebase)
        spec = EncoderChannel(
            name=name,
            ppr=ppr,
            station=station,
            speed_ratio=ratio,
            missing_teeth=missing,
            timebase_hz=timebase,
            edge=check.string(table, "edge", where, "rising"),
        )
        if kind == "encoder":
            return SensorConfig(name, kind, spec, live, replay)
        fs = _bounded(check, where, "fs", table, _sample_rate)
        if fs is None:
            raise check.fail(f"{where}.fs", "is required for a tacho")
        low, high = _tacho_levels(table, check, where)
        swing = check.number(table, "min_peak_to_peak", where, positive=False)
        if swing is not None and swing < 0:
            raise check.fail(f"{where}.min_peak_to_peak", f"must be >= 0, got {swing!r}")
        if swing is not None and low is not None:
            raise check.fail(
                f"{where}.min_peak_to_peak",
                "goes with automatic thresholds only (threshold_low and threshold_high are given)",
            )
        return SensorConfig(
            name,
            kind,
            spec,
            live,
            replay,
            fs=fs,
            threshold_low=low,
            threshold_high=high,
            min_peak_to_peak=swing or 0.0,
        )

    fs = _bounded(check, where, "fs", table, _sample_rate)
    if fs is None:
        raise check.fail(f"{where}.fs", "is required")
    if kind == "accelerometer":
        quantity, default_unit = "acceleration", "m/s^2"
    else:
        quantity = check.string(table, "quantity", where, "voltage")
        if quantity not in QUANTITIES:
            raise check.fail(
                f"{where}.quantity",
                f"unknown quantity {quantity!r} (known: {', '.join(QUANTITIES)})",
            )
        default_unit = "V"
    dtype = check.string(table, "dtype", where, "float32")
    if dtype not in SAMPLE_DTYPES:
        raise check.fail(
            f"{where}.dtype", f"must be one of {', '.join(SAMPLE_DTYPES)}, got {dtype!r}"
        )
    spec = SampledChannel(
        name=name,
        fs=fs,
        unit=check.string(table, "unit", where, default_unit),
        quantity=quantity,
        station=station,
        sensitivity=check.number(table, "sensitivity", where),
        sensitivity_unit=check.string(table, "sensitivity_unit", where, ""),
        serial=check.string(table, "serial", where, ""),
        dtype=dtype,
        radius=_bounded(check, where, "radius", table, _radius),
        axis=check.string(table, "axis", where, ""),
    )
    return SensorConfig(name, kind, spec, live, replay, fs=fs)


def parse_bench_config(text: str, *, path: str | os.PathLike[str] | None = None) -> BenchConfig:
    """Validate the text of a bench configuration.

    Parameters
    ----------
    text : str
        TOML text.
    path : str or os.PathLike, optional
        The file it came from: named in errors, and the base of relative paths.

    Raises
    ------
    ConfigError
        On any invalid content, naming the file and the field.
    """
    file = Path(path) if path is not None else None
    check = _Checker(str(file) if file else "<bench config>")
    document = _document(text, check)
    check.keys(document, {"run", "gear", "source", "sensor", "trigger", "limit"}, "top level")
    run = check.table(document.get("run", {}), "run")
    check.keys(run, _RUN_KEYS, "run")
    info = RunInfo(
        operator=check.string(run, "operator", "run", ""),
        notes=check.string(run, "notes", "run", ""),
        bench_config=text,
        tags=_run_tags(run, check),
    )
    layout = _shaft_layout(document, check)

    sources: dict[str, SourceConfig] = {}
    raw_sources = document.get("source", [])
    if not isinstance(raw_sources, list):
        raise check.fail("source", "must be an array of tables ([[source]])")
    for i, raw in enumerate(raw_sources):
        table = check.table(raw, f"source[{i}]")
        name = check.string(table, "name", f"source[{i}]")
        if name in sources:
            raise check.fail(f"source {name!r}", "is declared twice")
        options = {k: v for k, v in table.items() if k not in _SOURCE_KEYS}
        kind = check.string(table, "type", f"source {name!r}")
        sources[name] = SourceConfig(name, kind, options, origin=check.where)

    raw_sensors = document.get("sensor", [])
    if not isinstance(raw_sensors, list):
        raise check.fail("sensor", "must be an array of tables ([[sensor]])")
    if not raw_sensors:
        raise check.fail("sensor", "a bench configuration needs at least one [[sensor]]")
    base = file.parent if file else Path.cwd()
    sensors: list[SensorConfig] = []
    for i, raw in enumerate(raw_sensors):
        sensor = _sensor(check.table(raw, f"sensor[{i}]"), i, check, layout.station_ratios, base)
        if any(s.name == sensor.name for s in sensors):
            raise check.fail(f"sensor {sensor.name!r}", "is declared twice")
        if sensor.live and sensor.live.source and sensor.live.source not in sources:
            declared = ", ".join(sources) or "none"
            raise check.fail(
                f"sensor {sensor.name!r}.live.source",
                f"{sensor.live.source!r} is not a declared [[source]] (declared: {declared})",
            )
        sensors.append(sensor)
    trigger = _trigger(document, sensors, check) if "trigger" in document else None
    limits = _limits(document, sensors, check)
    return BenchConfig(
        path=file,
        text=text,
        info=info,
        title=check.string(run, "title", "run", ""),
        shaft_layout=layout,
        sensors=tuple(sensors),
        sources=sources,
        trigger=trigger,
        limits=limits,
    )


#: Sensor kinds a limit can watch: an order of any processed channel, the twist of encoders.
_LIMIT_SENSORS = {
    "order": ("encoder", "tacho", "accelerometer", "analog"),
    "twist": ("encoder", "tacho"),
}


def check_limit(limit: Limit, sensors: Iterable[SensorConfig], *, where: str) -> None:
    """Refuse a limit on a channel the bench does not have, or cannot process for it.

    Raises
    ------
    ConfigError
        Naming ``where`` and the channel.
    """
    kinds = {s.name: s.kind for s in sensors}
    allowed = _LIMIT_SENSORS[limit.kind]
    for name in (limit.channel, limit.other):
        if name is None:
            continue
        if name not in kinds:
            raise ConfigError(f"{limit.describe()}: no sensor {name!r}", where=where)
        if kinds[name] not in allowed:
            raise ConfigError(
                f"{limit.describe()}: {name!r} is a {kinds[name]} sensor; {limit.kind} limits "
                f"watch {', '.join(allowed)} sensors",
                where=where,
            )


def _limits(
    document: Mapping[str, Any], sensors: list[SensorConfig], check: _Checker
) -> tuple[Limit, ...]:
    """The ``[[limit]]`` tables, each on sensors the bench has."""
    raw = document.get("limit", [])
    if not isinstance(raw, list):
        raise check.fail("limit", "must be an array of tables ([[limit]])")
    limits = []
    for i, item in enumerate(raw):
        table = check.table(item, f"limit[{i}]")
        try:
            limit = Limit.from_table(table)
        except ConfigError as exc:
            field = f"limit[{i}]" + (f".{exc.where}" if exc.where else "")
            raise check.fail(field, exc.message) from None
        check_limit(limit, sensors, where=f"{check.where}: limit[{i}]")
        limits.append(limit)
    return tuple(limits)


def _trigger(
    document: Mapping[str, Any], sensors: list[SensorConfig], check: _Checker
) -> TriggerSpec:
    """The ``[trigger]`` table, its channel one of the encoders or tachos."""
    table = check.table(document["trigger"], "trigger")
    encoders = {s.name: s.spec for s in sensors if isinstance(s.spec, EncoderChannel)}
    try:
        spec = TriggerSpec.from_table(table)
        trigger_encoder(spec, encoders)
    except ConfigError as exc:  # named within the table: name the file too
        raise check.fail(exc.where or "trigger", exc.message) from None
    return spec


def read_file(path: str | os.PathLike[str], *, what: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (:data:`MAX_FILE_BYTES`).

    A FIFO, device or folder is refused without waiting on it (it is opened
    non-blocking and checked before it is read).

    Raises
    ------
    ConfigError
        Naming the file: missing, not a regular file, larger than ``limit``, unreadable.

    Examples
    --------
    >>> read_file("/dev/null", what="CAN database")
    Traceback (most recent call last):
    ...
    torsionlab.errors.ConfigError: CAN database is not a regular file (/dev/null)
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise ConfigError(f"{what} not found", where=path) from None
    except OSError as exc:
        raise ConfigError(f"cannot read the {what}: {exc.strerror}", where=path) from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise ConfigError(f"{what} is not a regular file", where=path)
    with os.fdopen(fd, "rb") as file:
        too_large = ConfigError(
            f"{what} is larger than {limit // 2**20} MiB (docs/bench-config.md, Limits)",
            where=path,
        )
        if info.st_size > limit:
            raise too_large
        try:
            data = file.read(limit + 1)
        except OSError as exc:
            raise ConfigError(f"cannot read the {what}: {exc.strerror}", where=path) from None
    if len(data) > limit:
        raise too_large
    return data


def read_text_file(path: str | os.PathLike[str], *, what: str) -> str:
    """The UTF-8 text of a regular file (see :func:`read_file`); other bytes are refused
    as ``not UTF-8 text``, naming the file."""
    data = read_file(path, what=what)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} is not UTF-8 text (byte {exc.start} is {data[exc.start]:#04x})", where=path
        ) from None


def load_bench_config(path: str | os.PathLike[str]) -> BenchConfig:
    """Read and validate a bench configuration file (see :func:`parse_bench_config`)."""
    file = Path(path)
    return parse_bench_config(read_text_file(file, what="bench configuration"), path=file)
