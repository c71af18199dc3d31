"""Known answers on recordings shaped like other rigs': a keyphasor beside an accelerometer at a
low sample rate, run-up then coast-down, several sweeps with a stop, coarse wheels.

The accelerometer's order-o component at speed n is ``A_o |H(o n / 60)| cos(o angle + arg H)``
with H a sum of single-degree-of-freedom modes (tests/support/rigs.py): a resonance of
order o lies at ``60 f_m sqrt(1 - 2 zeta^2) / o`` rpm, where arg H is known too.
"""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.pulses import PulseEdgeDetector
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.results import write_results
from torsionlab.processing.runprocess import process_run
from torsionlab.processing.sweeps import detect_sweeps

from support.cli import without_progress
from support.rigs import Rig, peak_frequency, sine_tacho

ORDERS = ProcessingParameters(order=1.0, more_orders=(4.0,))


def check_sweep_resonances(
    results, rig: Rig, *, tolerance: float = 0.01, phase_rad: float = 0.05
) -> None:
    """Each sweep: the order-1 resonance of the 30 Hz mode, the order-4 one of the 100 Hz mode,
    within ``tolerance``; the phase at the order cut's maximum within ``phase_rad`` of the
    model's."""
    (station,) = [s for s in results.stations if s.name == "acc"]
    assert [s.sweep.direction for s in station.sweeps] == ["up", "down"]
    for curves in station.sweeps:
        for order, (f_n, zeta) in ((1.0, rig.modes[0]), (4.0, rig.modes[1])):
            inner = [p for p in curves.cut_peaks[order] if not p.at_edge]
            (found,) = [p for p in inner if abs(p.frequency_hz / f_n - 1) < 0.1]
            assert found.frequency_hz == pytest.approx(peak_frequency(f_n, zeta), rel=tolerance)
            cut = curves.cuts[order]
            k = int(np.argmax(cut.magnitude))
            truth = np.angle(rig.response(order, cut.rpm[k]))
            assert np.angle(np.exp(1j * (cut.phase[k] - truth))) == pytest.approx(0, abs=phase_rad)


class TestKeyphasorRunUpCoastDown:
    """A once-per-revolution tacho and one accelerometer sampled at 2 kHz, 600 -> 3600 -> 600 rpm."""

    def test_exact_edges(self, tmp_path):
        rig = Rig()
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1), ORDERS)
        check_sweep_resonances(results, rig)
        up, down = results.sweeps
        assert up.rate_rpm_per_s == pytest.approx(75.0, rel=0.02)
        assert down.rate_rpm_per_s == pytest.approx(-75.0, rel=0.02)
        assert up.rpm_range[1] == pytest.approx(3600, rel=0.005)
        # a keyphasor gives the speed only, and says so
        assert any("no torsional results" in n for n in results.notes)
        assert any("tooth geometry not estimated" in n for n in results.notes)
        assert [s.name for s in results.stations] == ["acc"]

    def test_sine_tacho_sampled_at_2_khz(self, tmp_path):
        """The edges of a +-2 V sine-like tacho sampled at 2 kHz (the rig's own sample rate),
        found by the hysteresis detector, with noise."""
        rig = Rig()
        fs = 2000.0
        tacho = sine_tacho(rig, fs, noise=0.02)
        detector = PulseEdgeDetector(fs, low=-0.5, high=0.5, name="tacho")
        edges = np.concatenate(
            [detector.process(k / fs, tacho[k : k + 4096]) for k in range(0, tacho.size, 4096)]
        )
        assert edges.size == pytest.approx(rig.edges(1).size, abs=1)
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1, edges=edges), ORDERS)
        check_sweep_resonances(results, rig)

    def test_square_keyphasor_at_1_khz(self, tmp_path):
        """A narrow (5 % duty) 0/5 V pulse once per revolution, sampled at 1 kHz."""
        rig = Rig(fs=1000.0)
        fs = 1000.0
        t = np.arange(round(rig.duration * fs)) / fs
        phase = np.mod(rig.angle(t), 2 * np.pi)
        pulse = np.where(phase < 0.05 * 2 * np.pi, 5.0, 0.0)
        detector = PulseEdgeDetector(fs, low=1.0, high=4.0, name="tacho")
        edges = detector.process(0.0, pulse)
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1, edges=edges), ORDERS)
        # a square pulse is timed to within a sample (1 ms): the speed is smoothed over
        # revolutions, so the resonances still hold within 1 %; the phase of order 4 at
        # 1500 rpm moves by 2 pi 100 Hz * 0.5 ms = 0.31 rad per half sample of timing error,
        # which the smoothing averages down
        check_sweep_resonances(results, rig, phase_rad=0.2)

    def test_results_file_holds_every_sweep_and_order(self, tmp_path):
        import h5py

        rig = Rig()
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1), ORDERS)
        path = write_results(results, tmp_path / "results.h5")
        with h5py.File(path) as f:
            assert f["sweeps/t_start"].shape == (2,)
            assert f["sweeps/rate"].attrs["unit"] == "rpm/s"
            cut = f["stations/acc/order_cuts/4"]
            assert cut["phase"].attrs["unit"] == "rad"
            assert set(np.unique(cut["sweep"][:])) <= {-1, 0, 1}
            for k in ("0", "1"):
                sweep = f[f"stations/acc/sweeps/{k}"]
                assert sweep.attrs["direction"] in ("up", "down")
                freqs = sweep["order_peaks/4/frequency_hz"][:]
                assert np.any(np.abs(freqs / peak_frequency(*rig.modes[1]) - 1) < 0.01)
        summary = results.summary()
        assert [s["direction"] for s in summary["sweeps"]] == ["up", "down"]


class TestSweeps:
    def test_run_up_dwell_coast_down_stop_restart(self, tmp_path):
        """Three sweeps in one file: up, (dwell), down to rest, a stop of 5 s, up again."""
        knots = (
            (0, 800),
            (30, 3000),
            (40, 3000),
            (70, 60),
            (71, 0),
            (76, 0),
            (77, 60),
            (107, 2600),
        )
        rig = Rig(knots=knots)
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1), ORDERS)
        directions = [s.direction for s in results.sweeps]
        assert directions == ["up", "down", "up"]
        first, second, third = results.sweeps
        assert first.t_stop == pytest.approx(30, abs=1.0)
        assert second.t_start == pytest.approx(40, abs=1.0)
        assert third.rpm_range[1] == pytest.approx(2600, rel=0.01)
        (station,) = results.stations
        up_again = station.sweeps[2]
        f_n, zeta = rig.modes[1]
        assert any(
            abs(p.frequency_hz / peak_frequency(f_n, zeta) - 1) < 0.01
            for p in up_again.cut_peaks[4.0]
        )

    def test_steady_run_is_one_bin_set(self, tmp_path):
        rig = Rig(knots=((0, 1500), (30, 1500)))
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1), ORDERS)
        assert any("no sweep found" in n for n in results.notes)
        (station,) = results.stations
        assert station.rms.rpm.size >= 1

    def test_detect_sweeps_ignores_speed_wobble(self):
        t = np.linspace(0, 60, 60_001)
        rpm = np.interp(t, [0, 30, 60], [1000, 3000, 1000]) + 30 * np.sin(2 * np.pi * 0.5 * t)
        sweeps = detect_sweeps(t, rpm)
        assert [s.direction for s in sweeps] == ["up", "down"]
        assert sweeps[0].t_stop == pytest.approx(30, abs=1.5)


class TestCoarseWheels:
    def test_four_pulses_cannot_give_order_two_torsion(self, tmp_path):
        rig = Rig()
        results = process_run(
            rig.write(tmp_path / "run.h5", ppr=4), ProcessingParameters(order=2.0)
        )
        assert any("resolves torsional vibration below order 2" in n for n in results.notes)
        assert [s.name for s in results.stations] == ["acc"]

    def test_sixty_minus_two_wheel_at_low_speed(self, tmp_path):
        """A 60-2 wheel from 150 to 600 rpm: the speed profile right, torsional results there."""
        rig = Rig(knots=((0, 150), (60, 600)))
        edges = rig.edges(60)
        tooth = np.arange(edges.size) % 60
        edges = edges[tooth < 58]  # teeth 58 and 59 missing
        results = process_run(rig.write(tmp_path / "run.h5", ppr=60, edges=edges), ORDERS)
        truth = rig.rpm(results.speed_t)
        inner = (results.speed_t > 5) & (results.speed_t < 55)
        assert np.max(np.abs(results.speed_rpm[inner] / truth[inner] - 1)) < 0.002
        assert {s.name for s in results.stations} == {"tacho", "acc"}
        assert not any("tooth geometry" in n for n in results.notes)


class TestCommandLine:
    def test_keyphasor_run_several_orders(self, tmp_path, capsys):
        from torsionlab.cli import main

        run = Rig().write(tmp_path / "run.h5", ppr=1)
        assert main(["process", str(run), "--out", str(tmp_path / "r.h5"), "--order", "1,4"]) == 0
        out = capsys.readouterr().out
        assert "sweep 1: up" in out and "sweep 2: down" in out
        assert "order 4" in out and "note: tacho (1 per revolution)" in out

    @pytest.mark.parametrize(
        ("orders", "message"),
        [("0", "must be positive"), ("1,x", "not a number: 'x'"), ("inf", "must be positive")],
    )
    def test_bad_orders(self, tmp_path, capsys, orders, message):
        from torsionlab.cli import main

        run = Rig(knots=((0, 600), (20, 900))).write(tmp_path / "run.h5", ppr=1)
        assert main(["process", str(run), "--out", str(tmp_path / "r.h5"), "--order", orders]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0] and "--order" in err[0]

    def test_too_few_edges_names_the_channel(self, tmp_path, capsys):
        from torsionlab.cli import main

        rig = Rig(knots=((0, 600), (20, 700)))
        run = rig.write(tmp_path / "run.h5", ppr=1, edges=np.array([0.1, 0.2]))
        assert main(["process", str(run), "--out", str(tmp_path / "r.h5")]) == 2
        (line,) = without_progress(capsys.readouterr().err).strip().splitlines()
        assert line.startswith("error: need at least 3 edge times") and "channel 'tacho'" in line
        assert not (tmp_path / "r.h5").exists()


def test_results_file_reads_back_the_sweeps_and_the_report_lists_them(tmp_path):
    from torsionlab.processing.results import read_results
    from torsionlab.reports.report import measured_run

    rig = Rig()
    results = process_run(rig.write(tmp_path / "run.h5", ppr=1), ORDERS)
    read = read_results(write_results(results, tmp_path / "results.h5"))
    assert [s.direction for s in read.sweeps] == ["up", "down"]
    assert read.sweeps[0].t_start == pytest.approx(results.sweeps[0].t_start)
    order4 = [
        p for p in read.stations["acc"].sweep_peaks if p.curve == "order_cut" and p.order == 4
    ]
    assert sorted({p.sweep for p in order4}) == [0, 1]
    sweeps, resonances = measured_run(read).tables
    assert [row[1] for row in sweeps.rows] == ["up", "down"]
    assert {(row[0], row[2], row[4][:4]) for row in resonances.rows} >= {
        ("1", "4", "99.9"),
        ("2", "4", "99.9"),
    }


class TestKeyphasorRepairs:
    def test_missed_pulses_are_bridged_and_reported(self, tmp_path):
        """A notch narrower than the sample period is missed now and then: the interval is
        twice its neighbours; the speed stays right and the run says how many."""
        rig = Rig()
        edges = rig.edges(1)
        missed = np.arange(100, edges.size - 100, 97)
        results = process_run(
            rig.write(tmp_path / "run.h5", ppr=1, edges=np.delete(edges, missed)), ORDERS
        )
        assert any(f"{missed.size} missing pulses bridged" in w for w in results.warnings)
        truth = rig.rpm(results.speed_t)
        inner = (results.speed_t > 5) & (results.speed_t < 75)
        assert np.median(np.abs(results.speed_rpm[inner] / truth[inner] - 1)) < 0.001
        check_sweep_resonances(results, rig)

    def test_a_coast_down_to_rest_is_not_a_dropout(self, tmp_path):
        rig = Rig(knots=((0, 2000), (40, 0)))
        results = process_run(rig.write(tmp_path / "run.h5", ppr=1), ORDERS)
        assert not results.warnings


def test_an_order_the_signal_does_not_carry_has_no_resonance(tmp_path):
    rig = Rig()
    parameters = ProcessingParameters(order=1.0, more_orders=(2.0, 4.0))
    results = process_run(rig.write(tmp_path / "run.h5", ppr=1), parameters)
    (station,) = results.stations
    for curves in station.sweeps:
        assert curves.cut_peaks[2.0] == []  # only noise at order 2
        assert [p for p in curves.cut_peaks[4.0] if not p.at_edge]


def test_noise_alone_has_no_resonance():
    from torsionlab.processing.peaks import find_resonances

    rng = np.random.default_rng(3)
    rpm = np.linspace(1000, 3500, 400)
    for _ in range(20):
        noise = np.hypot(rng.normal(size=rpm.size), rng.normal(size=rpm.size))  # |complex noise|
        assert find_resonances(rpm, noise, order=2.0) == []
    # a resonance 20 noise deviations high on the same noise is still found
    r = 2 * rpm / 60 / 70.0
    curve = noise + 20 / np.sqrt((1 - r**2) ** 2 + (0.1 * r) ** 2) / 10
    (peak,) = [p for p in find_resonances(rpm, curve, order=2.0) if not p.at_edge]
    assert peak.frequency_hz == pytest.approx(70.0, rel=0.01)


def test_orders_above_a_low_rate_channels_band_are_unknown(tmp_path):
    """A 500 Hz logger: order 10 at 3600 rpm (600 Hz) was never recorded."""
    rig = Rig(fs=500.0)
    parameters = ProcessingParameters(order=1.0, more_orders=(4.0, 10.0))
    results = process_run(rig.write(tmp_path / "run.h5", ppr=1), parameters)
    assert any("carries order 10 only below 1172 rpm" in n for n in results.notes)
    (station,) = results.stations
    cut = station.cuts[10.0]
    assert np.all(np.isnan(cut.magnitude[cut.rpm > 1200]))
    for curves in station.sweeps:
        assert curves.cut_peaks[10.0] == []
        (found,) = [p for p in curves.cut_peaks[4.0] if not p.at_edge]
        assert found.frequency_hz == pytest.approx(peak_frequency(*rig.modes[1]), rel=0.01)


class TestResonancesBesideGapsAndEnds:
    rpm = np.arange(1000.0, 3500.0, 25.0)

    def curve(self, resonance_rpm: float, zeta: float = 0.03) -> np.ndarray:
        r = self.rpm / resonance_rpm
        return 1 / np.sqrt((1 - r**2) ** 2 + (2 * zeta * r) ** 2)

    def test_a_peak_whose_top_is_in_a_gap_is_an_edge(self):
        from torsionlab.processing.peaks import find_resonances

        amplitude = self.curve(1800.0)
        keep = np.abs(self.rpm - 1800) > 60  # the recording lost 1740-1860 rpm
        (peak,) = find_resonances(self.rpm[keep], amplitude[keep], order=1.0)
        assert peak.at_edge and peak.damping_ratio is None
        (whole,) = find_resonances(self.rpm, amplitude, order=1.0)
        assert not whole.at_edge and whole.rpm == pytest.approx(1800, rel=0.005)

    def test_a_curve_still_rising_at_a_sparse_last_bin_has_no_resonance_there(self):
        from torsionlab.processing.peaks import find_resonances

        amplitude = self.curve(4000.0)  # rising to the end: its mode lies above the sweep
        amplitude[-1] *= 0.8  # the last bin holds a few samples, read low
        assert all(p.at_edge for p in find_resonances(self.rpm, amplitude, order=1.0))

    def test_unknown_values_split_the_curve(self):
        from torsionlab.processing.peaks import find_resonances

        amplitude = self.curve(2000.0)
        amplitude[np.abs(self.rpm - 2000) < 40] = np.nan
        assert all(p.at_edge for p in find_resonances(self.rpm, amplitude, order=1.0))


def test_lost_samples_make_no_resonance_and_no_warning(tmp_path):
    """Two stretches of NaN in the accelerometer (a logger's lost blocks): the blocks
    touching them are left out of the order cuts; no spurious resonance beside them."""
    import h5py

    rig = Rig(knots=((0, 600), (40, 3600)))
    path = rig.write(tmp_path / "run.h5", ppr=1)
    with h5py.File(path, "r+") as f:  # the samples of 10-11 s and 25-25.3 s lost
        (name,) = [k for k in f["channels/acc"] if "samples" in k] or ["samples"]
        samples = f[f"channels/acc/{name}"]
        data = samples[:]
        data[round(10 * rig.fs) : round(11 * rig.fs)] = np.nan
        data[round(25 * rig.fs) : round(25.3 * rig.fs)] = np.nan
        samples[...] = data
    results = process_run(path, ORDERS)
    (station,) = results.stations
    (sweep,) = station.sweeps
    for order, (f_n, zeta) in ((1.0, rig.modes[0]), (4.0, rig.modes[1])):
        inner = [p for p in sweep.cut_peaks[order] if not p.at_edge]
        assert len(inner) == 1
        assert inner[0].frequency_hz == pytest.approx(peak_frequency(f_n, zeta), rel=0.01)


def test_an_encoder_without_vibration_has_no_resonance(tmp_path):
    """A 60-tooth wheel timed to picoseconds, no vibration: the torsional curves hold a few
    1e-10 rad of timing noise, below what any counter resolves: no resonance."""
    rig = Rig(knots=((0, 600), (40, 3600)))
    edges = rig.edges(60)
    edges += np.random.default_rng(0).normal(0.0, 3e-12, edges.size)
    results = process_run(rig.write(tmp_path / "run.h5", ppr=60, edges=edges), ORDERS)
    (tacho,) = [s for s in results.stations if s.name == "tacho"]
    for curves in tacho.sweeps:
        found = curves.peaks + [p for peaks in curves.cut_peaks.values() for p in peaks]
        assert [p for p in found if not p.at_edge] == []


def test_bins_narrower_than_a_revolution_are_warned(tmp_path):
    rig = Rig()
    results = process_run(
        rig.write(tmp_path / "run.h5", ppr=1), ProcessingParameters(order=1.0, bin_rpm=1.0)
    )
    (up, down) = [w for w in results.warnings if "holds" in w]
    assert "use --bin-rpm 7 or more" in up and down.startswith("sweep 2: down")


def test_orders_below_the_block_resolution_are_refused_and_max_order_follows():
    with pytest.raises(ValueError, match="below the order resolution"):
        ProcessingParameters(order=1e-9)
    assert ProcessingParameters(order=2.0, more_orders=(24.0,)).max_order == 24.0
