"""WAV (PCM 8/16/24/32 bit, float): channels, rates and samples come back exactly; streaming
recorders' unset sizes, truncated files; bad files and bindings give one line."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import scipy.io
import scipy.io.wavfile

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli, without_progress
from support.replay import PCM16, samples_of, write_pcm24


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
    assert code == 0 and without_progress(err) == "", err
    assert f"note: {note} ({path})" in out
    with open_run(out_path) as run:
        np.testing.assert_array_equal(run.sampled["mic"].read().samples, PCM16[:3, 0] / 32768)
