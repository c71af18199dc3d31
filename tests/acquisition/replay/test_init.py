"""open_replay: the reader chosen by the file's suffix, anything but a regular file refused
before it is opened; library_reports: what a reading library logs, warns or prints kept
off the terminal and counted in a note."""

from __future__ import annotations

import logging
import os
import warnings
from pathlib import Path

import pytest

from torsionlab.acquisition.replay import ReplayFile, library_reports, open_replay
from torsionlab.errors import SourceError


def test_a_missing_file(tmp_path):
    with pytest.raises(SourceError, match="replay file not found"):
        open_replay(tmp_path / "absent.txt")


def test_a_folder_or_fifo_is_refused_without_opening_it(tmp_path):
    folder = tmp_path / "data.csv"
    folder.mkdir()
    targets = [folder]
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "bus.asc"
        os.mkfifo(fifo)  # opening it for reading would wait for a writer forever
        targets.append(fifo)
    for target in targets:
        with pytest.raises(SourceError) as info:
            open_replay(target)
        assert str(info.value) == f"not a regular file (a folder, FIFO or device) ({target})"


class _Vendor:
    """A library as npTDMS sets up its logging: a handler on each module's logger."""

    def __init__(self, name: str) -> None:
        self.log = logging.getLogger(f"{name}.reader")
        self.handler = logging.StreamHandler()
        self.log.addHandler(self.handler)

    def read(self) -> int:
        self.log.warning("Last segment of file has less data than expected")
        self.log.info("not a report")  # below WARNING: not collected
        logging.getLogger(self.log.name.split(".")[0]).error("from the package logger")
        warnings.warn("a RuntimeWarning of its own", RuntimeWarning, stacklevel=1)
        print("dump of block ##DG")
        return 7


def test_library_reports_collect_logging_warnings_and_prints(capsys, caplog):
    vendor = _Vendor("vendorlib")
    with library_reports("vendorlib") as reports:
        assert vendor.read() == 7
    assert reports == [
        "Last segment of file has less data than expected",
        "from the package logger",
        "a RuntimeWarning of its own",
        "dump of block ##DG",
    ]
    out, err = capsys.readouterr()
    assert (out, err, caplog.records) == ("", "", [])
    # and the library's own set-up is back
    assert vendor.log.handlers == [vendor.handler] and vendor.log.propagate
    assert logging.getLogger("vendorlib").handlers == []


def test_library_reports_restore_the_loggers_when_the_call_fails(capsys):
    vendor = _Vendor("failinglib")
    with pytest.raises(ValueError, match="damaged"), library_reports("failinglib"):
        vendor.log.warning("about to fail")
        raise ValueError("damaged")
    assert vendor.log.handlers == [vendor.handler]
    assert logging.getLogger("failinglib").propagate
    assert capsys.readouterr() == ("", "")


class _Plain(ReplayFile):
    def describe(self) -> str:
        return "plain"


@pytest.mark.parametrize(
    ("reports", "note"),
    [
        ([], None),
        (["only one"], "lib reported a problem reading the file, the first: only one (f.x)"),
        (
            ["first\n  spread   over lines", "second", "third"],
            "lib reported 3 problems reading the file, the first: first spread over lines (f.x)",
        ),
        (
            ["x" * 200],
            f"lib reported a problem reading the file, the first: {'x' * 157}... (f.x)",
        ),
    ],
)
def test_reports_become_one_counted_note(reports, note):
    file = _Plain(Path("f.x"))
    file.note_reports("lib", reports)
    file.note_reports("lib", reports)  # the same again: one note
    assert file.notes == ([] if note is None else [note])
