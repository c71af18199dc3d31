"""Regression tests for problems found in review of the acquisition layer."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.blocks import make_frames
from torsionlab.acquisition.candecode import CanDecoder
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import partial_path
from torsionlab.errors import SourceError

DBC = Path(__file__).resolve().parents[2] / "examples" / "virtual-bench.dbc"


def config(tmp_path: Path, text: str):
    return parse_bench_config(text, path=tmp_path / "bench.toml")


def test_blocks_without_data_frames_decode_to_nothing():
    decoder = CanDecoder(DBC.read_text(), "v.dbc")
    remote = make_frames([0.0], [0x100], [b""], is_remote=True)
    assert decoder.decode(remote).series == {}
    assert decoder.decode(remote[:0]).series == {}


def test_a_source_that_cannot_open_leaves_no_file(tmp_path):
    text = (
        '[[source]]\nname = "bus"\ntype = "can"\ninterface = "no-such-interface"\nchannel = "x"\n'
        '[[sensor]]\nname = "can0"\nkind = "can"\nlive = { source = "bus" }\n'
    )
    out = tmp_path / "run.h5"
    with pytest.raises(SourceError, match="cannot open the CAN bus"):
        acquire(config(tmp_path, text), out)
    assert not out.exists() and not partial_path(out).exists()
    with pytest.raises(SourceError):  # and a second try is not blocked by a leftover
        acquire(config(tmp_path, text), out)


def test_a_wrong_database_still_publishes_the_recording(tmp_path):
    wrong = tmp_path / "wrong.dbc"
    wrong.write_text(
        DBC.read_text().replace("BENCH_SPEED: 8", "BENCH_SPEED: 12").replace("0|16@1+", "80|16@1+")
    )
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 1.0\nrealtime = false\n'
        f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{wrong}"\nlive = {{ source = "bench" }}\n'
    )
    path, stats = acquire(config(tmp_path, text), tmp_path / "run.h5")
    assert path.exists() and any("BENCH_SPEED" in w for w in stats.warnings)
    with open_run(path) as run:
        assert run.can["can0"].n_frames == 100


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


def test_nan_edges_are_counted_not_turned_into_ticks(tmp_path):
    csv = tmp_path / "edges.csv"
    csv.write_text(
        "time,enc\n"
        + "\n".join(f"{i * 0.001},{'nan' if i == 5 else i * 0.001}" for i in range(50))
        + "\n"
    )
    text = '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 10\ntimebase_hz = 1e6\nreplay = { channel = "enc" }\n'
    summary = import_files([csv], config(tmp_path, text), tmp_path / "run.h5")
    with open_run(summary.path) as run:
        edges = run.encoders["enc"].read()
        assert edges.size == 49 and edges.min() >= 0
        assert run.counters()["enc"]["rejected_edges"] == 1


def test_a_tacho_sampled_at_another_rate_is_refused(tmp_path):
    csv = tmp_path / "tacho.csv"
    csv.write_text("time,tacho\n" + "\n".join(f"{i / 1000},{i % 2 * 5}" for i in range(100)) + "\n")
    text = (
        '[[sensor]]\nname = "tacho"\nkind = "tacho"\nppr = 60\nfs = 51200.0\nthreshold_low = 1\n'
        'threshold_high = 4\nreplay = { channel = "tacho" }\n'
    )
    with pytest.raises(SourceError, match=r"sampled at 1000 Hz.*declares fs=51200 Hz"):
        import_files([csv], config(tmp_path, text), tmp_path / "run.h5")


def test_csv_with_a_bom_and_european_decimals(tmp_path):
    csv = tmp_path / "export.csv"
    rows = "\n".join(f"{i / 100:.2f};{i * 1.5:.1f}".replace(".", ",") for i in range(20))
    csv.write_bytes(("\ufeffTime [s];Acc 1\n" + rows + "\n").encode("utf-8"))
    text = '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 100.0\nreplay = { channel = "Acc 1" }\n'
    summary = import_files([csv], config(tmp_path, text), tmp_path / "run.h5")
    with open_run(summary.path) as run:
        np.testing.assert_allclose(run.sampled["acc"].read().samples, np.arange(20) * 1.5)


def test_a_rate_change_between_chunks_is_refused(tmp_path, monkeypatch):
    import torsionlab.acquisition.replay.delimited as delimited

    monkeypatch.setattr(delimited, "CHUNK_SAMPLES", 100)
    t = np.concatenate([np.arange(100) * 0.001, 0.1 + np.arange(100) * 0.002])
    csv = tmp_path / "data.csv"
    csv.write_text("time,acc\n" + "\n".join(f"{x:.6f},1" for x in t) + "\n")
    text = '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 1000.0\nreplay = { channel = "acc" }\n'
    with pytest.raises(
        SourceError, match=r"(changes from 1000 to 500 Hz|not sampled at a constant rate)"
    ):
        import_files([csv], config(tmp_path, text), tmp_path / "run.h5")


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


def test_utc_origin_of_an_import(tmp_path):
    import can

    log = tmp_path / "bus.log"
    with can.Logger(log) as logger:
        logger.on_message_received(can.Message(timestamp=1714557600.25, arbitration_id=1, data=b""))
    summary = import_files(
        [log], config(tmp_path, '[[sensor]]\nname = "c"\nkind = "can"\n'), tmp_path / "r.h5"
    )
    expected = dt.datetime.fromtimestamp(1714557600.25, dt.UTC).isoformat(timespec="microseconds")
    assert summary.time_origin_utc == expected.replace("+00:00", "Z")
    assert inspect_run(summary.path).metadata.info.time_origin_utc == summary.time_origin_utc
