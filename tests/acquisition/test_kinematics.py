"""Kinematics of the synthetic sources against known answers: the speed ramp and its analytic
integral, edge counts of ppr x revolutions, edges that do not depend on block boundaries,
spacing errors and missing teeth, and the speed frame through ``examples/virtual-bench.dbc``."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from torsionlab.acquisition.blocks import make_frames
from torsionlab.acquisition.candecode import CanDecoder
from torsionlab.acquisition.kinematics import (
    FINE_DT_S,
    SPEED_FRAME_ID,
    SPEED_SIGNAL,
    TORQUE_SIGNAL,
    SpeedRamp,
    WheelEdges,
    decode_speed_frames,
    edge_times,
    spacing_errors,
    speed_frames,
)
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.synthetic import SyntheticRunUp, write_synthetic_run

from support.paths import DBC

TO_RAD = 2 * np.pi / 60.0


def grid(t_stop: float, t_start: float = 0.0) -> np.ndarray:
    """The fine time grid from t_start to t_stop inclusive, s."""
    n = round((t_stop - t_start) / FINE_DT_S)
    return t_start + np.arange(n + 1) * FINE_DT_S


class TestSpeedRamp:
    @pytest.mark.parametrize(
        ("start", "stop", "duration"), [(1000.0, 3500.0, 10.0), (3000.0, 800.0, 4.0)]
    )
    def test_speed_is_linear_then_holds(self, start, stop, duration):
        ramp = SpeedRamp(rpm_start=start, rpm_stop=stop, duration=duration)
        t = np.linspace(-1.0, duration + 2.0, 1001)
        expected = np.where(
            t < 0, start, np.where(t > duration, stop, start + (stop - start) * t / duration)
        )
        np.testing.assert_allclose(ramp.rpm(t), expected, rtol=0, atol=1e-9)
        assert not ramp.is_steady

    @pytest.mark.parametrize(
        ("start", "stop", "duration"),
        [(1000.0, 3500.0, 10.0), (3000.0, 800.0, 4.0), (0.0, 6000.0, 0.5)],
    )
    def test_angle_is_the_analytic_integral(self, start, stop, duration):
        ramp = SpeedRamp(rpm_start=start, rpm_stop=stop, duration=duration)
        t = np.linspace(0.0, duration, 2001)
        analytic = TO_RAD * (start * t + (stop - start) * t**2 / (2 * duration))
        np.testing.assert_allclose(ramp.angle(t), analytic, rtol=1e-14, atol=1e-12)
        # after the ramp the shaft turns on at the end speed; before it at the start speed
        end = TO_RAD * (start + stop) / 2 * duration
        after = ramp.angle(np.array([duration + 1.5]))[0]
        assert after == pytest.approx(end + TO_RAD * stop * 1.5, rel=1e-14)
        assert ramp.angle(np.array([-2.0]))[0] == pytest.approx(-TO_RAD * start * 2.0)

    def test_angle_rate_is_the_speed(self):
        ramp = SpeedRamp(rpm_start=1200.0, rpm_stop=2400.0, duration=3.0)
        t = np.linspace(-1.0, 5.0, 60_001)
        rate = np.gradient(ramp.angle(t), t)
        smooth = (np.abs(t) > 2e-4) & (np.abs(t - 3.0) > 2e-4)  # not across the corners
        np.testing.assert_allclose(rate[smooth], TO_RAD * ramp.rpm(t)[smooth], rtol=1e-9)

    def test_steady_speed(self):
        ramp = SpeedRamp.steady(1500.0)
        t = np.array([0.0, 0.5, 1e4])
        assert ramp.is_steady and ramp.duration == np.inf
        np.testing.assert_array_equal(ramp.rpm(t), 1500.0)
        np.testing.assert_allclose(ramp.angle(t), 2 * np.pi * 25.0 * t, rtol=1e-15)

    @pytest.mark.parametrize(
        ("kwargs", "message"),
        [
            ({"rpm_start": -1.0, "rpm_stop": 10.0, "duration": 1.0}, "rpm_start=-1.0"),
            ({"rpm_start": 1.0, "rpm_stop": float("nan"), "duration": 1.0}, "rpm_stop=nan"),
            ({"rpm_start": 1.0, "rpm_stop": 10.0, "duration": 0.0}, "duration=0.0"),
            ({"rpm_start": 1.0, "rpm_stop": 10.0, "duration": float("inf")}, "finite"),
        ],
    )
    def test_bad_arguments_are_named(self, kwargs, message):
        with pytest.raises(ValueError, match=message):
            SpeedRamp(**kwargs)
        with pytest.raises(ValueError, match="rpm=-5"):
            SpeedRamp.steady(-5.0)


class TestEdgeTimes:
    @pytest.mark.parametrize(
        ("ppr", "start", "stop", "duration", "revolutions"),
        [
            (60, 1000.0, 3000.0, 3.0, 100),  # (1000 + 3000) / 2 rpm for 3 s
            (36, 3500.0, 1000.0, 2.4, 90),  # a coast-down
            (1, 600.0, 1800.0, 5.0, 100),  # a keyphasor
            (128, 0.0, 1200.0, 2.0, 20),  # from standstill
        ],
    )
    def test_a_ramp_gives_ppr_edges_per_revolution(self, ppr, start, stop, duration, revolutions):
        ramp = SpeedRamp(rpm_start=start, rpm_stop=stop, duration=duration)
        t = grid(duration)
        angle = ramp.angle(t)
        assert angle[-1] / (2 * np.pi) == pytest.approx(revolutions, rel=1e-12)
        # the first edge sits at angle 0; one more after every pitch, the last at the end
        edges = edge_times(angle, t, ppr=ppr)
        assert edges.size - 1 == ppr * revolutions
        assert np.all(np.diff(edges) > 0)
        # one pass less a fraction of a pitch loses exactly the last edge
        short = edge_times(ramp.angle(t[:-10]), t[:-10], ppr=ppr)
        assert short.size == ppr * revolutions

    def test_edges_are_where_the_angle_passes_each_pitch(self):
        start, stop, duration, ppr = 1000.0, 3500.0, 10.0, 60
        ramp = SpeedRamp(rpm_start=start, rpm_stop=stop, duration=duration)
        t = grid(duration)
        edges = edge_times(ramp.angle(t), t, ppr=ppr)
        # invert the quadratic angle(t) = k * 2 pi / ppr analytically (in revolutions)
        k = np.arange(edges.size)
        rate = (stop - start) / duration / 60.0  # rev/s^2
        exact = (-start / 60.0 + np.sqrt((start / 60.0) ** 2 + 2 * rate * k / ppr)) / rate
        np.testing.assert_allclose(edges, exact, rtol=0, atol=1e-10)  # << an 80 MHz tick

    def test_spacing_errors_shift_each_tooth(self):
        ppr, rpm = 8, 600.0  # 10 rev/s
        ramp = SpeedRamp.steady(rpm)
        t = grid(0.3)
        errors = np.zeros(ppr)
        errors[3] = 0.01  # rad late
        plain = edge_times(ramp.angle(t), t, ppr=ppr, counts=np.arange(16))
        shifted = edge_times(ramp.angle(t), t, ppr=ppr, counts=np.arange(16), spacing_errors=errors)
        delay = shifted - plain
        late = np.arange(16) % ppr == 3
        np.testing.assert_allclose(delay[late], 0.01 / (TO_RAD * rpm), rtol=1e-9)
        np.testing.assert_array_equal(delay[~late], 0.0)

    def test_bad_ppr(self):
        t = grid(0.01)
        with pytest.raises(ValueError, match="ppr=0"):
            edge_times(t, t, ppr=0)


class TestSpacingErrors:
    def test_zero_mean_and_butt_joint(self):
        errors = spacing_errors(60, sd_rad=1e-3, butt_joint_rad=0.01, rng=np.random.default_rng(1))
        assert errors.shape == (60,) and abs(errors.mean()) < 1e-15
        assert errors[0] - np.mean(errors[1:]) == pytest.approx(0.01, abs=2e-3)

    def test_no_random_draws_without_scatter(self):
        rng = np.random.default_rng(7)
        errors = spacing_errors(4, sd_rad=0.0, rng=rng)
        np.testing.assert_array_equal(errors, 0.0)
        assert rng.random() == np.random.default_rng(7).random()


class TestWheelEdges:
    def run_in_blocks(
        self, wheel: WheelEdges, ramp: SpeedRamp, bounds: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        times, present = [], []
        for t0, t1 in itertools.pairwise(bounds):
            t = np.arange(t0, t1 + 2 * FINE_DT_S, FINE_DT_S)
            block, keep = wheel.next_edges(ramp.angle(t), t, t_stop=t1)
            assert np.all((block >= t0) & (block < t1))
            times.append(block)
            present.append(keep)
        return np.concatenate(times), np.concatenate(present)

    def test_blocks_give_the_edges_of_one_pass(self):
        ramp = SpeedRamp(rpm_start=1000.0, rpm_stop=3000.0, duration=3.0)
        cuts = np.sort(np.random.default_rng(2).uniform(0.0, 3.0, 40))
        bounds = np.concatenate([[0.0], cuts, [3.0 + 1e-4]])
        times, present = self.run_in_blocks(WheelEdges(60), ramp, bounds)
        t = grid(3.0 + 1e-4)
        whole = edge_times(ramp.angle(t), t, ppr=60)
        assert present.all() and times.size == 6001 == whole.size
        # the same edges; only the grid's nodes differ (linear interpolation error)
        np.testing.assert_allclose(times, whole, rtol=0, atol=1e-10)

    def test_missing_teeth_leave_gaps(self):
        ramp = SpeedRamp.steady(1500.0)  # 25 rev/s
        wheel = WheelEdges(60, missing_teeth=(58, 59))
        times, present = self.run_in_blocks(wheel, ramp, np.linspace(0.0, 2.0005, 21))
        assert times.size == 60 * 50 + 1 and present.sum() == 58 * 50 + 1
        gaps = np.diff(times[present]) * 1500.0  # in pitches
        assert np.sum(np.isclose(gaps, 3.0)) == 50 and np.sum(np.isclose(gaps, 1.0)) == 57 * 50
        assert wheel.next_count == 60 * 50 + 1

    def test_spacing_errors_of_the_wrong_size(self):
        with pytest.raises(ValueError, match="spacing_errors"):
            WheelEdges(60, spacing_errors=np.zeros(59))


class TestSpeedFrames:
    def test_a_frame_round_trips_through_the_dbc(self):
        rpm = np.array([0.0, 999.9, 1000.0, 3500.12, 16383.75])
        torque = np.array([0.0, -12.34, 150.0, 3276.7, -3276.8])
        frames = speed_frames(np.arange(5) * 0.01, rpm, torque)
        assert np.all(frames["arbitration_id"] == SPEED_FRAME_ID) and np.all(frames["dlc"] == 8)
        decoder = CanDecoder(DBC.read_text(), DBC.name)
        result = decoder.decode(frames)
        assert (result.unknown, result.errors) == (0, 0)
        t, speed = result.series[SPEED_SIGNAL]
        np.testing.assert_allclose(t, np.arange(5) * 0.01)
        np.testing.assert_allclose(speed, np.round(rpm / 0.25) * 0.25, rtol=0, atol=1e-9)
        np.testing.assert_allclose(result.series[TORQUE_SIGNAL][1], torque, rtol=0, atol=0.05)
        # the built-in decoder reads what the database reads
        t_own, speed_own, torque_own = decode_speed_frames(frames)
        np.testing.assert_array_equal(t_own, t)
        np.testing.assert_allclose(speed_own, speed, rtol=0, atol=1e-12)
        np.testing.assert_allclose(torque_own, result.series[TORQUE_SIGNAL][1], atol=1e-9)

    def test_out_of_range_values_are_clipped(self):
        frames = speed_frames([0.0, 0.01], [-5.0, 20000.0], [1e5, -1e5])
        _, rpm, torque = decode_speed_frames(frames)
        np.testing.assert_allclose(rpm, [0.0, 16383.75])
        np.testing.assert_allclose(torque, [3276.7, -3276.8])

    def test_other_frames_are_not_decoded(self):
        ours = speed_frames([0.0], [1000.0], is_rx=True)
        assert ours["is_rx"].all()
        other = make_frames(
            [0.1, 0.2, 0.3], [0x101, SPEED_FRAME_ID, SPEED_FRAME_ID], [bytes(8)] * 3
        )
        other["is_extended"][1] = True
        other["is_error"][2] = True
        t, rpm, _ = decode_speed_frames(np.concatenate([ours, other]))
        np.testing.assert_array_equal(t, [0.0])
        np.testing.assert_array_equal(rpm, [1000.0])

    def test_the_synthetic_run_carries_the_speed_the_dbc_decodes(self, tmp_path):
        params = SyntheticRunUp(duration=2.0)
        path = write_synthetic_run(tmp_path / "run.h5", params=params)
        with open_run(path) as run:
            bus = run.can["can0"]
            frames = bus.frames()
            stored_t, stored = bus.signal(SPEED_SIGNAL)
        result = CanDecoder(DBC.read_text(), DBC.name).decode(frames)
        t, rpm = result.series[SPEED_SIGNAL]
        assert frames.size == 200 and result.unknown == 0
        np.testing.assert_array_equal(t, stored_t)
        np.testing.assert_allclose(rpm, stored, rtol=0, atol=1e-9)
        np.testing.assert_allclose(rpm, params.ramp.rpm(t), rtol=0, atol=0.125)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SpeedRamp(rpm_start=1000, rpm_stop=1e12, duration=10), "rpm_stop=1000000000000.0"),
        (lambda: SpeedRamp(rpm_start=-1000, rpm_stop=3500, duration=10), "rpm_start=-1000"),
        (lambda: SpeedRamp(rpm_start=float("nan"), rpm_stop=3500, duration=10), "rpm_start=nan"),
        (lambda: SpeedRamp(rpm_start=1000, rpm_stop=3500, duration=1e7), "duration=10000000.0"),
        (lambda: SpeedRamp.steady(float("inf")), "rpm=inf"),
    ],
)
def test_ramps_beyond_the_limits_are_refused(make, message):
    """Speeds 0 ... MAX_RPM, durations up to MAX_DURATION_S (docs/bench-config.md, Limits)."""
    with pytest.raises(ValueError) as info:
        make()
    assert str(info.value).startswith(message)


def test_speed_and_duration_checks():
    from torsionlab.acquisition.kinematics import MAX_RPM, checked_duration, checked_rpm

    assert checked_rpm("rpm", MAX_RPM) == MAX_RPM and checked_rpm("rpm", 0) == 0.0
    with pytest.raises(ValueError, match="rpm=0 must be positive"):
        checked_rpm("rpm", 0, zero=False)
    with pytest.raises(ValueError, match="must be at most 100000 rpm"):
        checked_rpm("rpm", MAX_RPM * (1 + 1e-12))
    with pytest.raises(ValueError, match="duration=0"):
        checked_duration("duration", 0)
