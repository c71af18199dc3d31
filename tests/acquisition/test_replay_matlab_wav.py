"""MATLAB .mat (v5 through scipy, v7.3 as MATLAB writes its HDF5) and WAV (PCM 8/16/24/32 bit,
float): channels, rates and samples come back exactly; bad files give one line."""

from __future__ import annotations

import struct

import h5py
import numpy as np
import pytest
import scipy.io
import scipy.io.wavfile

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import ConfigError, SourceError

from support.cli import assert_one_line_error, run_cli

_MATLAB_CLASS = {"float64": "double", "float32": "single", "int16": "int16", "uint8": "uint8"}


def write_mat73(path, variables: dict, structs: dict | None = None):
    """A MAT v7.3 file as MATLAB writes it: a 512-byte header, then HDF5 with every array
    transposed (a MATLAB N x k matrix is a (k, N) dataset) and its MATLAB_class."""

    def put(group, name, value):
        if isinstance(value, str):
            data = np.frombuffer(value.encode("utf-16-le"), np.uint16).reshape(-1, 1)
            group.create_dataset(name, data=data).attrs["MATLAB_class"] = np.bytes_("char")
            return
        value = np.asarray(value)
        matrix = value.reshape(-1, 1) if value.ndim == 1 else np.atleast_2d(value)
        dataset = group.create_dataset(name, data=matrix.T, chunks=True)
        dataset.attrs["MATLAB_class"] = np.bytes_(_MATLAB_CLASS[str(value.dtype)])

    with h5py.File(path, "w", userblock_size=512) as f:
        for name, value in variables.items():
            put(f, name, value)
        for name, fields in (structs or {}).items():
            group = f.create_group(name)
            group.attrs["MATLAB_class"] = np.bytes_("struct")
            for field, value in fields.items():
                put(group, field, value)
    text = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2024 HDF5 schema 1.00 ."
    with open(path, "r+b") as f:
        f.write(text.ljust(116) + b"\0" * 8 + b"\x00\x02" + b"IM")
    return path


def write_pcm24(path, samples: np.ndarray, rate: int):
    """A 24-bit PCM WAV (scipy writes none): little-endian 3-byte samples, frames x channels."""
    frames = np.atleast_2d(samples.T).T.astype(np.int32)
    raw = frames.astype("<i4").view(np.uint8).reshape(*frames.shape, 4)[..., :3].tobytes()
    channels = frames.shape[1]
    fmt = struct.pack("<HHIIHH", 1, channels, rate, rate * 3 * channels, 3 * channels, 24)
    body = (
        b"WAVE"
        + b"fmt "
        + struct.pack("<I", 16)
        + fmt
        + b"data"
        + struct.pack("<I", len(raw))
        + raw
    )
    path.write_bytes(b"RIFF" + struct.pack("<I", len(body)) + body)
    return path


def config(tmp_path, text: str):
    return parse_bench_config(text, path=tmp_path / "bench.toml")


def samples_of(file, name="", column=None, fs=None):
    pieces = list(file.read_channel(name, sensor="s", column=column, fs=fs))
    return pieces, np.concatenate([p.samples for p in pieces])


N = 3000
T = np.arange(N) / 500.0
MATRIX = np.column_stack([np.sin(2 * np.pi * 7 * T), np.cos(2 * np.pi * 3 * T), T**2])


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


# -- WAV ------------------------------------------------------------------------------------

PCM16 = np.array([[0, 0], [1, -1], [-1, 1], [16384, -16384], [-32768, 32767]], np.int16)


class TestWav:
    @pytest.mark.parametrize(
        ("dtype", "scale"), [(np.int16, 2.0**15), (np.int32, 2.0**31), (np.float32, 1.0)]
    )
    def test_samples_scaled_to_full_scale(self, tmp_path, dtype, scale):
        raw = (PCM16.astype(np.int32) << 16).astype(dtype) if dtype is np.int32 else PCM16
        if dtype is np.float32:
            raw = (PCM16 / 32768.0).astype(np.float32)
        path = tmp_path / "rec.wav"
        scipy.io.wavfile.write(path, 48000, raw)
        file = open_replay(path)
        assert [(c.column, c.fs, c.unit, c.length) for c in file.list_channels()] == [
            (1, 48000.0, "FS", 5),
            (2, 48000.0, "FS", 5),
        ]
        for column in (1, 2):
            pieces, values = samples_of(file, column=column)
            assert pieces[0].fs == 48000.0
            np.testing.assert_array_equal(values, raw[:, column - 1].astype(np.float64) / scale)

    def test_24_bit_pcm(self, tmp_path):
        values = np.array([[0, 5], [1, -1], [-1, 8388607], [4096, -8388608]])
        file = open_replay(write_pcm24(tmp_path / "r24.wav", values, 96000))
        assert "24-bit PCM" in file.describe()
        for column in (1, 2):
            np.testing.assert_array_equal(
                samples_of(file, column=column)[1], values[:, column - 1] / 2.0**23
            )

    def test_8_bit_pcm_is_offset_binary(self, tmp_path):
        path = tmp_path / "u8.wav"
        scipy.io.wavfile.write(path, 8000, np.array([0, 64, 128, 255], np.uint8))
        np.testing.assert_array_equal(
            samples_of(open_replay(path), column=1)[1], [-1.0, -0.5, 0.0, 127 / 128]
        )

    def test_read_in_pieces(self, tmp_path, monkeypatch):
        import torsionlab.acquisition.replay.wav as wav

        monkeypatch.setattr(wav, "CHUNK_SAMPLES", 1000)
        signal = (np.sin(np.arange(9500) * 0.01) * 30000).astype(np.int16)
        path = tmp_path / "long.wav"
        scipy.io.wavfile.write(path, 44100, signal)
        pieces, values = samples_of(open_replay(path), column=1)
        assert len(pieces) == 10 and max(p.samples.size for p in pieces) == 1000
        np.testing.assert_array_equal(values, signal / 32768.0)
        assert pieces[3].t0 == 3000 / 44100

    def test_import_with_the_rate_of_the_file(self, tmp_path):
        path = tmp_path / "mic.wav"
        scipy.io.wavfile.write(path, 8000, PCM16)
        bench = config(
            tmp_path,
            '[[sensor]]\nname = "mic"\nkind = "analog"\nquantity = "other"\nunit = "FS"\n'
            'fs = 8000.0\ndtype = "float64"\nreplay = { column = 2 }\n',
        )
        with open_run(import_files([path], bench, tmp_path / "r.h5").path) as run:
            np.testing.assert_array_equal(run.sampled["mic"].read().samples, PCM16[:, 1] / 32768)


def _wav_bytes(tmp_path) -> bytes:
    path = tmp_path / "ok.wav"
    scipy.io.wavfile.write(path, 8000, PCM16)
    return path.read_bytes()


BAD_WAV = {
    "not one whole frame": (
        lambda b: b[:-17],
        "truncated WAV: the data chunk declares 20 bytes, 3 are present: not one whole frame",
    ),
    "header only": (lambda b: b[:36], "truncated WAV: no data chunk"),
    "not wav": (lambda b: b"RIFX1234AVIx" + b[12:], "not a WAV file"),
    "empty": (lambda b: b"", "not a WAV file"),
    "a-law": (lambda b: b[:20] + struct.pack("<H", 6) + b[22:], "WAV format 0x6"),
}


@pytest.mark.parametrize("case", sorted(BAD_WAV))
def test_bad_wav_files_are_one_line(capsys, tmp_path, case):
    cut, *fragments = BAD_WAV[case]
    path = tmp_path / "bad.wav"
    path.write_bytes(cut(_wav_bytes(tmp_path)))
    code, _, err = run_cli(capsys, "import", str(path), "--list")
    assert_one_line_error(code, err, *fragments, "bad.wav")


@pytest.mark.parametrize(
    ("binding", "fragment"),
    [
        ("{ column = 3 }", "column 3 of sensor 'mic' is out of range (the file has 2)"),
        ('{ channel = "left" }', "WAV channels have no names: bind sensor 'mic' by column"),
    ],
)
def test_wav_bindings_that_do_not_fit(tmp_path, binding, fragment):
    path = tmp_path / "mic.wav"
    scipy.io.wavfile.write(path, 8000, PCM16)
    bench = config(
        tmp_path, f'[[sensor]]\nname = "mic"\nkind = "analog"\nfs = 8000.0\nreplay = {binding}\n'
    )
    with pytest.raises(SourceError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        import_files([path], bench, tmp_path / "r.h5")
    assert not (tmp_path / "r.h5").exists()


# -- import --list and --starter-config ------------------------------------------------------


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_starter_config_of_a_mat_file_imports_unchanged(starter_round_trip, tmp_path, version):
    path = tmp_path / f"rig{version.replace('.', '')}.mat"
    variables = {"data": MATRIX, "fs": 500.0}
    if version == "5":
        scipy.io.savemat(path, {**variables, "rec": {"speed": np.arange(8.0), "fs": 20.0}})
    else:
        write_mat73(path, variables, structs={"rec": {"speed": np.arange(8.0), "fs": 20.0}})
    config, run_path = starter_round_trip(path)
    sensors = {s["name"]: s for s in config["sensor"]}
    assert set(sensors) == {"data_col1", "data_col2", "data_col3", "rec.speed"}
    assert sensors["data_col2"]["replay"] == {"channel": "data", "column": 2, "file": path.name}
    assert sensors["rec.speed"]["fs"] == 20.0 and sensors["data_col1"]["fs"] == 500.0
    with open_run(run_path) as run:
        for k in (1, 2, 3):
            np.testing.assert_allclose(
                run.sampled[f"data_col{k}"].read().samples, MATRIX[:, k - 1], rtol=1e-6
            )
        np.testing.assert_array_equal(run.sampled["rec.speed"].read().samples, np.arange(8.0))


@pytest.mark.parametrize("bits", [16, 24])
def test_starter_config_of_a_wav_file_imports_unchanged(starter_round_trip, tmp_path, bits):
    path = tmp_path / "handheld.wav"
    if bits == 16:
        scipy.io.wavfile.write(path, 48000, PCM16)
        expected = PCM16 / 2.0**15
    else:
        write_pcm24(path, PCM16.astype(np.int32) << 8, 48000)
        expected = (PCM16.astype(np.int32) << 8) / 2.0**23
    config, run_path = starter_round_trip(path)
    assert [(s["name"], s["kind"], s["unit"], s["fs"]) for s in config["sensor"]] == [
        ("handheld_col1", "analog", "FS", 48000.0),
        ("handheld_col2", "analog", "FS", 48000.0),
    ]
    with open_run(run_path) as run:
        for k in (1, 2):
            np.testing.assert_allclose(
                run.sampled[f"handheld_col{k}"].read().samples, expected[:, k - 1], rtol=1e-6
            )


def test_list_of_a_mat_and_a_wav_file(capsys, tmp_path):
    mat = tmp_path / "rig.mat"
    scipy.io.savemat(mat, {"data": MATRIX, "Fs": 500.0, "vib": np.arange(3000.0)})
    wav = tmp_path / "mic.wav"
    scipy.io.wavfile.write(wav, 48000, PCM16)
    code, out, err = run_cli(capsys, "import", str(mat), str(wav), "--list")
    assert code == 0, err
    assert "MATLAB v5 MAT file (4 channels in 2 variables; rate from Fs)" in out
    assert "WAV (2 channels, 48000 Hz, 16-bit PCM)" in out
    lines = out.splitlines()
    assert any(
        "data column 3" in x and 'channel = "data", column = 3' in x and "3000" in x for x in lines
    )
    assert sum("column = " in x and "48000" in x and "FS" in x for x in lines) == 2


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


# -- WAV files from streaming recorders and cut short ----------------------------------------


def test_a_data_size_left_unset_reads_to_the_end(tmp_path):
    raw = bytearray(_wav_bytes(tmp_path))
    raw[4:8] = raw[40:44] = b"\xff\xff\xff\xff"  # RIFF and data sizes a streaming recorder leaves
    path = tmp_path / "stream.wav"
    path.write_bytes(bytes(raw))
    file = open_replay(path)
    np.testing.assert_array_equal(samples_of(file, column=2)[1], PCM16[:, 1] / 32768)
    assert file.notes == [] and "truncated" not in file.describe()


def test_a_truncated_wav_is_read_as_far_as_its_whole_frames_with_a_note(capsys, tmp_path):
    path = tmp_path / "cut.wav"
    path.write_bytes(_wav_bytes(tmp_path)[:-7])  # 13 of 20 data bytes: 3 whole frames
    note = (
        "truncated WAV: the data chunk declares 20 bytes, 13 are present: read 3 whole frames "
        "(0.000375 of 0.000625 s)"
    )
    code, out, err = run_cli(capsys, "import", str(path), "--list")
    assert code == 0 and "13 are present: read 3 whole frames" in out, err
    assert open_replay(path).notes == [f"{note} ({path})"]
    bench = tmp_path / "bench.toml"
    bench.write_text(
        '[[sensor]]\nname = "mic"\nkind = "analog"\nfs = 8000.0\nreplay = { column = 1 }\n'
    )
    out_path = tmp_path / "r.h5"
    code, out, err = run_cli(
        capsys, "import", str(path), "--config", str(bench), "--out", str(out_path)
    )
    assert code == 0 and err == "", err
    assert f"note: {note} ({path})" in out
    with open_run(out_path) as run:
        np.testing.assert_array_equal(run.sampled["mic"].read().samples, PCM16[:3, 0] / 32768)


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
