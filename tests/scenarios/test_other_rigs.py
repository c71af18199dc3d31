"""The first recording from another rig, as a new user brings it: a run-up then a coast-down
with one vibration channel and a once-per-revolution sine-like tacho (+-2 V), sampled at
1.3 kHz, exported as TAB-separated text with no header and no time column. Imported with a
bench configuration (columns by position, the rate from fs, tacho levels automatic),
processed at orders 1 and 4: each sweep's resonances within 1 % of the truth."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from torsionlab.cli import main

from support.rigs import Rig, peak_frequency, sine_tacho

FS = 1300.0


CONFIG = f"""
[run]
title = "another rig"
[[sensor]]
name = "vib"
kind = "accelerometer"
fs = {FS}
replay = {{ column = 1 }}
[[sensor]]
name = "tacho"
kind = "tacho"
station = "input"
ppr = 1
fs = {FS}
threshold_low = "auto"
threshold_high = "auto"
replay = {{ column = 2 }}
"""


@pytest.fixture(scope="module")
def export(tmp_path_factory) -> tuple[Rig, Path, Path]:
    folder = tmp_path_factory.mktemp("rig")
    rig = Rig(fs=FS)
    t = np.arange(round(rig.duration * FS)) / FS
    columns = np.column_stack([rig.acceleration(t), sine_tacho(rig, FS, noise=0.01)])
    path = folder / "runup.txt"
    np.savetxt(path, columns, delimiter="\t", fmt="%.9g")
    config = folder / "bench.toml"
    config.write_text(CONFIG)
    return rig, path, config


def test_list_shows_the_two_columns(export, capsys):
    _, path, _ = export
    assert main(["import", "--list", str(path)]) == 0
    out = capsys.readouterr().out
    assert "2" in out and str(path.name) in out


def test_import_then_process_finds_each_sweeps_resonances(export, tmp_path, capsys):
    rig, path, config = export
    run = tmp_path / "run.h5"
    assert main(["import", str(path), "--config", str(config), "--out", str(run)]) == 0, (
        capsys.readouterr().err
    )
    capsys.readouterr()
    results = tmp_path / "results.h5"
    code = main(["process", str(run), "--out", str(results), "--order", "1,4", "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "Warning" not in captured.err and "warning:" not in captured.err
    summary = json.loads(captured.out)
    assert [s["direction"] for s in summary["sweeps"]] == ["up", "down"]
    for sweep in summary["sweeps"]:
        cuts = [r for r in sweep["resonances"] if r["curve"] == "order_cut" and not r["at_edge"]]
        for order, (f_n, zeta) in ((1.0, rig.modes[0]), (4.0, rig.modes[1])):
            found = [r["frequency_hz"] for r in cuts if r["order"] == order]
            truth = peak_frequency(f_n, zeta)
            assert any(abs(f / truth - 1) < 0.01 for f in found), (order, found, truth)
