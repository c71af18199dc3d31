"""The campaign report: every run of a processed campaign on one self-contained page.

:func:`write_campaign_report` draws, from a campaign's summary
(:func:`~torsionlab.processing.results.campaign.read_campaign`) and its runs' results files
(docs/report.md, Campaign report):

1. **Summary**: the runs processed, skipped (processed before with the same input and
   parameters) and failed, the runs per tag family, every failed run with its error;
2. **Runs**: one row per run: status, family, tags, speed range, time taken, error;
3. **Curves by family**: per station, the overall RMS curves of every run, coloured by the
   run's tag family;
4. **Resonance spread**: per resonance cluster, its frequency across the runs (a box with
   each run's point) and a table of count, mean, standard deviation, range and spread;
5. **Provenance**.

A report reads results, it never recomputes them: grouping the runs by tag
(:func:`tag_family`) and their resonances into clusters (:func:`resonance_clusters`,
:func:`resonance_spread`) is bookkeeping over the campaign's tables.

Examples
--------
>>> import pandas as pd
>>> from types import SimpleNamespace
>>> resonances = pd.DataFrame({
...     "run": ["a", "b", "c", "a", "b"], "station": "k11", "unit": "rad", "curve": "rms",
...     "at_edge": False, "frequency_hz": [40.0, 41.0, 42.0, 80.0, 84.0]})
>>> spread = resonance_spread(SimpleNamespace(resonances=resonances))
>>> spread[["cluster", "count", "runs", "mean_hz"]].values.tolist()
[['k11 ~41.0 Hz (rad)', 3, 3, 41.0], ['k11 ~82.0 Hz (rad)', 2, 2, 82.0]]
>>> spread["spread_pct"].round(2).tolist()  # 100 std / mean
[2.44, 3.45]
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from torsionlab._progress import Progress, track
from torsionlab.errors import TorsionlabError
from torsionlab.processing.results import StationCurve
from torsionlab.reports.figures import campaign as figures
from torsionlab.reports.figures.campaign import RunCurve
from torsionlab.reports.page import check_page_outputs, publish_page, written_by
from torsionlab.reports.report import Figure, ReportOptions, Section, Table

if TYPE_CHECKING:
    from torsionlab.processing.results.campaign import Campaign

__all__ = [
    "CLUSTER_WITHIN",
    "UNTAGGED",
    "resonance_clusters",
    "resonance_spread",
    "run_families",
    "tag_family",
    "write_campaign_report",
]

#: A resonance cluster takes every frequency up to this fraction above its lowest one.
CLUSTER_WITHIN = 0.10

#: The family of a run without tags (no grouping asked for).
UNTAGGED = "untagged"

#: The columns of :func:`resonance_spread`.
SPREAD_COLUMNS = (
    "cluster",
    "station",
    "unit",
    "count",
    "runs",
    "mean_hz",
    "std_hz",
    "min_hz",
    "max_hz",
    "spread_pct",
)


def tag_family(tags: str, group_by: str | None = None) -> str:
    """The family of a run of ``tags`` (``"; "``-joined): its first tag starting with
    ``group_by`` (a prefix such as ``"torque="``, or a whole tag), or its first tag when
    ``group_by`` is None; a run without such a tag is ``"no <group_by> tag"`` (or
    :data:`UNTAGGED`).

    Examples
    --------
    >>> tag_family("bench=a; torque=50", "torque=")
    'torque=50'
    >>> tag_family("bench=a; torque=50")
    'bench=a'
    >>> tag_family("bench=a", "torque="), tag_family("")
    ('no torque= tag', 'untagged')
    """
    found = [t.strip() for t in tags.split(";") if t.strip()]
    if group_by is None:
        return found[0] if found else UNTAGGED
    return next((t for t in found if t.startswith(group_by)), f"no {group_by} tag")


def run_families(runs: pd.DataFrame, group_by: str | None = None) -> dict[str, str]:
    """Each run's (``runs``' ``run`` column) family by its ``tags`` (:func:`tag_family`)."""
    return {
        str(run): tag_family(str(tags), group_by)
        for run, tags in zip(runs["run"], runs["tags"].fillna(""), strict=True)
    }


def resonance_clusters(
    campaign: Campaign, *, within: float = CLUSTER_WITHIN, curve: str = "rms"
) -> pd.DataFrame:
    """The campaign's resonances of ``curve`` (``"rms"``: the overall RMS curves; or
    ``"order_cut"``) inside their sweeps (not at an edge), each with its ``cluster``.

    Per station and unit, a cluster starts at the lowest frequency not yet in one and takes
    every higher frequency up to ``(1 + within)`` times it; it is named by the station, the
    members' mean frequency and the unit (``"k11 ~41.0 Hz (rad)"``). Rows come sorted by
    station, unit and frequency.
    """
    if not 0 < within < 1:
        raise ValueError(f"the cluster width must be in (0, 1), not {within!r}")
    found = campaign.resonances
    keep = (found["curve"] == curve) & ~found["at_edge"].astype(bool)
    keep &= np.isfinite(found["frequency_hz"].to_numpy(np.float64))
    kept = found[keep].sort_values(["station", "unit", "frequency_hz"], kind="stable")
    numbers = np.zeros(len(kept), np.int64)
    start, count, last_group = np.inf, 0, None
    for k, (station, unit, frequency) in enumerate(
        zip(kept["station"], kept["unit"], kept["frequency_hz"], strict=True)
    ):
        if (station, unit) != last_group or frequency > start * (1 + within):
            start, count, last_group = frequency, count + 1, (station, unit)
        numbers[k] = count
    means = pd.Series(kept["frequency_hz"].to_numpy(np.float64)).groupby(numbers).transform("mean")
    labels = [
        f"{station} ~{mean:.1f} Hz ({unit})"
        for station, unit, mean in zip(kept["station"], kept["unit"], means, strict=True)
    ]
    return kept.assign(cluster=labels).reset_index(drop=True)


def resonance_spread(
    campaign: Campaign, *, within: float = CLUSTER_WITHIN, curve: str = "rms"
) -> pd.DataFrame:
    """Per resonance cluster (:func:`resonance_clusters`): ``count`` (resonances), ``runs``
    (distinct runs), ``mean_hz``, ``std_hz`` (sample standard deviation, NaN for one
    resonance), ``min_hz``, ``max_hz`` and ``spread_pct`` = 100 std / mean, in the clusters'
    order (by station, unit and frequency)."""
    members = resonance_clusters(campaign, within=within, curve=curve)
    if members.empty:
        return pd.DataFrame({name: [] for name in SPREAD_COLUMNS})
    grouped = members.groupby("cluster", sort=False)
    frequency = grouped["frequency_hz"]
    table = pd.DataFrame(
        {
            "station": grouped["station"].first(),
            "unit": grouped["unit"].first(),
            "count": frequency.size(),
            "runs": grouped["run"].nunique(),
            "mean_hz": frequency.mean(),
            "std_hz": frequency.std(ddof=1),
            "min_hz": frequency.min(),
            "max_hz": frequency.max(),
        }
    )
    table["spread_pct"] = 100.0 * table["std_hz"] / table["mean_hz"]
    return table.reset_index()[list(SPREAD_COLUMNS)]


def _number(value: float, spec: str) -> str:
    return format(value, spec) if np.isfinite(value) else "-"


def _light(curve: StationCurve) -> StationCurve:
    """A channel's RMS curve alone (the report keeps no maps or cuts of a run in memory)."""
    return StationCurve(
        name=curve.name,
        station=curve.station,
        kind=curve.kind,
        unit=curve.unit,
        rpm=curve.rpm,
        rms=curve.rms,
        peaks=[],
        quantity=curve.quantity,
    )


class _CampaignReport:
    """What a campaign's report draws."""

    def __init__(self, campaign: Campaign, group_by: str | None, options: ReportOptions) -> None:
        self.campaign, self.group_by, self.options = campaign, group_by, options
        self.runs = campaign.runs
        self.families = run_families(self.runs, group_by)
        self.colours = figures.family_colours(figures.family_order(self.families.values()))
        self.curves: list[RunCurve] = []
        self.unread: list[str] = []

    def _with_results(self) -> list[str]:
        done = self.runs[(self.runs["status"] != "failed") & (self.runs["results_path"] != "")]
        return [str(r) for r in done["run"]]

    def read(self, progress: Progress | None) -> None:
        """Every run's RMS curves, counted to ``progress`` (``report: runs read``); a
        results file that cannot be read is noted, not fatal."""
        runs = self._with_results()
        with track(progress, "report: runs read", total=len(runs), unit="runs") as task:
            for run in runs:
                try:
                    results = self.campaign.results(run)
                except TorsionlabError as exc:
                    self.unread.append(f"the results of {run} could not be read: {exc}")
                else:
                    self.curves += [
                        RunCurve(run, self.families[run], _light(c))
                        for c in results.stations.values()
                    ]
                task.advance()

    def _count(self, status: str) -> int:
        return int((self.runs["status"] == status).sum())

    @property
    def counts(self) -> str:
        """One sentence: the runs and what became of them."""
        return (
            f"{len(self.runs)} runs: {self._count('processed')} processed, "
            f"{self._count('skipped')} skipped (processed before with the same input and "
            f"parameters), {self._count('failed')} failed."
        )

    @property
    def failed_note(self) -> str:
        failed = self._count("failed")
        if not failed:
            return ""
        return f"{failed} run{'s' * (failed > 1)} failed: each with its error in the summary."

    # -- sections -------------------------------------------------------------------------

    def summary(self) -> Section:
        grouping = "runs grouped by their first tag"
        if self.group_by is not None:
            grouping += f" starting with {self.group_by!r}"
        families = Table(
            ["family", "runs", "processed or skipped", "failed"],
            [
                [
                    family,
                    str(len(runs)),
                    str(sum(s != "failed" for s in runs)),
                    str(sum(s == "failed" for s in runs)),
                ]
                for family, runs in self._statuses_by_family().items()
            ],
            caption=f"Tag families ({grouping}).",
        )
        failed = self.runs[self.runs["status"] == "failed"]
        errors = Table(
            ["run", "run file", "error"],
            [
                [str(r), str(p), str(e)]
                for r, p, e in zip(failed["run"], failed["run_path"], failed["error"], strict=True)
            ],
            caption="Failed runs and their errors.",
            row_classes=["fail"] * len(failed),
        )
        section = Section("summary", "Summary", intro=self.counts, tables=[families, errors])
        if self.runs.empty:
            section.empty = "The campaign holds no run."
        return section

    def _statuses_by_family(self) -> dict[str, list[str]]:
        found: dict[str, list[str]] = {}
        for run, status in zip(self.runs["run"], self.runs["status"], strict=True):
            found.setdefault(self.families[str(run)], []).append(str(status))
        return {family: found[family] for family in figures.family_order(found)}

    def run_table(self) -> Section:
        rows = [
            [
                str(r.run),
                str(r.status),
                self.families[str(r.run)],
                str(r.tags) or "-",
                _speed_range(r.rpm_min, r.rpm_max),
                _number(r.wall_s, ".1f"),
                str(r.error) or "-",
            ]
            for r in self.runs.itertuples(index=False)
        ]
        table = Table(
            ["run", "status", "family", "tags", "speed (rpm)", "time (s)", "error"],
            rows,
            caption="Every run of the campaign.",
            fold=True,
            row_classes=[_status_class(str(s)) for s in self.runs["status"]],
        )
        return Section("runs", "Runs", tables=[table], intro=f"Results in {self.campaign.folder}.")

    def curves_section(self) -> Section:
        section = Section(
            "curves",
            "Curves by family",
            intro=(
                "Per station, the overall RMS of every run against input speed, each run in its "
                "tag family's colour (a sequential scale when the families are numbers). "
                + self.options.scale.describe
            ),
        )
        stations = sorted({c.curve.station for c in self.curves})
        section.figures = [
            Figure(
                f"family-{station}",
                figures.family_curves(station, self.curves, self.colours, self.options.scale),
            )
            for station in stations
        ]
        section.notes = list(self.unread)
        if not stations:
            section.empty = "No run has results to draw (every run failed or none was read)."
        return section

    def spread_section(self) -> Section:
        section = Section(
            "spread",
            "Resonance spread",
            intro=(
                "The resonances of the overall RMS curves (inside their sweeps) grouped per "
                "station and unit: a cluster takes the frequencies up to "
                f"{100 * CLUSTER_WITHIN:g} % above its lowest one. "
                "Spread = standard deviation / mean."
            ),
        )
        members = resonance_clusters(self.campaign)
        table = resonance_spread(self.campaign)
        if table.empty:
            section.empty = "No resonance inside a sweep in any run: nothing to spread."
            return section
        section.figures.append(Figure("spread-boxes", figures.resonance_spread(members, table)))
        section.tables.append(
            Table(
                [
                    "cluster",
                    "station",
                    "unit",
                    "resonances",
                    "runs",
                    "mean (Hz)",
                    "std (Hz)",
                    "min (Hz)",
                    "max (Hz)",
                    "spread (%)",
                ],
                [
                    [
                        str(r.cluster),
                        str(r.station),
                        str(r.unit),
                        str(r.count),
                        str(r.runs),
                        f"{r.mean_hz:.2f}",
                        _number(r.std_hz, ".3f"),
                        f"{r.min_hz:.2f}",
                        f"{r.max_hz:.2f}",
                        _number(r.spread_pct, ".2f"),
                    ]
                    for r in table.itertuples(index=False)
                ],
                caption="Each resonance across the runs (a run's sweeps count one each).",
            )
        )
        return section

    def provenance(self) -> Section:
        table = Table(
            ["item", "value"],
            [
                ["campaign", str(self.campaign.folder)],
                [
                    "grouped by",
                    "first tag"
                    if self.group_by is None
                    else f"first tag starting with {self.group_by!r}",
                ],
                [
                    "resonance clusters",
                    f"within {100 * CLUSTER_WITHIN:g} % of the lowest frequency",
                ],
                ["amplitude scale", self.options.scale.describe],
                *written_by(),
            ],
        )
        return Section("provenance", "Provenance", tables=[table])

    def makers(self) -> tuple[Callable[[], Section], ...]:
        return (
            self.summary,
            self.run_table,
            self.curves_section,
            self.spread_section,
            self.provenance,
        )


def _speed_range(low: float, high: float) -> str:
    return f"{low:.0f} - {high:.0f}" if np.isfinite(low) and np.isfinite(high) else "-"


def _status_class(status: str) -> str:
    return "fail" if status == "failed" else ""


def write_campaign_report(
    campaign: Campaign,
    out: str | os.PathLike[str],
    *,
    group_by: str | None = None,
    options: ReportOptions | None = None,
    force: bool = False,
    progress: Progress | None = None,
) -> Path:
    """Write a campaign's report (atomically; never over an existing file without
    ``force``).

    ``group_by``: the runs' families are their first tag starting with it (``"torque="``,
    or a whole tag); by default their first tag. ``options``: the amplitude scale, and with
    ``static`` the PNG/SVG figures into ``<out stem>_figures/`` (by default the page alone).
    ``progress`` receives the runs read (``report: runs read``), the sections drawn
    (``report: sections``) and the static files (``report: static files``).

    Raises
    ------
    TorsionlabError
        The output exists (without ``force``), or static figures are asked for without
        Chrome or Chromium.
    """
    options = options or ReportOptions(static=False)
    target = check_page_outputs(out, static=options.static, force=force)
    report = _CampaignReport(campaign, group_by, options)
    report.read(progress)
    publish_page(
        target,
        "campaign.html.j2",
        f"Campaign report: {campaign.folder.name}",
        report.makers(),
        static=options.static,
        force=force,
        progress=progress,
        counts=report.counts,
        failed=report.failed_note,
    )
    return target
