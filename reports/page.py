"""A report page from its sections: the campaign and study reports' shared machinery.

The validation report (:mod:`~torsionlab.reports.report`) lays out its sections with
``reports/templates/report.html.j2``; a campaign's or a study's page extends that template
(``campaign.html.j2``, ``study.html.j2``: the same layout, contents and tables, with a lead
of their own above the contents), so every page is self-contained in the same way: Plotly's
JavaScript written into it once, no external script, font or image.

:func:`check_page_outputs` refuses an existing page (without ``force``) before any work;
:func:`write_page` writes the page atomically and, asked for, the PNG/SVG of its figures into
``<stem>_figures/`` beside it (the page and the folder appear together).

Examples
--------
>>> from torsionlab.reports.report import Section
>>> page = render_page("report.html.j2", "A page", [Section("empty", "Nothing", empty="none")])
>>> "<h1>A page</h1>" in page and 'src="http' not in page
True
"""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Callable, Sequence
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import torsionlab
from torsionlab._files import atomic_folder, check_output, check_output_folder, write_text_atomic
from torsionlab._progress import Progress, Task, track
from torsionlab.reports.static import require_browser, write_static

if TYPE_CHECKING:  # the validation report's module uses this one
    from torsionlab.reports.report import Section

__all__ = [
    "check_page_outputs",
    "figures_folder",
    "make_sections",
    "publish_page",
    "render_page",
    "write_page",
    "written_by",
]


def _template_text(name: str) -> str:
    return (resources.files("torsionlab.reports") / "templates" / name).read_text(encoding="utf-8")


def render_page(template: str, title: str, sections: Sequence[Section], **context: Any) -> str:
    """The HTML of a page: ``template`` (a name in ``reports/templates/``, which may extend
    ``report.html.j2``) rendered with ``title``, ``sections`` (their figures drawn as Plotly
    divs, Plotly's JavaScript inlined once) and the template's own ``context``."""
    import jinja2
    import markupsafe
    import plotly.io as pio
    from plotly.offline import get_plotlyjs

    for section in sections:
        for item in section.all_figures():
            item.html = pio.to_html(
                item.figure,
                include_plotlyjs=False,
                full_html=False,
                div_id=item.key,
                config={"displaylogo": False},
            )
    environment = jinja2.Environment(
        loader=jinja2.FunctionLoader(_template_text),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    return environment.get_template(template).render(
        title=title,
        sections=list(sections),
        plotly_js=markupsafe.Markup(get_plotlyjs()),
        software=f"torsionlab {torsionlab.__version__}",
        **context,
    )


def written_by() -> list[list[str]]:
    """The last rows of every page's provenance table: the software and when (UTC)."""
    return [
        ["software", f"torsionlab {torsionlab.__version__}"],
        ["written", dt.datetime.now(dt.UTC).isoformat(timespec="seconds")],
    ]


def make_sections(
    makers: Sequence[Callable[[], Section]], task: Task | None = None
) -> list[Section]:
    """Each section made in order (its figures drawn), counted to ``task``."""
    made = []
    for make in makers:
        made.append(make())
        if task is not None:
            task.advance()
    return made


def figures_folder(target: Path) -> Path:
    """Where a page's PNG/SVG figures go: ``<stem>_figures/`` beside it."""
    return target.with_name(f"{target.stem}_figures")


def check_page_outputs(out: str | os.PathLike[str], *, static: bool, force: bool) -> Path:
    """The checks before a page (and, with ``static``, its figures' folder) is made: neither
    exists (without ``force``), and a browser can render the static figures.

    Raises
    ------
    TorsionlabError
        An output exists, or static figures are asked for without Chrome or Chromium.
    """
    target = check_output(out, force=force)
    if static:
        check_output_folder(figures_folder(target), force=force)
        require_browser(str(target))
    return target


def write_page(
    target: Path,
    page: str,
    sections: Sequence[Section],
    *,
    static: bool,
    force: bool,
    progress: Progress | None = None,
) -> list[Path]:
    """Write ``page`` to ``target`` atomically and, with ``static``, every figure of
    ``sections`` as PNG and SVG into :func:`figures_folder` (counted to ``progress`` as
    ``report: static files``). Returns the static figures' paths (none without
    ``static``)."""
    if not static:
        write_text_atomic(target, page, force=force)
        return []
    figures = [(f.key, f.figure) for s in sections for f in s.all_figures()]
    folder = figures_folder(target)
    with atomic_folder(folder, force=force) as building:
        written = write_static(figures, building, where=folder, progress=progress)
        write_text_atomic(target, page, force=force)
    return [folder / p.name for p in written]


def publish_page(
    target: Path,
    template: str,
    title: str,
    makers: Sequence[Callable[[], Section]],
    *,
    static: bool,
    force: bool,
    progress: Progress | None = None,
    **context: Any,
) -> list[Path]:
    """A page made and written: its sections drawn (counted to ``progress`` as ``report:
    sections``), ``template`` rendered (:func:`render_page`, with ``context``) and written
    (:func:`write_page`, checked before by :func:`check_page_outputs`). Returns the static
    figures' paths."""
    with track(progress, "report: sections", total=len(makers), unit="sections") as task:
        sections = make_sections(makers, task)
        page = render_page(template, title, sections, **context)
    return write_page(target, page, sections, static=static, force=force, progress=progress)
