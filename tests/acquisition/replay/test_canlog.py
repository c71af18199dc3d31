"""CAN logs: ASC and BLF logs of the same frames start at the same absolute time; a sensor
bound to one bus channel of a log takes only its frames; what python-can logs while reading
is a counted note, never printed."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.reader import open_run

from support.bench import config


def test_asc_logs_are_aligned_by_their_date(tmp_path):
    import can

    messages = [
        can.Message(timestamp=1714557600.0 + i * 0.01, arbitration_id=0x100, data=bytes(8))
        for i in range(10)
    ]
    paths = {}
    for suffix in (".asc", ".blf"):
        paths[suffix] = tmp_path / f"bus{suffix}"
        with can.Logger(paths[suffix]) as logger:
            for message in messages:
                logger.on_message_received(message)
    from torsionlab.acquisition.replay import open_replay

    starts = {suffix: open_replay(p).start_epoch for suffix, p in paths.items()}
    assert starts[".asc"] == pytest.approx(starts[".blf"], abs=1e-3)


def test_can_sensors_take_only_their_bus_channel(tmp_path):
    import can

    log = tmp_path / "two-buses.log"
    with can.Logger(log) as logger:
        for i in range(20):
            logger.on_message_received(
                can.Message(
                    timestamp=1.7e9 + i * 0.01,
                    arbitration_id=i,
                    data=b"\x01",
                    channel=f"can{i % 2}",
                )
            )
    text = '[[sensor]]\nname = "bus1"\nkind = "can"\nreplay = { channel = "can1" }\n'
    summary = import_files([log], config(tmp_path, text), tmp_path / "run.h5")
    with open_run(summary.path) as run:
        np.testing.assert_array_equal(
            run.can["bus1"].frames()["arbitration_id"], np.arange(1, 20, 2)
        )


def test_lines_python_can_cannot_parse_are_counted_not_printed(tmp_path, capsys):
    """python-can logs them as warnings, which reached stderr raw (file content and all)."""
    import can

    log = tmp_path / "bus.trc"
    with can.Logger(log) as logger:
        for i in range(5):
            logger.on_message_received(
                can.Message(timestamp=1.7e9 + i * 0.01, arbitration_id=0x100, data=bytes(8))
            )
    lines = log.read_text().splitlines(keepends=True)
    bad = ["      5        41.000 DT\n", "      6        42.000 DT  1\x1b[2J\n"]
    log.write_text("".join(lines[:-1] + bad + lines[-1:]))
    text = '[[sensor]]\nname = "bus"\nkind = "can"\nreplay = { channel = "" }\n'
    summary = import_files([log], config(tmp_path, text), tmp_path / "run.h5")
    assert summary.counts["bus"] == 5
    assert summary.notes == [
        "python-can reported 2 problems reading the file, the first: TRCReader: Failed to "
        f"parse message '5 41.000 DT' ({log})"
    ]
    assert capsys.readouterr() == ("", "")
