"""The study file (``STUDY.h5``): a parameter study's plan and results, one home.

A study's file is made whole at its start (:meth:`StudyWriter.create`): the parameter
table, the study's text and its SHA-256, and every dataset of every point at its full
size, NaN (HDF5's early allocation: the file never changes its structure afterwards).
:meth:`StudyWriter.write_point` fills one point's rows and sets its ``done`` flag last,
flushing before and after, so a process killed at any moment leaves a file that opens with
every point done before (at most the point being written is lost, its flag still false).
Writing a point changes raw data only, never HDF5's metadata: nothing a kill could leave
half written. The price: the file takes its full size at once (some 40 MB for 1000 points
of the paper's model over 251 speeds).

Layout (``docs/study.md``; every dataset has a ``unit`` attribute):

=============================  ======================  =====================================
path                           shape                   content
=============================  ======================  =====================================
``parameters/<name>``          (point,)                the parameter's values as varied
``rpm``                        (rpm,)                  the sweep's speeds, rpm
``stations``                   (station,)              station names
``rms/<quantity>``             (point, station, rpm)   RMS angle (rad), angular velocity
                                                       (rad/s), angular acceleration (rad/s^2)
``natural_frequencies``        (point, mode)           Hz, the elastic modes from 1, lowest first
``peaks/<column>``             (point, peak)           station (index, -1: none), quantity
                                                       (index), rpm, frequency_hz, amplitude,
                                                       at_edge
``done``                       (point,)                the point's results are complete
``errors``                     (point,)                one-line error of a failed point
``wall_s``                     (point,)                wall time of the point, s
=============================  ======================  =====================================

The root's attributes hold ``format``, ``version``, ``title``, ``model`` (the driveline's
name), ``spec_sha256``, ``spec_text``, ``model_text``, ``parameter_names`` and ``units``
(JSON).

:func:`read_study` reads a finished file or one in progress (``STUDY.h5.partial``) into a
:class:`Study`, with its sensitivity table (:mod:`torsionlab.model.sensitivity`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd
import xarray as xr

from torsionlab.errors import RunFileError
from torsionlab.model.sensitivity import sensitivity_table
from torsionlab.model.study import QUANTITIES, PointResult, StudySpec

__all__ = [
    "FORMAT",
    "MAX_PEAKS_PER_CURVE",
    "PARTIAL_SUFFIX",
    "VERSION",
    "Study",
    "StudyWriter",
    "partial_path",
    "read_spec_sha256",
    "read_study",
]

#: The ``format`` attribute of a study file.
FORMAT = "torsionlab study"
#: Its layout's version.
VERSION = 1
#: The name of a study file in progress: the target's name with this appended.
PARTIAL_SUFFIX = ".partial"
#: Most peaks kept per curve (station and quantity) of a point: the largest.
MAX_PEAKS_PER_CURVE = 8
#: Longest error line kept, bytes of UTF-8.
ERROR_BYTES = 400

_PEAK_COLUMNS = {
    "station": ("i2", -1, ""),
    "quantity": ("i1", -1, ""),
    "rpm": ("f8", np.nan, "rpm"),
    "frequency_hz": ("f8", np.nan, "Hz"),
    "amplitude": ("f8", np.nan, "of its quantity"),
    "at_edge": ("?", False, ""),
}


def partial_path(path: str | os.PathLike[str]) -> Path:
    """The file in progress of a study whose output is ``path``: ``STUDY.h5.partial``."""
    target = Path(path)
    return target.with_name(target.name + PARTIAL_SUFFIX)


def _dataset(
    parent: h5py.Group, name: str, shape: tuple[int, ...], dtype: str, fill: Any, unit: str
) -> h5py.Dataset:
    """A dataset allocated at its full size now, filled with ``fill``."""
    dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
    dcpl.set_alloc_time(h5py.h5d.ALLOC_TIME_EARLY)
    dataset = parent.create_dataset(name, shape=shape, dtype=dtype, fillvalue=fill, dcpl=dcpl)
    dataset.attrs["unit"] = unit
    return dataset


class StudyWriter:
    """Writes the points of a study file as they are computed (see the module notes).

    Use :meth:`create` for a new study, :meth:`open` to continue one; close it (or use it
    as a context manager) at the end.
    """

    def __init__(self, file: h5py.File) -> None:
        self._file = file
        self.path = Path(file.filename)
        self.stations = [s.decode() for s in file["stations"][()]]
        self.modes = int(file["natural_frequencies"].shape[1])
        self.peaks = int(file["peaks/station"].shape[1])

    @classmethod
    def create(
        cls,
        path: str | os.PathLike[str],
        spec: StudySpec,
        points: pd.DataFrame,
        *,
        stations: list[str],
        modes: int,
    ) -> StudyWriter:
        """A new study file at ``path`` (replaced if it exists) for the planned ``points``
        of ``spec``, with the ``stations`` of its model and room for ``modes`` natural
        frequencies per point."""
        n, rpm = len(points), spec.rpm
        file = h5py.File(path, "w")
        try:
            attrs = file.attrs
            attrs.update({
                "format": FORMAT, "version": VERSION, "title": spec.title,
                "model": spec.model_name, "spec_sha256": spec.sha256, "spec_text": spec.text,
                "model_text": spec.model_text,
                "parameter_names": json.dumps(list(points.columns)),
                "units": json.dumps(spec.units),
            })  # fmt: skip
            group = file.create_group("parameters")
            for name in points.columns:
                _dataset(group, name, (n,), "f8", np.nan, spec.units[name])[...] = points[name]
            _dataset(file, "rpm", rpm.shape, "f8", np.nan, "rpm")[...] = rpm
            width = max((len(s.encode()) for s in stations), default=1)
            names = _dataset(file, "stations", (len(stations),), f"S{width}", b"", "")
            names[...] = np.array([s.encode() for s in stations])
            group = file.create_group("rms")
            for quantity, unit in QUANTITIES.items():
                _dataset(group, quantity, (n, len(stations), rpm.size), "f8", np.nan, unit)
            _dataset(file, "natural_frequencies", (n, modes), "f8", np.nan, "Hz")
            per_point = MAX_PEAKS_PER_CURVE * len(QUANTITIES) * max(len(stations), 1)
            group = file.create_group("peaks")
            for column, (dtype, fill, unit) in _PEAK_COLUMNS.items():
                _dataset(group, column, (n, per_point), dtype, fill, unit)
            group["quantity"].attrs["names"] = json.dumps(list(QUANTITIES))
            _dataset(file, "done", (n,), "?", False, "")
            _dataset(file, "errors", (n,), f"S{ERROR_BYTES}", b"", "")
            _dataset(file, "wall_s", (n,), "f8", np.nan, "s")
            file.flush()
        except BaseException:
            file.close()
            raise
        return cls(file)

    @classmethod
    def open(cls, path: str | os.PathLike[str]) -> StudyWriter:
        """An existing study file, to write its missing points."""
        _check_format(path)
        return cls(h5py.File(path, "r+"))

    @property
    def done(self) -> np.ndarray:
        """The ``done`` flag of every point."""
        return np.asarray(self._file["done"][()], dtype=bool)

    def write_point(self, point: int, result: PointResult) -> None:
        """Fill one point's rows, then set its ``done`` flag (each step flushed)."""
        file = self._file
        if result.stations != self.stations:
            raise RunFileError(
                f"point {point} has stations {result.stations}, the study {self.stations}",
                where=self.path,
            )
        for quantity in QUANTITIES:
            file[f"rms/{quantity}"][point] = result.rms[quantity]
        frequencies = np.full(self.modes, np.nan)
        count = min(self.modes, result.natural_frequencies.size)
        frequencies[:count] = result.natural_frequencies[:count]
        file["natural_frequencies"][point] = frequencies
        peaks = self._peak_rows(result.peaks)
        for column, (_, fill, _) in _PEAK_COLUMNS.items():
            row = np.full(self.peaks, fill, dtype=file[f"peaks/{column}"].dtype)
            row[: len(peaks)] = peaks[column].to_numpy()
            file[f"peaks/{column}"][point] = row
        file["errors"][point] = b""
        file["wall_s"][point] = result.wall_s
        file.flush()
        file["done"][point] = True
        file.flush()

    def _peak_rows(self, peaks: pd.DataFrame) -> pd.DataFrame:
        """A point's peaks as stored: station and quantity as indices, the largest
        :data:`MAX_PEAKS_PER_CURVE` of each curve."""
        if peaks.empty:
            return pd.DataFrame({column: [] for column in _PEAK_COLUMNS})
        kept = (
            peaks.sort_values("amplitude", ascending=False)
            .groupby(["station", "quantity"], sort=False)
            .head(MAX_PEAKS_PER_CURVE)
        )
        stations = {s: k for k, s in enumerate(self.stations)}
        quantities = {q: k for k, q in enumerate(QUANTITIES)}
        coded = kept.assign(
            station=kept["station"].map(stations), quantity=kept["quantity"].map(quantities)
        )
        return coded.sort_values(["quantity", "station", "rpm"]).head(self.peaks)

    def write_error(self, point: int, message: str) -> None:
        """Record a failed point's one-line error (its ``done`` flag stays false)."""
        encoded = message.encode("utf-8")[:ERROR_BYTES].decode("utf-8", "ignore").encode()
        self._file["errors"][point] = encoded
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> StudyWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _open(path: str | os.PathLike[str]) -> h5py.File:
    """A study file for reading (also while its writer has it open)."""
    if not os.path.isfile(path):
        raise RunFileError("no such study file", where=os.fspath(path))
    try:
        return h5py.File(path, "r", locking=False)
    except OSError:
        raise RunFileError("not an HDF5 file (or a damaged one)", where=os.fspath(path)) from None


def _check_format(path: str | os.PathLike[str]) -> None:
    with _open(path) as file:
        if file.attrs.get("format") != FORMAT:
            raise RunFileError("not a torsionlab study file", where=os.fspath(path))
        version = int(file.attrs.get("version", 0))
        if version != VERSION:
            raise RunFileError(
                f"study file version {version}; this torsionlab reads version {VERSION}",
                where=os.fspath(path),
            )


def read_spec_sha256(path: str | os.PathLike[str]) -> str:
    """The SHA-256 of the study a file holds (what a resumed study must match)."""
    _check_format(path)
    with _open(path) as file:
        return str(file.attrs["spec_sha256"])


@dataclass(frozen=True)
class Study:
    """A parameter study's file, read (see :func:`read_study`).

    Attributes
    ----------
    path : Path
    title : str
    model : str
        The base driveline's name.
    spec_sha256 : str
    parameters : pandas.DataFrame
        Index ``point`` 0 ... n-1; one column per parameter, its values as varied.
    units : dict of str to str
        Unit of each parameter ("" for factors).
    done : numpy.ndarray
        Whether each point is complete.
    errors : dict of int to str
        The one-line error of each failed point.
    rms : xarray.Dataset
        ``angle`` (rad), ``angular_velocity`` (rad/s), ``angular_acceleration`` (rad/s^2),
        dims (point, station, rpm); NaN where a point is not done.
    natural_frequencies : xarray.DataArray
        Dims (point, mode), Hz, NaN padded.
    peaks : pandas.DataFrame
        One row per resonance peak: point, station, quantity, rpm, frequency_hz, amplitude,
        at_edge.
    sensitivity : pandas.DataFrame
        One row per tracked frequency: what, kind, station, f_hz, then each parameter's
        normalised sensitivity (:func:`~torsionlab.model.sensitivity.sensitivity_table`).
    spec_text : str
        The study file's text.
    """

    path: Path
    title: str
    model: str
    spec_sha256: str
    parameters: pd.DataFrame
    units: dict[str, str]
    done: np.ndarray
    errors: dict[int, str]
    rms: xr.Dataset
    natural_frequencies: xr.DataArray
    peaks: pd.DataFrame
    sensitivity: pd.DataFrame
    spec_text: str = ""

    def curves(self, station: str, quantity: str = "angle") -> xr.DataArray:
        """One station's RMS curves of ``quantity``, dims (point, rpm).

        Raises
        ------
        KeyError
            An unknown station or quantity, naming the known ones.
        """
        if quantity not in self.rms:
            raise KeyError(f"no quantity {quantity!r} (known: {', '.join(map(str, self.rms))})")
        stations = [str(s) for s in self.rms["station"].values]
        if station not in stations:
            raise KeyError(f"no station {station!r} (known: {', '.join(stations)})")
        return self.rms[quantity].sel(station=station)

    @property
    def complete(self) -> bool:
        """Every point is done."""
        return bool(self.done.all())


def read_study(path: str | os.PathLike[str]) -> Study:
    """A study file, finished or in progress (``STUDY.h5.partial``).

    Raises
    ------
    RunFileError
        Not a study file, or of another version.
    """
    _check_format(path)
    with _open(path) as file:
        attrs = file.attrs
        names = json.loads(attrs["parameter_names"])
        parameters = pd.DataFrame({name: file[f"parameters/{name}"][()] for name in names})
        parameters.index.name = "point"
        done = np.asarray(file["done"][()], dtype=bool)
        points = np.arange(done.size)
        stations = [s.decode() for s in file["stations"][()]]
        rpm = file["rpm"][()]
        rms = xr.Dataset(
            {
                quantity: xr.DataArray(
                    file[f"rms/{quantity}"][()],
                    dims=("point", "station", "rpm"),
                    attrs={"unit": str(file[f"rms/{quantity}"].attrs["unit"])},
                )
                for quantity in QUANTITIES
            },
            coords={"point": points, "station": stations, "rpm": ("rpm", rpm, {"unit": "rpm"})},
        )
        natural = file["natural_frequencies"][()]
        natural_frequencies = xr.DataArray(
            natural,
            dims=("point", "mode"),
            coords={"point": points, "mode": np.arange(1, natural.shape[1] + 1)},
            attrs={"unit": "Hz"},
            name="natural_frequencies",
        )
        peaks = _peaks(file, stations)
        errors = {
            int(k): text.decode("utf-8", "replace")
            for k, text in enumerate(file["errors"][()])
            if text
        }
        study = Study(
            path=Path(path),
            title=str(attrs["title"]),
            model=str(attrs["model"]),
            spec_sha256=str(attrs["spec_sha256"]),
            parameters=parameters,
            units=json.loads(attrs["units"]),
            done=done,
            errors=errors,
            rms=rms,
            natural_frequencies=natural_frequencies,
            peaks=peaks,
            sensitivity=sensitivity_table(parameters, done, natural, peaks),
            spec_text=str(attrs["spec_text"]),
        )
    return study


def _peaks(file: h5py.File, stations: list[str]) -> pd.DataFrame:
    """The peaks of the done points, one row each."""
    done = np.asarray(file["done"][()], dtype=bool)
    columns = {column: file[f"peaks/{column}"][()] for column in _PEAK_COLUMNS}
    station = columns["station"]
    valid = (station >= 0) & done[:, None]
    point, _ = np.nonzero(valid)
    quantities = list(QUANTITIES)
    return pd.DataFrame(
        {
            "point": point.astype(np.int64),
            "station": [stations[k] for k in station[valid]],
            "quantity": [quantities[k] for k in columns["quantity"][valid]],
            "rpm": columns["rpm"][valid],
            "frequency_hz": columns["frequency_hz"][valid],
            "amplitude": columns["amplitude"][valid],
            "at_edge": columns["at_edge"][valid].astype(bool),
        }
    )
