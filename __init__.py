"""torsionlab: torsional-vibration work on powertrain test benches.

Acquire runs into HDF5 run files, process them into amplitude-vs-speed curves
and resonances, simulate the lumped-mass driveline through the same sweep, and
compare the two in a validation report.

Subpackages
-----------
acquisition
    Sources, recorder, the run file format (writer and reader).
processing
    Speed and angle from encoders, torsional vibration, orders, rpm binning, peaks.
model
    Driveline elements, assembly, equations of motion, modal analysis, sweeps.
reports
    Comparison of measured and simulated results, figures, HTML report, Rerun views.
"""

from __future__ import annotations

from importlib import metadata as _metadata

from torsionlab.errors import (
    ConfigError,
    ModelError,
    ProcessingError,
    RunFileError,
    SourceError,
    TorsionlabError,
)

try:
    __version__ = _metadata.version("torsionlab")
except _metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "ConfigError",
    "ModelError",
    "ProcessingError",
    "RunFileError",
    "SourceError",
    "TorsionlabError",
    "__version__",
]
