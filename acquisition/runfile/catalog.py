"""A catalog of the run files in a folder: one entry per run, read quickly.

Every ``*.h5`` file (finished runs and ``.partial.h5`` ones) of a folder, and of its
sub-folders with ``recursive``, becomes a :class:`CatalogEntry`: when the run started,
how long it lasted, the input speed range, its channels, title, operator, tags and
notes, and its integrity. Each file is read as a quick summary
(:func:`~torsionlab.acquisition.runfile.inspection.summarize_run` with ``quick=True``):
attributes, the small tables and the edges of one speed channel, never the samples, so a
folder of hundreds of runs lists in seconds. Results files and HDF5 files of other
programs are entries too, marked as no run (``is_run`` false), and a damaged file is an
entry with its problem: no file stops the listing. Hidden files and folders (a name
starting with ``.``: the temporaries of outputs being written) are left out.

Examples
--------
>>> import tempfile, pathlib
>>> from torsionlab.acquisition.synthetic import write_synthetic_run
>>> folder = pathlib.Path(tempfile.mkdtemp())
>>> _ = write_synthetic_run(folder / "run.h5", duration=2.0)
>>> (entry,) = list_runs(folder)
>>> entry.name, entry.integrity, entry.speed_channel, entry.n_channels
('run.h5', 'ok', 'enc_input', 4)
>>> [round(rpm) for rpm in (entry.input_rpm_min, entry.input_rpm_max)]
[1036, 3489]
>>> tag_matches("torque", ["gear3", "torque=150Nm"]), tag_matches("torque=200Nm", ["torque=150Nm"])
(True, False)
"""

from __future__ import annotations

import csv
import io
import os
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from torsionlab._attrs import attr_text, epoch_of_utc
from torsionlab.acquisition.runfile import format as fmt
from torsionlab.acquisition.runfile.inspection import NOT_FINALIZED, RunSummary, summarize_run
from torsionlab.acquisition.runfile.reader import RunReader, open_hdf5
from torsionlab.errors import RunFileError

__all__ = [
    "RUN_SUFFIX",
    "CatalogEntry",
    "catalog_csv",
    "catalog_entry",
    "list_runs",
    "run_file_candidates",
    "tag_matches",
]

#: The suffix of the files a catalog reads (``run.h5`` and ``run.partial.h5``), any case.
RUN_SUFFIX = ".h5"


@dataclass
class CatalogEntry:
    """One file of a catalog.

    Attributes
    ----------
    path : Path
        The file.
    name : str
        Its path below the folder listed (``/`` between folders).
    is_run : bool
        False for a file that is no run file (a results file, an HDF5 file of another
        program): ``integrity`` says what it is, every other field is empty.
    start_utc : str
        When the run's time 0 was (ISO 8601 UTC, ``time_origin_utc``), ``""`` when unknown.
    duration_s : float or None
        From the first to the last datum of any channel, s.
    input_rpm_min, input_rpm_max : float or None
        The input shaft's speed range, rpm, from ``speed_channel``.
    speed_channel : str or None
        The encoder or CAN signal the speeds come from
        (:func:`~torsionlab.acquisition.runfile.inspection.speed_reference`).
    n_channels : int or None
        Sampled channels, encoders and CAN buses read (decoded signals not counted).
    title, operator, notes : str
        The bench configuration's ``[run] title`` and the run's operator and notes.
    tags : tuple of str
        The run's tags.
    finalized : bool or None
        Whether the writer closed the file (None when it could not be read).
    integrity : str
        ``"ok"``, ``"unfinished"`` (the writer did not close the file), the first problem
        found (after ``"unfinished; "`` for an unfinished run), or for no run file
        ``"not a run file (...)"``.
    problems : list of str
        Every problem the quick summary found.
    run_id, created_utc : str
        The run's id and when its file was created.
    size_bytes : int
        The file's size.
    """

    path: Path
    name: str
    is_run: bool = True
    start_utc: str = ""
    duration_s: float | None = None
    input_rpm_min: float | None = None
    input_rpm_max: float | None = None
    speed_channel: str | None = None
    n_channels: int | None = None
    title: str = ""
    operator: str = ""
    tags: tuple[str, ...] = ()
    notes: str = ""
    finalized: bool | None = None
    integrity: str = "ok"
    problems: list[str] = field(default_factory=list)
    run_id: str = ""
    created_utc: str = ""
    size_bytes: int = 0

    @property
    def start_epoch(self) -> float | None:
        """POSIX time of :attr:`start_utc`, s; None when unknown or unreadable."""
        try:
            return epoch_of_utc(self.start_utc) if self.start_utc else None
        except ValueError:
            return None

    def matches(self, wanted: Iterable[str]) -> bool:
        """Whether the run has every tag of ``wanted`` (see :func:`tag_matches`)."""
        return all(tag_matches(tag, self.tags) for tag in wanted)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary of every field."""
        return {
            "path": str(self.path),
            "name": self.name,
            "is_run": self.is_run,
            "start_utc": self.start_utc,
            "duration_s": self.duration_s,
            "input_rpm_min": self.input_rpm_min,
            "input_rpm_max": self.input_rpm_max,
            "speed_channel": self.speed_channel,
            "n_channels": self.n_channels,
            "title": self.title,
            "operator": self.operator,
            "tags": list(self.tags),
            "notes": self.notes,
            "finalized": self.finalized,
            "integrity": self.integrity,
            "problems": list(self.problems),
            "run_id": self.run_id,
            "created_utc": self.created_utc,
            "size_bytes": self.size_bytes,
        }


def tag_matches(wanted: str, tags: Iterable[str]) -> bool:
    """Whether ``wanted`` is among ``tags``: a ``key=value`` tag matches that very tag, a
    plain one itself or any ``key=...`` of that key (``torque`` matches ``torque=150Nm``).

    Examples
    --------
    >>> tag_matches("hot", ["gear3", "hot"]), tag_matches("hot", ["hotter"])
    (True, False)
    """
    if "=" in wanted:
        return wanted in tags
    return any(tag == wanted or tag.split("=", 1)[0] == wanted for tag in tags)


def run_file_candidates(folder: Path, *, recursive: bool = False) -> list[Path]:
    """The ``*.h5`` files of ``folder`` (and of its sub-folders with ``recursive``), hidden
    ones and those in hidden folders left out, sorted by path; symbolic links to folders are
    not followed, folders that cannot be read are skipped."""
    found = []
    for root, folders, files in os.walk(folder):
        folders[:] = [] if not recursive else sorted(f for f in folders if not f.startswith("."))
        found += [
            Path(root, name)
            for name in files
            if name.lower().endswith(RUN_SUFFIX) and not name.startswith(".")
        ]
    return sorted(p for p in found if p.is_file())


def catalog_entry(path: str | os.PathLike[str], folder: str | os.PathLike[str]) -> CatalogEntry:
    """The catalog entry of one file below ``folder``: a run's quick summary, a file that is
    no run file, or a damaged file with its problem (never raises for the file's content)."""
    path = Path(path)
    entry = CatalogEntry(path=path, name=path.relative_to(folder).as_posix())
    try:
        entry.size_bytes = path.stat().st_size
        file, recovered = open_hdf5(path)
    except OSError as exc:  # RunFileError too: not HDF5, truncated, corrupt, unreadable
        return _damaged(entry, exc)
    try:
        kind = attr_text(file.attrs.get("format", ""))
        if kind != fmt.FORMAT_NAME:
            file.close()
            entry.is_run, entry.integrity = False, f"not a run file ({_what_file(kind)})"
            return entry
        with RunReader(file, path, recovered=recovered, allow_damage=True) as run:
            _fill(entry, summarize_run(run, quick=True))
    except Exception as exc:  # a damaged file is listed with its problem, whatever it is
        file.close()
        return _damaged(entry, exc)
    return entry


def list_runs(
    folder: str | os.PathLike[str],
    *,
    recursive: bool = False,
    tags: Sequence[str] = (),
    include_other: bool = False,
) -> list[CatalogEntry]:
    """The catalog of a folder's run files, sorted by start time (runs of unknown start
    last), then by name.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder.
    recursive : bool
        Its sub-folders too.
    tags : sequence of str
        Only runs having every one of these tags (:func:`tag_matches`).
    include_other : bool
        Files that are no run file too (results files, HDF5 files of other programs).

    Raises
    ------
    RunFileError
        If ``folder`` does not exist or is no folder.
    """
    folder = Path(folder)
    if not folder.exists():
        raise RunFileError("folder not found", where=folder)
    if not folder.is_dir():
        raise RunFileError("is a file, not a folder", where=folder)
    entries = [
        catalog_entry(path, folder) for path in run_file_candidates(folder, recursive=recursive)
    ]
    listed = [e for e in entries if (e.is_run or include_other) and e.matches(tags)]
    return sorted(listed, key=_order)


def catalog_csv(entries: Sequence[CatalogEntry]) -> str:
    """The entries as CSV text: a header row of the :meth:`CatalogEntry.to_dict` keys, one
    row per entry (tags separated by spaces, problems by ``"; "``, None as empty)."""
    text = io.StringIO()
    columns = list(CatalogEntry(path=Path(), name="").to_dict())
    writer = csv.DictWriter(text, columns, lineterminator="\n")
    writer.writeheader()
    for entry in entries:
        row = entry.to_dict()
        row["tags"] = " ".join(entry.tags)
        row["problems"] = "; ".join(entry.problems)
        writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return text.getvalue()


def _order(entry: CatalogEntry) -> tuple[bool, float, str]:
    start = entry.start_epoch
    return start is None, 0.0 if start is None else start, entry.name


def _what_file(kind: str) -> str:
    if not kind:
        return "HDF5 file of another program"
    if kind.startswith("torsionlab-"):
        return f"torsionlab {kind.removeprefix('torsionlab-')} file"
    return f"HDF5 file of format {kind!r}"


def _damaged(entry: CatalogEntry, exc: BaseException) -> CatalogEntry:
    message = exc.message if isinstance(exc, RunFileError) else f"{type(exc).__name__}: {exc}"
    if isinstance(exc, OSError) and not isinstance(exc, RunFileError) and exc.strerror:
        message = f"cannot read: {exc.strerror}"
    entry.integrity, entry.problems = message, [message]
    return entry


def _fill(entry: CatalogEntry, summary: RunSummary) -> None:
    """The fields of a run's entry from its quick summary."""
    meta, info = summary.metadata, summary.metadata.info
    starts = [c.t_start for c in summary.channels if c.t_start is not None]
    ends = [c.t_end for c in summary.channels if c.t_end is not None]
    speeds = summary.input_rpm_range
    problems = summary.all_problems
    first = next((p for p in problems if p != NOT_FINALIZED), None)
    integrity = [] if meta.finalized else ["unfinished"]
    entry.start_utc = info.time_origin_utc
    entry.duration_s = max(ends) - min(starts) if starts and ends else None
    entry.input_rpm_min, entry.input_rpm_max = speeds if speeds else (None, None)
    entry.speed_channel = summary.speed_channel
    entry.n_channels = sum(c.kind != "can-signal" for c in summary.channels)
    entry.title = _title(info.bench_config)
    entry.operator, entry.notes, entry.tags = info.operator, info.notes, info.tags
    entry.finalized = meta.finalized
    entry.integrity = "; ".join(integrity + ([first] if first else [])) or "ok"
    entry.problems = problems
    entry.run_id, entry.created_utc = meta.run_id, meta.created_utc


def _title(bench_config: str) -> str:
    """``[run] title`` of a stored bench configuration ("" without one, or unreadable)."""
    try:
        run = tomllib.loads(bench_config).get("run", {})
    except tomllib.TOMLDecodeError:
        return ""
    title = run.get("title", "") if isinstance(run, dict) else ""
    return title if isinstance(title, str) else ""
