"""torsionlab view: a run and its results sent to an .rrd file in bulk, read back; to a
viewer that takes them, and to one that never answers (one error, in time)."""

from __future__ import annotations

from collections import Counter
from importlib.util import find_spec
from pathlib import Path

import numpy as np
import pytest

from torsionlab.acquisition import rerun_sink
from torsionlab.cli import main
from torsionlab.errors import RunFileError, SourceError
from torsionlab.reports.view import view

from support.viewers import bounded, free_port, rerun_server, silent_listener, url

if find_spec("rerun") is None:
    pytest.skip("the view extra (rerun-sdk) is not installed", allow_module_level=True)
rr = rerun_sink.import_rerun()  # its Rust log silenced, as torsionlab imports it


def rrd_chunks(path: Path) -> list:
    try:
        from rerun.chunk import RrdReader
    except ImportError:  # older rerun-sdk
        from rerun.experimental import RrdReader  # type: ignore[no-redef]
    return list(RrdReader(path).stream().to_chunks())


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
    assert main(["view", str(run), "--rrd", str(rrd)]) == 2
    assert "exists" in capsys.readouterr().err


def test_results_file_curves_maps_and_resonances(processed, tmp_path):
    _, results = processed
    rrd = tmp_path / "results.rrd"
    assert main(["view", str(results), "--rrd", str(rrd)]) == 0
    paths = {str(c.entity_path) for c in rrd_chunks(rrd)}
    assert any(p.startswith("/rms_vs_rpm/") for p in paths)
    assert any(p.startswith("/rpm_order_map/") for p in paths)
    assert any(p.startswith("/resonances/") for p in paths)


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
