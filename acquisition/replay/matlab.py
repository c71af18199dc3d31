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
  tables and timeseries objects are not channels.

The sample rate comes from a scalar named ``fs``, ``sample_rate``, ``samplerate``,
``sampling_rate`` or ``srate`` (any case), from a step ``dt`` (s), or from a time
vector ``t`` or ``time`` (s; also its start), looked for in a channel's struct first,
then at the top level; without any, from the sensor's ``fs``.
"""

from __future__ import annotations

import warnings
from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from torsionlab.acquisition.replay import (
    CHUNK_SAMPLES,
    ChannelInfo,
    ReplayFile,
    SampledPiece,
    TimeAxis,
    snap_rate,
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


@dataclass(frozen=True)
class _Variable:
    """A variable (or struct field) with MATLAB's dimensions (rows x columns)."""

    name: str
    scope: str  # the struct it is a field of, "" at the top level
    rows: int
    cols: int
    matlab_class: str
    numeric: bool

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
        return f"{self.rows}x{self.cols} {self.matlab_class}"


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

    def __init__(self, path: Path) -> None:
        import scipy.io

        self._io = scipy.io
        self.path = path
        self.variables = {}
        self._cache: tuple[str, np.ndarray] | None = None
        for name, shape, matlab_class in _quiet(scipy.io.whosmat, path):
            if matlab_class == "struct" and tuple(shape) == (1, 1):
                self._struct(name)
            else:
                self._add(name, "", shape, matlab_class)

    def _add(self, name: str, scope: str, shape: tuple[int, ...], matlab_class: str) -> None:
        numeric = matlab_class in _NUMERIC_CLASSES and len(shape) == 2
        rows, cols = (*shape, 1, 1)[:2]
        self.variables[name] = _Variable(name, scope, rows, cols, matlab_class, numeric)

    def _struct(self, name: str) -> None:
        record = self._load(name)[0, 0]
        for field in record.dtype.names or ():
            value = np.asarray(record[field])
            dtype = value.dtype.name
            matlab_class = {"float64": "double", "float32": "single", "bool": "logical"}.get(
                dtype, dtype
            )
            self._add(f"{name}.{field}", name, value.shape, matlab_class)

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
        part = array[start:stop, channel] if var.samples_in_rows else array[channel, start:stop]
        return np.asarray(part, dtype=np.float64)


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
        numeric = (
            matlab_class in _NUMERIC_CLASSES
            and len(shape) == 2
            and dataset.dtype.kind in "fiub"
            and not empty
        )
        rows, cols = (*shape, 1, 1)[:2]
        self.variables[name] = _Variable(name, scope, rows, cols, matlab_class, numeric)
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
    value = item.attrs.get("MATLAB_class", b"")
    return value.decode() if isinstance(value, bytes) else str(value)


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
        import h5py

        self.version = "7.3" if h5py.is_hdf5(path) else "5"
        try:
            self._backend: _Backend = _V73(path) if self.version == "7.3" else _V5(path)
        except Exception as exc:  # scipy and h5py raise many kinds on damaged files
            raise SourceError(
                f"not a readable MAT file: {type(exc).__name__}: {exc}", where=path
            ) from None
        variables = self._backend.variables
        self._rates = {scope: self._rate(scope) for scope in {v.scope for v in variables.values()}}
        used = {r.time.name for r in self._rates.values() if r.time is not None}
        self._channels = {
            name: v
            for name, v in variables.items()
            if v.numeric and v.length > 1 and name not in used and not self._is_rate(v)
        }
        if not self._channels:
            listed = ", ".join(f"{v.name} ({v.size_text})" for v in variables.values())
            raise SourceError(
                f"holds no numeric variable (variables: {listed or 'none'})", where=path
            )

    # -- sample rates -------------------------------------------------------------------

    @staticmethod
    def _is_rate(var: _Variable) -> bool:
        short = var.name.rsplit(".", 1)[-1].lower()
        return short in _RATE_NAMES + _STEP_NAMES and var.rows * var.cols == 1

    def _scalar(self, var: _Variable) -> float:
        value = float(self._backend.read(var, 0, 0, 1)[0])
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
            if key in members and members[key].rows * members[key].cols == 1:
                return _Rate(fs=snap_rate(self._scalar(members[key])), source=members[key].name)
        for key in _STEP_NAMES:
            if key in members and members[key].rows * members[key].cols == 1:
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
                f"cannot read variable {var.name!r}: {type(exc).__name__}: {exc}", where=self.path
            ) from None

    def read_channel(
        self, name: str, *, sensor: str, column: int | None = None, fs: float | None = None
    ) -> Iterator[SampledPiece]:
        var, channel = self._located(name, sensor, column)
        rate = self._rate_of(var)
        if rate.time is not None:
            if rate.time.length != var.length:
                raise SourceError(
                    f"time vector {rate.time.name!r} has {rate.time.length} samples, "
                    f"channel {name!r} of sensor {sensor!r} {var.length}",
                    where=self.path,
                )
            axis = TimeAxis(where=self.path, sensor=sensor)
            times = self._pieces(rate.time, 0)
            for (_, samples), (_, t) in zip(self._pieces(var, channel), times, strict=True):
                yield SampledPiece(float(t[0]), axis.piece(t), samples)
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

    def list_channels(self) -> list[ChannelInfo]:
        infos = []
        for var in self._channels.values():
            rate = self._rate_of(var)
            fs = rate.fs
            if rate.time is not None:
                head = self._backend.read(rate.time, 0, 0, min(CHUNK_SAMPLES, rate.time.length))
                fs = TimeAxis(where=self.path, sensor=var.name).piece(head)
            for channel in range(var.n_channels):
                edges = "edge" in var.name.lower()
                if not edges and fs is None and var.vector:
                    head = self._backend.read(var, 0, 0, min(_EDGE_CHECK, var.length))
                    edges = bool(np.all(np.diff(head) > 0))
                infos.append(
                    ChannelInfo(
                        name=var.name,
                        column=None if var.vector else channel + 1,
                        fs=None if edges else fs,
                        unit="s" if edges else "",
                        length=var.length,
                        edges=edges,
                        in_matrix=not var.vector,
                    )
                )
        return infos

    def close(self) -> None:
        self._backend.close()

    def describe(self) -> str:
        n = sum(v.n_channels for v in self._channels.values())
        rates = sorted({r.source for r in self._rates.values() if r.source})
        rate = f"rate from {', '.join(rates)}" if rates else "no sample rate"
        variables = len(self._channels)
        return f"MATLAB v{self.version} MAT file ({n} channels in {variables} variables; {rate})"
