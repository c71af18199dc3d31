"""TDMS files: channels whose start time was never set do not move the others; a file cut
short is read as far as it goes with the figures in a note (or refused when nothing is
left), npTDMS's log lines never printed."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import SourceError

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


ACC = '[[sensor]]\nname = "acc"\nkind = "analog"\nfs = 1000.0\nreplay = { channel = "g/acc" }\n'


def _tdms(path, segments=8, per_segment=8000):
    """``segments`` segments of ``per_segment`` float64 samples at 1 kHz, as a logger
    appends them; returns the bytes."""
    from nptdms import ChannelObject, TdmsWriter

    with TdmsWriter(path) as writer:
        for k in range(segments):
            data = np.arange(per_segment, dtype=np.float64) + k * per_segment
            writer.write_segment(
                [ChannelObject("g", "acc", data, properties={"wf_increment": 1e-3})]
            )
    return path.read_bytes()


@pytest.mark.parametrize(
    ("segments", "keep", "count", "note"),
    [
        # the file: 64,000 samples, two thirds missing
        (1, 170709, 21322, "segment 1 declares 512000 bytes of data, 170582 are present (33.3 %)"),
        (8, 170937, 21326, "segment 3 declares 64000 bytes of data, 42614 are present (66.6 %)"),
        (8, 70000, 8721, "segment 2 declares 64000 bytes of data, 5775 are present (9.02 %)"),
        (8, 200, 9, "segment 1 declares 64000 bytes of data, 73 are present (0.114 %)"),
    ],
)
def test_a_truncated_tdms_is_read_as_far_as_it_goes_with_the_figures(
    tmp_path, capsys, segments, keep, count, note
):
    path = tmp_path / "cut.tdms"
    path.write_bytes(_tdms(tmp_path / "whole.tdms", segments, 64000 // segments)[:keep])
    summary = import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    assert summary.counts["acc"] == count
    assert summary.notes == [
        f"truncated TDMS file: {note}: its channels are read as far as they go ({path})"
    ]
    assert capsys.readouterr() == ("", "")  # npTDMS's WARNING lines were not printed


@pytest.mark.parametrize(
    ("keep", "what"),
    [
        (10, "it ends inside the lead-in of segment 1"),
        (40, "it ends inside the metadata of segment 1"),
        (100, "it ends inside the metadata of segment 1"),
    ],
)
def test_a_tdms_cut_before_its_first_data_is_refused(tmp_path, capsys, keep, what):
    path = tmp_path / "cut.tdms"
    path.write_bytes(_tdms(tmp_path / "whole.tdms")[:keep])
    with pytest.raises(SourceError) as info:
        import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    assert str(info.value) == f"truncated TDMS file: {what}: nothing to read ({path})"
    assert capsys.readouterr() == ("", "") and not (tmp_path / "run.h5").exists()


@pytest.mark.parametrize(
    ("keep", "what"),
    [(64137, "lead-in"), (64167, "metadata")],
)
def test_a_tdms_cut_in_a_later_segment_keeps_the_whole_ones(tmp_path, capsys, keep, what):
    path = tmp_path / "cut.tdms"
    path.write_bytes(_tdms(tmp_path / "whole.tdms")[:keep])
    summary = import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    assert summary.counts["acc"] == 8000
    assert summary.notes == [
        f"truncated TDMS file: it ends inside the {what} of segment 2 ({path})"
    ]
    assert capsys.readouterr() == ("", "")


def test_a_whole_tdms_has_no_note(tmp_path):
    path = tmp_path / "whole.tdms"
    _tdms(path)
    summary = import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    assert summary.counts["acc"] == 64000 and summary.notes == []


def test_an_unfinished_segment_is_read_to_the_end_of_the_file(tmp_path):
    """LabVIEW leaves the segment length unknown (all ones) when it stops mid-write."""
    path = tmp_path / "unfinished.tdms"
    data = bytearray(_tdms(tmp_path / "whole.tdms", segments=1, per_segment=64000))
    data[12:20] = b"\xff" * 8
    path.write_bytes(bytes(data))
    summary = import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    assert summary.counts["acc"] == 64000
    assert summary.notes == [
        "unfinished TDMS file: segment 1 has no length (its writer stopped): read to the end "
        f"of the file ({path})"
    ]
