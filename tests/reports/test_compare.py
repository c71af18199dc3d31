"""compare: a synthetic measured/simulated pair with known frequency offsets; like with like on
mixed stations (encoders, accelerometers with and without radius, a gear body, a station the
model lacks, a unit that differs); files without the quantity attribute; the command."""

from __future__ import annotations

import html
import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from torsionlab.acquisition.channels import SampledChannel
from torsionlab.cli import app, main
from torsionlab.model.description import load_driveline
from torsionlab.model.output import write_sweep
from torsionlab.model.simulate import SweepResult
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.quantities import channel_attributes
from torsionlab.processing.results import RunResults, StationResult, read_results, write_results
from torsionlab.processing.rpmbins import RpmCurve
from torsionlab.reports.compare import compare, curve_correlation, write_comparison

MEASURED_HZ = (35.0, 55.7, 88.3)
OFFSETS_PCT = (-4.857, -4.309, +5.663)  # the paper's model against its bench, in our convention
SIMULATED_HZ = [f * (1 + d / 100) for f, d in zip(MEASURED_HZ, OFFSETS_PCT, strict=True)]
RPM = np.arange(800.0, 3000.0, 1.0)
OMEGA = 2.0 * RPM / 60 * 2 * np.pi  # the 2nd order, rad/s
RADIUS = 0.05  # m


def curve(rpm, modes_hz, zeta=0.005, order=2.0):
    """RMS of a sum of SDOF responses excited by the order (rad)."""
    f = order * rpm / 60
    total = np.zeros(rpm.size, complex)
    for fn in modes_hz:
        r = f / fn
        total += 1e-4 / (1 - r**2 + 2j * zeta * r)
    return np.abs(total)


def station_result(name, station, unit, rms, *, kind="torsional", attributes=None):
    return StationResult(
        name=name,
        kind=kind,
        station=station,
        unit=unit,
        rms=RpmCurve(RPM, rms, np.ones(RPM.size, int), np.zeros(RPM.size), 2.0, "up"),
        order_rpm=np.empty(0),
        order_magnitude=np.empty(0),
        peaks=find_resonances(RPM, rms, order=2.0),
        attributes=attributes or {},
    )


def write_curves(path: Path, stations: list[StationResult]) -> Path:
    results = RunResults(path, "0" * 64, "id", ProcessingParameters(bin_rpm=2.0), "enc",
                         RPM, RPM, stations, [])  # fmt: skip
    return write_results(results, path)


def results_file(path: Path, station: str, unit: str, modes_hz, *, name=None, kind="torsional"):
    return write_curves(path, [station_result(name or station, station, unit, curve(RPM, modes_hz),
                                              kind=kind)])  # fmt: skip


@pytest.fixture
def pair(tmp_path):
    measured = results_file(tmp_path / "measured.h5", "rear_axle_input", "rad", MEASURED_HZ,
                            name="enc_rear_axle_input")  # fmt: skip
    # the model has one more resonance, far from every measured one: left unmatched
    simulated = results_file(tmp_path / "simulated.h5", "rear_axle_input", "rad",
                             [*SIMULATED_HZ, 75.0], kind="simulated")  # fmt: skip
    return measured, simulated


def test_known_offsets_are_reported(pair):
    measured, simulated = pair
    result = compare(read_results(measured), read_results(simulated), tolerance=0.1)
    assert [round(m.measured.frequency_hz, 1) for m in result.modes] == [35.0, 55.7, 88.3]
    for mode, offset in zip(result.modes, OFFSETS_PCT, strict=True):
        assert mode.error_pct == pytest.approx(offset, abs=0.1)  # percentage points
        assert mode.amplitude_ratio == pytest.approx(1.0, rel=0.2)
        assert (mode.channel, mode.quantity, mode.unit) == ("enc_rear_axle_input", "angle", "rad")
    (lone,) = result.unmatched
    assert lone["side"] == "simulated" and lone["frequency_hz"] == pytest.approx(75.0, rel=0.01)
    # Pearson correlation of the two curves on the measured speeds (sharp peaks 5 % apart
    # hardly overlap: near 0); the same curve at another scale correlates to 1
    m, s = read_results(measured).stations, read_results(simulated).stations
    a, b = m["enc_rear_axle_input"], s["rear_axle_input"]
    expected = np.corrcoef(a.rms, np.interp(a.rpm, b.rpm, b.rms))[0, 1]
    assert result.correlation["enc_rear_axle_input"] == pytest.approx(expected, abs=1e-12)
    assert curve_correlation(a.rpm, a.rms, a.rpm, 3 * a.rms) == pytest.approx(1.0)


def test_unmatched_peaks_are_not_forced_into_pairs(pair):
    measured, simulated = pair
    tight = compare(read_results(measured), read_results(simulated), tolerance=0.03)
    assert tight.modes == []  # every offset is above 3 %
    assert len([u for u in tight.unmatched if u["side"] == "measured"]) == 3


def accelerometer(**mounting) -> dict:
    spec = SampledChannel(name="acc", fs=1000.0, unit="m/s^2", quantity="acceleration",
                          **mounting)  # fmt: skip
    return channel_attributes(spec)


@pytest.fixture
def mixed(tmp_path):
    """A bench with an encoder and a tangential accelerometer (radius 0.05 m) on one station,
    an accelerometer without radius, one on the pinion body's z axis and one without axis
    there, a laser vibrometer's angular velocity, an angle in degrees, a station the model
    lacks; the model (written by write_sweep) with the same modes shifted by the offsets."""
    angle_m, angle_s = curve(RPM, MEASURED_HZ), curve(RPM, [*SIMULATED_HZ, 75.0])
    measured = write_curves(tmp_path / "measured.h5", [
        station_result("enc_transmission_output", "transmission_output", "rad", angle_m),
        station_result("acc_gearbox", "transmission_output", "m/s^2",
                       RADIUS * OMEGA**2 * angle_m, kind="sampled",
                       attributes=accelerometer(radius=RADIUS)),
        station_result("acc_support", "drive_shaft", "m/s^2", OMEGA**2 * angle_m,
                       kind="sampled", attributes=accelerometer()),
        station_result("acc_pinion_z", "pinion_body", "m/s^2", 1e-3 * OMEGA**2 * angle_m,
                       kind="sampled", attributes=accelerometer(axis="z")),
        station_result("acc_pinion", "pinion_body", "m/s^2", 1e-3 * OMEGA**2 * angle_m,
                       kind="sampled", attributes=accelerometer()),
        station_result("lv_input", "input", "rad/s", OMEGA * angle_m, kind="sampled",
                       attributes={"quantity": "angular_velocity"}),
        station_result("angle_input_deg", "input", "deg", np.degrees(angle_m), kind="sampled",
                       attributes={"quantity": "angle"}),
        station_result("acc_housing", "housing", "m/s^2", OMEGA**2 * angle_m, kind="sampled",
                       attributes=accelerometer(radius=RADIUS)),
    ])  # fmt: skip
    stations = ["drive_shaft", "input", "transmission_output"]
    sweep = SweepResult(
        rpm=RPM,
        stations=stations,
        rms=np.column_stack([angle_s] * 3),
        windows=np.full(RPM.size, 2),
        settled=np.ones(RPM.size, bool),
        rhs_evaluations=0,
        wall_s=0.0,
        step_s=np.full(RPM.size, 1e-4),
        velocity_rms=np.column_stack([OMEGA * angle_s] * 3),
        acceleration_rms=np.column_stack([OMEGA**2 * angle_s] * 3),
        body_translations=["pinion_body.x", "pinion_body.y", "pinion_body.z"],
        body_acceleration_rms=np.column_stack([k * 1e-3 * OMEGA**2 * angle_s for k in (3, 2, 1)]),
    )
    simulated, _ = write_sweep(sweep, load_driveline("paper-2020"), tmp_path / "simulated.h5")
    return measured, simulated


def test_like_is_compared_with_like(mixed):
    result = compare(*(read_results(p) for p in mixed), tolerance=0.1)
    pairs = {p.measured.name: p for p in result.pairs}
    assert {name: (p.simulated.name, p.quantity, p.unit) for name, p in pairs.items()} == {
        "enc_transmission_output": ("transmission_output", "angle", "rad"),
        "acc_gearbox": ("transmission_output.angular_acceleration * 0.05 m", "acceleration",
                        "m/s^2"),
        "acc_pinion_z": ("pinion_body.z.acceleration", "acceleration", "m/s^2"),
        "lv_input": ("input.angular_velocity", "angular_velocity", "rad/s"),
    }  # fmt: skip
    # every pair: the same modes at the known offsets; the amplitudes in one unit (the
    # tangential accelerometer's against the model's angular acceleration times 0.05 m)
    for name in pairs:
        modes = [m for m in result.modes if m.channel == name]
        assert [round(m.measured.frequency_hz, 1) for m in modes] == list(MEASURED_HZ), name
        for mode, offset in zip(modes, OFFSETS_PCT, strict=True):
            assert mode.error_pct == pytest.approx(offset, abs=0.1), name
            # the acceleration peaks of the shifted model modes scale by (1 + offset)^2
            assert mode.amplitude_ratio == pytest.approx(1.0, rel=0.15), name
        assert pairs[name].correlation is not None
    reasons = {n.measured.name: n.reason for n in result.not_comparable}
    assert set(reasons) == {"acc_support", "acc_pinion", "angle_input_deg", "acc_housing"}
    assert "without radius" in reasons["acc_support"] and "drive_shaft" in reasons["acc_support"]
    assert "without axis" in reasons["acc_pinion"]
    assert "units differ" in reasons["angle_input_deg"] and "'deg'" in reasons["angle_input_deg"]
    assert reasons["acc_housing"] == "station 'housing' is not in the model"
    # nothing not comparable is ever matched or left unmatched
    assert not {m.channel for m in result.modes} & set(reasons)
    assert not {u["channel"] for u in result.unmatched} & set(reasons)


def test_outputs_name_the_one_quantity(mixed, tmp_path):
    result = compare(*(read_results(p) for p in mixed), tolerance=0.1)
    out = write_comparison(result, tmp_path / "cmp")
    summary = json.loads((out / "compare.json").read_text())
    assert [p["measured"] for p in summary["pairs"]] == [p.measured.name for p in result.pairs]
    assert {n["measured"]: n["reason"] for n in summary["not_comparable"]} == {
        n.measured.name: n.reason for n in result.not_comparable
    }
    assert all(m["quantity"] and m["unit"] for m in summary["modes"])
    headers = {p.name: p.read_text().splitlines()[0] for p in out.glob("overlay_*.csv")}
    assert headers == {
        "overlay_enc_transmission_output.csv": "rpm,measured_rad,simulated_rad",
        "overlay_acc_gearbox.csv": "rpm,measured_m/s^2,simulated_m/s^2",
        "overlay_acc_pinion_z.csv": "rpm,measured_m/s^2,simulated_m/s^2",
        "overlay_lv_input.csv": "rpm,measured_rad/s,simulated_rad/s",
    }
    # the model's tangential acceleration in the CSV: its angular acceleration x 0.05 m
    rows = np.loadtxt(out / "overlay_acc_gearbox.csv", delimiter=",", skiprows=1)
    expected = RADIUS * (OMEGA**2 * curve(RPM, [*SIMULATED_HZ, 75.0]))
    assert rows[:, 2] == pytest.approx(expected, rel=1e-5)


def test_report_shows_the_same(mixed, tmp_path):
    from torsionlab.reports.report import write_report

    measured, simulated = (read_results(p) for p in mixed)
    result = compare(measured, simulated, tolerance=0.1)
    path, _ = write_report(measured, simulated, result, load_driveline("paper-2020"),
                           tmp_path / "report.html")  # fmt: skip
    text = html.unescape(path.read_text())
    assert "Not comparable" in text and "Curves compared" in text
    for lone in result.not_comparable:
        assert lone.reason in text
    assert "acc_gearbox: acceleration (m\\u002fs^2) model" in text  # the overlay's trace


def test_files_without_the_quantity_attribute(tmp_path):
    """Results written before the attribute existed: the quantity from kind and unit; an
    accelerometer (m/s^2) is then not comparable, an encoder's angle is."""
    angle = curve(RPM, MEASURED_HZ)
    measured = write_curves(tmp_path / "measured.h5", [
        station_result("enc_input", "input", "rad", angle),
        station_result("acc_input", "input", "m/s^2", OMEGA**2 * angle, kind="sampled"),
    ])  # fmt: skip
    simulated = write_curves(tmp_path / "simulated.h5", [
        station_result("input", "input", "rad", angle, kind="simulated"),
    ])  # fmt: skip
    for path in (measured, simulated):
        with h5py.File(path, "r+") as f:
            for group in f["stations"].values():
                del group.attrs["quantity"]
    m, s = read_results(measured), read_results(simulated)
    assert [c.quantity for c in m.stations.values()] == ["angle", "acceleration"]
    assert s.stations["input"].quantity == "angle"
    result = compare(m, s)
    assert [p.measured.name for p in result.pairs] == ["enc_input"]
    (lone,) = result.not_comparable
    assert lone.measured.name == "acc_input" and "without radius" in lone.reason


def test_compare_command(pair, tmp_path, capsys):
    measured, simulated = pair
    out = tmp_path / "cmp"
    assert main(["compare", str(measured), str(simulated), "--json", "--out", str(out),
                 "--tolerance", "10"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["modes"]) == 3 and len(summary["unmatched"]) == 1
    assert set(summary["modes"][0]) >= {"measured_hz", "simulated_hz", "error_pct",
                                        "measured_rpm", "simulated_rpm", "amplitude_ratio"}  # fmt: skip
    assert summary["correlation"] == pytest.approx(summary["pairs"][0]["correlation"])
    assert summary["not_comparable"] == []
    assert json.loads((out / "compare.json").read_text())["modes"] == summary["modes"]
    text = (out / "overlay_enc_rear_axle_input.csv").read_text()
    assert text.startswith("rpm,measured_rad,simulated_rad\n")
    # outputs are not overwritten without --force
    assert main(["compare", str(measured), str(simulated), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["compare", str(measured), str(simulated), "--station", "nowhere"]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert main(["compare", str(measured), str(tmp_path / "missing.h5")]) == 2
    assert "not found" in capsys.readouterr().err


def test_compare_command_says_not_comparable(mixed):
    result = CliRunner().invoke(app, ["compare", *map(str, mixed), "--tolerance", "10"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    (support,) = [line for line in lines if "acc_support" in line]
    assert support.strip().startswith("not comparable: acc_support (acceleration, m/s^2):")
    assert "without radius" in support
    assert any(line.strip().startswith("compared acc_gearbox with") for line in lines)
    assert sum("not comparable" in line for line in lines) == 4
    # the --station filter keeps the listing for that station
    result = CliRunner().invoke(app, ["compare", *map(str, mixed), "--station", "drive_shaft"])
    assert result.exit_code == 0 and "not comparable: acc_support" in result.output
