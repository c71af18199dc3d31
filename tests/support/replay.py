"""Replay files written the way rigs and their software write them (tests import it):
delimited text, MAT v7.3 as MATLAB writes its HDF5, 24-bit WAV; and the bench
configurations that bind them."""

from __future__ import annotations

import struct

import h5py
import numpy as np

from torsionlab.acquisition.replay import ReplayFile

from support.bench import config


def write(path, text: str, *, newline: str = "\n"):
    path.write_bytes(text.replace("\n", newline).encode("utf-8"))
    return path


def read_all(file: ReplayFile, name: str = "", *, column=None, fs=None, sensor="s"):
    pieces = list(file.read_channel(name, sensor=sensor, column=column, fs=fs))
    return pieces, np.concatenate([p.samples for p in pieces])


FS = 1302.0
F_ROT = 10.0  # Hz: 600 rpm
PHASE = 0.3  # rad


DEWESOFT_LIKE = """Dewesoft data export
Start time: 12.03.2024 10:00:00
Sample rate: 1000 Hz

"Time";"AI 1";"Acc X";
[ms];[V];[m/s^2];
0;0,25;-1,5;
1;0,5;-1,25;
2;0,75;-1;
3;1;-0,75;


"""


EDGES = np.array([0.0125, 0.0375, 0.0625, 0.0875, 0.1125, 0.125, 0.1375])


def time_file(path, t, *, fmt: str, values=None):
    """A ``time,acc`` file with the times written with ``fmt`` and acc = sample number."""
    values = np.arange(t.size, dtype=float) if values is None else values
    rows = "\n".join(f"{a:{fmt}},{float(b)!r}" for a, b in zip(t, values, strict=True))
    return write(path, "time,acc\n" + rows + "\n")


def acc_config(tmp_path, fs: float, extra: str = ""):
    return config(
        tmp_path,
        f'[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = {fs}\n{extra}'
        'replay = { channel = "acc" }\n',
    )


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


def samples_of(file, name="", column=None, fs=None):
    pieces = list(file.read_channel(name, sensor="s", column=column, fs=fs))
    return pieces, np.concatenate([p.samples for p in pieces])


N = 3000
T = np.arange(N) / 500.0
MATRIX = np.column_stack([np.sin(2 * np.pi * 7 * T), np.cos(2 * np.pi * 3 * T), T**2])


PCM16 = np.array([[0, 0], [1, -1], [-1, 1], [16384, -16384], [-32768, 32767]], np.int16)
