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

In a notebook: :func:`open_run`, :func:`read_results` (labelled curves, maps and spectra,
the report's figures), :func:`compare`, :func:`load_model`, :func:`read_campaign` and
:func:`read_study` (module :mod:`torsionlab.notebook`,
loaded on first use: ``import torsionlab`` stays light).
"""

from __future__ import annotations

from importlib import metadata as _metadata

from torsionlab import errors as _errors
from torsionlab.errors import ConfigError as ConfigError
from torsionlab.errors import ModelError as ModelError
from torsionlab.errors import ProcessingError as ProcessingError
from torsionlab.errors import RunFileError as RunFileError
from torsionlab.errors import SourceError as SourceError
from torsionlab.errors import TorsionlabError as TorsionlabError

try:
    __version__ = _metadata.version("torsionlab")
except _metadata.PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

#: The notebook API (:mod:`torsionlab.notebook`), imported when first asked for.
_NOTEBOOK = ("compare", "load_model", "open_run", "read_campaign", "read_results", "read_study")

#: The exception tree of :mod:`torsionlab.errors` (its helpers stay there), the version and
#: the notebook API.
__all__ = [
    *(name for name in _errors.__all__ if name.endswith("Error")),
    "__version__",
    *_NOTEBOOK,
]


def __getattr__(name: str) -> object:
    if name in _NOTEBOOK:
        from torsionlab import notebook

        return getattr(notebook, name)
    raise AttributeError(f"module 'torsionlab' has no attribute {name!r}")
