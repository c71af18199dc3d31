"""The results file: everything processing finds is written and read back; the format is checked."""

from __future__ import annotations

import os

import h5py
import numpy as np
import pytest

from torsionlab.errors import RunFileError
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.results import FORMAT_VERSION, read_results, write_results
from torsionlab.processing.runprocess import process_run

from support.rigs import Rig

# a run-up, a 6 s dwell (a steady stretch: fixed-speed spectra) and a coast-down
RIG = Rig(knots=((0.0, 600.0), (20.0, 2400.0), (26.0, 2400.0), (46.0, 600.0)))


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("results")
    run = RIG.write(folder / "run.h5", ppr=60)
    results = process_run(run, ProcessingParameters(order=1.0, more_orders=(4.0,)))
    return results, read_results(write_results(results, folder / "r.h5"))


def test_every_curve_reads_back_as_written(processed):
    results, read = processed
    assert read.format_version == FORMAT_VERSION
    assert read.reference == results.reference
    assert read.order == 1.0 and read.parameters["more_orders"] == [4.0]
    np.testing.assert_array_equal(read.speed_rpm, results.speed_rpm)
    assert [s.direction for s in read.sweeps] == [s.direction for s in results.sweeps]
    assert list(read.warnings) == results.warnings and list(read.notes) == results.notes
    assert set(read.stations) == {s.name for s in results.stations}
    for written in results.stations:
        curve = read.stations[written.name]
        np.testing.assert_array_equal(curve.rms, written.rms.rms)
        np.testing.assert_array_equal(curve.curve.count, written.rms.count)
        assert curve.curve.direction == written.rms.direction
        np.testing.assert_array_equal(curve.order_magnitude, written.order_magnitude)
        np.testing.assert_array_equal(curve.order_phase, written.order_phase)
        assert curve.peaks == written.peaks and curve.order_peaks == written.order_peaks
        assert set(curve.cuts) == set(written.cuts) == {1.0, 4.0}
        for order, cut in written.cuts.items():
            np.testing.assert_array_equal(curve.cuts[order].magnitude, cut.magnitude)
            np.testing.assert_array_equal(curve.cuts[order].t, cut.t)
        assert written.order_map is not None and curve.order_map is not None
        np.testing.assert_array_equal(curve.order_map.magnitude, written.order_map.magnitude)
        np.testing.assert_array_equal(curve.order_map.axis, written.order_map.axis)
        assert len(curve.sweeps) == len(written.sweeps) == 2
        for mine, theirs in zip(curve.sweeps, written.sweeps, strict=True):
            assert mine.sweep == theirs.sweep
            assert mine.peaks == theirs.peaks and mine.cut_peaks == theirs.cut_peaks
            if theirs.rms is not None:
                np.testing.assert_array_equal(mine.rms.rms, theirs.rms.rms)
            for order, cut in theirs.cuts.items():
                np.testing.assert_array_equal(mine.cuts[order].magnitude, cut.magnitude)


def test_steady_spectra_read_back_with_lines_and_units(processed):
    results, read = processed
    assert len(read.steady) == len(results.steady) >= 1
    for mine, theirs in zip(read.steady, results.steady, strict=True):
        assert mine.segment.rpm == pytest.approx(theirs.segment.rpm)
        assert mine.lines == theirs.lines
        assert set(mine.spectra) == set(theirs.spectra)
        for name, (f, amplitude) in theirs.spectra.items():
            np.testing.assert_array_equal(mine.spectra[name][1], amplitude)
            np.testing.assert_array_equal(mine.spectra[name][0], f)
            assert mine.units[name] == read.stations[name].unit


def test_reprs_say_what_is_inside(processed):
    _, read = processed
    text = repr(read)
    assert "r.h5" in text and "stations" in text and "2 sweeps" in text
    station = next(iter(read.stations.values()))
    assert station.name in repr(station) and "rpm" in repr(station)


def _copy_with(tmp_path, processed, **attrs) -> str:
    _, read = processed
    path = tmp_path / "changed.h5"
    path.write_bytes(read.path.read_bytes())
    with h5py.File(path, "r+") as f:
        f.attrs.update(attrs)
    return os.fspath(path)


def test_a_newer_format_version_is_refused_by_name(tmp_path, processed):
    path = _copy_with(tmp_path, processed, format_version=FORMAT_VERSION + 1)
    with pytest.raises(RunFileError, match="newer than this torsionlab reads") as info:
        read_results(path)
    assert "changed.h5" in str(info.value)


@pytest.mark.parametrize("version", [0, "one"])
def test_an_invalid_format_version_is_refused(tmp_path, processed, version):
    with pytest.raises(RunFileError, match="invalid results format version"):
        read_results(_copy_with(tmp_path, processed, format_version=version))


def test_a_run_file_is_not_a_results_file(tmp_path):
    run = RIG.write(tmp_path / "run.h5", ppr=60)
    with pytest.raises(RunFileError, match="not a torsionlab results file"):
        read_results(run)
