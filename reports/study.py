"""The study report: a parameter study (``torsionlab study``) on one self-contained page.

:func:`write_study_report` draws, from a study file
(:func:`~torsionlab.model.studyfile.read_study`, finished or in progress; docs/report.md,
Study report):

1. **Summary**: the points done, failed and not yet run (a study in progress says so above
   the contents: the page draws the points done), each parameter's range, each failed point
   with its error;
2. **Parameters**: the parameter table, one row per point with its status;
3. **RMS curves**: per station, the RMS angle of every point, coloured by one parameter;
4. **Natural frequencies** against each parameter;
5. **Resonance peaks** against each parameter: frequency and amplitude;
6. **Sensitivity**: the normalised sensitivities ``(p / f) df/dp`` as a heat map and a table;
7. **Provenance**.

The report draws the study's results; it computes nothing of them (the sensitivity table
comes with the study file).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from torsionlab._files import sha256_file
from torsionlab._progress import Progress
from torsionlab.errors import ConfigError
from torsionlab.reports.figures import study as figures
from torsionlab.reports.figures.study import parameter_title
from torsionlab.reports.page import check_page_outputs, publish_page, written_by
from torsionlab.reports.report import Figure, ReportOptions, Section, Table

if TYPE_CHECKING:
    from torsionlab.model.studyfile import Study

__all__ = ["CURVE_QUANTITY", "point_status", "write_study_report"]

#: The RMS quantity whose curves and peaks the report draws.
CURVE_QUANTITY = "angle"


def point_status(study: Study) -> list[str]:
    """Each point's status: ``"done"``, ``"failed"`` (it has an error) or ``"not run"``."""
    done = np.asarray(study.done, dtype=bool)
    return [
        "done" if done[k] else "failed" if k in study.errors else "not run"
        for k in range(done.size)
    ]


def _value(value: float) -> str:
    return f"{value:.6g}" if np.isfinite(value) else "-"


class _StudyReport:
    """What a study's report draws."""

    def __init__(self, study: Study, colour_by: str | None, options: ReportOptions) -> None:
        names = [str(c) for c in study.parameters.columns]
        if colour_by is not None and colour_by not in names:
            raise ConfigError(
                f"the study varies no parameter {colour_by!r} (it varies "
                f"{', '.join(names) or 'none'})",
                where="colour_by",
            )
        self.study, self.options = study, options
        self.names = names
        self.colour_by = colour_by if colour_by is not None else (names[0] if names else None)
        self.status = point_status(study)

    def _count(self, status: str) -> int:
        return self.status.count(status)

    @property
    def counts(self) -> str:
        s = self.study
        return (
            f"Study {s.title!r} of the model {s.model}: {len(self.names)} parameters over "
            f"{len(self.status)} points, {self._count('done')} done, "
            f"{self._count('failed')} failed, {self._count('not run')} not yet run."
        )

    @property
    def partial(self) -> str:
        """What the page of a study in progress holds ("" for a finished study)."""
        waiting = self._count("not run")
        if not waiting and not self.study.path.name.endswith(".partial"):
            return ""
        return (
            f"Partial study: {self._count('done')} of {len(self.status)} points done "
            f"({waiting} not yet run, {self._count('failed')} failed). The figures and "
            "tables show the points done; run the study again to finish it (the points "
            "done are not computed again)."
        )

    # -- sections -------------------------------------------------------------------------

    def summary(self) -> Section:
        table = self.study.parameters
        ranges = Table(
            ["parameter", "unit", "values", "lowest", "highest"],
            [
                [
                    name,
                    self.study.units.get(name, "") or "-",
                    str(table[name].nunique()),
                    _value(table[name].min()),
                    _value(table[name].max()),
                ]
                for name in self.names
            ],
            caption="The parameters varied (SI units, as the study gives them).",
        )
        failed = [k for k, s in enumerate(self.status) if s == "failed"]
        errors = Table(
            ["point", *self.names, "error"],
            [[str(k), *self._values(k), self.study.errors[k]] for k in failed],
            caption="Failed points and their errors.",
            row_classes=["fail"] * len(failed),
        )
        section = Section("summary", "Summary", intro=self.counts, tables=[ranges, errors])
        if not self._count("done"):
            section.empty = "No point of the study is done yet: nothing to draw."
        return section

    def _values(self, point: int) -> list[str]:
        row = self.study.parameters.loc[point]
        return [_value(float(row[name])) for name in self.names]

    def parameters(self) -> Section:
        header = [
            "point",
            *(parameter_title(n, self.study.units.get(n, "")) for n in self.names),
            "status",
            "error",
        ]
        rows = [
            [str(k), *self._values(k), status, self.study.errors.get(k, "") or "-"]
            for k, status in enumerate(self.status)
        ]
        table = Table(
            header,
            rows,
            caption="Every point of the study.",
            fold=True,
            row_classes=["fail" if s == "failed" else "" for s in self.status],
        )
        return Section("parameters", "Parameters", tables=[table])

    def curves(self) -> Section:
        section = Section(
            "curves",
            "RMS curves",
            intro=(
                f"Per station, the RMS {CURVE_QUANTITY} of every point done against input speed, "
                f"coloured by {self.colour_by} (Viridis: dark for its lowest value, yellow for its "
                f"highest). {self.options.scale.describe}"
            ),
        )
        if self.colour_by is None or not self._count("done"):
            section.empty = "No point done: no curve to draw."
            return section
        for station in (str(s) for s in self.study.rms["station"].values):
            section.figures.append(
                Figure(
                    f"curves-{station}",
                    figures.curve_family(
                        self.study,
                        station,
                        self.colour_by,
                        self.options.scale,
                        quantity=CURVE_QUANTITY,
                    ),
                )
            )
        return section

    def natural(self) -> Section:
        section = Section(
            "natural",
            "Natural frequencies",
            intro="Each mode's natural frequency against each parameter, "
            "over the points done (modes numbered from the lowest, as in the sensitivity table).",
        )
        if not np.isfinite(self.study.natural_frequencies.values).any():
            section.empty = "No natural frequency in the study's points done."
            return section
        section.figures.append(
            Figure("natural-frequencies", figures.natural_frequencies(self.study))
        )
        return section

    def peaks(self) -> Section:
        section = Section(
            "peaks",
            "Resonance peaks",
            intro=(
                f"The resonance peaks of each station's RMS {CURVE_QUANTITY} curve (inside the "
                "sweep, not at its edges) against each parameter: frequency and amplitude."
            ),
        )
        found = self.study.peaks
        if not ((found["quantity"] == CURVE_QUANTITY) & ~found["at_edge"].astype(bool)).any():
            section.empty = "No resonance peak inside the sweep in the points done."
            return section
        section.figures.append(
            Figure(
                "peak-trends",
                figures.resonance_peaks(self.study, self.options.scale, quantity=CURVE_QUANTITY),
            )
        )
        return section

    def sensitivity(self) -> Section:
        section = Section(
            "sensitivity",
            "Sensitivity",
            intro=(
                "Normalised sensitivity of each tracked frequency to each parameter, (p / f) df/dp "
                "at the base (or mean) point: the relative change of the frequency per relative "
                "change of the parameter (0.5: a frequency growing as the square root of a "
                "stiffness)."
            ),
        )
        table = self.study.sensitivity
        if table.empty:
            section.empty = (
                "No sensitivity: the study's points done do not give a derivative "
                "(each parameter needs two values or more)."
            )
            return section
        names = [n for n in self.names if n in table.columns]
        section.figures.append(Figure("sensitivity-map", figures.sensitivity_map(self.study)))
        section.tables.append(
            Table(
                ["tracked frequency", "kind", "station", "f (Hz)", *names],
                [
                    [
                        str(r["what"]),
                        str(r["kind"]),
                        str(r["station"]) or "-",
                        f"{r['f_hz']:.2f}",
                        *(f"{r[n]:+.4f}" if np.isfinite(r[n]) else "-" for n in names),
                    ]
                    for _, r in table.iterrows()
                ],
                caption="Normalised sensitivities (p / f) df/dp (dimensionless).",
            )
        )
        return section

    def provenance(self) -> Section:
        s = self.study
        table = Table(
            ["item", "value"],
            [
                [
                    "study file",
                    f"{s.path} (SHA-256 {sha256_file(s.path)})"
                    if s.path.is_file()
                    else str(s.path),
                ],
                ["study", f"{s.title} (SHA-256 of its text {s.spec_sha256})"],
                ["model", s.model],
                ["curves coloured by", self.colour_by or "-"],
                ["amplitude scale", self.options.scale.describe],
                *written_by(),
            ],
        )
        return Section("provenance", "Provenance", tables=[table])

    def makers(self) -> tuple[Callable[[], Section], ...]:
        return (
            self.summary,
            self.parameters,
            self.curves,
            self.natural,
            self.peaks,
            self.sensitivity,
            self.provenance,
        )


def write_study_report(
    study: Study,
    out: str | os.PathLike[str],
    *,
    colour_by: str | None = None,
    options: ReportOptions | None = None,
    force: bool = False,
    progress: Progress | None = None,
) -> Path:
    """Write a study's report (atomically; never over an existing file without ``force``).

    ``colour_by``: the parameter whose value colours the RMS curves (default: the first).
    ``options``: the amplitude scale, and with ``static`` the PNG/SVG figures into
    ``<out stem>_figures/`` (by default the page alone). ``progress`` receives the sections
    drawn (``report: sections``) and the static files (``report: static files``).

    Raises
    ------
    ConfigError
        ``colour_by`` is not a parameter of the study (``where="colour_by"``).
    TorsionlabError
        The output exists (without ``force``), or static figures are asked for without
        Chrome or Chromium.
    """
    options = options or ReportOptions(static=False)
    report = _StudyReport(study, colour_by, options)
    target = check_page_outputs(out, static=options.static, force=force)
    publish_page(
        target,
        "study.html.j2",
        f"Study report: {study.title}",
        report.makers(),
        static=options.static,
        force=force,
        progress=progress,
        counts=report.counts,
        partial=report.partial,
    )
    return target
