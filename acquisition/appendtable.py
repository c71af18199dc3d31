"""Growing HDF5 tables written in whole chunks, for crash-safe SWMR recording.

An :class:`AppendTable` is an HDF5 group of equal-length columns (1-D or 2-D
datasets, chunked, resizable) plus a scalar ``rows`` dataset: the number of
rows committed at the last flush. Appended rows wait in memory; a flush writes
them with direct chunk writes, so the compression of full chunks (byte shuffle
and deflate, the standard HDF5 filters any reader has) runs in a thread pool
across cores instead of inside HDF5's single-threaded filter pipeline. The
chunk still being filled is written without filters (its filter mask says so,
and HDF5 reads it as is) and is rewritten, compressed, once it is full or when
the table is closed.

Order of a flush: columns are resized and their chunks written, each column is
flushed, then ``rows`` is updated and flushed. A reader that trusts ``rows``
therefore never sees a half-written row, even after the writer was killed in
the middle of a flush.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from concurrent.futures import Executor, Future
from dataclasses import dataclass

import h5py
import numpy as np

__all__ = ["AppendTable", "Column", "committed_rows"]

ROWS = "rows"

#: Chunks are sized near this many bytes (a compromise between the cost of
#: rewriting the open chunk at every flush and the efficiency of reading).
TARGET_CHUNK_BYTES = 64 * 1024


@dataclass(frozen=True)
class Column:
    """One column of a table: dtype, shape of one row (``()`` for scalars), unit."""

    dtype: np.dtype
    unit: str
    row_shape: tuple[int, ...] = ()


def committed_rows(group: h5py.Group) -> int:
    """Rows of the append table in ``group`` that are complete on disk.

    The smaller of the committed count and every column's extent, so a table
    whose writer died mid-flush reads back only whole rows.
    """
    counter = group[ROWS]
    rows = int(counter[()])
    for name in counter.attrs["columns"]:
        rows = min(rows, group[name].shape[0])
    return rows


def _chunk_rows(columns: Mapping[str, Column], rate_hint: float) -> int:
    """Rows per chunk: about TARGET_CHUNK_BYTES of the widest column, no more
    than about four seconds of data at ``rate_hint`` rows/s, a power of two."""
    row_bytes = max(
        c.dtype.itemsize * int(np.prod(c.row_shape, dtype=np.int64)) for c in columns.values()
    )
    by_size = max(1, TARGET_CHUNK_BYTES // row_bytes)
    by_rate = max(64, int(4 * rate_hint))
    rows = min(by_size, by_rate)
    return 1 << max(6, int(rows).bit_length() - 1)


def _shuffle_deflate(chunk: np.ndarray, level: int) -> bytes:
    """Byte-shuffle (as HDF5's shuffle filter does) then deflate one full chunk."""
    itemsize = chunk.dtype.itemsize
    raw = np.ascontiguousarray(chunk)
    if itemsize > 1:
        raw = np.ascontiguousarray(raw.reshape(-1).view(np.uint8).reshape(-1, itemsize).T)
    return zlib.compress(raw.tobytes(), level)


class AppendTable:
    """A group of equal-length growing columns, written chunk by chunk.

    Parameters
    ----------
    group : h5py.Group
        Group to hold the columns; must be empty and the file not yet in SWMR mode.
    columns : mapping of str to Column
        Column names and their types.
    rate_hint : float
        Expected rows per second; sizes the chunks.
    compression_level : int or None
        Deflate level 1-9, or ``None`` to store uncompressed.
    """

    def __init__(
        self,
        group: h5py.Group,
        columns: Mapping[str, Column],
        *,
        rate_hint: float,
        compression_level: int | None,
    ) -> None:
        self.group = group
        self.columns = dict(columns)
        self.chunk_rows = _chunk_rows(self.columns, rate_hint)
        self.level = compression_level
        self._datasets: dict[str, h5py.Dataset] = {}
        self._masks: dict[str, int] = {}
        for name, column in self.columns.items():
            shuffle = compression_level is not None and column.dtype.itemsize > 1
            dataset = group.create_dataset(
                name,
                shape=(0, *column.row_shape),
                maxshape=(None, *column.row_shape),
                chunks=(self.chunk_rows, *column.row_shape),
                dtype=column.dtype,
                compression="gzip" if compression_level is not None else None,
                compression_opts=compression_level,
                shuffle=shuffle,
            )
            dataset.attrs["unit"] = column.unit
            self._datasets[name] = dataset
            n_filters = dataset.id.get_create_plist().get_nfilters()
            self._masks[name] = (1 << n_filters) - 1  # every filter skipped
        self._rows_dataset = group.create_dataset(ROWS, data=np.int64(0))
        self._rows_dataset.attrs["unit"] = "1"
        self._rows_dataset.attrs["columns"] = list(self.columns)
        self.rows_written = 0
        self._tail = {n: np.empty((0, *c.row_shape), c.dtype) for n, c in self.columns.items()}
        self._pending: dict[str, list[np.ndarray]] = {n: [] for n in self.columns}
        self.pending_rows = 0

    @property
    def total_rows(self) -> int:
        """Rows written plus rows waiting for the next flush."""
        return self.rows_written + self.pending_rows

    def append(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Queue rows; ``arrays`` maps every column name to an array of equal length.

        Arrays are cast to the column types (``same_kind``) and copied.
        """
        if set(arrays) != set(self.columns):
            raise ValueError(f"columns={sorted(arrays)!r} must be {sorted(self.columns)!r}")
        lengths = set()
        converted = {}
        for name, column in self.columns.items():
            array = np.asarray(arrays[name])
            if array.shape[1:] != column.row_shape:
                raise ValueError(
                    f"{name} rows have shape {array.shape[1:]}, expected {column.row_shape}"
                )
            if not np.can_cast(array.dtype, column.dtype, casting="same_kind"):
                raise ValueError(
                    f"{name} of dtype {array.dtype} cannot be stored as {column.dtype}"
                )
            converted[name] = np.array(array, dtype=column.dtype, copy=True)
            lengths.add(array.shape[0])
        if len(lengths) != 1:
            raise ValueError(
                f"columns of one append must have equal lengths, got {sorted(lengths)}"
            )
        n = lengths.pop()
        if n == 0:
            return
        for name, array in converted.items():
            self._pending[name].append(array)
        self.pending_rows += n

    def plan_flush(self, pool: Executor | None, *, final: bool) -> _FlushPlan | None:
        """Split pending rows into chunks and start compressing the full ones.

        Returns ``None`` when there is nothing to write.
        """
        if self.pending_rows == 0 and not (final and self._tail_needs_compression()):
            return None
        first_chunk = self.rows_written // self.chunk_rows
        new_total = self.total_rows
        writes: list[_ChunkWrite] = []
        tails = {}
        for name, column in self.columns.items():
            data = np.concatenate([self._tail[name], *self._pending[name]])
            n_full = data.shape[0] // self.chunk_rows
            for k in range(n_full):
                chunk = data[k * self.chunk_rows : (k + 1) * self.chunk_rows]
                writes.append(self._chunk_write(name, first_chunk + k, chunk, pool, compress=True))
            rest = data[n_full * self.chunk_rows :]
            tails[name] = rest
            if rest.shape[0]:
                padded = np.zeros((self.chunk_rows, *column.row_shape), column.dtype)
                padded[: rest.shape[0]] = rest
                writes.append(
                    self._chunk_write(name, first_chunk + n_full, padded, pool, compress=final)
                )
        return _FlushPlan(self, new_total, writes, tails)

    def _tail_needs_compression(self) -> bool:
        return self.level is not None and any(t.shape[0] for t in self._tail.values())

    def _chunk_write(
        self, name: str, index: int, chunk: np.ndarray, pool: Executor | None, *, compress: bool
    ) -> _ChunkWrite:
        offset = (index * self.chunk_rows, *(0 for _ in self.columns[name].row_shape))
        if self.level is None:
            return _ChunkWrite(name, offset, np.ascontiguousarray(chunk).tobytes(), 0)
        if not compress:
            return _ChunkWrite(
                name, offset, np.ascontiguousarray(chunk).tobytes(), self._masks[name]
            )
        if pool is None:
            return _ChunkWrite(name, offset, _shuffle_deflate(chunk, self.level), 0)
        return _ChunkWrite(name, offset, pool.submit(_shuffle_deflate, chunk, self.level), 0)

    def commit(self, plan: _FlushPlan) -> None:
        """Write a planned flush: resize, write chunks, flush columns, then ``rows``."""
        for dataset in self._datasets.values():
            dataset.resize(plan.new_total, axis=0)
        for write in plan.writes:
            data = write.data.result() if isinstance(write.data, Future) else write.data
            self._datasets[write.column].id.write_direct_chunk(
                write.offset, data, filter_mask=write.filter_mask
            )
        for dataset in self._datasets.values():
            dataset.flush()
        self._rows_dataset[()] = plan.new_total
        self._rows_dataset.flush()
        self.rows_written = plan.new_total
        self._tail = plan.tails
        self._pending = {n: [] for n in self.columns}
        self.pending_rows = 0


@dataclass
class _ChunkWrite:
    column: str
    offset: tuple[int, ...]
    data: bytes | Future[bytes]
    filter_mask: int


@dataclass
class _FlushPlan:
    table: AppendTable
    new_total: int
    writes: list[_ChunkWrite]
    tails: dict[str, np.ndarray]
