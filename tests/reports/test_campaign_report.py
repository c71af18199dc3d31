"""The campaign report: runs grouped by tag, a trace per run per station in its family's
colour, each resonance's spread against hand-computed numbers, the failed runs listed, a
self-contained page never written over an existing file without force, and the whole chain
from a campaign folder the summary's writer made."""

from __future__ import annotations

import html
import re
import statistics
from types import SimpleNamespace

import pandas as pd
import pytest

from torsionlab.cli import main
from torsionlab.errors import TorsionlabError
from torsionlab.processing.results.campaign import read_campaign, write_campaign_tables
from torsionlab.reports.campaign import (
    resonance_clusters,
    resonance_spread,
    run_families,
    tag_family,
    write_campaign_report,
)
from torsionlab.reports.figures.campaign import RunCurve, family_colours, family_curves
from torsionlab.reports.figures.style import Scale

from support.scaleout import (
    CAMPAIGN_HZ,
    CAMPAIGN_RUNS,
    FAILED_ERROR,
    STATION,
    campaign_frequencies,
    synthetic_campaign,
)

EXTERNAL = re.compile(r"""<(script|link|img)[^>]+(src|href)\s*=\s*["']?(https?:)?//""")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    return synthetic_campaign(tmp_path_factory.mktemp("campaign") / "results")


@pytest.fixture(scope="module")
def page(campaign, tmp_path_factory):
    out = tmp_path_factory.mktemp("page") / "campaign.html"
    return write_campaign_report(campaign, out, group_by="torque=")


def _resonances(rows):
    """A resonances table of (run, station, frequency, at_edge, curve) rows."""
    return pd.DataFrame(
        rows, columns=["run", "station", "frequency_hz", "at_edge", "curve"]
    ).assign(unit="rad")


@pytest.mark.parametrize(
    ("tags", "group_by", "family"),
    [
        ("torque=50", "torque=", "torque=50"),
        ("bench=a; torque=100", "torque=", "torque=100"),  # the first tag matching
        ("torque=100; torque=150", "torque=", "torque=100"),
        ("bench=a; torque=100", None, "bench=a"),  # no grouping: the first tag
        ("bench=a; hot", "hot", "hot"),  # a whole tag
        ("bench=a", "torque=", "no torque= tag"),
        ("", None, "untagged"),
    ],
)
def test_a_run_s_family_is_its_first_tag_of_the_grouping(tags, group_by, family):
    assert tag_family(tags, group_by) == family


def test_every_run_gets_a_family(campaign):
    assert run_families(campaign.runs, "torque=") == {
        "td-050": "torque=50", "td-100": "torque=100", "td-100b": "torque=100",
        "td-150": "torque=150", "broken": "torque=200",
    }  # fmt: skip


def test_numeric_families_follow_a_sequential_scale_in_value_order():
    colours = family_colours(["torque=150", "torque=50", "torque=100", "no torque= tag"])
    assert colours["torque=50"] == "#440154" and colours["torque=150"] == "#fde725"  # Viridis ends
    assert colours["no torque= tag"] == "#7f7f7f"
    distinct = family_colours(["bench-a", "bench-b", "cold"])
    assert len(set(distinct.values())) == 3


def test_the_spread_table_holds_hand_computed_numbers():
    table = _resonances([
        ("a", "k11", 40.0, False, "rms"), ("b", "k11", 41.0, False, "rms"),
        ("c", "k11", 43.9, False, "rms"),  # within 10 % of 40: same cluster
        ("a", "k11", 44.5, False, "rms"),  # more than 10 % above 40: a cluster of its own
        ("b", "k11", 45.0, False, "rms"),
        ("c", "k11", 60.0, True, "rms"),  # at the sweep's edge: not a resonance
        ("c", "k11", 41.5, False, "order_cut"),  # another curve's
        ("a", "k2", 41.0, False, "rms"),  # another station: its own cluster
    ])  # fmt: skip
    spread = resonance_spread(SimpleNamespace(resonances=table))
    assert spread["cluster"].tolist() == ["k11 ~41.6 Hz (rad)", "k11 ~44.8 Hz (rad)",
                                          "k2 ~41.0 Hz (rad)"]  # fmt: skip
    first = spread.iloc[0]
    values = [40.0, 41.0, 43.9]
    assert first["count"] == 3 and first["runs"] == 3
    assert first["mean_hz"] == pytest.approx(statistics.mean(values))
    assert first["std_hz"] == pytest.approx(statistics.stdev(values))
    assert first["spread_pct"] == pytest.approx(
        100 * statistics.stdev(values) / statistics.mean(values)
    )
    assert (first["min_hz"], first["max_hz"]) == (40.0, 43.9)
    assert spread.iloc[1]["std_hz"] == pytest.approx(statistics.stdev([44.5, 45.0]))
    lone = spread.iloc[2]
    assert lone["count"] == 1 and pd.isna(lone["std_hz"]) and pd.isna(lone["spread_pct"])


def test_a_cluster_width_outside_0_1_is_refused():
    with pytest.raises(ValueError, match="cluster width"):
        resonance_clusters(SimpleNamespace(resonances=_resonances([])), within=1.5)


def test_the_campaign_s_clusters_hold_each_run_s_resonances(campaign):
    spread = resonance_spread(campaign)
    ran = [r for r, (_, _, shift) in CAMPAIGN_RUNS.items() if shift is not None]
    assert len(spread) == len(CAMPAIGN_HZ) and (spread["runs"] == len(ran)).all()
    for k, row in spread.iterrows():
        found = campaign.resonances.query("curve == 'rms'")["frequency_hz"]
        members = found[(found > 0.9 * CAMPAIGN_HZ[k]) & (found < 1.1 * CAMPAIGN_HZ[k])]
        assert row["mean_hz"] == pytest.approx(members.mean())
        assert row["std_hz"] == pytest.approx(statistics.stdev(members))
        # the resonances sit where the runs' curves put them (within the 1 rpm bins)
        expected = [campaign_frequencies(r)[k] for r in ran]
        assert row["mean_hz"] == pytest.approx(statistics.mean(expected), rel=2e-3)


def test_one_trace_per_run_per_station_in_its_family_s_colour(campaign):
    families = run_families(campaign.runs, "torque=")
    curves = [RunCurve(run, families[run], c)
              for run in ("td-050", "td-100", "td-100b", "td-150")
              for c in campaign.results(run).stations.values()]  # fmt: skip
    colours = family_colours(sorted(set(families.values())))
    figure = family_curves(STATION, curves, colours, Scale())
    assert [t.meta for t in figure.data] == ["td-050", "td-100", "td-100b", "td-150"]
    for trace in figure.data:
        assert trace.line.color == colours[families[trace.meta]]
        assert trace.legendgroup == families[trace.meta] and trace.meta in trace.hovertemplate
    # one legend entry per family, the two torque=100 runs in one colour
    assert [t.name for t in figure.data if t.showlegend] == [
        "torque=50",
        "torque=100",
        "torque=150",
    ]
    assert figure.data[1].line.color == figure.data[2].line.color != figure.data[0].line.color
    assert figure.layout.yaxis.title.text == "overall RMS angle (rad)"
    assert family_curves("elsewhere", curves, colours, Scale()).data == ()


def test_the_page_is_self_contained_and_lists_runs_failures_and_spread(page, campaign):
    text = page.read_text()
    assert not EXTERNAL.search(text) and "Plotly" in text
    assert re.findall(r'<section id="([^"]+)">\s*<h2>', text) == [
        "summary", "runs", "curves", "spread", "provenance"]  # fmt: skip
    plain = html.unescape(text)
    lead = plain.split('<nav class="toc">', 1)[0]
    assert "5 runs: 3 processed, 1 skipped" in lead and "1 failed" in lead
    assert "1 run failed: each with its error in the summary." in lead
    summary = plain.split('<section id="summary">', 1)[1].split("</section>", 1)[0]
    assert f"<td>broken</td><td>runs/broken.h5</td><td>{FAILED_ERROR}</td>" in summary
    runs = plain.split('<section id="runs">', 1)[1].split("</section>", 1)[0]
    for run, (tags, status, _) in CAMPAIGN_RUNS.items():
        assert f"<td>{run}</td><td>{status}</td>" in runs and f"<td>{tags}</td>" in runs
    assert f'id="family-{STATION}"' in text and 'id="spread-boxes"' in text
    spread = plain.split('<section id="spread">', 1)[1].split("</section>", 1)[0]
    for row in resonance_spread(campaign).itertuples():
        assert f"<td>{row.cluster}</td>" in spread and f"{row.spread_pct:.2f}" in spread


def test_an_existing_page_is_refused_without_force(page, campaign):
    before = page.read_bytes()
    with pytest.raises(TorsionlabError, match="exists"):
        write_campaign_report(campaign, page)
    assert page.read_bytes() == before
    assert write_campaign_report(campaign, page, force=True) == page
    assert sorted(p.name for p in page.parent.iterdir()) == ["campaign.html"]  # nothing left over


def test_a_results_file_that_cannot_be_read_is_noted(campaign, tmp_path):
    class Unreadable(type(campaign)):
        def results(self, run):
            if run == "td-150":
                raise TorsionlabError("not an HDF5 file", where="td-150.h5")
            return super().results(run)

    broken = Unreadable(campaign.folder, campaign.runs, campaign.resonances)
    text = html.unescape(write_campaign_report(broken, tmp_path / "c.html").read_text())
    assert "the results of td-150 could not be read: not an HDF5 file (td-150.h5)" in text


def test_from_a_campaign_folder_the_summary_writer_made(campaign, tmp_path, capsys):
    """End to end: the tables written and read by processing/results/campaign.py, the
    report made by the command line, with its PNG/SVG figures."""
    folder = campaign.folder
    write_campaign_tables(campaign.runs, campaign.resonances, folder, force=True)
    found = read_campaign(folder)
    pd.testing.assert_frame_equal(resonance_spread(found), resonance_spread(campaign))
    out = tmp_path / "campaign.html"
    assert main(["report", "--campaign", str(folder), "-o", str(out), "--group-by", "torque="]) == 0
    assert f"report: {out}" in capsys.readouterr().out
    text = html.unescape(out.read_text())
    assert "torque=150" in text and FAILED_ERROR in text
    for key in (f"family-{STATION}", "spread-boxes"):
        for ext in ("png", "svg"):
            assert (tmp_path / "campaign_figures" / f"{key}.{ext}").stat().st_size > 1000
