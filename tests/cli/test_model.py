"""`torsionlab modal`, `simulate` and `calibrate`: their JSON summaries, printed results and
files, and their refusals in one line."""

from __future__ import annotations

import json

import h5py
import pytest
from typer.testing import CliRunner

from torsionlab.cli import app, main
from torsionlab.model.description import load_driveline

from support.cli import assert_one_line_error, run_cli


def test_calibrate_reads_its_input_as_an_argument(capsys, tmp_path):
    missing = tmp_path / "measured.h5"
    code, _, err = run_cli(
        capsys, "calibrate", str(missing), "--params", "k1", "-o", str(tmp_path / "c.toml")
    )
    assert_one_line_error(code, err, str(missing))
    code, _, err = run_cli(capsys, "calibrate", "--params", "k1", "-o", str(tmp_path / "c.toml"))
    assert_one_line_error(code, err, "Missing argument 'MEASURED'")


def test_modal_command(capsys):
    assert main(["modal", "--rigid-mesh", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"] == "paper-2020"
    first = summary["modes"][1]
    assert set(first) == {"frequency_hz", "damping_ratio", "dominant_stations", "shape"}
    assert first["frequency_hz"] == pytest.approx(5.55, rel=5e-3)
    assert main(["modal", "--model", "no-such-model"]) == 2
    assert "no such model" in capsys.readouterr().err
    assert main(["modal", "--fix", "bogus"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_simulate_command_stepped_and_runup(tmp_path, capsys):
    out = tmp_path / "sweep.h5"
    assert main(["simulate", "--rpm", "1600:1900:20", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["mode"] == "stepped" and summary["cost"]["rhs_evaluations"] > 0
    peaks = [p for p in summary["peaks"] if p["channel"] == "input" and not p["at_edge"]]
    assert len(peaks) == 1 and peaks[0]["frequency_hz"] == pytest.approx(58.9, rel=0.01)
    with h5py.File(out) as f:
        assert f.attrs["model"] == "paper-2020" and len(f.attrs["model_sha256"]) == 64
        assert f["stations/input/rms_vs_rpm/rms"].attrs["unit"] == "rad"
    assert main(["simulate", "--rpm", "1600:1900:20", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err

    run = tmp_path / "runup.h5"
    code = main(
        ["simulate", "--mode", "runup", "--rpm", "1500:2000:10", "--duration", "6",
         "--out", str(run), "--json"]
    )  # fmt: skip
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    low, high = summary["rpm_range"]
    assert 1490 < low < 1560 and 1940 < high < 2010
    # the run file is processed like a measurement: the 58.9 Hz resonance near 1767 rpm
    peaks = [p for p in summary["peaks"] if p["channel"] == "enc_input" and not p["at_edge"]]
    assert peaks and min(abs(p["frequency_hz"] - 58.9) for p in peaks) < 0.03 * 58.9


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rpm", "3500:1000:10"], "--rpm"),
        (["--mode", "sideways"], "--mode"),
        (["--td2", "-1"], "--td2"),
        (["--model", "nope"], "no such model"),
    ],
)
def test_simulate_refuses_bad_input(tmp_path, capsys, args, message):
    assert main(["simulate", "--out", str(tmp_path / "x.h5"), *args]) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_runup_that_cannot_be_processed_leaves_no_file(tmp_path, capsys):
    out = tmp_path / "short.h5"
    code = main(["simulate", "--mode", "runup", "--rpm", "1500:1600:10", "--duration", "0.3",
                 "--out", str(out)])  # fmt: skip
    assert code == 2
    assert "revolutions" in capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_calibrate_command(measured, tmp_path):
    _, path = measured
    out = tmp_path / "calibrated.toml"
    runner = CliRunner()
    args = ["calibrate", str(path), "--params", "k1,k5,k11", "--out", str(out)]
    shown = runner.invoke(app, args)
    assert shown.exit_code == 0, shown.output
    assert "fixed at x1: k5: moves no paired resonance" in shown.stdout
    assert "condition number" in shown.stdout and "singular values" in shown.stdout
    assert "sensitivity d ln f / d ln k" in shown.stdout
    text = out.read_text()
    assert text.startswith("# Calibrated by torsionlab calibrate")
    assert "# fixed at x1: k5" in text and "# conditioning of the fitted subset" in text

    as_json = runner.invoke(app, [*args, "--json", "--force"])
    assert as_json.exit_code == 0, as_json.output
    summary = json.loads(as_json.stdout)
    assert summary["fitted"] == ["k1", "k11"] and list(summary["fixed"]) == ["k5"]
    assert summary["conditioning"]["condition_number"] < 10
    assert len(summary["sensitivity"]["d_ln_f_d_ln_k"]) == len(summary["pairs"]) == 2
    fitted = load_driveline(out)
    stiffness = {s.name: s.stiffness for s in fitted.shafts}
    assert stiffness["k1"] == pytest.approx(10023.75 * summary["factors"]["k1"], rel=1e-6)
    assert stiffness["k5"] == 479e3


def test_calibrate_command_errors(measured, tmp_path, capsys):
    _, path = measured
    base = ["calibrate", str(path), "--out", str(tmp_path / "x.toml")]
    for extra, message in (
        (["--params", "k99"], "no shaft called 'k99'"),
        (["--params", "k1", "--min-mac", "2"], "must be in [0, 1], got 2.0 (--min-mac)"),
        (["--params", "k1", "--tolerance", "0"], "(--tolerance)"),
    ):
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
        assert message in err
    assert not (tmp_path / "x.toml").exists()


# -- the demo's measurement ---------------------------------------------------------------


@pytest.fixture(scope="module")
def demo_results(tmp_path_factory):
    """The demo's results file (the model sweep coarse: calibration reads only the
    measurement)."""
    out = tmp_path_factory.mktemp("demo")
    assert main(["demo", "--out", str(out), "--sweep-step", "2500"]) == 0
    return out / "results.h5"


DEMO_PARAMS = "k1,k2,k3,k5,k7,k8,k9,k11"


def test_demo_measurement_keeps_what_it_cannot_determine(demo_results, tmp_path, capsys):
    """One resonance (55.4 Hz) pairs with the model's 58.6 Hz mode: k1 is fitted, the seven
    others stay x1 and their stiffnesses are written unchanged. The demo's stand-in bench
    gives every station the same amplitude, unlike the model's mode (MAC 0.27), so this
    takes --min-mac 0; by default the command refuses and says why."""
    out = tmp_path / "calibrated.toml"
    args = ["calibrate", str(demo_results), "--params", DEMO_PARAMS]
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "has another shape (MAC 0.27 < 0.8)" in err and not out.exists()

    assert main([*args, "--out", str(out), "--min-mac", "0"]) == 0
    shown = capsys.readouterr().out
    assert shown.count("fixed at x1: ") == 7
    # the 34.5 Hz peak sits at the sweep's start (the curve does not fall to half power
    # below it): an edge resonance, left out of the fit, like the paper's first one
    assert "unpaired measured 88." in shown and "34." not in shown.split("paired resonances")[1]
    paper = {s.name: s.stiffness for s in load_driveline("paper-2020").shafts}
    written = {s.name: s.stiffness for s in load_driveline(out).shafts}
    for name in DEMO_PARAMS.split(",")[1:]:
        assert written[name] == paper[name], name
    assert written["k1"] == pytest.approx(paper["k1"] * (55.4 / 58.56) ** 2, rel=0.01)
    assert "x0.8" in out.read_text().splitlines()[0]


DRIVELINE = """[[inertia]]
name = "motor"
inertia = {inertia}
station = "input"
[[inertia]]
name = "load"
inertia = 0.2
[[shaft]]
between = ["motor", "load"]
k = 1e4
[excitation]
node = "motor"
torque_amplitude = 10.0
"""


@pytest.mark.parametrize("command", ["modal", "simulate"])
@pytest.mark.parametrize(
    ("text", "where", "message"),
    [
        (DRIVELINE.format(inertia="1e-300"), "inertia 'motor'.inertia", "must be 1e-09 ... 1e+06"),
        (DRIVELINE.format(inertia="nan"), "inertia 'motor'.inertia", "must be a number, got nan"),
        (DRIVELINE.format(inertia="0.1") + '[[inertia]]\nname = "lone"\ninertia = 1.0\n',
         "inertia 'lone'", "is connected to nothing"),
    ],
)  # fmt: skip
def test_models_beyond_the_limits_are_refused_in_one_line(
    capsys, tmp_path, command, text, where, message
):
    """1e-300 kg m^2 was a numba TypingError in simulate and a 1.6e151 Hz mode in modal."""
    model = tmp_path / "m.toml"
    model.write_text(text)
    out = tmp_path / "s.h5"
    args = ("-o", str(out)) if command == "simulate" else ()
    code, _, err = run_cli(capsys, command, "--model", str(model), *args)
    assert_one_line_error(code, err, f"{message}", f"({model}: {where})")
    assert not out.exists()


@pytest.mark.parametrize("kind", ["random bytes", "fifo", "folder"])
def test_a_model_file_that_is_no_text_file_is_one_line(capsys, tmp_path, kind):
    """Was a UnicodeDecodeError; a FIFO must not hang."""
    import os

    model = tmp_path / "m.toml"
    if kind == "random bytes":
        model.write_bytes(os.urandom(64) + b"\xff")
    elif kind == "fifo":
        os.mkfifo(model)
    else:
        model.mkdir()
    code, _, err = run_cli(capsys, "modal", "--model", str(model))
    what = "not UTF-8 text" if kind == "random bytes" else "not a regular file"
    assert_one_line_error(code, err, f"model description is {what}", f"({model})")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--rpm", "1000:1001:0.001"), "its step must be 0.1 ... 10000 rpm, got 0.001 (--rpm)"),
        (("--rpm", "1000:90000:30000"), "its step must be 0.1 ... 10000 rpm, got 30000 (--rpm)"),
        (("--mode", "runup", "--duration", "1e7"), "must be in (0, 1e+06] s (--duration)"),
        (("--td2", "1e300"), "torque_amplitude=1e+300 must be 0 ... 1e+07 N m (--td2)"),
        (("--spectrum-rpm", "1e6"), "must be in (0, 100000] rpm (--spectrum-rpm)"),
        (("--spectrum-rpm", "0.01", "--rpm", "1000:1100:50"), "RK4 steps, more than 1e+09"),
    ],
)
def test_simulate_refuses_sweeps_beyond_the_limits(capsys, tmp_path, args, message):
    """docs/model.md, "Limits": refused before anything is integrated or written; the
    spectra at 0.01 rpm would integrate for 1.2e10 steps."""
    out = tmp_path / "s.h5"
    code, _, err = run_cli(capsys, "simulate", "-o", str(out), *args)
    where = "(--spectrum-rpm)" if "0.01" in args else ""
    assert_one_line_error(code, err, message, where)
    assert list(tmp_path.iterdir()) == []
