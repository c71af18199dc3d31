"""Labelled views of a results file: values, coordinates, units, NaN fill and errors, on a
small results file of known content."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from torsionlab.errors import ProcessingError
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.peaks import Resonance
from torsionlab.processing.results import (
    OrderCut,
    RunResults,
    StationResult,
    SteadyResult,
    SweepCurves,
    read_results,
    write_results,
)
from torsionlab.processing.results.labelled import PEAK_COLUMNS, SWEEP_COLUMNS
from torsionlab.processing.rpmbins import RpmCurve, RpmMap
from torsionlab.processing.spectra import Line, SteadySegment
from torsionlab.processing.sweeps import Sweep

BIN = 50.0
SWEEPS = [Sweep(0, "up", 0.0, 20.0, 1000.0, 3000.0), Sweep(1, "down", 30.0, 50.0, 3000.0, 1000.0)]


def _curve(low: float, high: float, scale: float) -> RpmCurve:
    """Bins of BIN rpm centred on (k + 0.5) * BIN from ``low`` to ``high``; rms = scale * rpm."""
    rpm = np.arange(low, high, BIN) + BIN / 2
    return RpmCurve(rpm, scale * rpm, np.arange(rpm.size) + 1, np.zeros(rpm.size), BIN, "up")


def _peak(rpm: float, order: float = 2.0, *, damping: float | None = 0.05) -> Resonance:
    return Resonance(rpm, order * rpm / 60, 1.5, 0.5, damping, False)


def _order_map(order: float) -> RpmMap:
    """A map of 4 bins with one line (magnitude 1) at ``order``."""
    orders = np.arange(0.0, 6.01, 0.25)
    m = RpmMap(orders, bin_rpm=BIN * 10, rpm_min=1000.0, rpm_max=2999.0)
    rpm = np.array([1100.0, 1700.0, 2300.0, 2900.0])
    m.add(rpm, np.tile(np.where(orders == order, 1.0, 0.0), (rpm.size, 1)))
    return m


@pytest.fixture(scope="module")
def read(tmp_path_factory):
    """A file with: ``enc`` (1000-2000 rpm, two orders cut on the same blocks, a map, per-sweep
    curves and resonances), ``acc`` (1500-3000 rpm, orders cut on different blocks, no map,
    an accelerometer's radius and axis) and two steady stretches."""
    t = np.array([1.0, 2.0, 3.0, 40.0])
    rpm = np.array([1100.0, 1200.0, 1300.0, 2000.0])
    enc_cuts = {
        order: OrderCut(order, t, rpm, order * np.ones(4), np.full(4, 0.1 * order))
        for order in (2.0, 4.0)
    }
    enc = StationResult(
        "enc", "torsional", "input", "rad", _curve(1000, 2000, 1e-6), rpm, np.ones(4),
        order_map=_order_map(2.0).result(), cuts=enc_cuts,
        peaks=[_peak(1500.0, damping=None)], order_peaks=[_peak(1510.0)],
    )  # fmt: skip
    enc.sweeps = [
        SweepCurves(
            SWEEPS[0], enc.rms, [_peak(1500.0)], cut_peaks={2.0: [], 4.0: [_peak(1200, 4)]}
        ),
        SweepCurves(SWEEPS[1], None, [_peak(1490.0)], cut_peaks={2.0: [_peak(1480)], 4.0: []}),
    ]
    acc_cuts = {
        1.0: OrderCut(1.0, np.array([1.0, 2.0]), np.array([1100.0, 1200.0]), np.ones(2), np.zeros(2)),
        3.0: OrderCut(3.0, np.array([2.0, 5.0]), np.array([1200.0, 1400.0]), np.full(2, 3.0), np.ones(2)),
    }  # fmt: skip
    acc = StationResult(
        "acc", "sampled", "gearbox", "m/s^2", _curve(1500, 3000, 1e-3), np.empty(0),
        np.empty(0), cuts=acc_cuts, attributes={"quantity": "acceleration", "radius": 0.05},
    )  # fmt: skip
    f_long, f_short = np.arange(0.0, 100.0, 0.5), np.arange(0.0, 60.0, 0.5)
    steady = [
        SteadyResult(
            SteadySegment(22.0, 28.0, 2400.0),
            [Line("order 2", 80.0), Line("mesh", 90.0)],
            {"enc": (f_long, np.full(f_long.size, 2.0)), "acc": (f_short, np.ones(f_short.size))},
        ),
        SteadyResult(SteadySegment(60.0, 65.0, 900.0), [], {"enc": (f_short, f_short)}),
    ]
    results = RunResults(
        source=tmp_path_factory.mktemp("run") / "run.h5", source_sha256="0" * 64, run_id="run-1",
        parameters=ProcessingParameters(order=2.0, more_orders=(4.0,)), reference="enc",
        speed_t=np.arange(3.0), speed_rpm=np.array([1000.0, 2000.0, 3000.0]),
        stations=[enc, acc], warnings=[], steady=steady, sweeps=SWEEPS,
    )  # fmt: skip
    return read_results(write_results(results, tmp_path_factory.mktemp("results") / "r.h5"))


def test_rms_joins_the_channels_bins_and_fills_nan_where_a_channel_has_none(read):
    ds = read.rms()
    np.testing.assert_array_equal(ds.rpm, np.arange(1000.0, 3000.0, BIN) + BIN / 2)
    enc, acc = ds["enc"].values, ds["acc"].values
    low = ds.rpm.values < 2000
    np.testing.assert_allclose(enc[low], 1e-6 * ds.rpm.values[low])
    assert np.isnan(enc[~low]).all()
    high = ds.rpm.values > 1500
    np.testing.assert_allclose(acc[high], 1e-3 * ds.rpm.values[high])
    assert np.isnan(acc[~high]).all()
    assert ds.rpm.attrs["units"] == "rpm" and ds.attrs["bin_rpm"] == BIN
    assert ds.attrs["primary_order"] == 2.0 and ds.attrs["run_id"] == "run-1"
    assert ds["enc"].attrs == {
        "units": "rad",
        "long_name": "angle RMS at input (enc)",
        "channel": "enc",
        "station": "input",
        "quantity": "angle",
        "kind": "torsional",
        "order": 2.0,
        "direction": "up",
        "bin_rpm": BIN,
    }
    attrs = ds["acc"].attrs
    assert (attrs["units"], attrs["quantity"], attrs["radius"]) == ("m/s^2", "acceleration", 0.05)
    assert "enc_count" not in ds


def test_rms_counts_are_zero_where_a_channel_has_no_bin(read):
    ds = read.rms(counts=True)
    count = ds["acc_count"].values
    assert count.dtype == np.int64 and ds["acc_count"].attrs["units"] == "1"
    high = ds.rpm.values > 1500
    np.testing.assert_array_equal(count[high], np.arange(high.sum()) + 1)
    assert (count[~high] == 0).all()


def test_rms_of_different_bin_widths_joins_on_the_exact_centres(read):
    from dataclasses import replace

    from torsionlab.processing.results.labelled import rms

    coarse = replace(read.stations["acc"], curve=replace(read.stations["acc"].curve, bin_rpm=75.0))
    ds = rms(replace(read, stations={**read.stations, "acc": coarse}))
    assert "bin_rpm" not in ds.attrs
    np.testing.assert_array_equal(ds.rpm, np.arange(1000.0, 3000.0, BIN) + BIN / 2)
    assert np.isfinite(ds["acc"].values).sum() == read.stations["acc"].rpm.size


def test_order_cuts_of_shared_blocks_have_every_order_on_them(read):
    ds = read.order_cuts("enc")
    assert ds.magnitude.dims == ("order", "block") and ds.order.values.tolist() == [2.0, 4.0]
    assert ds.t.values.tolist() == [1.0, 2.0, 3.0, 40.0] and ds.t.attrs["units"] == "s"
    assert ds.rpm.values.tolist() == [1100.0, 1200.0, 1300.0, 2000.0]
    assert ds.sweep.values.tolist() == [0, 0, 0, 1]
    np.testing.assert_array_equal(ds.magnitude.sel(order=4.0), 4.0)
    np.testing.assert_allclose(ds.phase.sel(order=4.0), 0.4)
    assert ds.magnitude.attrs["units"] == "rad" and ds.phase.attrs["units"] == "rad"
    assert ds.magnitude.attrs["scaling"] == "rms" and ds.order.attrs["units"] == "1"
    assert ds.rpm.attrs["units"] == "rpm" and ds.attrs["channel"] == "enc"


def test_order_cuts_of_different_blocks_are_joined_on_their_times_with_nan(read):
    ds = read.order_cuts("acc")
    assert ds.t.values.tolist() == [1.0, 2.0, 5.0]
    assert ds.rpm.values.tolist() == [1100.0, 1200.0, 1400.0]
    np.testing.assert_array_equal(ds.magnitude.sel(order=1.0), [1.0, 1.0, np.nan])
    np.testing.assert_array_equal(ds.magnitude.sel(order=3.0), [np.nan, 3.0, 3.0])
    assert ds.magnitude.attrs["units"] == "m/s^2"


def test_the_order_map_has_its_axes_counts_and_units(read):
    da = read.order_map("enc")
    assert da.dims == ("rpm", "order") and da.name == "enc"
    assert da.rpm.values.tolist() == [1250.0, 1750.0, 2250.0, 2750.0]
    assert da["count"].dims == ("rpm",) and da["count"].values.tolist() == [1, 1, 1, 1]
    assert (da.attrs["units"], da.attrs["bin_rpm"]) == ("rad", 500.0)
    assert da.order.attrs["units"] == "1" and da.rpm.attrs["units"] == "rpm"
    np.testing.assert_array_equal(da.sel(order=2.0), 1.0)
    assert "order spectrum" in da.attrs["long_name"]


def test_an_order_2_line_lands_at_twice_the_speed_in_every_bin_of_the_frequency_map(read):
    da = read.frequency_map("enc")
    step = float(da.frequency[1] - da.frequency[0])
    assert da.dims == ("rpm", "frequency") and da.frequency.attrs["units"] == "Hz"
    assert step == pytest.approx(1250.0 / 60 * 0.25) == da.attrs["resolution_hz"]
    assert float(da.frequency[-1]) == pytest.approx(6.0 * 2750.0 / 60, abs=step)
    peaks = da.frequency.values[np.nanargmax(da.values, axis=1)]
    np.testing.assert_allclose(peaks, 2.0 * da.rpm.values / 60, atol=step)
    top = da.sel(rpm=1250.0)
    assert np.isnan(top.where(da.frequency > 6.0 * 1250.0 / 60 + 1e-9, drop=True)).all()
    assert da["count"].values.tolist() == [1, 1, 1, 1] and da.attrs["units"] == "rad"
    fine = read.frequency_map("enc", resolution_hz=1.0, max_hz=50.0)
    assert fine.frequency.values.tolist() == [float(f) for f in range(51)]


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda r: r.order_map("nope"),
            r"no channel 'nope' in the results file \(channels: enc, acc\)",
        ),
        (
            lambda r: r.order_map("acc"),
            r"channel 'acc' has no rpm-order map \(channels with one: enc\)",
        ),
        (lambda r: r.frequency_map("acc"), r"channel 'acc' has no rpm-order map"),
        (lambda r: r.order_cuts("nope"), r"no channel 'nope'"),
        (lambda r: r.spectrum(2), r"no steady stretch 2: the file has 2 \(0 ... 1\)"),
    ],
)
def test_what_the_file_lacks_is_a_processing_error_naming_what_it_has(read, call, message):
    with pytest.raises(ProcessingError, match=message) as caught:
        call(read)
    assert caught.value.where == str(read.path)


def test_a_channel_without_cuts_is_named_with_those_that_have_them(read):
    from dataclasses import replace

    bare = replace(read, stations={**read.stations, "acc": replace(read.stations["acc"], cuts={})})
    with pytest.raises(
        ProcessingError, match=r"'acc' has no order cuts \(channels with cuts: enc\)"
    ):
        bare.order_cuts("acc")


def test_spectra_are_one_dataset_per_steady_stretch_with_lines_and_nan_beyond_a_channel(read):
    first, second = read.spectra()
    assert first.frequency.attrs["units"] == "Hz" and first.frequency.size == 200
    np.testing.assert_array_equal(first["enc"], 2.0)
    acc = first["acc"].values
    assert (acc[:120] == 1.0).all() and np.isnan(acc[120:]).all()
    assert first["acc"].attrs["units"] == "m/s^2" and first["acc"].attrs["scaling"] == "peak"
    assert first["enc"].attrs["station"] == "input"
    assert [first.attrs[key] for key in ("rpm", "t_start", "t_stop")] == [2400.0, 22.0, 28.0]
    assert first.attrs["line_labels"] == ["order 2", "mesh"]
    assert first.attrs["line_hz"].tolist() == [80.0, 90.0]
    assert second.attrs["index"] == 1 and list(second.data_vars) == ["enc"]
    assert second.attrs["line_labels"] == [] and second.attrs["line_hz"].size == 0
    assert read.spectrum(1).identical(second) and read.spectrum(-1).identical(second)
    assert read.spectrum().identical(first)


def test_peaks_list_the_primary_curves_then_every_sweep(read):
    df = read.peaks()
    assert list(df.columns) == list(PEAK_COLUMNS)
    enc = df[df.channel == "enc"]
    rows = list(zip(enc.curve, enc.order, enc.sweep, enc.rpm, strict=True))
    assert rows == [
        ("rms", 2.0, -1, 1500.0),
        ("order_cut", 2.0, -1, 1510.0),
        ("rms", 2.0, 0, 1500.0),
        ("order_cut", 4.0, 0, 1200.0),
        ("rms", 2.0, 1, 1490.0),
        ("order_cut", 2.0, 1, 1480.0),
    ]
    assert (df.channel == "acc").sum() == 0
    first = enc.iloc[0]
    assert (first.station, first.quantity, first.unit) == ("input", "angle", "rad")
    assert np.isnan(first.damping_ratio) and enc.iloc[1].damping_ratio == 0.05
    assert first.frequency_hz == pytest.approx(50.0)
    assert enc.iloc[3].frequency_hz == pytest.approx(80.0)  # order 4 at 1200 rpm
    assert df.sweep.dtype == np.int64 and df.at_edge.dtype == bool


def test_an_empty_file_gives_typed_empty_tables(read):
    from dataclasses import replace

    empty = replace(read, stations={}, sweeps=())
    peaks, sweeps = empty.peaks(), empty.sweep_table()
    assert peaks.empty and list(peaks.columns) == list(PEAK_COLUMNS)
    assert peaks.rpm.dtype == np.float64 and peaks.sweep.dtype == np.int64
    assert sweeps.empty and list(sweeps.columns) == list(SWEEP_COLUMNS)
    assert sweeps.t_start.dtype == np.float64
    assert empty.rms().rpm.size == 0
    with pytest.raises(ProcessingError, match="never held its speed"):
        replace(read, steady=()).spectrum()


def test_the_sweep_table_has_one_row_per_sweep(read):
    df = read.sweep_table()
    assert list(df.columns) == list(SWEEP_COLUMNS)
    assert df["index"].tolist() == [0, 1] and df.direction.tolist() == ["up", "down"]
    assert df.rate_rpm_per_s.tolist() == pytest.approx([100.0, -100.0])
    assert df.t_stop.tolist() == [20.0, 50.0]


def test_importing_the_results_reader_leaves_xarray_and_pandas_unimported():
    code = (
        "import sys; import torsionlab.processing.results as r; "
        "print(sorted(m for m in ('xarray', 'pandas') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
