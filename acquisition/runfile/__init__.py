"""The run file: one HDF5 file per run (docs/run-format.md).

Modules
-------
format
    The layout of run file format version 1: names, attributes, version check.
appendtable
    Growing HDF5 tables written in whole chunks for crash-safe SWMR recording.
chunkread
    Reading a growing table in chunks, with look-back and look-ahead margins.
writer
    :class:`~torsionlab.acquisition.runfile.writer.RunWriter`, the crash-safe run file sink.
reader
    :func:`~torsionlab.acquisition.runfile.reader.open_run` and the readers of each kind.
inspection
    Summary and integrity check of a run file.
catalog
    A folder's run files listed quickly, one entry each (``torsionlab runs``).
"""
