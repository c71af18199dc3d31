"""torsionlab view: a run and its results sent to an .rrd file in bulk, read back; to a
viewer that takes them, and to one that never answers (one error, in time)."""

from __future__ import annotations

from collections import Counter
from importlib.util import find_spec

import numpy as np
import pytest

from torsionlab.acquisition import rerun_sink
from torsionlab.cli import main
from torsionlab.errors import RunFileError, SourceError
from torsionlab.reports.view import view

from support.rrd import blueprint_texts, column, rrd_chunks, rrd_rows, timelines
from support.viewers import bounded, free_port, rerun_server, silent_listener, url

if find_spec("rerun") is None:
    pytest.skip("rerun-sdk is not installed", allow_module_level=True)
rr = rerun_sink.import_rerun()  # its Rust log silenced, as torsionlab imports it


@pytest.fixture(scope="module")
def processed(tmp_path_factory):
    from torsionlab.acquisition.synthetic import SyntheticRunUp, write_synthetic_run

    folder = tmp_path_factory.mktemp("view")
    run = write_synthetic_run(folder / "run.h5", params=SyntheticRunUp(duration=10.0))
    assert main(["process", str(run), "--out", str(folder / "results.h5")]) == 0
    return run, folder / "results.h5"


def test_run_file_goes_in_bulk_on_time_and_rpm(processed, tmp_path, capsys):
    run, _ = processed
    rrd = tmp_path / "run.rrd"
    assert main(["view", str(run), "--rrd", str(rrd)]) == 0
    chunks = rrd_chunks(rrd)
    rows = Counter()
    for chunk in chunks:
        rows[str(chunk.entity_path)] += chunk.num_rows
    speed = [p for p in rows if p.startswith("/speed/")]
    assert speed and all(rows[p] > 50 for p in speed)
    # bulk: a few chunks carry many rows each (not one row per log call)
    big = [c for c in chunks if str(c.entity_path).startswith("/speed/")]
    assert max(c.num_rows for c in big) > 50
    # the speed is on the rpm timeline too, in the run's range
    batch = big[0].to_record_batch()
    rpm = np.array(batch.column(batch.schema.names.index("rpm")).to_pylist())
    assert rpm.min() > 900 and rpm.max() < 3600
    # sampled channels grouped by unit; the layout opens on the time timeline
    assert any(p.startswith("/sensors/m_s2/") for p in rows)
    texts = blueprint_texts(rrd)
    assert {"Speeds and channels", "time"} <= texts
    assert main(["view", str(run), "--rrd", str(rrd)]) == 2
    assert "exists" in capsys.readouterr().err


def test_results_file_curves_maps_spectra_and_layout(processed, tmp_path):
    _, results = processed
    rrd = tmp_path / "results.rrd"
    assert main(["view", str(results), "--rrd", str(rrd)]) == 0
    rows = rrd_rows(rrd)
    rms = [p for p in rows if p.startswith("/rms/")]
    # every curve under its unit, on the rpm timeline only (speeds in the run's range)
    assert rms and all(p.split("/")[2] in ("rad", "m_s2") for p in rms)
    assert timelines(rrd, rms[0]) == {"rpm"}
    speeds = np.array(column(rrd, rms[0], "rpm"))
    assert speeds.min() >= 900 and speeds.max() <= 3600
    assert any(p.startswith("/order_cuts/") and p.endswith("/order_2") for p in rows)
    # a map is a colour image with its speed and order labels and a colour bar
    maps = {p.split("/")[2] for p in rows if p.startswith("/maps/")}
    assert maps
    name = sorted(maps)[0]
    for part in ("image", "rpm_axis", "order_axis", "colour_bar", "colour_bar/labels"):
        assert f"/maps/{name}/{part}" in rows
    labels = column(rrd, f"/maps/{name}/rpm_axis", "Points2D:labels")
    assert labels and all(text.endswith(" rpm") for text in labels[0])
    assert "/resonances" in rows
    texts = blueprint_texts(rrd)
    assert {"Orders", "Maps", "rpm", f"rpm-order map: {name}"} <= texts
    assert any(t.startswith("RMS vs speed, rad") for t in texts)


def test_view_refuses_other_files(tmp_path, capsys):
    other = tmp_path / "notes.txt"
    other.write_text("hello")
    assert main(["view", str(other), "--rrd", str(tmp_path / "x.rrd")]) == 2
    assert "not an HDF5 file" in capsys.readouterr().err


def test_a_viewer_that_never_answers_fails_the_view_in_time(processed):
    """A viewer accepting the connection and never speaking gRPC: the view ends with one
    error naming it once the end of the stream has had its time to get through."""
    run, _ = processed
    with silent_listener() as target, pytest.raises(SourceError) as info:
        bounded(lambda: view(run, url=target, close_s=0.5, stall_s=1.0), 30)
    assert str(info.value) == (
        "the end of the Rerun stream did not get through in time (viewer not responding) "
        f"({target})"
    )


def test_a_viewer_that_takes_the_stream(processed):
    _, results = processed
    with rerun_server() as target:
        assert bounded(lambda: view(results, url=target), 60) > 0


def test_a_file_that_is_no_run_is_refused_before_a_viewer_is_sought(tmp_path):
    other = tmp_path / "notes.h5"
    other.write_text("hello")
    with pytest.raises(RunFileError, match="not an HDF5 file"):  # not "connection refused"
        view(other, url=url(free_port()), where="--viewer-url")
