"""RMS per speed bin and rpm maps against known answers."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.errors import ProcessingError
from torsionlab.processing.rpmbins import RpmBinner, RpmMap, rms_per_rpm, speed_rising


def _runup(seconds: float = 20.0, fs: float = 5000.0):
    t = np.arange(0.0, seconds, 1 / fs)
    return t, 1000.0 + 100.0 * t  # 1000 -> 3000 rpm


def test_a_sine_of_constant_amplitude_has_its_rms_in_every_bin():
    t, rpm = _runup()
    x = 2.0 * np.sin(2 * np.pi * 37.0 * t)
    curve = rms_per_rpm(x, t, rpm=rpm, bin_rpm=50.0)
    assert curve.rpm[0] == 1025.0 and curve.bin_rpm == 50.0 and curve.direction == "up"
    np.testing.assert_allclose(curve.rms, np.sqrt(2.0), rtol=5e-3)
    assert (curve.count > 0).all()


def test_an_amplitude_growing_with_speed_is_read_at_the_bin_centres():
    t, rpm = _runup()
    x = (rpm / 1000.0) * np.sin(2 * np.pi * 53.0 * t)
    curve = rms_per_rpm(x, t, rpm=rpm, bin_rpm=100.0)
    np.testing.assert_allclose(curve.rms, curve.rpm / 1000.0 / np.sqrt(2), rtol=5e-3)


def test_samples_weigh_by_the_time_they_stand_for_not_by_their_number():
    """Edge-sampled signals are dense where the shaft is fast: a bin's RMS is a time mean."""
    sparse = np.linspace(0.0, 1.0, 11)[:-1]  # 10 samples of x = 1 over the first second
    dense = np.linspace(1.0, 2.0, 1001)  # 1001 samples of x = 3 over the next one
    t = np.concatenate([sparse, dense])
    x = np.concatenate([np.ones(sparse.size), 3.0 * np.ones(dense.size)])
    rpm = np.full(t.size, 1010.0)
    curve = rms_per_rpm(x, t, rpm=rpm, bin_rpm=25.0, direction="any")
    assert curve.rms == pytest.approx([np.sqrt((1 + 9) / 2)], rel=0.02)  # not ~3


def test_run_up_and_coast_down_are_kept_apart():
    t = np.arange(0.0, 40.0, 1e-3)
    rpm = np.where(t < 20, 1000 + 100 * t, 5000 - 100 * t)
    x = np.where(t < 20, 1.0, 2.0) * np.sin(2 * np.pi * 41.0 * t)
    up = rms_per_rpm(x, t, rpm=rpm, bin_rpm=100.0, direction="up")
    down = rms_per_rpm(x, t, rpm=rpm, bin_rpm=100.0, direction="down")
    np.testing.assert_allclose(up.rms[1:-1], 1 / np.sqrt(2), rtol=0.01)
    np.testing.assert_allclose(down.rms[1:-1], 2 / np.sqrt(2), rtol=0.01)
    assert speed_rising(t, rpm)[:100].all() and not speed_rising(t, rpm)[-100:].any()


def test_pieces_give_the_same_curve_as_the_whole_signal():
    t, rpm = _runup()
    x = np.random.default_rng(3).normal(size=t.size)
    whole = rms_per_rpm(x, t, rpm=rpm, bin_rpm=25.0)
    binner = RpmBinner(speed_t=t, speed_rpm=rpm, bin_rpm=25.0)
    for piece in np.array_split(np.arange(t.size), 7):
        binner.add(x[piece], t[piece])
    pieces = binner.curve()
    np.testing.assert_array_equal(pieces.rpm, whole.rpm)
    np.testing.assert_allclose(pieces.rms, whole.rms, rtol=2e-3)


def test_the_spread_is_zero_for_a_steady_signal_and_grows_with_a_changing_one():
    t, rpm = _runup()
    steady = rms_per_rpm(np.sin(2 * np.pi * 50.0 * t), t, rpm=rpm, bin_rpm=100.0)
    assert np.nanmax(steady.spread[1:-1]) < 0.01
    beating = rms_per_rpm(
        np.sin(2 * np.pi * 50.0 * t) * (1 + 0.5 * np.sin(2 * np.pi * 0.2 * t)),
        t, rpm=rpm, bin_rpm=100.0,
    )  # fmt: skip
    assert np.nanmedian(beating.spread) > 10 * np.nanmax(steady.spread[1:-1])


def test_lost_samples_are_left_out():
    t, rpm = _runup()
    x = np.sin(2 * np.pi * 37.0 * t)
    x[1000:3000] = np.nan
    curve = rms_per_rpm(x, t, rpm=rpm, bin_rpm=50.0)
    assert np.isfinite(curve.rms).all()
    np.testing.assert_allclose(curve.rms, 1 / np.sqrt(2), rtol=0.01)


@pytest.mark.parametrize("width", [0.0, -25.0, np.inf, np.nan])
def test_a_bin_width_must_be_positive_and_finite(width):
    t, rpm = _runup(2.0)
    with pytest.raises(ValueError, match="bin_rpm"):
        rms_per_rpm(np.ones(t.size), t, rpm=rpm, bin_rpm=width)


def test_no_speed_in_the_direction_asked_is_a_processing_error():
    t, rpm = _runup(2.0)
    with pytest.raises(ProcessingError, match="no speed going down"):
        rms_per_rpm(np.ones(t.size), t, rpm=rpm, direction="down")


def test_the_map_averages_power_and_leaves_out_speeds_beyond_its_range():
    axis = np.arange(5) / 2.0
    rpm_map = RpmMap(axis, bin_rpm=100.0, rpm_min=1000.0, rpm_max=1199.0)
    spectra = np.zeros((5, 5))
    spectra[:, 2] = [1.0, 7.0, 2.0, 9.0, 9.0]
    rpm_map.add(np.array([1010.0, 1090.0, 1150.0, np.nan, 1500.0]), spectra)
    result = rpm_map.result()
    assert result.rpm.tolist() == [1050.0, 1150.0] and result.count.tolist() == [2, 1]
    np.testing.assert_allclose(result.magnitude[:, 2], [np.sqrt((1 + 49) / 2), 2.0])
    assert result.magnitude.shape == (2, axis.size)


@pytest.mark.parametrize(
    ("width", "message"),
    [
        (1e-9, "must be 0.1 ... 10000 rpm, got 1e-09"),
        (1e9, "must be 0.1 ... 10000 rpm, got 1e+09"),
        (float("nan"), "got nan"),
        (float("inf"), "got inf"),
        (0.0, "got 0"),
        ("25", "must be a number of rpm"),
    ],
)
def test_bin_widths_beyond_the_limits_are_refused(width, message):
    """docs/cli.md, "Limits": at most MAX_SPEED_BINS bins over any speed range."""
    from torsionlab.errors import ProcessingError
    from torsionlab.processing.rpmbins import RpmMap, bin_width

    for make in (
        lambda: bin_width(width),
        lambda: rms_per_rpm(np.zeros(3), np.arange(3.0), rpm=np.arange(3.0), bin_rpm=width),
        lambda: RpmMap(np.arange(3.0), bin_rpm=width, rpm_min=0.0, rpm_max=1.0),
    ):
        with pytest.raises(ProcessingError) as info:
            make()
        assert info.value.where == "bin_rpm" and message in info.value.message


def test_too_many_bins_are_refused_before_they_are_allocated():
    """A speed profile of a corrupt file (1e12 rpm) would need 1e13 bins of 0.1 rpm."""
    from torsionlab.errors import ProcessingError
    from torsionlab.processing.rpmbins import RpmMap

    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(ProcessingError) as info:
        rms_per_rpm(np.ones(5), t, rpm=np.linspace(0, 1e12, 5), bin_rpm=0.1)
    assert info.value.where == "bin_rpm" and "more than 1e+06: widen them" in info.value.message
    with pytest.raises(ProcessingError) as info:
        RpmMap(np.arange(3.0), bin_rpm=25.0, rpm_min=0.0, rpm_max=float("inf"))
    assert info.value.where == "rpm_min" and "must be finite" in info.value.message
    assert RpmMap(np.arange(3.0), bin_rpm=0.1, rpm_min=0.0, rpm_max=1e5).bins.n == 1_000_001


def _order_line_map(order: float, rpm: np.ndarray, *, max_order: float = 8.0, step: float = 0.25):
    """A map whose every bin holds one line, at ``order`` (magnitude 1)."""
    orders = np.arange(0.0, max_order + step / 2, step)
    line = np.where(np.isclose(orders, order), 1.0, 0.0)
    return RpmMap(orders, bin_rpm=100.0, rpm_min=rpm.min(), rpm_max=rpm.max()), line


def test_an_order_line_lands_at_its_frequency_in_every_bin_of_the_frequency_map():
    rpm = np.arange(1000.0, 3001.0, 100.0) + 10.0
    accumulated, line = _order_line_map(2.0, rpm)
    accumulated.add(rpm, np.tile(line, (rpm.size, 1)))
    orders = accumulated.result()
    hz = orders.to_frequency()
    step = hz.axis[1] - hz.axis[0]
    assert step == pytest.approx(orders.rpm.min() / 60 * 0.25)
    assert hz.axis[-1] == pytest.approx(8.0 * orders.rpm.max() / 60, abs=step)
    np.testing.assert_array_equal(hz.rpm, orders.rpm)
    np.testing.assert_array_equal(hz.count, orders.count)
    peaks = hz.axis[np.nanargmax(hz.magnitude, axis=1)]
    np.testing.assert_allclose(peaks, 2.0 * orders.rpm / 60, atol=step)
    for speed, row in zip(hz.rpm, hz.magnitude, strict=True):
        reached = hz.axis <= 8.0 * speed / 60 + 1e-9
        assert np.isfinite(row[reached]).all() and np.isnan(row[~reached]).all()


def test_the_frequency_map_takes_a_resolution_and_a_top_and_refuses_nonsense():
    rpm = np.array([1200.0, 2400.0])
    accumulated, line = _order_line_map(2.0, rpm)
    accumulated.add(rpm, np.tile(line, (rpm.size, 1)))
    orders = accumulated.result()
    hz = orders.to_frequency(resolution_hz=1.0, max_hz=100.0)
    assert hz.axis.tolist() == [float(f) for f in range(101)]
    assert hz.axis[np.nanargmax(hz.magnitude[0])] == pytest.approx(2 * orders.rpm[0] / 60, abs=1)
    for bad in ({"resolution_hz": 0.0}, {"max_hz": float("nan")}, {"resolution_hz": -1.0}):
        with pytest.raises(ProcessingError, match="positive number of Hz"):
            orders.to_frequency(**bad)
    with pytest.raises(ProcessingError, match="more than"):
        orders.to_frequency(resolution_hz=1e-6)
