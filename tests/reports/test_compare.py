"""compare: a synthetic measured/simulated pair with known frequency offsets; like with like on
mixed stations (encoders, accelerometers with and without radius, a gear body, a station the
model lacks, a unit that differs); files without the quantity attribute; the pandas tables and
the repr."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from torsionlab.processing.results import read_results
from torsionlab.reports.compare import compare, curve_correlation, write_comparison

from support.resonances import (
    MEASURED_HZ,
    OFFSETS_PCT,
    OMEGA,
    RADIUS,
    RPM,
    SIMULATED_HZ,
    curve,
    station_result,
    write_curves,
)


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


def test_tables_have_a_row_per_mode_curve_and_lone_peak(mixed):
    result = compare(*(read_results(p) for p in mixed), tolerance=0.1)
    modes = result.modes_frame()
    assert list(modes.columns) == list(result.modes[0].as_dict())
    assert len(modes) == len(result.modes)
    assert modes.error_pct.tolist() == pytest.approx([m.error_pct for m in result.modes])
    assert modes.measured_hz.dtype == np.float64
    pairs = result.pairs_frame()
    assert len(pairs) == len(result.pairs) + len(result.not_comparable)
    comparable = pairs[pairs.comparable]
    assert comparable.measured.tolist() == [p.measured.name for p in result.pairs]
    assert comparable.reason.isna().all()
    lacking = pairs[~pairs.comparable].set_index("measured")
    assert lacking.reason.to_dict() == {n.measured.name: n.reason for n in result.not_comparable}
    assert lacking.simulated.isna().all() and lacking.correlation.isna().all()
    unmatched = result.unmatched_frame()
    assert unmatched.to_dict("records") == result.unmatched


def test_tables_of_a_comparison_without_modes_are_typed_and_empty(pair):
    measured, simulated = pair
    tight = compare(read_results(measured), read_results(simulated), tolerance=0.03)
    modes = tight.modes_frame()
    assert modes.empty and modes.error_pct.dtype == np.float64
    assert "measured_hz" in modes.columns and "simulated_damping" in modes.columns


def test_the_repr_counts_and_lists_the_errors(pair):
    measured, simulated = pair
    result = compare(read_results(measured), read_results(simulated), tolerance=0.1)
    assert repr(result) == (
        "<Comparison: 1 pair, 0 not comparable, 3 modes matched (errors -4.9, -4.3, +5.7 %), "
        "1 peak unmatched; tolerance 10 %>"
    )
    tight = compare(read_results(measured), read_results(simulated), tolerance=0.03)
    assert "0 modes matched, 7 peaks unmatched; tolerance 3 %" in repr(tight)
