"""The layout of results file format version 1 (docs/results-format.md): its names.

Every group, dataset and attribute name of a results file that more than one place needs is
here, written once; the writer (:mod:`~torsionlab.processing.results.writer`) and the reader
(:mod:`~torsionlab.processing.results.reader`) use them, and nothing else opens a results
file with h5py.

Examples
--------
>>> FORMAT_NAME, FORMAT_VERSION
('torsionlab-results', 1)
>>> f"{STATIONS}/enc_input/{RMS}"
'stations/enc_input/rms_vs_rpm'
"""

from __future__ import annotations

import os

import h5py
import numpy as np

from torsionlab._attrs import attr_text
from torsionlab.errors import RunFileError

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "check_format",
    "is_results_file",
]

FORMAT_NAME = "torsionlab-results"
FORMAT_VERSION = 1

# root groups
SPEED = "speed"
SWEEPS = "sweeps"
STATIONS = "stations"
STEADY = "steady"
# per station
RMS = "rms_vs_rpm"
ORDER_CUT = "order_cut"
ORDER_CUTS = "order_cuts"
ORDER_MAP = "rpm_order_map"
PEAKS = "peaks"
ORDER_PEAKS = "order_peaks"
# per steady stretch
LINE_LABELS = "line_labels"
LINE_HZ = "line_hz"
# the columns of a resonance table, with the unit of each ("" for the curve's own)
PEAK_COLUMNS = {
    "rpm": "rpm",
    "frequency_hz": "Hz",
    "amplitude": "",
    "prominence": "",
    "damping_ratio": "1",
    "at_edge": "1",
}
# the columns of the /sweeps table, with their units
SWEEP_COLUMNS = {
    "t_start": "s",
    "t_stop": "s",
    "rpm_start": "rpm",
    "rpm_stop": "rpm",
    "rate": "rpm/s",
}


def is_results_file(file: h5py.File) -> bool:
    """Whether an open HDF5 file says it is a torsionlab results file."""
    return attr_text(file.attrs.get("format", "")) == FORMAT_NAME


def check_format(file: h5py.File, path: str | os.PathLike[str]) -> int:
    """The format version of an open results file.

    Raises
    ------
    RunFileError
        If the file is not a torsionlab results file, or of a version this torsionlab does
        not read (naming the file).
    """
    if not is_results_file(file):
        raise RunFileError(
            "not a torsionlab results file (process or simulate writes one)", where=path
        )
    version = file.attrs.get("format_version")
    if not isinstance(version, int | np.integer) or version < 1:
        raise RunFileError(f"invalid results format version {version!r}", where=path)
    if version > FORMAT_VERSION:
        raise RunFileError(
            f"results format version {int(version)} is newer than this torsionlab reads "
            f"(up to {FORMAT_VERSION}); upgrade torsionlab",
            where=path,
        )
    return int(version)
