"""A campaign's summary tables: written as CSV and Parquet, read back alike, typed, with units."""

from __future__ import annotations

import json
import math

import pandas as pd
import pyarrow.parquet as pq
import pytest

from torsionlab.errors import RunFileError
from torsionlab.processing.parameters import ProcessingParameters
from torsionlab.processing.results import (
    SUMMARY_RESONANCES,
    SUMMARY_RUNS,
    read_campaign,
    read_results,
    write_campaign_tables,
    write_results,
)
from torsionlab.processing.results.campaign import (
    PARQUET_KEY,
    RESONANCE_COLUMNS,
    ROW_UNIT,
    RUN_COLUMNS,
    empty_resonances,
    resonance_rows,
)
from torsionlab.processing.runprocess import process_run

from support.resonances import MEASURED_HZ, results_file
from support.rigs import Rig

# a run-up, a dwell and a coast-down: two sweeps
RIG = Rig(knots=((0.0, 600.0), (20.0, 2400.0), (26.0, 2400.0), (46.0, 600.0)))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """A results file of a run with two sweeps, and the results file of curves without any."""
    folder = tmp_path_factory.mktemp("campaign")
    run = RIG.write(folder / "run.h5", ppr=60)
    with_sweeps = write_results(process_run(run, ProcessingParameters()), folder / "up-down.h5")
    no_sweeps = results_file(folder / "curves.h5", "input", "rad", MEASURED_HZ)
    return read_results(with_sweeps), read_results(no_sweeps)


def _runs() -> pd.DataFrame:
    return pd.DataFrame(
        [
            {"run": "r1", "run_path": "/data/day1/r1.h5", "results_path": "/out/r1.h5",
             "status": "processed", "error": "", "tags": "gear3; torque=150Nm",
             "input_sha256": "ab" * 32, "rpm_min": 1000.0 / 3, "rpm_max": 3500.25,
             "wall_s": 1.5},
            {"run": "bad", "run_path": "/data/day1/bad.h5", "results_path": "",
             "status": "failed", "error": "truncated HDF5 file (/data/day1/bad.h5)", "tags": "",
             "input_sha256": "", "rpm_min": math.nan, "rpm_max": math.nan, "wall_s": 0.0},
        ]
    )  # fmt: skip


def test_rows_of_a_swept_run_are_every_sweeps_resonances(swept):
    results, _ = swept
    rows = resonance_rows(results, "up-down", "gear3; hot")
    expected = [p for curve in results.stations.values() for p in curve.sweep_peaks]
    assert len(rows) == len(expected) > 0
    assert {r["direction"] for r in rows} == {"up", "down"}
    assert {r["curve"] for r in rows} <= {"rms", "order_cut"}
    assert all(r["run"] == "up-down" and r["tags"] == "gear3; hot" for r in rows)
    for row, found in zip(rows, expected, strict=True):
        assert row["sweep"] == found.sweep and row["frequency_hz"] == found.peak.frequency_hz
        assert row["direction"] == results.sweeps[found.sweep].direction
    assert set(rows[0]) == set(RESONANCE_COLUMNS)


def test_rows_of_curves_without_sweeps_are_their_own_peaks(swept):
    _, curves = swept
    rows = resonance_rows(curves, "curves", "")
    assert [r["sweep"] for r in rows] == [-1] * len(MEASURED_HZ)
    assert [round(r["frequency_hz"]) for r in rows] == [round(f) for f in MEASURED_HZ]
    assert {r["unit"] for r in rows} == {"rad"} and {r["direction"] for r in rows} == {"up"}


def test_csv_and_parquet_read_back_the_same_typed_tables(swept, tmp_path):
    results, _ = swept
    resonances = pd.DataFrame(resonance_rows(results, "r1", "gear3; torque=150Nm"))
    paths = write_campaign_tables(_runs(), resonances, tmp_path, force=False)
    assert sorted(p.name for p in paths) == sorted(
        f"{stem}{suffix}"
        for stem in (SUMMARY_RUNS, SUMMARY_RESONANCES)
        for suffix in (".csv", ".parquet")
    )
    from_parquet = read_campaign(tmp_path)
    for stem in (SUMMARY_RUNS, SUMMARY_RESONANCES):
        (tmp_path / f"{stem}.parquet").unlink()
    from_csv = read_campaign(tmp_path)
    for table in ("runs", "resonances"):
        pd.testing.assert_frame_equal(getattr(from_csv, table), getattr(from_parquet, table))
    runs = from_parquet.runs
    assert list(runs.columns) == list(RUN_COLUMNS)
    assert runs.loc[0, "rpm_min"] == 1000.0 / 3  # exact through the CSV text as well
    assert math.isnan(runs.loc[1, "rpm_max"]) and runs.loc[1, "results_path"] == ""
    table = from_csv.resonances
    assert list(table.columns) == list(RESONANCE_COLUMNS) and len(table) == len(resonances)
    assert table["at_edge"].dtype == bool and table["sweep"].dtype == "int64"
    assert table["damping_ratio"].isna().sum() == resonances["damping_ratio"].isna().sum()
    assert from_csv.tags() == ["gear3", "torque=150Nm"]


def test_parquet_keeps_the_units(tmp_path):
    write_campaign_tables(_runs(), empty_resonances(), tmp_path, force=False)
    stored = pq.read_schema(tmp_path / f"{SUMMARY_RESONANCES}.parquet").metadata[PARQUET_KEY]
    units = json.loads(stored)["units"]
    assert (units["rpm"], units["frequency_hz"], units["amplitude"]) == ("rpm", "Hz", ROW_UNIT)
    runs = read_campaign(tmp_path).runs
    assert runs.attrs["units"]["rpm_max"] == "rpm" and runs.attrs["units"]["wall_s"] == "s"


def test_an_empty_resonances_table_round_trips(tmp_path):
    write_campaign_tables(_runs(), empty_resonances(), tmp_path, force=False)
    campaign = read_campaign(tmp_path)
    assert campaign.resonances.empty and list(campaign.resonances.columns) == list(
        RESONANCE_COLUMNS
    )


def test_results_of_a_run_and_of_a_failed_one(swept, tmp_path):
    results, _ = swept
    runs = _runs()
    runs.loc[0, "results_path"] = str(results.path)
    write_campaign_tables(runs, empty_resonances(), tmp_path, force=False)
    campaign = read_campaign(tmp_path)
    assert campaign.results("r1").stations.keys() == results.stations.keys()
    with pytest.raises(RunFileError, match="failed"):
        campaign.results("bad")
    with pytest.raises(RunFileError, match="no run 'r9'"):
        campaign.results("r9")


def test_tables_are_not_replaced_without_force(tmp_path):
    write_campaign_tables(_runs(), empty_resonances(), tmp_path, force=False)
    with pytest.raises(RunFileError, match="exists"):
        write_campaign_tables(_runs(), empty_resonances(), tmp_path, force=False)
    write_campaign_tables(_runs().iloc[:1], empty_resonances(), tmp_path, force=True)
    assert len(read_campaign(tmp_path).runs) == 1


def test_a_table_lacking_a_column_is_refused(tmp_path):
    with pytest.raises(ValueError, match="lacks the columns error"):
        write_campaign_tables(_runs().drop(columns="error"), empty_resonances(), tmp_path,
                              force=False)  # fmt: skip
    assert not any(tmp_path.iterdir())


def test_a_folder_without_a_summary_is_one_error_naming_it(tmp_path):
    with pytest.raises(RunFileError, match="no campaign summary") as caught:
        read_campaign(tmp_path)
    assert str(tmp_path) in str(caught.value)
    with pytest.raises(RunFileError, match="not found"):
        read_campaign(tmp_path / "missing")
