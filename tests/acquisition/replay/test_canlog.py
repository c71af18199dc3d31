"""CAN logs: ASC and BLF logs of the same frames start at the same absolute time; a sensor
bound to one bus channel of a log takes only its frames."""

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
