"""The ``runs`` command: the run files of a folder, one row each
(:func:`~torsionlab.acquisition.runfile.catalog.list_runs`)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.table import Table

from torsionlab._files import claim_output, write_text_atomic
from torsionlab.cli._common import Force, console, print_json, print_line, shown, tag_list

if TYPE_CHECKING:
    from torsionlab.acquisition.runfile.catalog import CatalogEntry

PANEL = "Runs"

#: Characters of the notes a row shows (the JSON and CSV keep them whole).
NOTES_WIDTH = 40

app = typer.Typer()


@app.command(rich_help_panel=PANEL)
def runs(
    folder: Annotated[Path, typer.Argument(metavar="DIR", help="Folder of run files.")],
    recursive: Annotated[
        bool, typer.Option("-r", "--recursive", help="Its sub-folders too.")
    ] = False,
    tag: Annotated[
        list[str] | None,
        typer.Option(
            "--tag",
            metavar="TAG",
            callback=tag_list,
            help="Only runs with this tag (repeatable: all must match); KEY=VALUE matches "
            "exactly, KEY any KEY=... tag.",
        ),
    ] = None,
    all_files: Annotated[
        bool, typer.Option("--all", help="List the other HDF5 files too (results, ...).")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print the list as JSON.")] = False,
    csv: Annotated[
        Path | None, typer.Option("--csv", metavar="FILE", help="Write the list as CSV.")
    ] = None,
    force: Force = False,
) -> None:
    """The run files of a folder: start, duration, input speeds, tags, notes, integrity.

    Every *.h5 and *.partial.h5 file by start time, read quickly (never the samples).

    A damaged file is listed with its problem; results files are left out (--all lists them).
    """
    from torsionlab.acquisition.runfile.catalog import catalog_csv, list_runs

    if csv is not None:
        claim_output(csv, force=force)  # before the work
    entries = list_runs(folder, recursive=recursive, tags=tag or (), include_other=all_files)
    if csv is not None:
        write_text_atomic(csv, catalog_csv(entries), force=force)
    if as_json:
        print_json([entry.to_dict() for entry in entries])
        return
    n_runs = sum(entry.is_run for entry in entries)
    if not entries:
        tagged = f" tagged {' '.join(tag)}" if tag else ""
        print_line(f"no run files in {folder}{tagged}")
    else:
        _print_entries(entries)
        print_line(f"{n_runs} run file{'' if n_runs == 1 else 's'} in {folder}")
    if csv is not None:
        print_line(f"csv: {csv}")


def _print_entries(entries: list[CatalogEntry]) -> None:
    """One row per entry, every stored text through :func:`shown`."""
    table = Table(show_header=True, header_style="bold")
    for column, justify, wrap in (
        ("file", "left", False),
        ("start (UTC)", "left", False),
        ("duration s", "right", False),
        ("input rpm", "right", False),
        ("channels", "right", False),
        ("title / operator", "left", True),
        ("tags", "left", True),
        ("notes", "left", False),  # cut to NOTES_WIDTH
        ("integrity", "left", True),
    ):
        table.add_column(column, justify=justify, no_wrap=not wrap)  # type: ignore[arg-type]
    for entry in entries:
        table.add_row(
            shown(entry.name),
            _start(entry),
            "-" if entry.duration_s is None else f"{entry.duration_s:.1f}",
            _speeds(entry),
            "-" if entry.n_channels is None else str(entry.n_channels),
            shown(" / ".join(x for x in (entry.title, entry.operator) if x) or "-"),
            shown(" ".join(entry.tags) or "-"),
            shown(_cut(entry.notes, NOTES_WIDTH) or "-"),
            _integrity(entry),
        )
    console().print(table)


def _start(entry: CatalogEntry) -> str:
    epoch = entry.start_epoch
    if epoch is None:
        return "-"
    return dt.datetime.fromtimestamp(epoch, dt.UTC).strftime("%Y-%m-%d %H:%M:%S")


def _speeds(entry: CatalogEntry) -> str:
    low, high = entry.input_rpm_min, entry.input_rpm_max
    return "-" if low is None or high is None else f"{low:.0f}-{high:.0f}"


def _cut(text: str, width: int) -> str:
    """``text`` on one line (runs of white space as one space), cut to ``width`` characters
    with ``...`` at the end when longer."""
    line = " ".join(text.split())
    return line if len(line) <= width else line[: width - 3].rstrip() + "..."


def _integrity(entry: CatalogEntry) -> str:
    text = shown(entry.integrity)
    if not entry.is_run:
        return f"[dim]{text}[/dim]"
    if entry.integrity == "ok":
        return f"[green]{text}[/green]"
    return f"[yellow]{text}[/yellow]" if entry.integrity == "unfinished" else f"[red]{text}[/red]"
