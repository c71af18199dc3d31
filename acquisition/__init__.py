"""Acquisition: sources, recorder, and the run file format.

Modules
-------
channels
    Declarations of sampled channels, encoders and CAN buses; run metadata.
blocks
    Typed blocks that sources yield and sinks consume.
runformat
    The layout of run file format version 1.
appendtable
    Growing HDF5 tables written in whole chunks for crash-safe SWMR recording.
runwriter
    :class:`~torsionlab.acquisition.runwriter.RunWriter`, the crash-safe run file sink.
runreader
    :func:`~torsionlab.acquisition.runreader.open_run` and the readers of each kind.
inspection
    Summary and integrity check of a run file.
synthetic
    Synthetic run files with known content (tests, benchmarks, demo).
"""
