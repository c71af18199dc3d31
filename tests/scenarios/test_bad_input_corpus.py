"""A corpus of bad inputs: every case gives correct output or one line naming what is wrong.

Each case mutates one field of a valid input (a bench configuration, a model description, a
run file, an option, an output path) into a value users do write by mistake: negative, zero,
NaN, infinite, absurdly large, the wrong type, text with terminal markup or control
characters. The command must then either succeed (and what it wrote must inspect cleanly) or
fail with exit code 2 and a single ``error: ...`` line, no traceback, no internal error, and
leave no output behind.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from support.cli import run_cli

BAD_NUMBERS = {
    "negative": -1.0,
    "zero": 0.0,
    "nan": math.nan,
    "inf": math.inf,
    "huge": 1e300,
    "text": "fast",
    "bool": True,
    "list": [],
}


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return str(value)


#: A small bench: a virtual run-up, an encoder, an accelerometer, a gear stage.
BENCH = {
    "run": {"title": "corpus", "operator": "tester", "notes": "a note"},
    "gear": {"input": "input", "output": "out", "ratio": 2.0},
    "source": {
        "name": "bench",
        "type": "virtual",
        "rpm_start": 1000.0,
        "rpm_stop": 1600.0,
        "duration": 1.5,
        "realtime": False,
    },
    "encoder": {
        "name": "enc",
        "kind": "encoder",
        "station": "input",
        "ppr": 60,
        "timebase_hz": 80e6,
        "live": {"source": "bench"},
    },
    "accelerometer": {
        "name": "acc",
        "kind": "accelerometer",
        "station": "out",
        "fs": 2000.0,
        "unit": "m/s^2",
        "live": {"source": "bench"},
    },
}


def _bench_text(table: str | None = None, field: str | None = None, value: object = None) -> str:
    lines = []
    for name, content in BENCH.items():
        header = {"run": "[run]", "gear": "[[gear]]", "source": "[[source]]"}.get(
            name, "[[sensor]]"
        )
        lines.append(header)
        for key, item in content.items():
            if name == table and key == field:
                if value is _MISSING:
                    continue
                item = value
            if isinstance(item, dict):
                inner = ", ".join(f"{k} = {_toml(v)}" for k, v in item.items())
                lines.append(f"{key} = {{ {inner} }}")
            else:
                lines.append(f"{key} = {_toml(item)}")
        lines.append("")
    return "\n".join(lines)


_MISSING = object()

BENCH_CASES = [
    (table, field, label, value)
    for table, fields in {
        "source": ("rpm_start", "rpm_stop", "duration"),
        "encoder": ("ppr", "timebase_hz"),
        "accelerometer": ("fs",),
        "gear": ("ratio",),
    }.items()
    for field in fields
    for label, value in BAD_NUMBERS.items()
] + [
    ("encoder", "ppr", "fractional", 60.5),
    ("encoder", "ppr", "enormous", 10**12),
    ("accelerometer", "fs", "enormous", 1e15),
    ("source", "rpm_stop", "enormous", 1e12),
    ("encoder", "station", "unknown station", "nowhere"),
    ("encoder", "name", "empty name", ""),
    ("encoder", "kind", "unknown kind", "laser"),
    ("accelerometer", "unit", "markup", "m/s^2[/]"),
    ("accelerometer", "name", "ansi escape", "acc\x1b[31mred"),
    ("run", "operator", "markup", "[/bold] x"),
    ("run", "notes", "osc escape", "\x1b]0;title\x07notes"),
    ("gear", "output", "unknown input", "out"),
    ("gear", "input", "cycle", "out"),
    ("source", "type", "unknown source", "teleport"),
    ("encoder", "live", "unknown source", {"source": "elsewhere"}),
] + [(table, field, "missing", _MISSING) for table, field in (
    ("encoder", "ppr"), ("accelerometer", "fs"), ("encoder", "station"), ("source", "type"),
    ("gear", "ratio"),
)]  # fmt: skip


def _assert_clean(code: int, err: str) -> None:
    """Success, or exit 2 with one line ``error: ...`` that is not an internal error."""
    assert code in (0, 2), (code, err)
    assert "Traceback" not in err and "internal error" not in err, err
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "\x1b" not in err, repr(err)  # control characters never reach the terminal raw


@pytest.mark.parametrize(
    ("table", "field", "label", "value"),
    BENCH_CASES,
    ids=[f"{t}.{f}={label}" for t, f, label, _ in BENCH_CASES],
)
def test_a_bench_configuration_field(tmp_path, capsys, table, field, label, value):
    config = tmp_path / "bench.toml"
    config.write_text(_bench_text(table, field, value), encoding="utf-8")
    out = tmp_path / "run.h5"
    code, _, err = run_cli(capsys, "acquire", "--config", str(config), "-o", str(out))
    _assert_clean(code, err)
    if code == 2:
        assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml"], err
        return
    code, out_text, err = run_cli(capsys, "inspect", str(out))
    _assert_clean(code, err)
    assert code == 0 and "\x1b" not in out_text


def test_the_valid_bench_records(tmp_path, capsys):
    config = tmp_path / "bench.toml"
    config.write_text(_bench_text(), encoding="utf-8")
    code, _, err = run_cli(capsys, "acquire", "--config", str(config), "-o", str(tmp_path / "r.h5"))
    assert code == 0, err


OPTION_CASES = [
    ("process", "--bin-rpm", v) for v in ("0", "-25", "nan", "inf", "1e-9", "1e9", "x")
] + [
    ("process", "--order", v) for v in ("0", "-2", "nan", "inf", "1e-9", "x", "2,,4", "")
] + [
    ("process", "--sweep-min-rpm", v) for v in ("0", "-1", "nan", "inf", "x")
] + [
    ("simulate", "--rpm", v)
    for v in ("1000:3500:1e-9", "1e9:1e9:1", "3500:1000:10", "1000:3500", "1000:3500:0",
              "1000:inf:10", "nan:3500:10", "-1000:3500:10", "1000:3500:10:5", "a:b:c", "")
] + [
    ("modal", "--rpm", v)
    for v in ("1000:inf", "1000:3500:5", "3500:1000", "0:1000", "-1:1000", "nan:1", "x", "")
] + [
    ("compare", "--tolerance", v) for v in ("0", "-5", "100", "nan", "x")
]  # fmt: skip


@pytest.mark.parametrize(
    ("command", "option", "value"), OPTION_CASES, ids=[f"{c} {o}={v!r}" for c, o, v in OPTION_CASES]
)
def test_an_option_value(tmp_path, capsys, synthetic_run, command, option, value):
    args = {
        "process": ["process", str(synthetic_run), "-o", str(tmp_path / "r.h5")],
        "simulate": ["simulate", "-o", str(tmp_path / "s.h5")],
        "modal": ["modal"],
        "compare": ["compare", str(tmp_path / "a.h5"), str(tmp_path / "b.h5")],
    }[command]
    code, _, err = run_cli(capsys, *args, option, value)
    _assert_clean(code, err)
    assert code == 2, f"{command} {option} {value!r} was accepted"
    assert option in err or "option" in err.lower() or "missing" in err.lower(), err
    assert list(tmp_path.iterdir()) == []


def _damaged(run: Path, tmp_path: Path, how: str) -> Path:
    data = run.read_bytes()
    path = tmp_path / f"{how}.h5"
    if how == "empty":
        path.write_bytes(b"")
    elif how == "random bytes":
        path.write_bytes(bytes(range(256)) * 64)
    elif how.startswith("truncated"):
        path.write_bytes(data[: int(len(data) * float(how.split()[1]))])
    elif how == "text":
        path.write_text("time,rpm\n0,1000\n")
    elif how == "folder":
        path.mkdir()
    elif how == "missing":
        pass
    return path


DAMAGE = ["empty", "random bytes", "text", "folder", "missing"] + [
    f"truncated {f}" for f in ("0.001", "0.1", "0.5", "0.9", "0.999")
]


@pytest.mark.parametrize("command", ["inspect", "process", "view"])
@pytest.mark.parametrize("how", DAMAGE)
def test_a_damaged_run_file(tmp_path, capsys, synthetic_run, command, how):
    path = _damaged(Path(synthetic_run), tmp_path, how)
    args = {
        "inspect": ["inspect", str(path)],
        "process": ["process", str(path), "-o", str(tmp_path / "r.h5")],
        "view": ["view", str(path), "--rrd", str(tmp_path / "v.rrd")],
    }[command]
    code, _, err = run_cli(capsys, *args)
    _assert_clean(code, err)
    if how.startswith("truncated") and command == "inspect":
        return  # inspect reports a truncated file's problems (exit 0 or 2)
    assert code == 2 and str(path) in err, err
    assert not (tmp_path / "r.h5").exists() and not (tmp_path / "v.rrd").exists()


def _model_with(tmp_path: Path, old: str, new: str) -> Path:
    from importlib import resources

    text = (resources.files("torsionlab") / "model" / "paper-2020.toml").read_text("utf-8")
    assert old in text, old
    path = tmp_path / "model.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def _first_value(key: str) -> str:
    from importlib import resources

    text = (resources.files("torsionlab") / "model" / "paper-2020.toml").read_text("utf-8")
    line = next(x for x in text.splitlines() if x.strip().startswith(f"{key} ="))
    return line.split("#")[0].rstrip()


MODEL_KEYS = ("inertia", "k", "mass", "damping_ratio", "angle_deg", "torque_mean")
#: Values that are bad elsewhere but physical here: no damping, a straight U-joint, a braking
#: or zero mean torque (the model must accept them).
PHYSICAL = {
    ("damping_ratio", "zero"),
    ("angle_deg", "zero"),
    ("torque_mean", "negative"),
    ("torque_mean", "zero"),
}
MODEL_CASES = [
    (key, label, value) for key in MODEL_KEYS for label, value in BAD_NUMBERS.items()
] + [
    ("inertia", "tiny", 1e-300),
    ("k", "tiny", 1e-300),
    ("mass", "tiny", 1e-300),
]


@pytest.mark.parametrize(
    ("key", "label", "value"), MODEL_CASES, ids=[f"{k}={label}" for k, label, _ in MODEL_CASES]
)
def test_a_model_value(tmp_path, capsys, key, label, value):
    line = _first_value(key)
    name = line.split("=")[0]
    model = _model_with(tmp_path, line, f"{name}= {_toml(value)}")
    code, _, err = run_cli(capsys, "modal", "--model", str(model))
    _assert_clean(code, err)
    if (key, label) in PHYSICAL:
        assert code == 0, err
    else:
        assert code == 2 and str(model) in err, err


@pytest.mark.parametrize("how", ["random bytes", "empty", "folder", "not toml"])
def test_a_model_file_that_is_not_a_model(tmp_path, capsys, how):
    path = tmp_path / "model.toml"
    if how == "random bytes":
        path.write_bytes(bytes(range(256)) * 8)
    elif how == "empty":
        path.write_text("")
    elif how == "folder":
        path.mkdir()
    else:
        path.write_text("[[inertia]\nname = ")
    code, _, err = run_cli(capsys, "modal", "--model", str(path))
    _assert_clean(code, err)
    assert code == 2 and str(path) in err, err


OUTPUTS = ["missing folder", "a file as folder", "dev null", "a folder", "exists"]


@pytest.mark.parametrize("how", OUTPUTS)
def test_an_output_path(tmp_path, capsys, synthetic_run, how):
    blocker = tmp_path / "file"
    blocker.write_text("mine")
    target = {
        "missing folder": tmp_path / "new" / "deeper" / "r.h5",
        "a file as folder": blocker / "r.h5",
        "dev null": Path("/dev/null"),
        "a folder": tmp_path,
        "exists": blocker,
    }[how]
    code, _, err = run_cli(capsys, "process", str(synthetic_run), "-o", str(target))
    _assert_clean(code, err)
    if how == "missing folder":
        assert code == 0 and target.exists(), err
    elif how == "a folder":  # a campaign of one run: its results go into the folder
        assert code == 0 and (target / f"{synthetic_run.stem}.h5").is_file(), err
        assert blocker.read_text() == "mine"
    else:
        assert code == 2 and str(target) in err, err
        assert blocker.read_text() == "mine"
