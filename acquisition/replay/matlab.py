"""MATLAB ``.mat`` files: numeric variables as channels.

Versions 4, 5 and 7 are read with :func:`scipy.io.loadmat` (a variable is loaded
whole when read: these formats compress each variable as one piece); version 7.3
files are HDF5 and are read with h5py in pieces of :data:`CHUNK_SAMPLES` samples,
so memory does not grow with the recording (MATLAB stores arrays transposed: a
MATLAB N x k matrix is an HDF5 dataset of shape (k, N)).

Channels:

* a numeric vector (1 x N or N x 1) is one channel, named by the variable;
* a numeric matrix is one channel per column (``replay = { channel = "data",
  column = 2 }``, 1-based), samples along its longer dimension (a 4 x 100000 matrix
  is read as four channels in its rows);
* the fields of a 1 x 1 struct are channels named ``struct.field``;
* scalars, text, cells, struct arrays, nested structs, sparse, complex and N-d arrays,
  tables and timeseries objects are not channels (binding a complex one says so).

The sample rate comes from a scalar named ``fs``, ``sample_rate``, ``samplerate``,
``sampling_rate`` or ``srate`` (any case; a short vector of equal values too, one per
channel), from a step ``dt`` (s), or from a time vector ``t`` or ``time`` (s; also its
start; fitted to a uniform grid as :mod:`~torsionlab.acquisition.replay.timegrid`
does), looked for in a channel's struct first, then at the top level; without any, from
the sensor's ``fs``.

Before scipy or h5py reads a file, its element headers are walked: they give the
version (4, 5, 7 when its variables are compressed, 7.3), which variables are complex
(scipy's listing does not say), and whether the file is as long as they say (a file
cut short, or one without a MAT header, is refused in plain words).
"""

from __future__ import annotations

import struct
import warnings
import zlib
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab._attrs import attr_text
from torsionlab.acquisition.replay import (
    CHUNK_SAMPLES,
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    TimeAxis,
    edge_problem,
    looks_like_edges,
    snap_rate,
    uniform_rate,
)
from torsionlab.errors import SourceError

__all__ = ["MatFile"]

_RATE_NAMES = ("fs", "sample_rate", "samplerate", "sampling_rate", "srate")
_STEP_NAMES = ("dt",)
_TIME_NAMES = ("t", "time")
_NUMERIC_CLASSES = {
    "double", "single", "logical", "int8", "uint8", "int16", "uint16", "int32", "uint32",
    "int64", "uint64",
}  # fmt: skip
_EDGE_CHECK = 4096
#: The longest vector named like a rate (``fs``, ``dt``) read as one rate (one per channel).
_RATE_VECTOR = 64


# -- the file's layout, from its headers ------------------------------------------------------


@dataclass(frozen=True)
class _Layout:
    """What the element headers of a MAT file say: its version, its complex variables."""

    version: str  # "4", "5", "7" (v5 with compressed variables), "7.3"
    complex_names: frozenset[str] = frozenset()


def _truncated(path: Path, what: str, needed: int, present: int) -> SourceError:
    return SourceError(
        f"truncated MAT file: {what} needs {needed} bytes, {max(present, 0)} are present",
        where=path,
    )


def _v5_array(body: bytes, kind: int, endian: str) -> tuple[str, bool]:
    """Name and complex flag of an array element (miMATRIX 14, or miCOMPRESSED 15 holding
    one) from its first bytes; ``("", False)`` where they cannot be told."""
    try:
        if kind == 15:
            body = zlib.decompressobj().decompress(body, 512)
            kind = struct.unpack(f"{endian}I", body[:4])[0]
            body = body[8:]
        if kind != 14:
            return "", False
        flags = struct.unpack(f"{endian}I", body[8:12])[0]
        dims_tag = struct.unpack(f"{endian}I", body[16:20])[0]
        dims_bytes = struct.unpack(f"{endian}I", body[20:24])[0]
        offset = 24 if dims_tag >> 16 else 24 + -(-dims_bytes // 8) * 8
        first, second = struct.unpack(f"{endian}II", body[offset : offset + 8])
        if first >> 16:  # small element: size and type share the first word
            raw = body[offset + 4 : offset + 4 + (first >> 16)]
        else:
            raw = body[offset + 8 : offset + 8 + second]
        return raw.decode("latin-1"), bool(flags & 0x0800)
    except (struct.error, zlib.error):
        return "", False


def _walk_v5(path: Path, f: Any, size: int, endian: str) -> _Layout:
    """Walk the data elements after the 128-byte header (MAT-file format, level 5)."""
    position, index, compressed = 128, 0, False
    complex_names = set()
    while position < size:
        f.seek(position)
        tag = f.read(8)
        if len(tag) < 8:
            if tag.strip(b"\0"):
                raise _truncated(path, f"the header of variable {index + 1}", 8, len(tag))
            break
        kind, nbytes = struct.unpack(f"{endian}II", tag)
        if kind >> 16:  # a small element at the top level: no variable
            position += 8
            continue
        name, is_complex = _v5_array(f.read(min(nbytes, 1024)), kind, endian)
        if position + 8 + nbytes > size:
            what = f"variable {name!r}" if name else f"variable {index + 1}"
            raise _truncated(path, what, nbytes, size - position - 8)
        compressed = compressed or kind == 15
        if is_complex:
            complex_names.add(name)
        position += 8 + nbytes
        index += 1
    return _Layout("7" if compressed else "5", frozenset(complex_names))


_V4_BYTES = {0: 8, 1: 4, 2: 4, 3: 2, 4: 2, 5: 1}  # precision digit -> bytes per value


def _v4_header(raw: bytes) -> tuple[str, int, int, int, int] | None:
    """The byte order, precision digit, rows, columns and imaginary flag of a level 4
    matrix header, and its name length; None when the bytes are not one."""
    for endian in "<>":
        mopt, rows, cols, imagf, namlen = struct.unpack(f"{endian}5i", raw)
        machine, zero, precision = mopt // 1000, (mopt // 100) % 10, (mopt // 10) % 10
        if (
            0 <= mopt < 5000
            and machine == (0 if endian == "<" else 1)
            and zero == 0
            and precision in _V4_BYTES
            and mopt % 10 <= 2
            and rows >= 0
            and cols >= 0
            and imagf in (0, 1)
            and 1 < namlen < 256
        ):
            return endian, precision, rows * cols * (1 + imagf), imagf, namlen
    return None


def _walk_v4(path: Path, f: Any, size: int) -> _Layout | None:
    """Walk the matrices of a level 4 file; None when the first is not one."""
    position = 0
    complex_names = set()
    if size == 0:
        return None
    while position < size:
        f.seek(position)
        raw = f.read(20)
        header = _v4_header(raw) if len(raw) == 20 else None
        if header is None:
            if position == 0:
                return None
            raise SourceError(f"damaged MAT file: no matrix header at byte {position}", where=path)
        _, precision, values, imagf, namlen = header
        name_bytes = f.read(namlen)
        if not name_bytes.endswith(b"\0"):
            if position == 0:
                return None
            raise _truncated(path, f"the name at byte {position}", namlen, len(name_bytes))
        name = name_bytes.rstrip(b"\0").decode("latin-1")
        needed = values * _V4_BYTES[precision]
        body = position + 20 + namlen
        if body + needed > size:
            raise _truncated(path, f"variable {name!r}", needed, size - body)
        if imagf:
            complex_names.add(name)
        position = body + needed
    return _Layout("4", frozenset(complex_names))


def _layout(path: Path) -> _Layout:
    """The version and complex variables of a MAT file, from its headers.

    Raises
    ------
    SourceError
        If the file has no MAT header, or is shorter than its headers say.
    """
    import h5py

    try:
        if h5py.is_hdf5(path):
            return _Layout("7.3")
        size = path.stat().st_size
        with path.open("rb") as f:
            head = f.read(128)
            if len(head) == 128 and head[126:128] in (b"IM", b"MI"):
                return _walk_v5(path, f, size, "<" if head[126:128] == b"IM" else ">")
            layout = _walk_v4(path, f, size)
    except SourceError:
        raise
    except OSError as exc:
        raise SourceError(f"cannot read the file: {exc.strerror or exc}", where=path) from None
    if layout is None:
        raise SourceError("not a MATLAB file (no MAT header)", where=path)
    return layout


def _plain(exc: BaseException) -> str:
    """An exception's message without its class: what a damaged file's reader said."""
    text = str(exc).strip() or "unreadable data"
    return text[:200]


@dataclass(frozen=True)
class _Variable:
    """A variable (or struct field) with MATLAB's dimensions (rows x columns)."""

    name: str
    scope: str  # the struct it is a field of, "" at the top level
    rows: int
    cols: int
    matlab_class: str
    numeric: bool
    complex: bool = False

    @property
    def vector(self) -> bool:
        return self.rows == 1 or self.cols == 1

    @property
    def samples_in_rows(self) -> bool:
        """True when samples run down MATLAB's rows (channels are columns)."""
        return self.cols == 1 or (self.rows != 1 and self.rows >= self.cols)

    @property
    def n_channels(self) -> int:
        return 1 if self.vector else min(self.rows, self.cols)

    @property
    def length(self) -> int:
        """Samples per channel: the longer dimension."""
        return max(self.rows, self.cols)

    @property
    def size_text(self) -> str:
        complex_ = "complex " if self.complex else ""
        return f"{self.rows}x{self.cols} {complex_}{self.matlab_class}"


class _Backend(ABC):
    """Access to the variables of one MAT file version."""

    variables: dict[str, _Variable]

    @abstractmethod
    def read(self, var: _Variable, channel: int, start: int, stop: int) -> np.ndarray:
        """Samples ``start:stop`` of a variable's 0-based ``channel``, as float64."""

    def close(self) -> None:  # noqa: B027 - loadmat holds nothing open
        """Release the file."""


def _quiet(call: Any, *args: Any, **kwargs: Any) -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return call(*args, **kwargs)


class _V5(_Backend):
    """Versions 4, 5 and 7 through scipy.io."""

    def __init__(self, path: Path, complex_names: frozenset[str] = frozenset()) -> None:
        import scipy.io

        self._io = scipy.io
        self.path = path
        self.variables = {}
        self._cache: tuple[str, np.ndarray] | None = None
        for name, shape, matlab_class in _quiet(scipy.io.whosmat, path):
            if matlab_class == "struct" and tuple(shape) == (1, 1):
                self._struct(name)
            else:
                self._add(name, "", shape, matlab_class, complex_=name in complex_names)

    def _add(
        self,
        name: str,
        scope: str,
        shape: tuple[int, ...],
        matlab_class: str,
        *,
        complex_: bool = False,
    ) -> None:
        numeric = matlab_class in _NUMERIC_CLASSES and len(shape) == 2 and not complex_
        rows, cols = (*shape, 1, 1)[:2]
        self.variables[name] = _Variable(name, scope, rows, cols, matlab_class, numeric, complex_)

    def _struct(self, name: str) -> None:
        record = self._load(name)[0, 0]
        for field in record.dtype.names or ():
            value = np.asarray(record[field])
            is_complex = np.iscomplexobj(value)
            dtype = value.real.dtype.name if is_complex else value.dtype.name
            matlab_class = {"float64": "double", "float32": "single", "bool": "logical"}.get(
                dtype, dtype
            )
            self._add(f"{name}.{field}", name, value.shape, matlab_class, complex_=is_complex)

    def _load(self, name: str) -> np.ndarray:
        if self._cache is None or self._cache[0] != name:
            self._cache = None  # the previous variable goes before the next is loaded
            loaded = _quiet(self._io.loadmat, self.path, variable_names=[name])
            self._cache = (name, loaded[name])
        return self._cache[1]

    def _array(self, var: _Variable) -> np.ndarray:
        if not var.scope:
            return self._load(var.name)
        return np.asarray(self._load(var.scope)[0, 0][var.name[len(var.scope) + 1 :]])

    def read(self, var: _Variable, channel: int, start: int, stop: int) -> np.ndarray:
        array = self._array(var)
        if np.iscomplexobj(array):
            raise _complex(var, self.path)
        part = array[start:stop, channel] if var.samples_in_rows else array[channel, start:stop]
        return np.asarray(part, dtype=np.float64)


def _complex(var: _Variable, path: Path, sensor: str = "") -> SourceError:
    """The error for a complex variable bound as a channel."""
    reader = f" (sensor {sensor!r})" if sensor else ""
    return SourceError(
        f"variable {var.name!r}{reader} holds complex values ({var.size_text}): not a channel; "
        "save its real part, magnitude or phase as a real variable",
        where=path,
    )


class _V73(_Backend):
    """Version 7.3 (HDF5) through h5py, read in pieces."""

    def __init__(self, path: Path) -> None:
        import h5py

        self._file = h5py.File(path, "r")
        self.variables = {}
        self._datasets: dict[str, Any] = {}
        for name, item in self._file.items():
            if name.startswith("#"):  # '#refs#', '#subsystem#': MATLAB's internals
                continue
            if isinstance(item, h5py.Group):
                if _class(item) == "struct":
                    for field, value in item.items():
                        if isinstance(value, h5py.Dataset):
                            self._add(f"{name}.{field}", name, value)
                continue
            self._add(name, "", item)

    def _add(self, name: str, scope: str, dataset: Any) -> None:
        matlab_class = _class(dataset)
        shape = tuple(reversed(dataset.shape))  # MATLAB's order
        empty = bool(dataset.attrs.get("MATLAB_empty", 0))
        is_complex = dataset.dtype.names is not None and {"real", "imag"} <= set(
            dataset.dtype.names
        )
        numeric = (
            matlab_class in _NUMERIC_CLASSES
            and len(shape) == 2
            and dataset.dtype.kind in "fiub"
            and not empty
        )
        rows, cols = (*shape, 1, 1)[:2]
        self.variables[name] = _Variable(name, scope, rows, cols, matlab_class, numeric, is_complex)
        self._datasets[name] = dataset

    def read(self, var: _Variable, channel: int, start: int, stop: int) -> np.ndarray:
        dataset = self._datasets[var.name]
        if dataset.ndim == 1:  # written by another tool than MATLAB
            part = dataset[start:stop]
        elif var.samples_in_rows:  # HDF5 holds MATLAB's transpose: a column is a dataset row
            part = dataset[channel, start:stop]
        else:
            part = dataset[start:stop, channel]
        return np.asarray(part, dtype=np.float64)

    def close(self) -> None:
        self._file.close()


def _class(item: Any) -> str:
    return attr_text(item.attrs.get("MATLAB_class", b""))


@dataclass(frozen=True)
class _Rate:
    """Where a scope's sample rate comes from."""

    fs: float | None = None
    time: _Variable | None = None
    source: str = ""


class MatFile(ReplayFile):
    """A MATLAB MAT file."""

    has_channels = True
    by_column = True

    def __init__(self, path: Path) -> None:
        super().__init__(path)
        layout = _layout(path)
        self.version = layout.version
        try:
            self._backend: _Backend = (
                _V73(path) if self.version == "7.3" else _V5(path, layout.complex_names)
            )
            variables = self._backend.variables
            scopes = {v.scope for v in variables.values()}
            self._rates = {scope: self._rate(scope) for scope in scopes}
        except SourceError:
            raise
        except Exception as exc:  # scipy and h5py raise many kinds on damaged files
            raise SourceError(f"damaged MAT file: {_plain(exc)}", where=path) from None
        used = {r.time.name for r in self._rates.values() if r.time is not None}
        self._channels = {
            name: v
            for name, v in variables.items()
            if v.numeric and v.length > 1 and name not in used and not self._is_rate(v)
        }
        if not self._channels:
            listed = ", ".join(f"{v.name} ({v.size_text})" for v in variables.values())
            complex_ = [v.name for v in variables.values() if v.complex]
            why = f" ({', '.join(complex_)}: complex values)" if complex_ else ""
            raise SourceError(
                f"holds no numeric variable{why} (variables: {listed or 'none'})", where=path
            )

    # -- sample rates -------------------------------------------------------------------

    @staticmethod
    def _rate_like(var: _Variable) -> bool:
        """A scalar or a short vector (one value per channel) named like a rate or step."""
        return var.numeric and var.vector and var.length <= _RATE_VECTOR

    @classmethod
    def _is_rate(cls, var: _Variable) -> bool:
        short = var.name.rsplit(".", 1)[-1].lower()
        return short in _RATE_NAMES + _STEP_NAMES and cls._rate_like(var)

    def _scalar(self, var: _Variable) -> float:
        """The one value of a rate or step variable: a scalar, or a vector of equal values."""
        values = self._backend.read(var, 0, 0, var.length)
        value = float(values[0])
        if not np.all(values == value):
            raise SourceError(
                f"variable {var.name!r} holds {values.size} different values "
                f"({values.min():.6g} ... {values.max():.6g}), not one sample rate",
                where=self.path,
            )
        if not np.isfinite(value) or value <= 0:
            raise SourceError(f"variable {var.name!r} = {value} is not a rate", where=self.path)
        return value

    def _rate(self, scope: str) -> _Rate:
        """The sample rate a scope (a struct, or the top level) gives its channels."""
        prefix = f"{scope}." if scope else ""
        members = {
            v.name[len(prefix) :].lower(): v
            for v in self._backend.variables.values()
            if v.scope == scope and v.numeric
        }
        for key in _RATE_NAMES:
            if key in members and self._rate_like(members[key]):
                return _Rate(fs=snap_rate(self._scalar(members[key])), source=members[key].name)
        for key in _STEP_NAMES:
            if key in members and self._rate_like(members[key]):
                fs = snap_rate(1.0 / self._scalar(members[key]))
                return _Rate(fs=fs, source=members[key].name)
        for key in _TIME_NAMES:
            if key in members and members[key].vector and members[key].length > 1:
                return _Rate(time=members[key], source=members[key].name)
        return _Rate()

    def _rate_of(self, var: _Variable) -> _Rate:
        own = self._rates.get(var.scope, _Rate())
        return own if own.source else self._rates.get("", _Rate())

    # -- addressing ---------------------------------------------------------------------

    def channels(self) -> list[str]:
        return list(self._channels)

    def holds(self, name: str, column: int | None = None) -> bool:
        var = self._channels.get(name)
        if var is None:
            return False
        if var.vector:
            return column in (None, 1)
        return column is not None and 1 <= column <= var.n_channels

    def missing(self, name: str, sensor: str, column: int | None = None) -> SourceError:
        var = self._channels.get(name)
        other = self._backend.variables.get(name)
        if other is not None and other.complex:
            return _complex(other, self.path, sensor)
        if not name:
            message = (
                f"a MAT file names its variables: bind sensor {sensor!r} with replay.channel "
                "(and replay.column for a column of a matrix)"
            )
        elif var is None and other is not None:
            message = f"variable {name!r} of sensor {sensor!r} is {other.size_text}, not a channel"
        elif var is not None and column is None:
            message = (
                f"variable {name!r} of sensor {sensor!r} is a {var.size_text} matrix: pick its "
                f"channel with replay.column (1-{var.n_channels})"
            )
        elif var is not None:
            message = (
                f"column {column} of variable {name!r} (sensor {sensor!r}) is out of range "
                f"(1-{var.n_channels})"
            )
        else:
            return super().missing(name, sensor)
        return SourceError(message, where=self.path)

    def _located(self, name: str, sensor: str, column: int | None) -> tuple[_Variable, int]:
        if not self.holds(name, column):
            raise self.missing(name, sensor, column)
        return self._channels[name], (column or 1) - 1

    # -- reading ------------------------------------------------------------------------

    def _pieces(self, var: _Variable, channel: int) -> Iterator[tuple[int, np.ndarray]]:
        try:
            for start in range(0, var.length, CHUNK_SAMPLES):
                stop = min(start + CHUNK_SAMPLES, var.length)
                yield start, self._backend.read(var, channel, start, stop)
        except SourceError:
            raise
        except Exception as exc:
            raise SourceError(
                f"damaged MAT file: variable {var.name!r} cannot be read: {_plain(exc)}",
                where=self.path,
            ) from None

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        var, channel = self._located(name, sensor, column)
        rate = self._rate_of(var)
        if rate.time is not None:
            mismatch = self._time_mismatch(rate.time, var)
            if mismatch:
                raise SourceError(f"{mismatch} (sensor {sensor!r})", where=self.path)
            label = f"time vector {rate.time.name!r}"
            axis = TimeAxis(where=self.path, label=label, sensor=sensor)
            times = self._pieces(rate.time, 0)
            for (_, samples), (_, t) in zip(self._pieces(var, channel), times, strict=True):
                for span in axis.split(t):
                    assert axis.fs is not None
                    yield SampledPiece(span.t0, axis.fs, samples[span.start : span.stop])
            self.note_gaps(axis)
            return
        rate_hz = rate.fs if rate.fs is not None else fs
        if rate_hz is None:
            raise self.no_rate(sensor)
        for start, samples in self._pieces(var, channel):
            yield SampledPiece(start / rate_hz, rate_hz, samples)

    def read_values(
        self, name: str, *, sensor: str, column: int | None = None
    ) -> Iterator[np.ndarray]:
        var, channel = self._located(name, sensor, column)
        for _, values in self._pieces(var, channel):
            yield values

    # -- what the file holds --------------------------------------------------------------

    @staticmethod
    def _time_mismatch(time: _Variable, var: _Variable) -> str:
        """Why a time vector does not time a channel ("" when it does)."""
        if time.length == var.length:
            return ""
        return (
            f"time vector {time.name!r} has {time.length} samples, "
            f"channel {var.name!r} {var.length}"
        )

    def list_channels(self) -> list[ChannelInfo]:
        """The channels; the rate of a time vector judged from its first piece, edge lists
        from their name or their first values (see :func:`looks_like_edges`)."""
        infos = []
        for var in self._channels.values():
            rate = self._rate_of(var)
            fs, problem = rate.fs, ""
            if rate.time is not None:
                problem = self._time_mismatch(rate.time, var)
                if not problem:
                    head = self._backend.read(rate.time, 0, 0, min(CHUNK_SAMPLES, rate.time.length))
                    label = f"time vector {rate.time.name!r}"
                    fs = uniform_rate(head, where=self.path, label=label)
            edges = "edge" in var.name.lower()
            if var.vector and (edges or (fs is None and not problem)):
                head = self._backend.read(var, 0, 0, min(_EDGE_CHECK, var.length))
                edges = looks_like_edges(head, named=edges)
                bad = edge_problem(head) if edges else None
                if bad is not None:
                    problem = f"edge times do not increase at sample {bad + 1}"
            for channel in range(var.n_channels):
                infos.append(
                    ChannelInfo(
                        name=var.name,
                        column=None if var.vector else channel + 1,
                        fs=None if edges else fs,
                        length=var.length,
                        edges=edges,
                        in_matrix=not var.vector,
                        problem=problem,
                    )
                )
        return infos

    def close(self) -> None:
        self._backend.close()

    def describe(self) -> str:
        n = sum(v.n_channels for v in self._channels.values())
        rates = set()
        for r in self._rates.values():
            timed = [v for v in self._channels.values() if self._rate_of(v) is r]
            if r.time is not None and timed and all(self._time_mismatch(r.time, v) for v in timed):
                rates.add(f"{r.source} (its {r.time.length} samples fit no channel)")
            elif r.source:
                rates.add(r.source)
        rate = f"rate from {', '.join(sorted(rates))}" if rates else "no sample rate"
        variables = len(self._channels)
        held = f"{n} channel{'s' if n != 1 else ''} in {variables} variable"
        held += "s" if variables != 1 else ""
        return f"MATLAB v{self.version} MAT file ({held}; {rate})"
