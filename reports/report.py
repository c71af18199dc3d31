"""The validation report: one self-contained HTML file, and static figures for documents.

:func:`write_report` puts together, from a measured and a simulated results file and
the model description:

* the overlay of measured and simulated RMS against input speed per station (the
  paper's Fig. 11), and the measured curves of every station (Fig. 10);
* the fixed-speed spectrum with its excitation lines labelled (Fig. 6) from the
  simulated results' steady spectra (and the measured ones where the run had a
  steady stretch);
* the Campbell diagram: the model's natural frequencies against input speed with the
  excitation orders and their crossings;
* tables of the natural frequencies, of the curves compared (one quantity each) and those
  not comparable with the reason, and of the matched resonances with their errors;
* run metadata and provenance: file paths and SHA-256, software version, parameters,
  the model's assumptions.

Interactive figures are Plotly, its JavaScript written into the page once: the file
opens offline, with no external script, font or image. The same figures are written
as PNG and SVG (matplotlib) beside it.
"""

from __future__ import annotations

import datetime as dt
import html
import os
from pathlib import Path

import numpy as np

import torsionlab
from torsionlab._files import (
    atomic_folder,
    check_output,
    check_output_folder,
    sha256_file,
    write_text_atomic,
)
from torsionlab.model.description import Driveline
from torsionlab.model.modal import campbell, excitation_orders, modes
from torsionlab.processing.results import ResultsFile
from torsionlab.reports.compare import Comparison

__all__ = ["write_report"]


def _figures(
    measured: ResultsFile, simulated: ResultsFile, comparison: Comparison, driveline: Driveline
) -> list[tuple[str, str, object]]:
    """(id, title, plotly figure) of every figure of the report."""
    import plotly.graph_objects as go

    figures: list[tuple[str, str, object]] = []
    overlay = go.Figure()
    for pair in comparison.pairs:
        m, s = pair.measured, pair.simulated
        label = f"{m.name}: {pair.quantity} ({pair.unit})"
        overlay.add_trace(go.Scatter(x=m.rpm, y=m.rms, name=f"{label} measured"))
        overlay.add_trace(
            go.Scatter(x=s.rpm, y=s.rms, name=f"{label} model", line={"dash": "dash"})
        )
    overlay.update_layout(xaxis_title="input speed (rpm)", yaxis_title="RMS", yaxis_type="log")
    figures.append(("overlay", "Measured and simulated RMS against input speed (Fig. 11)", overlay))

    stations = go.Figure()
    for curve in measured.stations.values():
        stations.add_trace(
            go.Scatter(x=curve.rpm, y=curve.rms, name=f"{curve.name} ({curve.unit})")
        )
    stations.update_layout(xaxis_title="input speed (rpm)", yaxis_title="RMS", yaxis_type="log")
    figures.append(("stations", "Measured RMS of every channel (Fig. 10)", stations))

    for source, results in (("model", simulated), ("measured", measured)):
        for k, steady in enumerate(results.steady):
            spectrum = go.Figure()
            for name, (f, amplitude) in steady.spectra.items():
                unit = steady.units.get(name, "")
                spectrum.add_trace(go.Scatter(x=f, y=amplitude, name=f"{name} ({unit})"))
            for line in steady.lines:
                hz = line.frequency_hz
                label = f"{line.label} {hz:.2f} Hz"
                spectrum.add_vline(x=hz, line_dash="dot", annotation_text=label)
            spectrum.update_layout(
                xaxis_title="frequency (Hz)", yaxis_title="amplitude", yaxis_type="log",
                xaxis_range=[0, 300],
            )  # fmt: skip
            title = f"Spectrum at {steady.segment.rpm:.0f} rpm, {source} (Fig. 6)"
            figures.append((f"spectrum-{source}-{k}", title, spectrum))

    found = modes(driveline)
    low = min(c.rpm.min() for c in measured.stations.values())
    high = max(c.rpm.max() for c in measured.stations.values())
    diagram = go.Figure()
    rpm = np.array([low, high])
    top = 0.0
    for label, order in excitation_orders(driveline).items():
        diagram.add_trace(go.Scatter(x=rpm, y=order * rpm / 60, name=label, mode="lines"))
        top = max(top, order * high / 60)
    for mode in found:
        if 0 < mode.frequency_hz <= 1.1 * top:
            diagram.add_hline(
                y=mode.frequency_hz, line_dash="dash", annotation_text=f"{mode.frequency_hz:.1f} Hz"
            )
    crossings = campbell(driveline, found, rpm_range=(low, high))
    diagram.add_trace(
        go.Scatter(
            x=[c.rpm for c in crossings], y=[c.frequency_hz for c in crossings], mode="markers",
            name="crossings", marker={"size": 9, "symbol": "x"},
        )
    )  # fmt: skip
    diagram.update_layout(xaxis_title="input speed (rpm)", yaxis_title="frequency (Hz)")
    figures.append(("campbell", "Campbell diagram of the model", diagram))
    return figures


def _family(measured: ResultsFile, family: list[ResultsFile]) -> list[tuple[str, str, object]]:
    """One figure per station: its RMS curve in every run of the family."""
    import plotly.graph_objects as go

    runs = [measured, *family]
    figures: list[tuple[str, str, object]] = []
    for station in sorted({c.station for c in measured.stations.values()}):
        figure = go.Figure()
        for run in runs:
            for curve in run.stations.values():
                if curve.station == station:
                    label = f"{run.path.stem}: {curve.name} ({curve.unit})"
                    figure.add_trace(go.Scatter(x=curve.rpm, y=curve.rms, name=label))
        figure.update_layout(xaxis_title="input speed (rpm)", yaxis_title="RMS", yaxis_type="log")
        figures.append((f"family-{station}", f"{station} over the runs (Figs. 12-13)", figure))
    return figures


def _static(figures: list[tuple[str, str, object]], folder: Path) -> list[Path]:
    """PNG and SVG of every figure (matplotlib, from the plotly figures' data)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for key, title, figure in figures:
        fig, ax = plt.subplots(figsize=(9, 5))
        for trace in figure.data:  # type: ignore[attr-defined]
            ax.plot(trace.x, trace.y, label=trace.name, linestyle="--" if trace.line.dash else "-")
        layout = figure.layout  # type: ignore[attr-defined]
        for shape in layout.shapes:
            if shape.x0 == shape.x1 and shape.xref == "x":
                ax.axvline(shape.x0, color="grey", linestyle=":", linewidth=0.8)
            elif shape.y0 == shape.y1 and shape.yref == "y":
                ax.axhline(shape.y0, color="grey", linestyle="--", linewidth=0.8)
        if layout.yaxis.type == "log":
            ax.set_yscale("log")
        if layout.xaxis.range:
            ax.set_xlim(*layout.xaxis.range)
        ax.set_xlabel(layout.xaxis.title.text or "")
        ax.set_ylabel(layout.yaxis.title.text or "")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        traces = figure.data  # type: ignore[attr-defined]
        if any(trace.name for trace in traces):
            ax.legend(fontsize=7)
        if not traces:  # nothing to draw: say so rather than leave an empty frame
            ax.text(0.5, 0.5, "no curve to draw", ha="center", va="center", transform=ax.transAxes)
        for ext in ("png", "svg"):
            path = folder / f"{key}.{ext}"
            fig.savefig(path, dpi=120)
            written.append(path)
        plt.close(fig)
    return written


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


_STYLE = """
body { font-family: sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; } td:first-child, th:first-child { text-align: left; }
.figure { margin: 1.5em 0; } code { font-size: 0.9em; }
"""


def _sweeps_section(measured: ResultsFile) -> str:
    """The measurement's sweeps (direction, range, rate) and each one's resonances per
    channel and order cut: what a tracked run-up / run-down shows."""
    if not measured.sweeps:
        return "<p>The measured results hold no sweep table (processed before sweeps).</p>"
    table = _table(
        ["sweep", "direction", "from (rpm)", "to (rpm)", "rate (rpm/s)", "time (s)"],
        [[str(s.index + 1), s.direction, f"{s.rpm_start:.0f}", f"{s.rpm_stop:.0f}",
          f"{s.rate_rpm_per_s:+.1f}", f"{s.t_start:.1f} - {s.t_stop:.1f}"]
         for s in measured.sweeps],
    )  # fmt: skip
    rows = [
        [str(found.sweep + 1), curve.name, f"{found.order:g}", f"{found.peak.rpm:.0f}",
         f"{found.peak.frequency_hz:.2f}", f"{found.peak.amplitude:.4g} {curve.unit}"]
        for curve in measured.stations.values()
        for found in curve.sweep_peaks
        if found.curve == "order_cut" and not found.peak.at_edge
    ]  # fmt: skip
    resonances = _table(
        ["sweep", "channel", "order", "rpm", "frequency (Hz)", "amplitude (RMS)"], rows
    )
    return table + "<h3>Order-cut resonances per sweep</h3>" + resonances


def write_report(
    measured: ResultsFile,
    simulated: ResultsFile,
    comparison: Comparison,
    driveline: Driveline,
    out: str | os.PathLike[str],
    *,
    family: list[ResultsFile] | None = None,
    force: bool = False,
) -> tuple[Path, list[Path]]:
    """Write the report (atomically) and its static figures into ``<out stem>_figures/``.

    ``family``: further measured results (e.g. runs at other torque fluctuations) whose
    curves are drawn together per station (the paper's Figs. 12-13).

    Returns the report's path and the figures'.
    """
    import plotly.io as pio
    from plotly.offline import get_plotlyjs

    target = Path(out)
    check_output(target, force=force)
    figures_dir = check_output_folder(target.with_name(f"{target.stem}_figures"), force=force)
    figures = _figures(measured, simulated, comparison, driveline)
    if family:
        figures += _family(measured, family)
    blocks = []
    for key, title, figure in figures:
        div = pio.to_html(figure, include_plotlyjs=False, full_html=False, div_id=key)
        blocks.append(f'<div class="figure"><h3>{html.escape(title)}</h3>{div}</div>')
    found = modes(driveline)
    natural = _table(
        ["natural frequency (Hz)", "damping ratio", "stations it moves most"],
        [[f"{m.frequency_hz:.2f}", f"{m.damping_ratio:.4f}", ", ".join(m.dominant_stations)]
         for m in found if m.frequency_hz > 0][:12],
    )  # fmt: skip
    errors = _table(
        ["station", "measured channel", "quantity (unit)", "measured (Hz)", "model (Hz)",
         "error (%)", "measured rpm", "model rpm", "amplitude ratio"],
        [[m.station, m.channel, f"{m.quantity} ({m.unit})", f"{m.measured.frequency_hz:.2f}",
          f"{m.simulated.frequency_hz:.2f}", f"{m.error_pct:+.2f}", f"{m.measured.rpm:.0f}",
          f"{m.simulated.rpm:.0f}", f"{m.amplitude_ratio:.3g}"] for m in comparison.modes],
    )  # fmt: skip
    unmatched = _table(
        ["side", "station", "measured channel", "quantity", "frequency (Hz)", "rpm"],
        [[str(u["side"]), str(u["station"]), str(u["channel"]), str(u["quantity"]),
          f"{u['frequency_hz']:.2f}", f"{u['rpm']:.0f}"] for u in comparison.unmatched],
    )  # fmt: skip
    pairs = _table(
        ["station", "measured channel", "model curve", "quantity (unit)", "correlation"],
        [[p.station, p.measured.name, p.simulated.name, f"{p.quantity} ({p.unit})",
          "-" if p.correlation is None else f"{p.correlation:.3f}"] for p in comparison.pairs],
    )  # fmt: skip
    not_comparable = _table(
        ["station", "measured channel", "quantity (unit)", "reason"],
        [[n.measured.station, n.measured.name, f"{n.measured.quantity} ({n.measured.unit})",
          n.reason] for n in comparison.not_comparable],
    )  # fmt: skip
    provenance = _table(
        ["item", "value"],
        [
            ["measured results", f"{measured.path} (SHA-256 {sha256_file(measured.path)})"],
            ["measured from", f"{measured.attributes.get('source_file', '')} "
             f"(SHA-256 {measured.attributes.get('source_sha256', '')})"],
            ["simulated results", f"{simulated.path} (SHA-256 {sha256_file(simulated.path)})"],
            ["model", f"{driveline.name} ({driveline.source})"],
            ["processing parameters", str(measured.attributes.get("parameters", ""))],
            ["software", f"torsionlab {torsionlab.__version__}"],
            ["written", dt.datetime.now(dt.UTC).isoformat(timespec="seconds")],
        ],
    )  # fmt: skip
    assumptions = "".join(f"<li>{html.escape(a)}</li>" for a in driveline.assumptions)
    sweeps = _sweeps_section(measured)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>torsionlab validation report</title>
<style>{_STYLE}</style>
<script>{get_plotlyjs()}</script>
</head><body>
<h1>Validation report: {html.escape(driveline.name)} against the measurement</h1>
<p>Each measured curve is compared with the model's curve of the same quantity at its
station; matches within {100 * comparison.tolerance:g} % in frequency; error = (model -
measured) / measured.</p>
<h2>Measured sweeps</h2>{sweeps}
<h2>Curves compared</h2>{pairs}
<h2>Not comparable</h2>{not_comparable}
<h2>Matched resonances</h2>{errors}
<h2>Resonances without a partner</h2>{unmatched}
<h2>Natural frequencies of the model</h2>{natural}
<h2>Figures</h2>{"".join(blocks)}
<h2>Provenance</h2>{provenance}
<h2>Model assumptions</h2><ul>{assumptions}</ul>
</body></html>
"""
    # figures and page appear together: a failure or a kill leaves neither half-written
    with atomic_folder(figures_dir, force=force) as folder:
        static = [figures_dir / p.name for p in _static(figures, folder)]
        write_text_atomic(target, page, force=force)
    return target, static
