"""What replay files hold, and a starter bench configuration that binds all of it.

``torsionlab import FILE... --list`` prints :func:`survey`; ``--starter-config``
writes :func:`starter_config`: one ``[[sensor]]`` per channel with its ``replay``
binding (the channel's name, else its column, and the file's name), its rate and
unit, and a kind guessed from its name and unit:

=============== ===========================================================
kind            when
=============== ===========================================================
``encoder``     the values are edge times (a one-column list that increases)
``tacho``       the name says pulses (tacho, keyphasor, pulse, Impuls, once per rev),
                or speed (rpm, speed, Drehzahl, ``n_motor``) and the signal crosses
                its 30 % / 70 % levels at least :data:`MIN_PULSES` times; not when
                the unit is a speed's or an acceleration's (``rpm``, ``rad/s``, ``g``)
``accelerometer`` the unit is ``m/s^2`` or ``g``
``analog``      anything else (quantity from the unit where it tells)
``can``         a CAN log (add its ``database``)
=============== ===========================================================

Encoders and tachos get ``ppr = 1``, tachos automatic threshold levels (with 30 % and
70 % of the channel's range as a suggestion), each with a ``# CHECK`` comment: the file
cannot tell them. Files without a time base need the sample rate given (``--fs``); a
channel the file holds against itself (a time vector of another length, edge times that go
back) is refused with what is wrong.
"""

from __future__ import annotations

import glob
import json
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from torsionlab.acquisition.replay import ChannelInfo, ReplayFile, open_replay
from torsionlab.errors import ConfigError, SourceError

__all__ = ["FileSurvey", "starter_config", "survey"]

_PULSE_NAME = re.compile(
    r"tach|keyph|key[ _-]?phasor|puls|once[ _-]?per[ _-]?rev|1[ _/-]?rev", re.IGNORECASE
)
#: Names of a speed, pulses or values: a pulse train when the signal has pulses.
_SPEED_NAME = re.compile(r"rpm|speed|drehzahl|(?:^|[\s_.])n(?:_|$)", re.IGNORECASE)
#: Rising crossings of the 30 % / 70 % levels that make a speed-named channel a tacho.
MIN_PULSES = 3
#: Units of a speed signal (not a pulse train), whatever its name.
_SPEED_UNITS = {"rpm", "1/min", "u/min", "min^-1", "min-1", "rad/s", "hz", "km/h", "m/s"}
_ACCELERATION_UNITS = {"m/s^2", "m/s²", "m/s2", "g"}
_QUANTITY_OF_UNIT = {
    "v": "voltage", "mv": "voltage", "a": "current", "ma": "current",
    "n m": "torque", "nm": "torque", "n·m": "torque", "n.m": "torque", "n": "force",
    "kn": "force", "pa": "sound_pressure", "rad": "angle", "deg": "angle", "°": "angle",
    "rad/s": "angular_velocity", "rpm": "angular_velocity", "m/s": "velocity",
    "mm/s": "velocity", "m": "displacement", "mm": "displacement", "um": "displacement",
    "µm": "displacement", "°c": "temperature", "degc": "temperature",
}  # fmt: skip
#: Fractions of a tacho channel's range suggested as its levels (beside ``"auto"``).
THRESHOLD_FRACTIONS = (0.3, 0.7)


@dataclass(frozen=True)
class FileSurvey:
    """What one replay file holds.

    Attributes
    ----------
    path : Path
    description : str
        The reader's one line (format, layout, time base).
    channels : tuple of ChannelInfo
        Its data channels.
    has_frames : bool
        True for CAN logs (and MDF bus logging).
    """

    path: Path
    description: str
    channels: tuple[ChannelInfo, ...]
    has_frames: bool


def survey(paths: Sequence[str | os.PathLike[str]]) -> list[FileSurvey]:
    """What each file holds (see :meth:`ReplayFile.list_channels`).

    Raises
    ------
    SourceError, ConfigError
        If a file is missing, of an unknown format or unreadable.
    """
    surveys = []
    for path in paths:
        file = open_replay(path)
        try:
            channels = tuple(file.list_channels()) if file.has_channels else ()
            surveys.append(FileSurvey(Path(path), file.describe(), channels, file.has_frames))
        finally:
            file.close()
    return surveys


def _toml(value: str) -> str:
    """A TOML basic string (JSON's escapes are TOML's)."""
    return json.dumps(value, ensure_ascii=False)


def _sensor_name(text: str) -> str:
    """A valid sensor name (letters, digits, ``_ . -``) made from a channel's label."""
    name = re.sub(r"[^A-Za-z0-9_.\-]+", "_", text).strip("_.-")
    return name or "channel"


def _unique(name: str, taken: set[str]) -> str:
    candidate, k = name, 2
    while candidate in taken:
        candidate, k = f"{name}_{k}", k + 1
    taken.add(candidate)
    return candidate


def _binding(info: ChannelInfo, path: Path) -> str:
    channel, column = info.binding
    parts = [f"channel = {_toml(channel)}"] if channel else []
    parts += [f"column = {column}"] if column is not None else []
    parts.append(f"file = {_toml(glob.escape(path.name))}")
    return "{ " + ", ".join(parts) + " }"


def _tacho_levels(file: ReplayFile, info: ChannelInfo, fs: float) -> tuple[float, float]:
    """Threshold levels at :data:`THRESHOLD_FRACTIONS` of the channel's range."""
    low, high = np.inf, -np.inf
    channel, column = info.binding
    for piece in file.read_channel(channel, sensor=info.label, column=column, fs=fs):
        finite = piece.samples[np.isfinite(piece.samples)]
        if finite.size:
            low, high = min(low, float(finite.min())), max(high, float(finite.max()))
    if not low < high:
        low, high = 0.0, 1.0
    span = high - low
    return low + THRESHOLD_FRACTIONS[0] * span, low + THRESHOLD_FRACTIONS[1] * span


def _pulses(file: ReplayFile, info: ChannelInfo, fs: float, levels: tuple[float, float]) -> int:
    """How often the channel rises from below the lower level to above the upper one."""
    channel, column = info.binding
    rises, state = 0, 0
    for piece in file.read_channel(channel, sensor=info.label, column=column, fs=fs):
        side = np.where(piece.samples < levels[0], -1, np.where(piece.samples > levels[1], 1, 0))
        side = np.concatenate([[state], side[side != 0]])
        rises += int(np.count_nonzero((side[1:] == 1) & (side[:-1] == -1)))
        state = int(side[-1])
    return rises


def _sensor_lines(
    file: ReplayFile, info: ChannelInfo, name: str, path: Path, fs: float | None
) -> list[str]:
    """The ``[[sensor]]`` entry of one channel."""
    rate = info.fs or fs
    lines = ["[[sensor]]", f"name = {_toml(name)}"]
    binding = f"replay = {_binding(info, path)}"
    if info.problem:
        raise SourceError(f"{info.label}: {info.problem}", where=path)
    if info.edges:
        return [
            *lines,
            'kind = "encoder"',
            "ppr = 1  # CHECK: pulses per revolution of the wheel; add station",
            binding,
        ]
    if rate is None:
        raise ConfigError(
            f"{info.label} has no sample rate in the file: give it with --fs HZ", where=path
        )
    rate_line = f"fs = {rate!r}" + ("" if info.fs else "  # from --fs")
    unit = info.unit.lower()
    pulse_name, speed_name = _PULSE_NAME.search(info.name), _SPEED_NAME.search(info.name)
    low = high = 0.0
    if (pulse_name or speed_name) and unit not in _SPEED_UNITS | _ACCELERATION_UNITS:
        low, high = _tacho_levels(file, info, rate)
    if low < high and (pulse_name or _pulses(file, info, rate, (low, high)) >= MIN_PULSES):
        return [
            *lines,
            'kind = "tacho"',
            "ppr = 1  # CHECK: pulses per revolution; add station",
            rate_line,
            'threshold_low = "auto"  # CHECK: levels from the signal, or give both numbers',
            f'threshold_high = "auto"  # (30 % / 70 % of its range: {low:.6g} / {high:.6g})',
            *([f"unit = {_toml(info.unit)}"] if info.unit else []),
            binding,
        ]
    if info.unit.lower() in _ACCELERATION_UNITS:
        return [*lines, 'kind = "accelerometer"', rate_line, f"unit = {_toml(info.unit)}", binding]
    quantity = _QUANTITY_OF_UNIT.get(info.unit.lower(), "other")
    unit = f"unit = {_toml(info.unit)}" + ("" if info.unit else "  # CHECK: the file names none")
    return [*lines, 'kind = "analog"', f"quantity = {_toml(quantity)}", rate_line, unit, binding]


def starter_config(paths: Sequence[str | os.PathLike[str]], *, fs: float | None = None) -> str:
    """A bench configuration binding every channel of the files (see the module docs).

    Parameters
    ----------
    paths : sequence of path
        Replay files.
    fs : float, optional
        Sample rate (Hz) of the channels whose file has no time base.

    Returns
    -------
    str
        TOML text that ``torsionlab import`` accepts with the same files.

    Raises
    ------
    ConfigError
        If a channel has no sample rate and ``fs`` is not given, or a file holds nothing.
    SourceError
        If a file cannot be read.
    """
    header = [
        "# Starter bench configuration written by `torsionlab import --starter-config` from:",
    ]
    body: list[str] = []
    taken: set[str] = set()
    for raw in paths:
        path = Path(raw)
        file = open_replay(path)
        try:
            header.append(f"#   {path.name}: {file.describe()}")
            infos = file.list_channels() if file.has_channels else []
            if not infos and not file.has_frames:
                raise ConfigError("holds no channel to bind", where=path)
            if file.has_frames:
                name = _unique(_sensor_name(f"can_{path.stem}"), taken)
                body += [
                    "[[sensor]]",
                    f"name = {_toml(name)}",
                    'kind = "can"  # CHECK: add database = "FILE.dbc" to decode signals',
                    f"replay = {{ file = {_toml(glob.escape(path.name))} }}",
                    "",
                ]
            for info in infos:
                label = info.name or path.stem
                if info.in_matrix or not info.name:
                    label = f"{label}_col{info.column}"
                name = _unique(_sensor_name(label), taken)
                body += [*_sensor_lines(file, info, name, path, fs), ""]
        finally:
            file.close()
    header += [
        "# CHECK every sensor: kinds are guessed from names and units; stations, sensitivities",
        "# and pulses per revolution are yours to give (docs/bench-config.md).",
        "",
        "[run]",
        f"title = {_toml(Path(paths[0]).stem if paths else '')}",
        "",
    ]
    return "\n".join(header + body).rstrip("\n") + "\n"
