"""The notebook API: ``import torsionlab`` stays light (its heavy parts load on first use),
then ``read_results`` (with ``plot``), ``open_run``, ``compare`` and ``load_model`` at the top
level."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import torsionlab
from torsionlab.acquisition.runfile.reader import RunReader
from torsionlab.model.description import Driveline, load_driveline
from torsionlab.processing.results import read_results
from torsionlab.reports.compare import Comparison
from torsionlab.reports.compare import compare as compare_results
from torsionlab.reports.plots import Plots, Results

from support.resonances import MEASURED_HZ, results_file

#: What a bare ``import torsionlab`` must not load: plotting, labelled data, HDF5, science.
HEAVY = ("plotly", "xarray", "pandas", "h5py", "scipy", "numba", "rerun", "matplotlib")

_PROBE = """
import json, sys
import torsionlab
before = sorted(m for m in sys.modules if m.split(".")[0] in {heavy!r})
ours = sorted(m for m in sys.modules if m.startswith("torsionlab."))
torsionlab.read_results  # the first use loads the notebook module and what it needs
after = sorted(m for m in sys.modules if m.split(".")[0] in {heavy!r})
print(json.dumps({{"before": before, "ours": ours, "after": after}}))
"""


def test_import_torsionlab_loads_nothing_heavy():
    probe = _PROBE.format(heavy=set(HEAVY))
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True, timeout=60)  # fmt: skip
    found = json.loads(done.stdout)
    assert found["before"] == [], found["before"]
    rooms = ("acquisition", "processing", "model", "reports", "cli", "workflows", "notebook")
    assert not [m for m in found["ours"] if m.split(".")[1] in rooms], found["ours"]
    assert "h5py" in found["after"]  # loaded when asked for, not before


def test_read_results_gives_results_with_plots(tmp_path):
    path = results_file(tmp_path / "measured.h5", "rear_axle_input", "rad", MEASURED_HZ,
                        name="enc_rear_axle_input")  # fmt: skip
    results = torsionlab.read_results(path)
    assert isinstance(results, Results)
    plain = read_results(path)
    assert results.path == plain.path and list(results.stations) == list(plain.stations)
    assert isinstance(results.plot, Plots) and results.plot.results is results
    figure = results.plot.rms()
    assert figure.layout.yaxis.title.text == "overall RMS angle (rad)"
    assert [t.name for t in figure.data] == ["enc_rear_axle_input (rear_axle_input)"]


def test_open_run(synthetic_run):
    with torsionlab.open_run(synthetic_run) as run:
        assert isinstance(run, RunReader)
        assert run.channels
    with torsionlab.open_run(str(synthetic_run), allow_damage=True) as run:
        assert run.path == synthetic_run


def test_compare(pair):
    measured, simulated = (read_results(p) for p in pair)
    found = torsionlab.compare(measured, simulated, tolerance=0.1)
    assert isinstance(found, Comparison)
    assert found.summary() == compare_results(measured, simulated, tolerance=0.1).summary()
    assert len(found.modes) == 3
    assert torsionlab.compare(measured, simulated, tolerance=0.03).modes == []


def test_load_model():
    model = torsionlab.load_model("paper-2020")
    assert isinstance(model, Driveline) and model == load_driveline("paper-2020")


def test_an_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'read_result'"):
        torsionlab.read_result  # noqa: B018
    assert not hasattr(torsionlab, "plots")
    with pytest.raises(ImportError):
        from torsionlab import not_a_name  # noqa: F401


def test_the_notebook_api_is_exported():
    api = {"compare", "load_model", "open_run", "read_campaign", "read_results", "read_study"}
    assert api <= set(torsionlab.__all__)
    assert torsionlab.read_results is torsionlab.notebook.read_results


def test_read_campaign_and_read_study(tmp_path):
    from torsionlab.processing.results.campaign import write_campaign_tables

    from support.scaleout import synthetic_campaign, write_study_file

    made = synthetic_campaign(tmp_path / "campaign")
    write_campaign_tables(made.runs, made.resonances, made.folder, force=True)
    campaign = torsionlab.read_campaign(made.folder)
    assert len(campaign.runs) and set(campaign.resonances["run"]) <= set(campaign.runs["run"])
    study = torsionlab.read_study(write_study_file(tmp_path / "study.h5"))
    assert study.rms["angle"].dims == ("point", "station", "rpm") and study.done.all()
    assert list(study.natural_frequencies["mode"].values) == [1, 2]
