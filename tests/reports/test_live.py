"""acquire with live processing (reports/live.py): the virtual bench recorded in real time to
an .rrd with the live layout, read back; the run file is the one recorded without it."""

from __future__ import annotations

from importlib.util import find_spec

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.cli import main
from torsionlab.reports.live import LiveView, live_view

from support.rrd import blueprint_texts, column, rrd_rows, timelines

if find_spec("rerun") is None:
    pytest.skip("rerun-sdk is not installed", allow_module_level=True)

BENCH = """
[[gear]]
input = "input"
output = "out"
ratio = 1.35
[[source]]
name = "bench"
type = "virtual"
profile = "runup"
rpm_start = 1500
rpm_stop = 3000
duration = {duration}
realtime = {realtime}
[[sensor]]
name = "enc_input"
kind = "encoder"
station = "input"
ppr = 60
live = {{ source = "bench" }}
[[sensor]]
name = "enc_out"
kind = "encoder"
station = "out"
ppr = 60
timebase_hz = 80e6
live = {{ source = "bench" }}
[[sensor]]
name = "acc_a"
kind = "accelerometer"
station = "out"
fs = 51200.0
live = {{ source = "bench" }}
[[sensor]]
name = "acc_b"
kind = "accelerometer"
station = "input"
fs = 51200.0
live = {{ source = "bench" }}
"""


@pytest.fixture(scope="module")
def live_session(tmp_path_factory):
    """6 s of the virtual bench in real time through ``acquire --rrd`` with an alarm."""
    folder = tmp_path_factory.mktemp("live")
    config = folder / "bench.toml"
    config.write_text(BENCH.format(duration=6.0, realtime="true"))
    run, rrd = folder / "run.h5", folder / "live.rrd"
    code = main(
        ["acquire", "--config", str(config), "--out", str(run), "--rrd", str(rrd),
         "--live-rpm", "1000:3500", "--limit", "order:acc_a:2:1e-9"]
    )  # fmt: skip
    assert code == 0
    return run, rrd


def test_the_rpm_timeline_carries_rms_and_order_cuts_of_every_station(live_session):
    _, rrd = live_session
    rows = rrd_rows(rrd)
    for unit, name in [("rad", "enc_input"), ("rad", "enc_out"), ("m_s2", "acc_a")]:
        entity = f"/rms/{unit}/{name}"
        assert rows[entity] >= 20, entity  # 1500 -> 3000 rpm in 25 rpm bins: about 60
        assert "rpm" in timelines(rrd, entity)
        speeds = np.array(column(rrd, entity, "rpm"))
        assert speeds.min() >= 1400 and speeds.max() <= 3100
        assert np.all(np.array(column(rrd, entity, "Scalars:scalars")) > 0)
        assert rows[f"/order_cuts/{unit}/{name}/order_2"] >= 10


def test_the_maps_and_the_layout(live_session):
    _, rrd = live_session
    rows = rrd_rows(rrd)
    for name in ("enc_input", "acc_a"):
        assert rows[f"/maps/{name}/image"] >= 1
        assert rows[f"/maps/{name}/order_axis"] >= 1
    texts = blueprint_texts(rrd)
    assert {"Orders", "Maps", "Speeds and channels", "Events", "rpm"} <= texts
    assert "rpm-order map: acc_a" in texts
    assert any(t.startswith("RMS vs speed, m/s^2") for t in texts)


def test_alarms_show_live_and_are_events_of_the_run(live_session):
    run, rrd = live_session
    assert rrd_rows(rrd)["/alarms"] >= 1
    with open_run(run) as reader:
        _, labels = reader.events()
    assert any(label.startswith("alarm: acc_a order 2 above 1e-09") for label in labels)


def _datasets(path) -> dict[str, np.ndarray]:
    out = {}
    with h5py.File(path, "r") as file:
        file.visititems(
            lambda name, item: (
                out.__setitem__(name, item[()]) if isinstance(item, h5py.Dataset) else None
            )
        )
    return out


def test_the_run_file_is_written_exactly_as_without_live_processing(tmp_path):
    config = parse_bench_config(BENCH.format(duration=3.0, realtime="false"))
    plain, viewed = tmp_path / "plain.h5", tmp_path / "viewed.h5"
    acquire(config, plain)
    view = live_view(config, rrd=tmp_path / "live.rrd", rpm_range=(1000.0, 3500.0))
    assert isinstance(view, LiveView)
    try:
        acquire(config, viewed, extra_sinks=[view])
    finally:
        view.close()
    a, b = _datasets(plain), _datasets(viewed)
    assert a.keys() == b.keys()
    when = {"finished_utc"}  # the clock time the recording ended
    differ = [name for name in a if name not in when and not np.array_equal(a[name], b[name])]
    assert differ == []
    assert sum(a[name].size for name in a) > 100_000  # samples, edges: the data compared


def test_limits_without_a_view_or_malformed_are_refused(tmp_path, capsys):
    config = tmp_path / "bench.toml"
    config.write_text(BENCH.format(duration=1.0, realtime="false"))
    out = tmp_path / "run.h5"
    base = ["acquire", "--config", str(config), "--out", str(out)]
    assert main([*base, "--limit", "order:acc_a:2:1"]) == 2
    assert "needs a live view" in capsys.readouterr().err
    assert main([*base, "--rrd", str(tmp_path / "x.rrd"), "--limit", "order:acc_a:2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: must be order:CHANNEL:ORDER:ABOVE") and "(--limit)" in err
    assert main([*base, "--rrd", str(tmp_path / "x.rrd"), "--limit", "order:nope:2:1"]) == 2
    assert "no sensor 'nope' (--limit)" in capsys.readouterr().err
    assert (
        main(
            [*base, "--rrd", str(tmp_path / "x.rrd"), "--no-process", "--limit", "order:acc_a:2:1"]
        )
        == 2
    )
    assert "needs live processing" in capsys.readouterr().err
    assert not out.exists() and not (tmp_path / "x.rrd").exists()


def test_an_opendaq_reference_device_processed_live(tmp_path):
    """openDAQ's reference device: a 20 Hz square wave as a 1-pulse tacho (1200 rpm) and a
    10 Hz sine of 2.5 V amplitude: order 0.5 of the tacho's shaft, 2.5 / sqrt(2) V RMS."""
    pytest.importorskip("opendaq", reason="the openDAQ SDK (torsionlab[daq]) is not installed")
    from support.paths import REPO

    rrd = tmp_path / "daq.rrd"
    code = main(
        ["acquire", "--config", str(REPO / "examples" / "opendaq-reference.toml"),
         "--out", str(tmp_path / "daq.h5"), "--duration", "5", "--rrd", str(rrd),
         "--live-rpm", "1000:1500", "--order", "0.5"]
    )  # fmt: skip
    assert code == 0
    rows = rrd_rows(rrd)
    assert rows["/rms/V/ai0"] >= 1 and "rpm" in timelines(rrd, "/rms/V/ai0")
    cut = np.array(column(rrd, "/order_cuts/V/ai0/order_0.5", "Scalars:scalars"))
    speeds = np.array(column(rrd, "/order_cuts/V/ai0/order_0.5", "rpm"))
    assert cut.size >= 3
    np.testing.assert_allclose(speeds, 1200.0, atol=2.0)
    np.testing.assert_allclose(cut, 2.5 / np.sqrt(2), rtol=0.02)
    assert rows["/maps/ai0/image"] >= 1
    assert "Orders" in blueprint_texts(rrd)
