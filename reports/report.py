"""The validation report: one self-contained HTML page, and the same figures as PNG and SVG.

:func:`write_report` puts together, from a measured and a simulated results file and the
model description (docs/report.md describes every figure and table):

1. **Summary** first: a verdict per matched resonance (its frequency error within the
   acceptance tolerance the user sets, or not), what was left unmatched or not comparable;
2. **Measured run**: the input speed against time, the sweeps and their resonances;
3. **Amplitude against speed**: every measured channel (the paper's Fig. 10), measured
   against model per station (Fig. 11), the model at every station (Fig. 7);
4. **Order analysis** per measured channel: rpm-order and rpm-frequency colour maps with the
   excitation orders and the model's natural frequencies over them (the measured Campbell
   diagram), a waterfall, the order cuts with phase (Bode) and around each resonance
   (Nyquist);
5. **Fixed-speed spectra** with labelled excitation lines and noise floors (Fig. 6);
6. **The model**: Campbell diagram and natural frequencies;
7. **Runs compared**: a station's curves over further runs (Figs. 12-13);
8. **Resonance tables**; **provenance** last (files and SHA-256, software, parameters,
   the model's assumptions).

A section with nothing to show says why. The page is rendered from a Jinja2 template with
Plotly's JavaScript written into it once: it opens offline, with no external script, font or
image. The PNG/SVG files are Plotly's own export of the same figure objects (kaleido).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from torsionlab._files import sha256_file
from torsionlab._progress import Progress
from torsionlab.model.description import Driveline
from torsionlab.model.modal import Mode
from torsionlab.processing.results import ResultsFile, StationCurve
from torsionlab.reports.compare import ACCEPT_PCT, Comparison
from torsionlab.reports.figures import curves, cuts, maps, spectra
from torsionlab.reports.figures.style import Palette, Scale
from torsionlab.reports.page import check_page_outputs, publish_page, written_by
from torsionlab.reports.plots import Plots

__all__ = ["ReportOptions", "measured_run", "write_report"]

#: Natural frequencies listed in the model's table at most.
_NATURAL_ROWS = 12


@dataclass(frozen=True)
class ReportOptions:
    """How a report is drawn and judged.

    Attributes
    ----------
    scale : Scale
        Amplitude scale of every curve and map (log, linear, or dB re a reference).
    accept_pct : float
        A matched resonance passes when ``|error| <= accept_pct`` (%).
    static : bool
        Write the PNG/SVG figures beside the page.
    """

    scale: Scale = field(default_factory=Scale)
    accept_pct: float = ACCEPT_PCT
    static: bool = True

    def __post_init__(self) -> None:
        if not (0 < self.accept_pct < 1000):
            raise ValueError(f"the acceptance tolerance must be > 0 %, not {self.accept_pct!r}")


#: A table cell that holds a number (with or without a unit after it).
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)(e[+-]?\d+)?( \S+)?$")


@dataclass
class Table:
    """A table of the report: its header, rows of text and optional class per row."""

    header: list[str]
    rows: list[list[str]]
    caption: str = ""
    row_classes: list[str] = field(default_factory=list)
    #: fold a long table under its caption (the page stays readable; a click opens it)
    fold: bool = False

    @property
    def numeric(self) -> list[bool]:
        """Per column: whether it holds numbers (right-aligned), a dash standing for none."""
        cells = list(zip(*self.rows, strict=True)) if self.rows else [()] * len(self.header)
        return [
            any(c != "-" for c in column) and all(c == "-" or _NUMBER.match(c) for c in column)
            for column in cells
        ]


@dataclass
class Figure:
    """A figure of the report: its key (file and anchor name) and the Plotly figure."""

    key: str
    figure: Any
    html: str = ""

    @property
    def title(self) -> str:
        return str(self.figure.layout.title.text or self.key)


@dataclass
class Section:
    """A section (or a channel's subsection): text, figures and tables, or why it is empty."""

    key: str
    title: str
    intro: str = ""
    figures: list[Figure] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    empty: str = ""
    notes: list[str] = field(default_factory=list)
    children: list[Section] = field(default_factory=list)

    def all_figures(self) -> list[Figure]:
        return [*self.figures, *(f for child in self.children for f in child.all_figures())]


def measured_run(m: ResultsFile) -> Section:
    """The section of the measured run: its input speed against time, its sweeps and each
    sweep's order-cut resonances, the processing's warnings and notes."""
    section = Section("run", "Measured run", intro=f"Results {m.path.name} of the run "
                      f"{m.attributes.get('source_file', '')}; input speed from "
                      f"{m.reference or 'the reference'}.")  # fmt: skip
    if m.speed_t.size:
        section.figures.append(Figure("speed", curves.speed_profile(m)))
    else:
        section.notes.append("The results hold no input speed against time.")
    if m.sweeps:
        section.tables.append(Table(
            ["sweep", "direction", "from (rpm)", "to (rpm)", "rate (rpm/s)", "time (s)"],
            [[str(s.index + 1), s.direction, f"{s.rpm_start:.0f}", f"{s.rpm_stop:.0f}",
              f"{s.rate_rpm_per_s:+.1f}", f"{s.t_start:.1f} - {s.t_stop:.1f}"]
             for s in m.sweeps], caption="Sweeps found in the run."))  # fmt: skip
        section.tables.append(Table(
            ["sweep", "channel", "order", "rpm", "frequency (Hz)", "amplitude (RMS)"],
            [[str(f.sweep + 1), c.name, f"{f.order:g}", f"{f.peak.rpm:.0f}",
              f"{f.peak.frequency_hz:.2f}", f"{f.peak.amplitude:.4g} {c.unit}"]
             for c in m.stations.values() for f in c.sweep_peaks
             if f.curve == "order_cut" and not f.peak.at_edge],
            caption="Order-cut resonances per sweep.", fold=True))  # fmt: skip
    else:
        section.notes.append("No sweep table: the results were processed before sweeps "
                             "were recorded in them.")  # fmt: skip
    notes = [n for n in m.notes if not (m.sweeps and n.startswith("sweeps:"))]  # tabled above
    section.notes += [f"warning: {w}" for w in m.warnings] + notes
    return section


class _Report:
    """What a report draws, from the files it is given."""

    def __init__(self, measured: ResultsFile, simulated: ResultsFile, comparison: Comparison,
                 driveline: Driveline, family: Sequence[ResultsFile],
                 options: ReportOptions) -> None:  # fmt: skip
        self.measured, self.simulated, self.comparison = measured, simulated, comparison
        self.driveline, self.family, self.options = driveline, list(family), options
        self.scale = options.scale
        stations = sorted({c.station for c in measured.stations.values()})
        palette = Palette([*stations, *sorted(c.station for c in simulated.stations.values())])
        self.plots = Plots(measured, model=driveline, scale=self.scale.kind,
                           db_reference=self.scale.reference, palette=palette)  # fmt: skip
        self.palette = palette
        self.modes: list[Mode] = self.plots.modes()

    # -- sections -------------------------------------------------------------------------

    def summary(self) -> Section:
        accept, c = self.options.accept_pct, self.comparison
        order = f"{self.measured.order:g}"
        correlation = {p.measured.name: p.correlation for p in c.pairs}
        matches = sorted(c.modes, key=lambda m: (m.measured.frequency_hz, m.station))
        passed = [abs(m.error_pct) <= accept for m in matches]
        rows = [
            [("within" if ok else "outside") + f" \u00b1{accept:g} %", m.station, m.channel,
             order, f"{m.measured.frequency_hz:.2f}", f"{m.simulated.frequency_hz:.2f}",
             f"{m.error_pct:+.2f}", f"{m.measured.rpm:.0f}", f"{m.simulated.rpm:.0f}",
             f"{20 * math.log10(m.amplitude_ratio):+.1f}", _ratio(correlation.get(m.channel))]
            for m, ok in zip(matches, passed, strict=True)
        ]  # fmt: skip
        lone = sorted((u for u in c.unmatched if u["side"] == "measured"),
                      key=lambda u: (u["frequency_hz"], u["station"]))  # fmt: skip
        rows += [
            ["no model partner", str(u["station"]), str(u["channel"]), order,
             f"{u['frequency_hz']:.2f}", "-", "-", f"{u['rpm']:.0f}", "-", "-",
             _ratio(correlation.get(str(u["channel"])))]
            for u in lone
        ]  # fmt: skip
        table = Table(
            ["verdict", "station", "measured channel", "order", "measured (Hz)", "model (Hz)",
             "error (%)", "measured rpm", "model rpm", "amplitude model/measured (dB)",
             "curve correlation"],
            rows,
            caption=("Verdict per resonance of the measurement: error = (model - measured) / "
                     "measured in frequency; the amplitude ratio and the curves' correlation "
                     "(Pearson, shape) are shown, not judged."),
            row_classes=["pass" if ok else "fail" for ok in passed] + ["fail"] * len(lone),
        )  # fmt: skip
        lone_s = len(c.unmatched) - len(lone)
        overall = "ACCEPTED" if matches and all(passed) and not lone else "NOT ACCEPTED"
        verdict = (
            f"{overall} at \u00b1{accept:g} % in frequency: {sum(passed)} of {len(matches)} "
            f"matched resonances within the tolerance, {len(lone)} measured resonances "
            f"without a model partner within {100 * c.tolerance:g} % ({lone_s} of the model's "
            f"without a measured one); {len(c.pairs)} curves compared, "
            f"{len(c.not_comparable)} not comparable (see Amplitude against speed)."
        )
        section = Section("summary", "Summary", intro=verdict, tables=[table])
        if not matches:
            section.empty = (
                "No resonance of the measurement matched one of the model within "
                f"{100 * c.tolerance:g} % in frequency: nothing to judge."
            )
        return section

    def run(self) -> Section:
        return measured_run(self.measured)

    def amplitude(self) -> Section:
        section = Section("curves", "Amplitude against speed", intro=self.scale.describe)
        section.figures.append(Figure("measured-rms", self.plots.rms()))
        if self.comparison.pairs:
            section.figures.append(Figure("overlay", curves.overlay(
                self.comparison, self.scale, self.palette)))  # fmt: skip
        else:
            section.notes.append(
                "No measured curve has a model curve of the same quantity: "
                "no overlay (the reasons are in the table below)."
            )
        if any(c.quantity == "angle" for c in self.simulated.stations.values()):
            section.figures.append(Figure("model-rms", curves.model_rms(
                self.simulated, self.scale, self.palette)))  # fmt: skip
        section.tables.append(
            Table(
                ["station", "measured channel", "model curve", "quantity (unit)", "correlation"],
                [
                    [
                        p.station,
                        p.measured.name,
                        p.simulated.name,
                        f"{p.quantity} ({p.unit})",
                        "-" if p.correlation is None else f"{p.correlation:.3f}",
                    ]
                    for p in self.comparison.pairs
                ],
                caption="Curves compared, like with like (correlation: Pearson, curve shape).",
            )
        )
        if self.comparison.not_comparable:
            section.tables.append(Table(
                ["station", "measured channel", "quantity (unit)", "reason"],
                [[n.measured.station, n.measured.name,
                  f"{n.measured.quantity} ({n.measured.unit})", n.reason]
                 for n in self.comparison.not_comparable],
                caption="Measured curves not compared, and why."))  # fmt: skip
        return section

    def _channel(self, curve: StationCurve) -> Section:
        key = f"orders-{curve.name}"
        child = Section(key, f"{curve.name} ({curve.station}, {curve.unit})")
        found = curve.order_map
        if found is None or not found.rpm.size:
            child.empty = (
                "No rpm-order map in the results for this channel (processed "
                "without order spectra, or no block in any speed bin)."
            )
            return child
        plots, name = self.plots, curve.name
        child.figures += [
            Figure(f"{key}-map", plots.order_map(name)),
            Figure(f"{key}-campbell", plots.frequency_map(name)),
            Figure(f"{key}-waterfall", plots.waterfall(name)),
        ]
        if curve.cuts:
            child.figures.append(Figure(f"{key}-bode", plots.bode(name)))
        else:
            child.notes.append("No order cut in the results for this channel: no Bode plot.")
        if cuts.nyquist_resonances(curve):
            child.figures.append(Figure(f"{key}-nyquist", plots.nyquist(name)))
        elif any(not p.at_edge for p in curve.order_peaks) and curve.order_phase.size:
            turns = max(cuts.phase_turns(curve, p) for p in curve.order_peaks if not p.at_edge)
            child.notes.append(
                f"No Nyquist plot: the order {curve.order:g} phase turns {turns:.0f} times "
                "across its resonances (not held to a fixed shaft angle, see docs/report.md)."
            )
        else:
            child.notes.append(f"The order {curve.order:g} cut has no resonance inside the "
                               "sweep (or no phase): no Nyquist plot.")  # fmt: skip
        return child

    def orders_section(self) -> Section:
        section = Section(
            "orders", "Order analysis",
            intro=("Per measured channel: rpm-order and rpm-frequency colour maps (dB over "
                   f"{maps.MAP_RANGE_DB:g} dB below each map's largest value, or linear), with "
                   "the excitation orders (dashed) and the model's natural frequencies "
                   "(dotted); the rpm-frequency map is the rpm-order map's spectra at "
                   "f = order x rpm / 60, so its frequency resolution is that of the order "
                   "spectra at each speed. Then a waterfall, the order cuts (Bode) and the "
                   "primary order around each resonance (Nyquist)."),
        )  # fmt: skip
        channels = sorted(self.measured.stations.values(), key=lambda c: (c.station, c.name))
        section.children = [self._channel(c) for c in channels]
        if not channels:
            section.empty = "The measured results hold no channel."
        return section

    def spectra_section(self) -> Section:
        section = Section(
            "spectra", "Fixed-speed spectra",
            intro=(f"Amplitude spectra (peak) at steady speeds, the excitation lines labelled; "
                   f"the dotted level is each spectrum's noise floor (median), the axis shows "
                   f"{spectra.DISPLAY_RANGE_DB:g} dB below the largest line at most."),
        )  # fmt: skip
        for source, results in (("model", self.simulated), ("measured", self.measured)):
            names = {c.name: c.station for c in results.stations.values()}
            for k, steady in enumerate(results.steady):
                title = (f"Spectra at {steady.segment.rpm:.0f} rpm, {source} "
                         "(counterpart of the paper's Fig. 6)")  # fmt: skip
                section.figures.append(Figure(f"spectrum-{source}-{k}", spectra.spectrum(
                    steady, title, self.scale, self.palette, names)))  # fmt: skip
            if not results.steady:
                section.notes.append(
                    f"No {source} spectrum: the {source} results hold no steady stretch ("
                    + ("the input speed never stayed within +-0.2 % for 4 s or more"
                       if source == "measured" else
                       "simulate with --spectrum-rpm to add the spectra at a speed") + ")."
                )  # fmt: skip
        return section

    def model_section(self) -> Section:
        figure = self.plots.campbell()
        table = Table(
            ["natural frequency (Hz)", "damping ratio", "stations it moves most"],
            [[f"{m.frequency_hz:.2f}", f"{m.damping_ratio:.4f}", ", ".join(m.dominant_stations)]
             for m in self.modes[:_NATURAL_ROWS]],
            caption=f"The model's lowest {_NATURAL_ROWS} natural frequencies.")  # fmt: skip
        assumptions = Table(["the model's assumptions"], [[a] for a in self.driveline.assumptions],
                            caption="Where the paper is silent or ambiguous, what the model "
                            "assumes (docs/model.md).")  # fmt: skip
        return Section("model", f"The model: {self.driveline.name}", figures=[
            Figure("campbell", figure)], tables=[table, assumptions])  # fmt: skip

    def family_section(self) -> Section:
        section = Section("family", "Runs compared")
        if not self.family:
            section.empty = ("No further runs given: pass --family RESULTS.h5 for each run "
                             "(e.g. other torque fluctuations) to draw a station's curves "
                             "over the runs (the paper's Figs. 12-13).")  # fmt: skip
            return section
        runs = [self.measured, *self.family]
        for station in sorted({c.station for c in self.measured.stations.values()}):
            section.figures.append(
                Figure(f"family-{station}", curves.family(runs, station, self.scale))
            )
        return section

    def resonances(self) -> Section:
        c = self.comparison
        matched = Table(
            ["station", "measured channel", "quantity (unit)", "measured (Hz)", "model (Hz)",
             "error (%)", "measured rpm", "model rpm", "amplitude ratio", "measured damping",
             "model damping"],
            [[m.station, m.channel, f"{m.quantity} ({m.unit})", f"{m.measured.frequency_hz:.2f}",
              f"{m.simulated.frequency_hz:.2f}", f"{m.error_pct:+.2f}", f"{m.measured.rpm:.0f}",
              f"{m.simulated.rpm:.0f}", f"{m.amplitude_ratio:.3g}",
              _ratio(m.measured.damping_ratio), _ratio(m.simulated.damping_ratio)]
             for m in c.modes], caption="Matched resonances.")  # fmt: skip
        lone = Table(
            ["side", "station", "measured channel", "quantity", "frequency (Hz)", "rpm"],
            [[str(u["side"]), str(u["station"]), str(u["channel"]), str(u["quantity"]),
              f"{u['frequency_hz']:.2f}", f"{u['rpm']:.0f}"] for u in c.unmatched],
            caption="Resonances without a partner.")  # fmt: skip
        return Section("resonances", "Resonance tables", tables=[matched, lone],
                       intro=f"Resonances match within {100 * c.tolerance:g} % in frequency, "
                       "closest first, each used once.")  # fmt: skip

    def provenance(self) -> Section:
        m, s = self.measured, self.simulated
        table = Table(["item", "value"], [
            ["measured results", f"{m.path} (SHA-256 {sha256_file(m.path)})"],
            ["measured from", f"{m.attributes.get('source_file', '')} "
             f"(SHA-256 {m.attributes.get('source_sha256', '')})"],
            ["simulated results", f"{s.path} (SHA-256 {sha256_file(s.path)})"],
            *[[f"further run {k + 1}", f"{r.path} (SHA-256 {sha256_file(r.path)})"]
              for k, r in enumerate(self.family)],
            ["model", f"{self.driveline.name} ({self.driveline.source})"],
            *[[f"processing: {key}", _text(value)] for key, value in m.parameters.items()],
            ["amplitude scale", self.scale.describe],
            ["acceptance tolerance", f"\u00b1{self.options.accept_pct:g} % in frequency"],
            *written_by(),
        ])  # fmt: skip
        return Section("provenance", "Provenance", tables=[table])

    def makers(self) -> tuple[Callable[[], Section], ...]:
        """What makes each section of the page, in order."""
        return (self.summary, self.run, self.amplitude, self.orders_section,
                self.spectra_section, self.model_section, self.family_section,
                self.resonances, self.provenance)  # fmt: skip


def _ratio(value: float | None) -> str:
    return "-" if value is None else f"{value:.4f}"


def _text(value: object) -> str:
    """A parameter's value as a table shows it: lists joined, None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, list | tuple):
        return ", ".join(_text(v) for v in value) or "-"
    return f"{value:g}" if isinstance(value, float) else str(value)


def write_report(
    measured: ResultsFile,
    simulated: ResultsFile,
    comparison: Comparison,
    driveline: Driveline,
    out: str | os.PathLike[str],
    *,
    family: Sequence[ResultsFile] = (),
    options: ReportOptions | None = None,
    force: bool = False,
    progress: Progress | None = None,
) -> tuple[Path, list[Path]]:
    """Write the report (atomically) and, with ``options.static``, its PNG/SVG figures into
    ``<out stem>_figures/`` (the page and the folder appear together).

    ``family``: further measured results (e.g. runs at other torque fluctuations) whose
    curves are drawn together per station (the paper's Figs. 12-13). ``progress`` receives
    the sections drawn (task ``report: sections``, their figures with them) and the static
    files written (``report: static files``).

    Returns the report's path and the static figures'.

    Raises
    ------
    TorsionlabError
        The output exists (without ``force``), or static figures are asked for and there
        is no Chrome or Chromium to render them.
    """
    options = options or ReportOptions()
    target = check_page_outputs(out, static=options.static, force=force)
    report = _Report(measured, simulated, comparison, driveline, family, options)
    title = f"Validation report: {report.driveline.name} against the measurement"
    static = publish_page(
        target,
        "report.html.j2",
        title,
        report.makers(),
        static=options.static,
        force=force,
        progress=progress,
    )
    return target, static
