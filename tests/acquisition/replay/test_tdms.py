"""TDMS files: channels whose start time was never set do not move the others."""

from __future__ import annotations

import numpy as np

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.reader import open_run

from support.bench import config


def test_tdms_channels_without_a_start_time_do_not_move_the_others(tmp_path):
    from nptdms import ChannelObject, TdmsWriter

    path = tmp_path / "run.tdms"
    start = np.datetime64("2024-05-01T12:00:00", "us")
    unset = np.datetime64("1904-01-01T00:00:00", "us")
    with TdmsWriter(path) as writer:
        writer.write_segment(
            [
                ChannelObject(
                    "g",
                    "acc",
                    np.arange(100.0),
                    properties={"wf_increment": 0.01, "wf_start_time": start},
                ),
                ChannelObject(
                    "g",
                    "other",
                    np.arange(10.0),
                    properties={"wf_increment": 0.01, "wf_start_time": unset},
                ),
            ]
        )
    text = '[[sensor]]\nname = "acc"\nkind = "analog"\nfs = 100.0\nreplay = { channel = "g/acc" }\n'
    summary = import_files([path], config(tmp_path, text), tmp_path / "run.h5")
    assert summary.time_origin_utc.startswith("2024-05-01T12:00:00")
    with open_run(summary.path) as run:
        assert run.sampled["acc"].read().t0 == 0.0
