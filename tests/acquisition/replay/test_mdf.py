"""MDF 4 files: one cut short is refused naming the block past its end (asammdf would say
``seek out of range`` or read less without a word), asammdf's log lines and printed block
dumps never reach the terminal, and a logger's unfinalized file is read to its end."""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np
import pytest

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.replay import open_replay
from torsionlab.acquisition.replay.mdf import MdfFile
from torsionlab.errors import SourceError

from support.bench import config

ACC = '[[sensor]]\nname = "acc"\nkind = "analog"\nfs = 1000.0\nreplay = { channel = "acc" }\n'


@pytest.fixture
def mdf_bytes(tmp_path) -> bytes:
    """An MDF 4.10 file of one channel, 64,000 samples at 1 kHz, as asammdf saves it (data
    block first, the channel's description after it)."""
    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    t = np.arange(64000) / 1000
    mdf.append([Signal(np.sin(t), t, name="acc", unit="g")])
    path = tmp_path / "whole.mf4"
    mdf.save(path, overwrite=True)
    mdf.close()
    return path.read_bytes()


def _blocks(data: bytes) -> dict[bytes, int]:
    """The first offset of each block tag (``b"DT"``, ``b"CN"``, ...)."""
    found: dict[bytes, int] = {}
    at = data.find(b"##")
    while at >= 0:
        found.setdefault(data[at + 2 : at + 4], at)
        at = data.find(b"##", at + 1)
    return found


def test_a_whole_file_imports(tmp_path, mdf_bytes, capsys):
    path = tmp_path / "run.mf4"
    path.write_bytes(mdf_bytes)
    summary = import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    assert summary.counts["acc"] == 64000 and summary.notes == []
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("fraction", [0.33, 0.9, 0.999])
def test_a_file_cut_short_is_refused_naming_the_block(tmp_path, mdf_bytes, capsys, fraction):
    path = tmp_path / "cut.mf4"
    keep = int(len(mdf_bytes) * fraction)
    path.write_bytes(mdf_bytes[:keep])
    with pytest.raises(SourceError) as info:
        import_files([path], config(tmp_path, ACC), tmp_path / "run.h5")
    file_header = _blocks(mdf_bytes)[b"FH"]  # the first block of the description
    assert str(info.value) == (
        f"truncated MDF file: a block at byte {file_header} lies past its end at byte {keep} "
        f"({path})"
    )
    assert capsys.readouterr() == ("", "") and not (tmp_path / "run.h5").exists()


def test_a_data_block_longer_than_the_file_is_refused(tmp_path, mdf_bytes):
    """As a copy cut inside the data of a file whose description comes first."""
    data = bytearray(mdf_bytes)
    at = _blocks(mdf_bytes)[b"DT"]
    (length,) = struct.unpack("<Q", data[at + 8 : at + 16])
    data[at + 8 : at + 16] = struct.pack("<Q", length + len(data))
    path = tmp_path / "long.mf4"
    path.write_bytes(bytes(data))
    with pytest.raises(SourceError) as info:
        open_replay(path)
    assert str(info.value) == (
        f"truncated MDF file: its DT block at byte {at} declares {length + len(data)} bytes, "
        f"{len(data) - at} are present ({path})"
    )


def test_a_corrupt_file_is_one_error_and_nothing_printed(tmp_path, mdf_bytes, capsys):
    data = bytearray(mdf_bytes)
    at = _blocks(mdf_bytes)[b"CN"]
    data[at : at + 4] = b"XXXX"  # a channel block without its tag
    path = tmp_path / "bad.mf4"
    path.write_bytes(bytes(data))
    with pytest.raises(SourceError) as info:
        open_replay(path)
    assert info.value.where == str(path)
    assert info.value.message == (
        f'corrupt or truncated MDF file: MdfException: Expected "##CN" block @{at:#x} but '
        "found \"b'XXXX'\""
    )
    assert capsys.readouterr() == ("", "")


def test_what_asammdf_logs_while_reading_becomes_a_note(tmp_path, mdf_bytes, capsys):
    path = tmp_path / "run.mf4"
    path.write_bytes(mdf_bytes)
    file = open_replay(path)
    assert isinstance(file, MdfFile)
    original = file._mdf.iter_get

    def chatty(name, *args, **kwargs):
        logging.getLogger("asammdf.blocks").error("Channel %s has a bad conversion", name)
        print("<CNBlock dump>")
        return original(name, *args, **kwargs)

    file._mdf.iter_get = chatty
    pieces = list(file.read_channel("acc", sensor="acc"))
    file.close()
    assert sum(p.samples.size for p in pieces) == 64000
    assert file.notes == [
        "asammdf reported 2 problems reading the file, the first: Channel acc has a bad "
        f"conversion ({path})"
    ]
    assert capsys.readouterr() == ("", "")


def test_an_unfinalized_logger_file_is_not_checked_for_its_length(tmp_path, shared_data):
    """CANedge loggers write 'UnFinMF': the last data block's length is not known, so a cut
    there cannot be seen; the file reads to its end."""
    source = shared_data / "mf4" / "canedge-j1939-idle.MF4"
    from torsionlab.acquisition.replay.mdf import _cut

    assert source.read_bytes()[:8] == b"UnFinMF "
    assert _cut(Path(source)) is None
