"""The live Rerun view: `torsionlab acquire --rrd` streams the recording, read back from the file."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from torsionlab.cli import main

from support.paths import DBC

rr = pytest.importorskip("rerun", reason="the view extra (rerun-sdk) is not installed")


def rrd_rows(path: Path) -> Counter:
    """Rows per entity path in an .rrd file."""
    try:
        from rerun.chunk import RrdReader
    except ImportError:  # older rerun-sdk
        from rerun.experimental import RrdReader  # type: ignore[no-redef]
    rows: Counter = Counter()
    for chunk in RrdReader(path).stream().to_chunks():
        rows[str(chunk.entity_path)] += chunk.num_rows
    return rows


def test_acquire_streams_to_an_rrd_file(tmp_path, capsys):
    config = tmp_path / "bench.toml"
    config.write_text(
        f"""
[[gear]]
input = "input"
output = "out"
ratio = 2.0
[[source]]
name = "bench"
type = "virtual"
duration = 2.0
realtime = false
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "out"
fs = 51200.0
live = {{ source = "bench" }}
[[sensor]]
name = "enc"
kind = "encoder"
station = "out"
ppr = 60
live = {{ source = "bench" }}
[[sensor]]
name = "can0"
kind = "can"
database = "{DBC}"
live = {{ source = "bench" }}
"""
    )
    rrd = tmp_path / "live.rrd"
    code = main(
        ["acquire", "--config", str(config), "--out", str(tmp_path / "run.h5"), "--rrd", str(rrd)]
    )
    _, err = capsys.readouterr()
    assert code == 0, err
    rows = rrd_rows(rrd)
    # 51.2 kHz decimated to at most 2 kHz: every 26th sample of each 0.1 s block
    assert rows["/sensors/acc"] == 20 * int(np.ceil(5120 / 26))
    assert rows["/can/can0/BENCH_SPEED.InputSpeed"] == 200
    assert 20 * 25 <= rows["/speed/enc"] <= 20 * 100  # 50 to 100 speed points per block
    code = main(
        ["acquire", "--config", str(config), "--out", str(tmp_path / "other.h5"), "--rrd", str(rrd)]
    )
    _, err = capsys.readouterr()
    assert code == 2 and "output exists" in err


def test_speed_in_the_view_is_the_input_speed(tmp_path):
    from torsionlab.acquisition.blocks import EdgeBlock
    from torsionlab.acquisition.channels import EncoderChannel
    from torsionlab.acquisition.rerun_sink import RerunSink

    rrd = tmp_path / "speed.rrd"
    sink = RerunSink({"enc": EncoderChannel(name="enc", ppr=10, speed_ratio=0.5)}, rrd=rrd)
    edges = (
        np.arange(200) * 0.01
    )  # 10 edges/s / 10 ppr = 1 rev/s on a shaft at half the input speed
    sink.write(EdgeBlock("enc", edges))
    sink.close()
    try:
        from rerun.chunk import RrdReader
    except ImportError:
        from rerun.experimental import RrdReader  # type: ignore[no-redef]
    values = []
    for chunk in RrdReader(rrd).stream().to_chunks():
        if str(chunk.entity_path) == "/speed/enc":
            batch = chunk.to_record_batch()
            column = batch.column(batch.schema.names.index("Scalars:scalars"))
            values += [v[0] for v in column.to_pylist()]
    np.testing.assert_allclose(values, 1200.0)
