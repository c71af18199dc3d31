"""Calibration: known answers, identifiability, shape pairing."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from torsionlab.errors import ConfigError, ModelError
from torsionlab.model.calibrate import MAX_CONDITION, calibrate, mac
from torsionlab.model.description import parse_driveline
from torsionlab.model.response import harmonic_response, response_order
from torsionlab.processing.peaks import find_resonances
from torsionlab.processing.results import ResultsFile, StationCurve, read_results

from support.drivelines import TRUE

#: Speed bins of a measured RMS curve, as ``process`` makes them (25 rpm).
BIN_RPM = 25.0


def five_dof_chain(factors: dict[str, float] | None = None):
    """Friswell et al. (2010), ch. 9, 5-DOF chain (81.2, 141.2, 379.0, 536.4 Hz; the one of
    test_modal.py), every node a station, 2 % shaft damping, the input torque's 2nd order
    on n0, and a 0.1 g tip behind a 1e8 N m/rad coupling that no mode below 150 kHz
    deforms. ``factors`` scale the named shafts."""
    factors = factors or {}
    inertias = (3.5e-3, 3.5e-3, 3.5e-3, 0.15, 0.05)
    shafts = {"k1": 12e3, "k2": 12e3, "k3": 14e3, "k4": 10e3}
    text = "[excitation]\nnode = 'n0'\ntorque_amplitude = 10.0\norder = 2\n"
    text += "".join(
        f"[[inertia]]\nname = 'n{i}'\ninertia = {j!r}\nstation = 's{i}'\n"
        for i, j in enumerate(inertias)
    )
    text += "[[inertia]]\nname = 'tip'\ninertia = 1e-4\n"
    ends = [("n0", "n1"), ("n1", "n2"), ("n2", "n3"), ("n3", "n4"), ("n4", "tip")]
    for (name, k), (a, b) in zip({**shafts, "coupling": 1e8}.items(), ends, strict=True):
        text += (
            f"[[shaft]]\nname = '{name}'\nbetween = ['{a}', '{b}']\n"
            f"k = {k * factors.get(name, 1.0)!r}\ndamping_ratio = 0.02\n"
        )
    return parse_driveline(text)


def hub_with_two_branches(factors: dict[str, float] | None = None):
    """A 0.5 kg m^2 hub driven by the 2nd order, with two 0.01 kg m^2 branches tuned to 50
    and 54 Hz: two close modes, each moving its own branch."""
    factors = factors or {}
    text = "[excitation]\nnode = 'hub'\ntorque_amplitude = 10.0\n"
    text += "".join(
        f"[[inertia]]\nname = '{n}'\ninertia = {j}\nstation = '{n}'\n"
        for n, j in (("hub", 0.5), ("a", 0.01), ("b", 0.01))
    )
    for branch, hz in (("a", 50.0), ("b", 54.0)):
        k = (2 * math.pi * hz) ** 2 * 0.01 * factors.get(f"k{branch}", 1.0)
        text += (
            f"[[shaft]]\nname = 'k{branch}'\nbetween = ['hub', '{branch}']\nk = {k!r}\n"
            "damping_ratio = 0.02\n"
        )
    return parse_driveline(text)


def measured_from(driveline, rpm_range, *, noise=0.0, seed=7, shapes=True) -> ResultsFile:
    """A 'measurement' of a driveline: every station's RMS angle in 25 rpm bins (with
    ``noise``, relative, seeded), peaks found as ``process`` finds them. Without
    ``shapes`` every station gets the first station's curve (a flat shape)."""
    rpm = np.arange(rpm_range[0], rpm_range[1] + BIN_RPM / 2, BIN_RPM)
    curves = harmonic_response(driveline, rpm)
    first = next(iter(curves.values()))
    rng = np.random.default_rng(seed)
    order = response_order(driveline)
    stations = {}
    for station, rms in curves.items():
        rms = (rms if shapes else first) * (1 + noise * rng.standard_normal(rpm.size))
        stations[f"enc_{station}"] = StationCurve(
            f"enc_{station}", station, "torsional", "rad", rpm, rms,
            find_resonances(rpm, rms, order=order),
        )  # fmt: skip
    return ResultsFile(Path("measured.h5"), order, stations, {})


CHAIN_TRUTH = {"k1": 1.15, "k3": 1.1, "k4": 0.9, "coupling": 1.5}


@pytest.mark.parametrize("noise", [0.0, 0.005], ids=["exact", "0.5% noise"])
def test_known_answer_on_a_textbook_chain(noise):
    """'Measured' from the chain with k1 x1.15, k3 x1.1, k4 x0.9 (and the coupling x1.5,
    which no resonance sees), calibrated from the nominal chain: three resonances in range
    (77, 146, 401 Hz measured; 81, 141, 379 Hz at the start), so at most three factors. k4, k3, k1 are recovered within 1 %; k2
    is fixed (three resonances, three better factors) and the coupling stays exactly at 1
    as not identifiable, its stiffness written unchanged."""
    start = five_dof_chain()
    measured = measured_from(five_dof_chain(CHAIN_TRUTH), (1000, 14000), noise=noise)
    result = calibrate(start, measured, ["k1", "k2", "k3", "k4", "coupling"])
    assert [round(p.measured_hz) for p in result.pairs] == [77, 146, 401]
    assert set(result.fitted) == {"k1", "k3", "k4"}
    for name in result.fitted:
        assert result.factors[name] == pytest.approx(CHAIN_TRUTH[name], rel=0.01), name
    assert result.factors["coupling"] == 1.0 and result.factors["k2"] == 1.0
    assert "moves no paired resonance" in result.fixed["coupling"]
    assert "3 paired resonances determine at most 3 factors" in result.fixed["k2"]
    stiffness = {s.name: s.stiffness for s in result.driveline.shafts}
    assert stiffness["coupling"] == 1e8 and stiffness["k2"] == 12e3
    assert max(abs(p.error_before_pct) for p in result.pairs) > 4
    assert max(abs(p.error_after_pct) for p in result.pairs) < 0.05
    assert result.singular_values.size == 3
    assert 1 < result.condition_number < MAX_CONDITION
    assert set(result.standard_error_pct) == {"k1", "k3", "k4"}
    # the sensitivity of a mode to all stiffnesses together is 0.5 (f ~ sqrt(k)); the
    # coupling's column is zero to four places
    assert np.abs(result.sensitivity[:, 4]).max() < 1e-4
    assert result.sensitivity[:, :4].sum(axis=1) == pytest.approx(0.5, abs=0.02)


def test_a_factor_that_acts_as_a_combination_of_others_is_fixed():
    """Without k4 the 81 Hz mode (the heavy n3, n4 on k4) moves with none of k1-k3: two
    resonances are left to fit three factors, and k2's effect is a combination of k3's
    and k1's."""
    measured = measured_from(five_dof_chain(CHAIN_TRUTH), (1000, 14000))
    result = calibrate(five_dof_chain(), measured, ["k1", "k2", "k3"])
    assert result.fitted == ["k3", "k1"]
    assert "acts as a combination of k3, k1" in result.fixed["k2"]


def test_shapes_pair_two_close_modes_that_frequency_alone_swaps():
    """Model branches at 50.7 (a) and 54.8 Hz (b); measured with ka x1.12, kb x1.15: 53.7
    (a) and 58.9 Hz (b). By frequency, the measured 53.7 Hz goes to the model's 54.8 Hz
    (2 % away, branch b) and the fit goes wrong; by shape (MAC) each goes to its branch
    and both factors come back within 1 %."""
    truth = {"ka": 1.12, "kb": 1.15}
    measured = measured_from(hub_with_two_branches(truth), (1000, 2400))
    start = hub_with_two_branches()

    by_shape = calibrate(start, measured, ["ka", "kb"])
    assert [(round(p.measured_hz, 1), round(p.model_hz_before, 1)) for p in by_shape.pairs] == [
        (53.7, 50.7),
        (58.9, 54.9),
    ]
    assert all(p.shape_checked and p.mac > 0.99 for p in by_shape.pairs)
    for name, factor in truth.items():
        assert by_shape.factors[name] == pytest.approx(factor, rel=0.01), name

    by_frequency = calibrate(start, measured, ["ka", "kb"], min_mac=0)
    first = by_frequency.pairs[0]
    assert round(first.measured_hz, 1) == 53.7 and first.model_hz_before > 54
    assert first.mac < 0.5 and not first.shape_checked
    assert by_frequency.factors["kb"] != pytest.approx(truth["kb"], rel=0.05)


def test_a_measured_shape_unlike_every_model_mode_does_not_pair():
    """The same curve at every station (a flat shape, as the demo's stand-in bench makes)
    against branch modes: within the tolerance in frequency, but MAC below 0.8: no pair,
    and the error says why."""
    measured = measured_from(hub_with_two_branches({"ka": 1.12}), (1000, 2400), shapes=False)
    with pytest.raises(ModelError, match=r"has another shape \(MAC 0\.\d+ < 0\.8\)"):
        calibrate(hub_with_two_branches(), measured, ["ka"])


def test_mac():
    assert mac([1.0, 2.0, 3.0], [2.0, 4.0, 6.0]) == pytest.approx(1.0)
    assert mac([1.0, 0.0], [0.0, 1.0]) == 0.0
    assert mac([0.0, 0.0], [1.0, 1.0]) == 0.0
    assert mac([1.0, 1.0], [1.0, 0.0]) == pytest.approx(0.5)


def test_bad_arguments_name_what_is_wrong():
    chain = five_dof_chain()
    measured = measured_from(chain, (1000, 14000))
    with pytest.raises(ConfigError, match="no shaft called 'k9'"):
        calibrate(chain, measured, ["k1", "k9"])
    with pytest.raises(ConfigError, match="'k1' is named twice"):
        calibrate(chain, measured, ["k1", "k1"])
    with pytest.raises(ValueError, match=r"min_mac=1\.5"):
        calibrate(chain, measured, ["k1"], min_mac=1.5)
    with pytest.raises(ValueError, match="bounds="):
        calibrate(chain, measured, ["k1"], bounds=(2.0, 4.0))
    elsewhere = ResultsFile(
        Path("other.h5"), 2.0,
        {"x": replace(next(iter(measured.stations.values())), station="gearbox")}, {},
    )  # fmt: skip
    with pytest.raises(ConfigError, match="shares no station"):
        calibrate(chain, elsewhere, ["k1"])


def test_two_stiffness_factors_are_recovered(measured):
    paper, path = measured
    result = calibrate(paper, read_results(path), ["k1", "k11"])
    for name, factor in TRUE.items():
        assert result.factors[name] == pytest.approx(factor, rel=0.01), name
    assert max(abs(p.error_after_pct) for p in result.pairs) < 0.5
    assert max(abs(p.error_before_pct) for p in result.pairs) > 3
    assert result.fixed == {}
    assert all(p.mac is not None and p.mac > 0.95 for p in result.pairs)


def test_the_paper_model_fits_what_its_two_resonances_determine(measured):
    """Eight shafts asked, two resonances (64.2 and 105.7 Hz): k1 and k11 are fitted (and
    recovered), the six others stay at 1 - k5 (479e3 N m/rad between stiff neighbours)
    because it moves neither resonance."""
    paper, path = measured
    asked = ["k1", "k2", "k3", "k5", "k7", "k8", "k9", "k11"]
    result = calibrate(paper, read_results(path), asked)
    assert result.fitted == ["k1", "k11"]
    assert set(result.fixed) == set(asked) - {"k1", "k11"}
    assert "moves no paired resonance" in result.fixed["k5"]
    assert all(result.factors[n] == 1.0 for n in result.fixed)
    assert result.factors["k11"] == pytest.approx(TRUE["k11"], rel=0.01)
