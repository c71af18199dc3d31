"""Reading back what torsionlab sent to an .rrd file: its chunks, rows per entity, the
columns of an entity, and the names its blueprint gives views and containers."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any


def _reader(path: Path) -> Any:
    try:
        from rerun.chunk import RrdReader
    except ImportError:  # older rerun-sdk
        from rerun.experimental import RrdReader  # type: ignore[no-redef]
    return RrdReader(path)


def rrd_chunks(path: Path) -> list:
    """Every chunk of the recording (not the blueprint)."""
    return list(_reader(path).stream().to_chunks())


def rrd_rows(path: Path) -> Counter:
    """Rows per entity path."""
    rows: Counter = Counter()
    for chunk in rrd_chunks(path):
        rows[str(chunk.entity_path)] += chunk.num_rows
    return rows


def column(path: Path, entity: str, name: str) -> list:
    """Every value of column ``name`` (a timeline, or ``"Scalars:scalars"``) of ``entity``."""
    values: list = []
    for chunk in rrd_chunks(path):
        if str(chunk.entity_path) != entity:
            continue
        batch = chunk.to_record_batch()
        if name in batch.schema.names:
            values += batch.column(batch.schema.names.index(name)).to_pylist()
    return values


def timelines(path: Path, entity: str) -> set[str]:
    """The timelines an entity's data are on."""
    return {
        name
        for chunk in rrd_chunks(path)
        if str(chunk.entity_path) == entity
        for name in chunk.timeline_names
    }


def blueprint_texts(path: Path) -> set[str]:
    """Names, origins and the timeline of the file's blueprint (empty without one)."""
    reader = _reader(path)
    texts: set[str] = set()
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if any(key in name.lower() for key in ("name", "origin", "timeline")):
                    for value in batch.column(batch.schema.names.index(name)).to_pylist():
                        for item in value if isinstance(value, list) else [value]:
                            texts.add(str(item))
    return texts
