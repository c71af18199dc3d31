"""The study file (STUDY.h5): written point by point and read back whole or partial, its
units, and the sensitivity table on an analytic case."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.errors import RunFileError
from torsionlab.model.study import evaluate_point, load_study_spec, plan
from torsionlab.model.studyfile import (
    StudyWriter,
    partial_path,
    read_spec_sha256,
    read_study,
)

from support.studies import write_study

#: The shaft's stiffness +-10 % (factors) against the torque amplitude: 5 x 2 points.
FINE_GRID = """
[[parameter]]
name = "k"
target = "shaft[a-b].k"
relative = true
values = [0.9, 0.95, 1.0, 1.05, 1.1]

[[parameter]]
name = "td2"
target = "excitation.torque_amplitude"
values = [2.0, 5.0]
"""


@pytest.fixture(scope="module")
def computed(tmp_path_factory):
    """The fine grid's spec, plan and every point's result (serial)."""
    spec = load_study_spec(write_study(tmp_path_factory.mktemp("study"), FINE_GRID))
    points = plan(spec)
    results = [evaluate_point(spec, row.to_dict()) for _, row in points.iterrows()]
    return spec, points, results


def written(path, computed, which):
    spec, points, results = computed
    writer = StudyWriter.create(path, spec, points, stations=["input", "output"], modes=1)
    with writer:
        for point in which:
            writer.write_point(point, results[point])
    return path


def test_a_study_file_reads_back_what_was_written(tmp_path, computed):
    spec, points, results = computed
    study = read_study(written(tmp_path / "s.h5", computed, range(len(points))))
    assert (study.title, study.model, study.spec_sha256) == ("two-dof study", "two-dof",
                                                              spec.sha256)  # fmt: skip
    assert study.parameters.equals(points) and study.units == {"k": "", "td2": "N m"}
    assert study.done.all() and study.complete and study.errors == {}
    assert study.rms["angle"].dims == ("point", "station", "rpm")
    assert study.rms["rpm"].attrs["unit"] == "rpm" and study.rms["angle"].attrs["unit"] == "rad"
    for point, result in enumerate(results):
        for quantity, values in result.rms.items():
            assert np.array_equal(study.rms[quantity].values[point], values)
        assert np.array_equal(study.natural_frequencies.values[point],
                              result.natural_frequencies)  # fmt: skip
        stored = study.peaks[study.peaks.point == point].drop(columns="point")
        expected = result.peaks.sort_values(["station", "rpm"])
        assert sorted(stored["rpm"]) == pytest.approx(sorted(expected["rpm"]))
    curves = study.curves("output", "angular_velocity")
    assert curves.dims == ("point", "rpm") and curves.shape == (10, 20)
    with pytest.raises(KeyError, match="known: input, output"):
        study.curves("nowhere")


def test_every_dataset_has_its_unit(tmp_path, computed):
    path = written(tmp_path / "s.h5", computed, [0])
    units = {}

    def unit(name, item):
        if isinstance(item, h5py.Dataset):
            units[name] = item.attrs.get("unit")

    with h5py.File(path) as file:
        file.visititems(unit)
    assert None not in units.values(), units
    assert units["natural_frequencies"] == "Hz" and units["rms/angular_acceleration"] == "rad/s^2"
    assert units["parameters/td2"] == "N m" and units["wall_s"] == "s"


def test_a_partial_file_holds_the_points_done_and_the_errors(tmp_path, computed):
    spec, _, results = computed
    path = partial_path(tmp_path / "s.h5")
    assert path.name == "s.h5.partial"
    written(path, computed, [1, 4])
    with StudyWriter.open(path) as writer:
        writer.write_error(6, "a point's one-line error")
        assert writer.done.nonzero()[0].tolist() == [1, 4]
    study = read_study(path)
    assert study.done.nonzero()[0].tolist() == [1, 4] and not study.complete
    assert study.errors == {6: "a point's one-line error"}
    assert np.isnan(study.rms["angle"].values[0]).all()
    assert np.isnan(study.natural_frequencies.values[6]).all()
    assert set(study.peaks["point"]) == {1, 4}
    assert read_spec_sha256(path) == spec.sha256
    size = path.stat().st_size
    with StudyWriter.open(path) as writer:  # writing a point grows nothing: all allocated
        writer.write_point(7, results[7])
    assert path.stat().st_size == size and read_study(path).done.sum() == 3


def test_what_is_not_a_study_file_is_refused(tmp_path):
    with pytest.raises(RunFileError, match="no such study file"):
        read_study(tmp_path / "missing.h5")
    (tmp_path / "text.h5").write_text("no HDF5")
    with pytest.raises(RunFileError, match="not an HDF5 file"):
        read_study(tmp_path / "text.h5")
    with h5py.File(tmp_path / "other.h5", "w") as file:
        file.attrs["format"] = "something else"
    with pytest.raises(RunFileError, match="not a torsionlab study file"):
        read_spec_sha256(tmp_path / "other.h5")


def test_sensitivity_of_a_two_inertia_chain_is_half_for_its_stiffness(tmp_path, computed):
    """f = sqrt(k (1/Ja + 1/Jb)) / 2 pi: d ln f / d ln k = 0.5; the torque amplitude moves no
    natural frequency (and, the model being linear, no resonance)."""
    study = read_study(written(tmp_path / "s.h5", computed, range(10)))
    table = study.sensitivity
    assert list(table.columns) == ["what", "kind", "station", "f_hz", "k", "td2"]
    mode = table[table.kind == "natural frequency"].set_index("what")
    assert list(mode.index) == ["mode 1"]  # the rigid-body rotation is left out
    assert mode.loc["mode 1", "k"] == pytest.approx(0.5, rel=0.01)
    assert abs(mode.loc["mode 1", "td2"]) < 1e-9
    assert mode.loc["mode 1", "f_hz"] == pytest.approx(58.1, rel=0.01)
    peaks = table[table.kind == "resonance"]
    assert sorted(peaks.station) == ["input", "output"]
    assert peaks["what"].str.contains("peak near").all()
    assert np.allclose(peaks["k"], 0.5, atol=0.05) and np.allclose(peaks["td2"], 0, atol=1e-6)


def test_sensitivity_of_a_partial_study_uses_its_done_points(tmp_path, computed):
    study = read_study(written(tmp_path / "s.h5", computed, [0, 2, 4, 6, 8]))  # td2 = 2 only
    mode = study.sensitivity.set_index("what").loc["mode 1"]
    assert mode["k"] == pytest.approx(0.5, rel=0.01) and np.isnan(mode["td2"])
