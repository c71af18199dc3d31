"""MATLAB .mat (v4, v5 through scipy, v7.3 as MATLAB writes its HDF5): channels, rates and
samples come back exactly; bad files and bindings give one line."""

from __future__ import annotations

import h5py
import numpy as np
import pytest
import scipy.io
import scipy.io.wavfile

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError, SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli
from support.replay import MATRIX, N, T, samples_of, write_mat73


class TestMatV5:
    def test_vectors_matrix_columns_struct_and_rates(self, tmp_path):
        path = tmp_path / "run.mat"
        scipy.io.savemat(
            path,
            {
                "acc": np.arange(5.0),  # 1 x 5
                "torque": np.arange(4.0).reshape(-1, 1) * 0.5,  # 4 x 1
                "data": MATRIX,
                "Fs": 500.0,
                "comment": "bench 3",
                "rec": {"speed": np.array([1.0, 2.0, 4.0]), "t": np.array([10.0, 10.25, 10.5])},
            },
            do_compression=True,
        )
        file = open_replay(path)
        assert set(file.channels()) == {"acc", "torque", "data", "rec.speed"}
        pieces, acc = samples_of(file, "acc")
        np.testing.assert_array_equal(acc, np.arange(5.0))
        assert pieces[0].fs == 500.0 and pieces[0].t0 == 0.0
        np.testing.assert_array_equal(samples_of(file, "torque")[1], [0, 0.5, 1, 1.5])
        for column in (1, 2, 3):
            np.testing.assert_array_equal(
                samples_of(file, "data", column)[1], MATRIX[:, column - 1]
            )
        pieces, speed = samples_of(file, "rec.speed")  # the struct's own time vector
        assert (pieces[0].t0, pieces[0].fs) == (10.0, 4.0)
        np.testing.assert_array_equal(speed, [1, 2, 4])
        listing = file.list_channels()
        assert [(c.label, c.fs, c.length) for c in listing if c.name == "data"] == [
            (f"data column {k}", 500.0, N) for k in (1, 2, 3)
        ]

    def test_a_matrix_of_channels_in_rows_and_a_step_dt(self, tmp_path):
        path = tmp_path / "rows.mat"
        scipy.io.savemat(path, {"sig": MATRIX.T, "dt": 0.002})  # 3 x 3000
        file = open_replay(path)
        pieces, second = samples_of(file, "sig", 2)
        np.testing.assert_array_equal(second, MATRIX[:, 1])
        assert pieces[0].fs == 500.0

    def test_no_rate_in_the_file_takes_the_configuration(self, tmp_path):
        path = tmp_path / "bare.mat"
        scipy.io.savemat(path, {"vib": np.arange(6.0)})
        file = open_replay(path)
        assert samples_of(file, "vib", fs=1302.0)[0][0].fs == 1302.0
        with pytest.raises(ConfigError, match="sensor 's' no fs"):
            samples_of(file, "vib")

    def test_edge_times_in_a_vector(self, tmp_path):
        edges = np.cumsum(np.full(50, 0.02) + 0.001 * np.sin(np.arange(50)))
        path = tmp_path / "edges.mat"
        scipy.io.savemat(path, {"t_edges": edges})
        (info,) = open_replay(path).list_channels()
        assert info.edges and info.fs is None
        bench = config(
            tmp_path,
            '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 1\nreplay = { channel = "t_edges" }\n',
        )
        with open_run(import_files([path], bench, tmp_path / "r.h5").path) as run:
            np.testing.assert_array_equal(run.encoders["enc"].read(), edges)


class TestMatV73:
    def test_transposed_matrix_struct_and_rate_read_in_pieces(self, tmp_path, monkeypatch):
        import torsionlab.acquisition.replay.matlab as matlab

        monkeypatch.setattr(matlab, "CHUNK_SAMPLES", 256)
        path = write_mat73(
            tmp_path / "big.mat",
            {"data": MATRIX, "fs": 500.0, "note": "run 12", "gain": np.float32(2.0)},
            structs={"rec": {"acc": np.arange(10.0), "sample_rate": 100.0}},
        )
        file = open_replay(path)
        assert file.version == "7.3"
        assert set(file.channels()) == {"data", "rec.acc"}  # text and scalars are no channels
        for column in (1, 2, 3):
            pieces, values = samples_of(file, "data", column)
            assert len(pieces) == -(-N // 256) and max(p.samples.size for p in pieces) == 256
            np.testing.assert_array_equal(values, MATRIX[:, column - 1])
            np.testing.assert_allclose([p.t0 for p in pieces], np.arange(len(pieces)) * 256 / 500)
        pieces, acc = samples_of(file, "rec.acc")
        assert pieces[0].fs == 100.0
        np.testing.assert_array_equal(acc, np.arange(10.0))

    def test_a_time_vector_gives_rate_and_start(self, tmp_path):
        path = write_mat73(
            tmp_path / "t.mat", {"time": 2.5 + np.arange(400) / 1000.0, "x": np.arange(400.0)}
        )
        pieces, values = samples_of(open_replay(path), "x")
        assert (pieces[0].t0, pieces[0].fs) == (2.5, 1000.0)
        np.testing.assert_array_equal(values, np.arange(400.0))


BAD_MAT = {
    "no numeric variable": (
        lambda p: scipy.io.savemat(p, {"name": "x", "k": 3.0}),
        "holds no numeric variable",
        "name (1x1 char)",
    ),
    "garbage": (
        lambda p: p.write_bytes(b"not a mat file" * 20),
        "error: not a MATLAB file (no MAT header)",
    ),
    "empty": (lambda p: p.write_bytes(b""), "error: not a MATLAB file (no MAT header)"),
}


@pytest.mark.parametrize("case", sorted(BAD_MAT))
def test_bad_mat_files_are_one_line(capsys, tmp_path, case):
    make, *fragments = BAD_MAT[case]
    path = tmp_path / "bad.mat"
    make(path)
    code, _, err = run_cli(capsys, "import", str(path), "--list")
    assert_one_line_error(code, err, *fragments, "bad.mat")


@pytest.mark.parametrize(
    ("binding", "fragments"),
    [
        ('{ channel = "data" }', ("is a 3000x3 double matrix", "replay.column (1-3)")),
        ('{ channel = "data", column = 4 }', ("column 4 of variable 'data'", "out of range (1-3)")),
        ("{ column = 2 }", ("names its variables", "replay.channel")),
        ('{ channel = "fs" }', ("variable 'fs' of sensor 'acc' is 1x1 double, not a channel",)),
    ],
)
def test_mat_bindings_that_do_not_fit(capsys, tmp_path, binding, fragments):
    path = tmp_path / "run.mat"
    scipy.io.savemat(path, {"data": MATRIX, "fs": 500.0})
    bench = tmp_path / "bench.toml"
    bench.write_text(
        f'[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 500.0\nreplay = {binding}\n'
    )
    code, _, err = run_cli(
        capsys, "import", str(path), "--config", str(bench), "--out", str(tmp_path / "r.h5")
    )
    assert_one_line_error(code, err, *fragments)
    assert not (tmp_path / "r.h5").exists()


# -- MAT files that are not what they seem ----------------------------------------------------


@pytest.mark.parametrize("compressed", [False, True], ids=["v5", "v7 compressed"])
def test_a_complex_variable_is_not_a_channel(capsys, tmp_path, recwarn, compressed):
    path = tmp_path / "complex.mat"
    scipy.io.savemat(
        path,
        {"acc": MATRIX[:, 0] + 0j, "vib": MATRIX[:, 1], "fs": 500.0},
        do_compression=compressed,
    )
    file = open_replay(path)
    assert file.channels() == ["vib"] and file.version == ("7" if compressed else "5")
    code, out, err = run_cli(capsys, "import", str(path), "--list")
    assert code == 0 and '"acc"' not in out and '"vib"' in out, err
    bench = tmp_path / "bench.toml"
    bench.write_text(
        '[[sensor]]\nname = "a"\nkind = "accelerometer"\nfs = 500.0\nreplay = { channel = "acc" }\n'
    )
    code, _, err = run_cli(
        capsys, "import", str(path), "--config", str(bench), "--out", str(tmp_path / "r.h5")
    )
    assert_one_line_error(
        code,
        err,
        "variable 'acc' (sensor 'a') holds complex values (1x3000 complex double)",
        "complex.mat",
    )
    assert not recwarn.list


def test_a_file_of_complex_variables_only_says_so(capsys, tmp_path):
    path = tmp_path / "complex.mat"
    scipy.io.savemat(path, {"acc": MATRIX[:, 0] + 1j, "fs": 2000.0})
    code, _, err = run_cli(capsys, "import", str(path), "--list")
    assert_one_line_error(code, err, "acc: complex values", "complex.mat")


def test_a_truncated_mat_file(capsys, tmp_path):
    whole = tmp_path / "whole.mat"
    scipy.io.savemat(whole, {"acc": MATRIX[:, 0], "tacho": MATRIX[:, 1], "fs": 500.0})
    path = tmp_path / "cut.mat"
    path.write_bytes(whole.read_bytes()[:20000])
    code, _, err = run_cli(capsys, "import", str(path), "--list")
    assert_one_line_error(
        code,
        err,
        "error: truncated MAT file: variable 'acc' needs 24048 bytes, 19864 are present",
        "cut.mat",
    )
    assert "Error" not in err.replace("error:", "")


def test_a_text_file_named_mat(capsys, tmp_path):
    path = tmp_path / "garbage.mat"
    path.write_text("hello world this is not a mat file" * 10)
    code, _, err = run_cli(capsys, "import", str(path), "--list")
    assert err == f"error: not a MATLAB file (no MAT header) ({path})\n" and code == 2


def test_a_time_vector_that_fits_no_channel(capsys, tmp_path):
    path = tmp_path / "t_mismatch.mat"
    scipy.io.savemat(path, {"acc": MATRIX[:, 0], "t": T[:100]})
    code, out, err = run_cli(capsys, "import", str(path), "--list")
    assert code == 0, err
    assert "rate from t (its 100 samples fit no channel)" in out
    assert "time vector 't' has 100 samples, channel 'acc' 3000" in out
    code, _, err = run_cli(
        capsys, "import", str(path), "--starter-config", str(tmp_path / "b.toml"), "--fs", "500"
    )
    assert_one_line_error(code, err, "acc: time vector 't' has 100 samples", "t_mismatch.mat")


def test_an_fs_vector_of_equal_rates_is_the_rate(tmp_path):
    path = tmp_path / "fs_vector.mat"
    scipy.io.savemat(path, {"acc": MATRIX[:, 0], "tacho": MATRIX[:, 1], "fs": [500.0, 500.0]})
    file = open_replay(path)
    assert file.channels() == ["acc", "tacho"]
    assert [i.fs for i in file.list_channels()] == [500.0, 500.0]
    assert "rate from fs" in file.describe()
    scipy.io.savemat(path, {"acc": MATRIX[:, 0], "fs": [500.0, 1000.0]})
    with pytest.raises(
        SourceError, match=r"variable 'fs' holds 2 different values \(500 \.\.\. 1000\)"
    ):
        open_replay(path)


def test_a_version_4_file_says_so(tmp_path):
    path = tmp_path / "v4.mat"
    scipy.io.savemat(path, {"acc": MATRIX[:, 0], "z": MATRIX[:, 1] + 1j, "fs": 500.0}, format="4")
    file = open_replay(path)
    assert file.describe().startswith("MATLAB v4 MAT file (1 channel in 1 variable; rate from fs)")
    np.testing.assert_array_equal(samples_of(file, "acc")[1], MATRIX[:, 0])


def test_a_single_precision_time_vector(tmp_path):
    path = tmp_path / "t32.mat"
    t = (1000.0 + np.arange(20000) / 2000.0).astype(np.float32)
    scipy.io.savemat(path, {"acc": np.arange(20000.0), "t": t})
    pieces, _ = samples_of(open_replay(path), "acc")
    assert [(p.t0, p.fs) for p in pieces] == [(1000.0, 2000.0)]


def test_a_complex_v73_variable_is_not_a_channel(tmp_path):
    path = write_mat73(tmp_path / "c73.mat", {"vib": MATRIX[:, 1], "fs": np.array([[500.0]])})
    with h5py.File(path, "r+") as f:  # MATLAB stores complex arrays as (real, imag) records
        z = np.zeros((1, N), dtype=[("real", "<f8"), ("imag", "<f8")])
        f.create_dataset("acc", data=z).attrs["MATLAB_class"] = np.bytes_("double")
    assert open_replay(path).channels() == ["vib"]
    bench = config(
        tmp_path,
        '[[sensor]]\nname = "a"\nkind = "accelerometer"\nfs = 500.0\nreplay = { channel = "acc" }\n',
    )
    with pytest.raises(SourceError, match=r"variable 'acc' \(sensor 'a'\) holds complex values"):
        import_files([path], bench, tmp_path / "r.h5")
