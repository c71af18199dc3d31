"""Acquisition: from sensors and vendor files to one run file per run.

Modules
-------
channels
    Declarations of sampled channels, encoders and CAN buses; run metadata.
blocks
    Typed blocks that sources yield and sinks consume.
benchconfig
    The bench configuration (TOML): metadata, shaft layout, sensors, sources, replay files.
shaftlayout
    The ``[[gear]]`` stages and the speed-ratio propagation (bench and model description).
sources
    Live sources registered by name (virtual bench, CAN buses, plug-ins).
recorder
    Live recording: sources in reader threads, blocks fanned out to sinks.
pipeline
    What happens to blocks between a source and the sinks (pulse trains to edges, CAN decoding).
pulses
    Edge times of sampled pulse trains (tachos, keyphasors, gear-tooth pickups).
candecode
    Raw CAN frames decoded into signal series with a DBC database.
acquire
    Live acquisition of a bench configuration into one run file.
importer
    Replay files brought into one run file on one time axis.
replay
    Readers (and writers) of vendor files, registered by file suffix.
export
    Run files written out in vendor formats.
rerun_sink
    The live view of a recording in Rerun.
kinematics
    Speed ramps, shaft angle, encoder edge times and the CAN speed frame (one home for the
    virtual bench, synthetic runs and simulated run-ups).
synthetic
    Synthetic run files with known content (tests, benchmarks, demo).
runfile
    The run file: its format, the crash-safe writer, the readers and the integrity check.
"""
