"""What every command shares: --debug after the command, the rpm syntax of --rpm and its
errors, option values checked before any work."""

from __future__ import annotations

import pytest

import torsionlab
from torsionlab.cli import main
from torsionlab.cli._common import parse_rpm

from support.cli import assert_one_line_error, run_cli


def test_debug_after_the_command_shows_the_traceback(capsys, tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("hello")
    with pytest.raises(torsionlab.RunFileError):
        main(["inspect", str(path), "--debug"])
    with pytest.raises(torsionlab.RunFileError):
        main(["inspect", "--debug", str(path)])
    code, _, err = run_cli(capsys, "inspect", str(path))  # and nothing is left set
    assert_one_line_error(code, err, "not an HDF5 file")


def test_debug_after_the_command_shows_option_errors_too(tmp_path):
    with pytest.raises(torsionlab.TorsionlabError, match="--tolerance"):
        main(["compare", "a.h5", "b.h5", "--tolerance", "0", "--debug"])


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1000", "1 field, not 2"),
        ("1000:2000:10", "3 fields, not 2"),
        ("1000:nan", "HIGH must be a positive finite number"),
        ("inf:3000", "LOW must be a positive finite number"),
        ("-1000:3000", "LOW must be a positive finite number"),
        ("0:3000", "LOW must be a positive finite number"),
        ("fast:3000", "LOW 'fast' is not a number"),
        ("3000:1000", "LOW must be below HIGH"),
        ("1000:1000", "LOW must be below HIGH"),
    ],
)
def test_rpm_range_errors_name_the_option_and_the_fault(capsys, text, fragment):
    code, _, err = run_cli(capsys, "modal", "--rpm", text)
    assert_one_line_error(code, err, f"must be LOW:HIGH in rpm, got {text!r}: {fragment} (--rpm)")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("1000:3500", "2 fields, not 3"),
        ("1000:3500:10:1", "4 fields, not 3"),
        ("1000:3500:0", "STEP must be a positive finite number"),
        ("1000:3500:nan", "STEP must be a positive finite number"),
        ("1000:inf:10", "STOP must be a positive finite number"),
        ("3500:1000:10", "START must be at most STOP"),
    ],
)
def test_rpm_grid_errors_name_the_option_and_the_fault(capsys, tmp_path, text, fragment):
    out = tmp_path / "sim.h5"
    code, _, err = run_cli(capsys, "simulate", "-o", str(out), "--rpm", text)
    assert_one_line_error(
        code, err, f"must be START:STOP:STEP in rpm, got {text!r}: {fragment} (--rpm)"
    )
    assert not out.exists()


def test_one_rpm_syntax():
    assert parse_rpm("1000:3500", ("LOW", "HIGH")) == (1000.0, 3500.0)
    assert parse_rpm(" 1e3 :1500:50", ("START", "STOP", "STEP")) == (1000.0, 1500.0, 50.0)
    assert parse_rpm("1500:1500:10", ("START", "STOP", "STEP")) == (1500.0, 1500.0, 10.0)
    with pytest.raises(torsionlab.TorsionlabError, match=r"\(--speeds\)$"):
        parse_rpm("1:2:3", ("LOW", "HIGH"), option="--speeds")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["acquire", "--config", "b.toml", "-o", "r.h5", "--duration", "nan"],
            "must be in (0, 1e+06] s, got nan (--duration)",
        ),
        (
            ["acquire", "--config", "b.toml", "-o", "r.h5", "--flush-interval", "0"],
            "must be in (0, 1e+06] s, got 0.0 (--flush-interval)",
        ),
        (
            ["import", "x.csv", "--list", "--fs", "inf"],
            "must be a positive sample rate in Hz, got inf (--fs)",
        ),
        (
            ["process", "r.h5", "-o", "p.h5", "--bin-rpm", "-25"],
            "must be a positive speed in rpm, got -25.0 (--bin-rpm)",
        ),
        (["process", "r.h5", "-o", "p.h5", "--order", "2,x"], "not a number: 'x' (--order)"),
        (
            ["process", "r.h5", "-o", "p.h5", "--order", "0.01"],
            "is below the order resolution of 8-revolution blocks (0.125) (--order)",
        ),
        (
            ["compare", "a.h5", "b.h5", "--tolerance", "100"],
            "must be in (0, 100) %, got 100.0 (--tolerance)",
        ),
        (
            ["compare", "a.h5", "b.h5", "--order", "-2"],
            "must be a positive order, got -2.0 (--order)",
        ),
        (
            ["report", "a.h5", "b.h5", "-o", "r.html", "--tolerance", "nan"],
            "must be in (0, 100) %, got nan (--tolerance)",
        ),
        (
            ["calibrate", "m.h5", "--params", "k1", "-o", "c.toml", "--min-mac", "-0.1"],
            "must be in [0, 1], got -0.1 (--min-mac)",
        ),
        (
            ["calibrate", "m.h5", "--params", " , ", "-o", "c.toml"],
            "name at least one shaft (--params)",
        ),
        (["demo", "--sweep-step", "3000"], "must be in (0, 2500] rpm, got 3000.0 (--sweep-step)"),
        (
            ["simulate", "-o", "s.h5", "--spectrum-rpm", "0"],
            "must be a positive speed in rpm, got 0.0 (--spectrum-rpm)",
        ),
        (
            ["simulate", "-o", "s.h5", "--duration", "-6"],
            "must be a positive number of seconds, got -6.0 (--duration)",
        ),
    ],
)
def test_option_values_are_checked_before_any_work(capsys, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, message)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("command", "text", "fragment"),
    [
        ("modal", "1000:1e9", "HIGH must be at most 100000 rpm"),
        ("modal", "200000:300000", "LOW must be at most 100000 rpm"),
        ("simulate", "1e9:1e9:1", "START must be at most 100000 rpm"),
        ("simulate", "1000:3500:1e-9", "2.5e+12 speeds, more than 100000"),
        ("simulate", "1:100000:0.5", "2e+05 speeds, more than 100000"),
    ],
)
def test_speeds_and_grids_beyond_the_limits_are_refused(capsys, tmp_path, command, text, fragment):
    """docs/cli.md, "Limits": refused while the command line is parsed, before any allocation
    (a grid of 2.5e12 speeds would be 18 TiB; 1e9 rpm would run for ever)."""
    form = "LOW:HIGH" if command == "modal" else "START:STOP:STEP"
    out = tmp_path / "sim.h5"
    args = ("simulate", "-o", str(out)) if command == "simulate" else ("modal",)
    code, _, err = run_cli(capsys, *args, "--rpm", text)
    assert_one_line_error(code, err, f"must be {form} in rpm, got {text!r}: {fragment} (--rpm)")
    assert not out.exists()


def test_the_limits_themselves_parse():
    from torsionlab.cli._common import rpm_grid, rpm_range

    assert rpm_range("99999:100000").high == 100_000.0
    assert rpm_grid("1:100000:1").speeds().size == 100_000


def test_naming_options_names_the_option_of_a_library_error():
    from torsionlab.cli._common import naming_options
    from torsionlab.errors import ModelError, ProcessingError

    with (
        pytest.raises(torsionlab.TorsionlabError) as info,
        naming_options({"bin_rpm": "--bin-rpm"}),
    ):
        raise ProcessingError("must be 0.1 ... 10000 rpm, got 1e-09", where="bin_rpm")
    assert str(info.value) == "must be 0.1 ... 10000 rpm, got 1e-09 (--bin-rpm)"
    with pytest.raises(ModelError) as other, naming_options({"bin_rpm": "--bin-rpm"}):
        raise ModelError("bad", where="m.toml: inertia 'a'")
    assert other.value.where == "m.toml: inertia 'a'"  # other errors pass unchanged
