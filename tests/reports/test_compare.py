"""compare: a synthetic measured/simulated pair with known frequency offsets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from torsionlab.cli import main
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.resultsfile import read_results
from torsionlab.processing.rpmbins import RpmCurve
from torsionlab.processing.runprocess import (
    ProcessingParameters,
    RunResults,
    StationResult,
    write_results,
)
from torsionlab.reports.compare import compare

MEASURED_HZ = (35.0, 55.7, 88.3)
OFFSETS_PCT = (-4.857, -4.309, +5.663)  # the paper's model against its bench, in our convention


def curve(rpm, modes_hz, zeta=0.005, order=2.0):
    """RMS of a sum of SDOF responses excited by the order (rad)."""
    f = order * rpm / 60
    total = np.zeros(rpm.size, complex)
    for fn in modes_hz:
        r = f / fn
        total += 1e-4 / (1 - r**2 + 2j * zeta * r)
    return np.abs(total)


def results_file(path: Path, station: str, unit: str, modes_hz, *, name=None, kind="torsional"):
    rpm = np.arange(800.0, 3000.0, 1.0)
    rms = curve(rpm, modes_hz)
    station_result = StationResult(
        name=name or station,
        kind=kind,
        station=station,
        unit=unit,
        rms=RpmCurve(rpm, rms, np.ones(rpm.size, int), np.zeros(rpm.size), 2.0, "up"),
        order_rpm=np.empty(0),
        order_magnitude=np.empty(0),
        peaks=find_resonances(rpm, rms, order=2.0),
    )
    results = RunResults(path, "0" * 64, "id", ProcessingParameters(bin_rpm=2.0), station,
                         rpm, rpm, [station_result], [])  # fmt: skip
    return write_results(results, path)


@pytest.fixture
def pair(tmp_path):
    simulated_hz = [f * (1 + d / 100) for f, d in zip(MEASURED_HZ, OFFSETS_PCT, strict=True)]
    measured = results_file(tmp_path / "measured.h5", "rear_axle_input", "rad", MEASURED_HZ,
                            name="enc_rear_axle_input")  # fmt: skip
    # the model has one more resonance, far from every measured one: left unmatched
    simulated = results_file(tmp_path / "simulated.h5", "rear_axle_input", "rad",
                             [*simulated_hz, 75.0], kind="simulated")  # fmt: skip
    return measured, simulated


def test_known_offsets_are_reported(pair):
    measured, simulated = pair
    result = compare(read_results(measured), read_results(simulated), tolerance=0.1)
    assert [round(m.measured.frequency_hz, 1) for m in result.modes] == [35.0, 55.7, 88.3]
    for mode, offset in zip(result.modes, OFFSETS_PCT, strict=True):
        assert mode.error_pct == pytest.approx(offset, abs=0.1)  # percentage points
        assert mode.amplitude_ratio == pytest.approx(1.0, rel=0.2)
    (lone,) = result.unmatched
    assert lone["side"] == "simulated" and lone["frequency_hz"] == pytest.approx(75.0, rel=0.01)
    # Pearson correlation of the two curves on the measured speeds (sharp peaks 5 % apart
    # hardly overlap: near 0); the same curve at another scale correlates to 1
    m, s = read_results(measured).stations, read_results(simulated).stations
    a, b = m["enc_rear_axle_input"], s["rear_axle_input"]
    expected = np.corrcoef(a.rms, np.interp(a.rpm, b.rpm, b.rms))[0, 1]
    assert result.correlation["rear_axle_input"] == pytest.approx(expected, abs=1e-12)
    from torsionlab.reports.compare import curve_correlation

    assert curve_correlation(a.rpm, a.rms, a.rpm, 3 * a.rms) == pytest.approx(1.0)


def test_unmatched_peaks_are_not_forced_into_pairs(pair):
    measured, simulated = pair
    tight = compare(read_results(measured), read_results(simulated), tolerance=0.03)
    assert tight.modes == []  # every offset is above 3 %
    assert len([u for u in tight.unmatched if u["side"] == "measured"]) == 3


def test_compare_command(pair, tmp_path, capsys):
    measured, simulated = pair
    out = tmp_path / "cmp"
    assert main(["compare", str(measured), str(simulated), "--json", "--out", str(out),
                 "--tolerance", "10"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert len(summary["modes"]) == 3 and len(summary["unmatched"]) == 1
    assert set(summary["modes"][0]) >= {"measured_hz", "simulated_hz", "error_pct",
                                        "measured_rpm", "simulated_rpm", "amplitude_ratio"}  # fmt: skip
    assert summary["correlation"] == pytest.approx(
        summary["correlation_by_station"]["rear_axle_input"]
    )
    assert json.loads((out / "compare.json").read_text())["modes"] == summary["modes"]
    assert (out / "overlay_rear_axle_input.csv").read_text().startswith("rpm,measured_rad")
    # outputs are not overwritten without --force
    assert main(["compare", str(measured), str(simulated), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["compare", str(measured), str(simulated), "--station", "nowhere"]) == 2
    assert "nowhere" in capsys.readouterr().err
    assert main(["compare", str(measured), str(tmp_path / "missing.h5")]) == 2
    assert "not found" in capsys.readouterr().err
