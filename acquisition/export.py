"""Export of run files to vendor formats, the writer chosen by the output's extension.

For handing a run to tools that do not read torsionlab run files, and for
round-trip tests of the importers. :func:`export_run` writes either channels or
the frames of one CAN bus, with the writer the replay registries hold for the
extension (:data:`~torsionlab.acquisition.replay.CHANNEL_WRITERS`,
:data:`~torsionlab.acquisition.replay.CAN_LOG_WRITERS`; plug-ins add writers in
their entry-point groups). Each format's writer lives beside its reader in
:mod:`torsionlab.acquisition.replay`. Times are written as absolute where the
format has a clock (run time 0 = the run's ``time_origin_utc``, or the POSIX
epoch when the run has none), so an import aligns the files again.

=========== ==================================================================
format      what is written
=========== ==================================================================
CAN log     every frame of one bus; the writer is python-can's for the
            extension (.asc, .blf, .csv, .log, .trc)
MDF4        sampled channels with their time bases; encoder edges as a
            channel whose values are the edge times (s)
TDMS        sampled channels as waveforms (``wf_increment``, ``wf_start_time``)
            in the group ``torsionlab``
CSV         sampled channels of one sample rate and length beside ``time``
=========== ==================================================================

Every writer writes atomically (a failure leaves neither the output nor a
temporary file) and replaces an existing file only when forced.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from torsionlab.acquisition.replay import (
    CAN_LOG_WRITERS,
    CHANNEL_WRITERS,
    needs_package,
    time_origin_epoch,
)
from torsionlab.acquisition.replay.canlog import export_can_log
from torsionlab.acquisition.replay.delimited import export_csv
from torsionlab.acquisition.replay.mdf import export_mdf
from torsionlab.acquisition.replay.tdms import export_tdms
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import ConfigError

__all__ = [
    "export_can_log",
    "export_csv",
    "export_mdf",
    "export_run",
    "export_tdms",
    "time_origin_epoch",
]


def export_run(
    run: RunReader,
    path: str | os.PathLike[str],
    *,
    channels: Sequence[str] | None = None,
    bus: str | None = None,
    force: bool = False,
) -> Path:
    """Write a run to a file in the format its extension names: the CAN bus ``bus`` as a
    CAN log when given, else the channels ``channels`` (all the format holds when None).

    Parameters
    ----------
    run
        The open run file.
    path
        The output; its extension chooses the writer (``.mf4``, ``.tdms``, ``.csv`` for
        channels; ``.asc``, ``.blf``, ``.csv``, ``.log``, ``.trc`` for a bus).
    channels
        Names of the channels to write (all when None).
    bus
        Name of the CAN bus to write as a log.
    force
        Replace an existing file.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ValueError
        If both ``channels`` and ``bus`` are given.
    ConfigError
        If no writer of that kind is registered for the extension (the message lists
        the extensions there are writers for), or the writer's package is missing.
    RunFileError
        If a channel or the bus is not in the run, ``path`` exists and ``force`` is false,
        or the place cannot be written.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> from torsionlab.acquisition.runfile.reader import open_run
    >>> from torsionlab.acquisition.synthetic import write_synthetic_run
    >>> folder = Path(tempfile.mkdtemp())
    >>> with open_run(write_synthetic_run(folder / "run.h5", duration=0.5)) as run:
    ...     export_run(run, folder / "run.csv").name
    'run.csv'
    >>> (folder / "run.csv").read_text().splitlines()[0]
    'time,acc_gearbox'
    >>> with open_run(folder / "run.h5") as run:
    ...     export_run(run, folder / "run.xyz")
    Traceback (most recent call last):
    ...
    torsionlab.errors.ConfigError: cannot write channels as '.xyz' (channels: .csv .mf4 ...
    """
    target = Path(path)
    suffix = target.suffix.lower()
    if channels is not None and bus is not None:
        raise ValueError(
            f"{channels=} and {bus=}: a file holds channels or the frames of one CAN bus"
        )
    try:
        if bus is None:
            channel_writer = CHANNEL_WRITERS.get(suffix)
            if channel_writer is None:
                raise _not_writable("channels", suffix, target)
            return channel_writer(run, target, channels=channels, force=force)
        can_log_writer = CAN_LOG_WRITERS.get(suffix)
        if can_log_writer is None:
            raise _not_writable("a CAN log", suffix, target)
        return can_log_writer(run, bus, target, force=force)
    except ImportError as exc:
        raise needs_package(exc, doing="writing", where=target) from None


def _not_writable(what: str, suffix: str, target: Path) -> ConfigError:
    """The error for an extension without a writer, listing those with one."""
    asked = repr(suffix) if suffix else "a file without extension"
    return ConfigError(
        f"cannot write {what} as {asked} (channels: {' '.join(CHANNEL_WRITERS.suffixes())}; "
        f"a CAN bus: {' '.join(CAN_LOG_WRITERS.suffixes())})",
        where=target,
    )
