"""Import of the real recordings in ../shared/data (facts from its README)."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run


def can_config(tmp_path, database=None):
    line = f'database = "{database}"\n' if database else ""
    text = f'[[sensor]]\nname = "can0"\nkind = "can"\n{line}'
    return parse_bench_config(text, path=tmp_path / "bench.toml")


def test_civic_candump_log_with_its_dbc(tmp_path, shared_data):
    config = can_config(tmp_path, shared_data / "can" / "civic8th-powertrain.dbc")
    summary = import_files(
        [shared_data / "can" / "civic8th-2revlog.log"], config, tmp_path / "run.h5"
    )
    assert summary.counts["can0"] == 7197
    with open_run(summary.path) as run:
        bus = run.can["can0"]
        assert bus.n_frames == 7197
        frames = bus.frames()
        assert frames["timestamp"][-1] - frames["timestamp"][0] == pytest.approx(6.8, abs=0.01)
        t, rpm = bus.signal("POWERTRAIN_DATA.ENGINE_RPM")
        assert t.size == 680 and np.median(np.diff(t)) == pytest.approx(0.01, abs=1e-3)
        assert (rpm.min(), rpm.max()) == (1141.0, 4901.0)
        assert bus.signal("ENGINE_DATA.ENGINE_RPM")[1].max() == 0.0  # reads 0 in this car
        assert run.metadata.info.time_origin_utc.startswith("2024-12-27")
    counters = inspect_run(summary.path).channel("can0").counters
    assert counters["unknown_frames"] == 7197 - 680 - int((frames["arbitration_id"] == 0x158).sum())


def test_yaris_trc(tmp_path, shared_data):
    summary = import_files(
        [shared_data / "can" / "yaris09-revstockecu.trc"], can_config(tmp_path), tmp_path / "run.h5"
    )
    with open_run(summary.path) as run:
        frames = run.can["can0"].frames()
    assert frames.size == 1437 and np.unique(frames["arbitration_id"]).size == 27
    assert frames["timestamp"][-1] == pytest.approx(8.35, abs=0.01)


def test_canedge_mf4_with_the_j1939_dbc(tmp_path, shared_data):
    config = can_config(tmp_path, shared_data / "mf4" / "CSS-Electronics-SAE-J1939-DEMO.dbc")
    summary = import_files(
        [shared_data / "mf4" / "canedge-j1939-idle.MF4"], config, tmp_path / "run.h5"
    )
    with open_run(summary.path) as run:
        t, rpm = run.can["can0"].signal("EEC1.EngineSpeed")
    assert t.size == 12719 and t[-1] - t[0] == pytest.approx(127, abs=1)
    assert (rpm.min(), rpm.max()) == (646.5, 653.75)


def test_uff58_microphone(tmp_path, shared_data):
    text = (
        '[[sensor]]\nname = "mic"\nkind = "analog"\nquantity = "sound_pressure"\nunit = "Pa"\n'
        'fs = 65536.0\nreplay = { channel = "Mic 01.0Scalar" }\n'
    )
    config = parse_bench_config(text, path=tmp_path / "bench.toml")
    summary = import_files(
        [shared_data / "uff" / "Sample_UFF58_ascii.uff"], config, tmp_path / "run.h5"
    )
    with open_run(summary.path) as run:
        mic = run.sampled["mic"]
        assert mic.n_samples == 79292 and mic.spec.fs == 65536.0
        assert np.isfinite(mic.read().samples).all()
