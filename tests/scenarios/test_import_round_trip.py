"""Round trips: a virtual-bench run exported to every format there is a writer for (CAN logs:
BLF, ASC, candump, python-can CSV, TRC; channels: MDF4, TDMS, CSV) imports back the same."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.export import export_csv, export_mdf, export_run
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.reader import open_run

from support.paths import DBC

SENSORS = f"""
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[sensor]]
name = "acc"
kind = "accelerometer"
station = "out"
fs = 5120.0
live = {{ source = "bench" }}
replay = {{ channel = "acc" }}
[[sensor]]
name = "torque"
kind = "analog"
quantity = "torque"
unit = "N m"
fs = 5120.0
live = {{ source = "bench" }}
replay = {{ channel = "torque" }}
[[sensor]]
name = "can0"
kind = "can"
database = "{DBC}"
live = {{ source = "bench" }}
"""


@pytest.fixture(scope="module")
def bench_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 3.0\nrealtime = false\n' + SENSORS
    )
    config = parse_bench_config(text, path=tmp / "bench.toml")
    path, _ = acquire(config, tmp / "bench.h5")
    return path, config  # one configuration drives both recording and import


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log", ".csv", ".trc"])
def test_can_logs(tmp_path, bench_run, suffix):
    original, _ = bench_run
    with open_run(original) as run:
        log = export_run(run, tmp_path / f"bus{suffix}", bus="can0")
        frames = run.can["can0"].frames()
        speed = run.can["can0"].signal("BENCH_SPEED.InputSpeed")
    only_can = parse_bench_config(
        f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{DBC}"\n', path=tmp_path / "c.toml"
    )
    summary = import_files([log], only_can, tmp_path / "back.h5")
    with open_run(summary.path) as back:
        again = back.can["can0"].frames()
        np.testing.assert_array_equal(again["arbitration_id"], frames["arbitration_id"])
        np.testing.assert_array_equal(again["data"], frames["data"])
        np.testing.assert_array_equal(again["dlc"], frames["dlc"])
        # times come back relative to the first frame (ASC keeps 1 us)
        np.testing.assert_allclose(
            again["timestamp"], frames["timestamp"] - frames["timestamp"][0], atol=2e-6
        )
        np.testing.assert_allclose(back.can["can0"].signal("BENCH_SPEED.InputSpeed")[1], speed[1])


@pytest.mark.parametrize("suffix", [".mf4", ".tdms", ".csv"])
def test_channel_exports(tmp_path, bench_run, suffix):
    original, config = bench_run
    with open_run(original) as run:
        exported = [export_run(run, tmp_path / f"run{suffix}")]
        acc = run.sampled["acc"].read().samples
        torque = run.sampled["torque"].read().samples
        log = export_run(run, tmp_path / "bus.blf", bus="can0")
    if suffix == ".tdms":
        replay = config.text.replace('channel = "acc"', 'channel = "torsionlab/acc"').replace(
            'channel = "torque"', 'channel = "torsionlab/torque"'
        )
        config = parse_bench_config(replay, path=tmp_path / "replay.toml")
    summary = import_files([*exported, log], config, tmp_path / "back.h5")
    with open_run(summary.path) as back:
        np.testing.assert_array_equal(back.sampled["acc"].read().samples, acc)
        np.testing.assert_array_equal(back.sampled["torque"].read().samples, torque)
        assert back.sampled["acc"].read().t0 == pytest.approx(back.sampled["torque"].read().t0)
        assert back.can["can0"].n_frames == 300
        if suffix != ".csv":  # files with clocks line up with the CAN log
            frame_t0 = back.can["can0"].frames(0, 1)["timestamp"][0]
            assert back.sampled["acc"].read().t0 == pytest.approx(frame_t0, abs=1e-3)


def test_csv_columns_in_the_order_asked(tmp_path, bench_run):
    original, _ = bench_run
    with open_run(original) as run:
        path = export_csv(run, tmp_path / "run.csv", channels=["torque", "acc", "torque"])
    assert path.read_text().splitlines()[0] == "time,torque,acc"


def test_export_of_an_mdf_roundtrip_keeps_encoder_edges(tmp_path):
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 1.0\nrealtime = false\n'
        '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 60\nlive = { source = "bench" }\nreplay = { channel = "enc" }\n'
    )
    config = parse_bench_config(text, path=tmp_path / "b.toml")
    path, _ = acquire(config, tmp_path / "a.h5")
    with open_run(path) as run:
        edges = run.encoders["enc"].read()
        mf4 = export_mdf(run, tmp_path / "a.mf4")
    from torsionlab.acquisition.importer import import_files

    summary = import_files([mf4], config, tmp_path / "b.h5")
    with open_run(summary.path) as back:
        np.testing.assert_allclose(back.encoders["enc"].read(), edges, atol=1e-9)
