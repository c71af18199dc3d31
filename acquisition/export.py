"""Export of run files to vendor formats: CAN logs, MDF4, TDMS and CSV.

For handing a run to tools that do not read torsionlab run files, and for
round-trip tests of the importers. Times are written as absolute where the
format has a clock (run time 0 = the run's ``time_origin_utc``, or the POSIX
epoch when the run has none), so an import aligns the files again.

=========== ==================================================================
format      what is written
=========== ==================================================================
CAN log     every frame of one bus; the writer is python-can's for the
            extension (.asc, .blf, .log, .trc, .csv, .mf4)
MDF4        sampled channels with their time bases; encoder edges as a
            channel whose values are the edge times (s)
TDMS        sampled channels as waveforms (``wf_increment``, ``wf_start_time``)
            in the group ``torsionlab``
CSV         sampled channels of one sample rate and length beside ``time``
=========== ==================================================================
"""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from torsionlab._attrs import epoch_of_utc
from torsionlab._files import atomic_output, check_output
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.errors import RunFileError

__all__ = ["export_can_log", "export_csv", "export_mdf", "export_tdms", "time_origin_epoch"]

TDMS_GROUP = "torsionlab"


def time_origin_epoch(run: RunReader) -> float:
    """POSIX time of the run's time 0 (0.0 when the run records no absolute time)."""
    text = run.metadata.info.time_origin_utc
    if not text:
        return 0.0
    return epoch_of_utc(text)


def export_can_log(
    run: RunReader, bus: str, path: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """Write every frame of ``bus`` to a CAN log whose format the extension names."""
    import can

    origin = time_origin_epoch(run)
    with atomic_output(path, force=force) as file, can.Logger(file) as logger:
        for frames in run.can[bus].iter_chunks():
            for frame in frames:
                logger.on_message_received(
                    can.Message(
                        timestamp=origin + float(frame["timestamp"]),
                        arbitration_id=int(frame["arbitration_id"]),
                        is_extended_id=bool(frame["is_extended"]),
                        is_remote_frame=bool(frame["is_remote"]),
                        is_error_frame=bool(frame["is_error"]),
                        is_fd=bool(frame["is_fd"]),
                        bitrate_switch=bool(frame["bitrate_switch"]),
                        error_state_indicator=bool(frame["error_state_indicator"]),
                        is_rx=bool(frame["is_rx"]),
                        dlc=int(frame["dlc"]),
                        data=frame["data"][: frame["dlc"]].tobytes(),
                        channel=0,
                    )
                )
    return Path(path)


def export_mdf(run: RunReader, path: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write the sampled channels and encoder edges to an MDF 4 file."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.start_time = dt.datetime.fromtimestamp(time_origin_epoch(run), dt.UTC)
    for name, reader in run.sampled.items():
        for block in reader.segments():
            mdf.append([Signal(block.samples, block.times(), name=name, unit=reader.spec.unit)])
    for name, encoder in run.encoders.items():
        edges = encoder.read()
        if edges.size:
            mdf.append([Signal(edges, edges, name=name, unit="s")])
    with atomic_output(path, force=force) as file:
        mdf.save(file, overwrite=True)
    mdf.close()
    return Path(path)


def export_tdms(run: RunReader, path: str | os.PathLike[str], *, force: bool = False) -> Path:
    """Write the sampled channels to a TDMS file as waveforms."""
    from nptdms import ChannelObject, TdmsWriter

    origin = time_origin_epoch(run)
    with atomic_output(path, force=force) as file, TdmsWriter(file) as writer:
        for name, reader in run.sampled.items():
            block = reader.read()
            start = np.datetime64(round((origin + block.t0) * 1e6), "us")
            properties = {
                "wf_increment": 1.0 / block.fs,
                "wf_start_time": start,
                "wf_start_offset": 0.0,
                "unit_string": reader.spec.unit,
            }
            writer.write_segment(
                [ChannelObject(TDMS_GROUP, name, block.samples, properties=properties)]
            )
    return Path(path)


def export_csv(
    run: RunReader, channels: Sequence[str], path: str | os.PathLike[str], *, force: bool = False
) -> Path:
    """Write sampled channels of one sample rate and length beside a ``time`` column (s)."""
    check_output(path, force=force)
    blocks = [run.sampled[name].read() for name in channels]
    if len({(b.fs, b.samples.size, b.t0) for b in blocks}) != 1:
        raise RunFileError(
            "CSV export needs channels of one sample rate, start and length", where=path
        )
    columns = np.column_stack([blocks[0].times(), *(b.samples.astype(np.float64) for b in blocks)])
    header = ",".join(["time", *channels])
    with atomic_output(path, force=force) as file:
        np.savetxt(file, columns, delimiter=",", header=header, comments="", fmt="%.17g")
    return Path(path)
