"""Growing HDF5 tables written in whole chunks, for crash-safe SWMR recording.

An :class:`AppendTable` is an HDF5 group of equal-length columns (1-D or 2-D
datasets, chunked, resizable) plus a scalar ``rows`` dataset: the number of
rows committed at the last flush. Appended rows wait in memory until a flush
writes them with direct chunk writes. As soon as a chunk is full its
compression (byte shuffle and deflate, the standard HDF5 filters every reader
has) starts in a thread pool, so it runs on the other cores while appends go on,
instead of inside HDF5's single-threaded filter pipeline at flush time. The
chunk still being filled is written without filters (its filter mask says so,
and HDF5 reads it as is) and is rewritten, compressed, once it is full or when
the table is closed.

Order of a flush: columns are resized and their chunks written, each column is
flushed, then ``rows`` is updated and flushed. A reader that trusts ``rows``
therefore never sees a half-written row, even after the writer was killed in
the middle of a flush.

What a flush may add to the file is known before it starts
(:attr:`AppendTable.flush_bytes`: every chunk it writes, at its uncompressed size), so a
writer can check the room left on the disk first.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping
from concurrent.futures import Executor, Future
from dataclasses import dataclass

import h5py
import numpy as np

__all__ = ["AppendTable", "Column", "committed_rows", "deflate", "first_unfit"]

_fast_compress: Callable[[bytes, int], bytes] | None
try:  # ISA-L's deflate: the same zlib stream, about ten times faster than zlib's at level 1
    from isal import isal_zlib

    _fast_compress = isal_zlib.compress
except ImportError:  # pragma: no cover - isal is a dependency; stay correct without it
    _fast_compress = None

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


def first_unfit(values: np.ndarray, dtype: np.dtype | str) -> int | None:
    """The index of the first of ``values`` that ``dtype`` cannot hold, None when all fit.

    A float type holds NaN, infinities and every finite value within its range (1e308 does
    not fit float32: the cast would make it infinite); an integer type holds whole numbers
    within its range only.

    Examples
    --------
    >>> first_unfit(np.array([1.0, np.nan, 1e308]), "float32")
    2
    >>> first_unfit(np.array([3.0, -2.5]), "int16"), first_unfit(np.array([7.0]), "int16")
    (1, None)
    """
    dtype = np.dtype(dtype)
    values = np.asarray(values)
    if values.dtype.kind not in "fiu" or values.size == 0:
        return None
    if dtype.kind == "f":
        if values.dtype.kind != "f" or values.dtype.itemsize <= dtype.itemsize:
            return None
        with np.errstate(invalid="ignore"):
            bad = np.abs(values) > np.finfo(dtype).max
        bad &= np.isfinite(values)
    elif dtype.kind in "iu":
        info = np.iinfo(dtype)
        if values.dtype.kind in "iu":
            bad = (values < info.min) | (values > info.max)
        else:
            with np.errstate(invalid="ignore"):
                bad = ~((values >= info.min) & (values <= info.max) & (values == np.rint(values)))
    else:
        return None
    return int(np.argmax(bad)) if bad.any() else None


def _row_bytes(column: Column) -> int:
    """Bytes of one row of a column."""
    return column.dtype.itemsize * int(np.prod(column.row_shape, dtype=np.int64))


def _chunk_rows(columns: Mapping[str, Column], rate_hint: float) -> int:
    """Rows per chunk: about TARGET_CHUNK_BYTES of the widest column, no more
    than about four seconds of data at ``rate_hint`` rows/s, a power of two."""
    row_bytes = max(_row_bytes(c) for c in columns.values())
    by_size = max(1, TARGET_CHUNK_BYTES // row_bytes)
    by_rate = max(64, int(4 * rate_hint))
    rows = min(by_size, by_rate)
    return 1 << max(6, int(rows).bit_length() - 1)


def deflate(data: bytes, level: int) -> bytes:
    """A zlib stream of ``data``, as HDF5's deflate filter stores it.

    Levels 1-3 use ISA-L (package ``isal``) when it is installed: its levels 1-3
    compress about ten times faster than zlib's level 1, with output about 5 %
    larger. Levels 4-9, and every level without ISA-L, use zlib.

    Examples
    --------
    >>> zlib.decompress(deflate(b"torsion" * 100, 1)) == b"torsion" * 100
    True
    """
    if _fast_compress is not None and level <= 3:
        return _fast_compress(data, level)
    return zlib.compress(data, level)


def _encode_chunk(chunk: np.ndarray, level: int, skip_mask: int) -> tuple[bytes, int]:
    """Bytes and filter mask of one full chunk: byte-shuffled (as HDF5's shuffle
    filter does) and deflated, or raw with every filter skipped when that is not
    smaller.

    Compressed chunks are always smaller than raw ones, so a chunk rewritten with
    another mask always changes size too: HDF5 overwrites a same-size chunk in
    place and would keep the old mask.
    """
    itemsize = chunk.dtype.itemsize
    raw = np.ascontiguousarray(chunk)
    if itemsize > 1:
        raw = np.ascontiguousarray(raw.reshape(-1).view(np.uint8).reshape(-1, itemsize).T)
    compressed = deflate(raw.tobytes(), level)
    if len(compressed) >= chunk.nbytes:
        return chunk.tobytes(), skip_mask
    return compressed, 0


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
    pool : Executor, optional
        Where full chunks are compressed; in the calling thread when ``None``.
    """

    def __init__(
        self,
        group: h5py.Group,
        columns: Mapping[str, Column],
        *,
        rate_hint: float,
        compression_level: int | None,
        pool: Executor | None = None,
    ) -> None:
        self.group = group
        self.columns = dict(columns)
        self.rate_hint = rate_hint
        self.chunk_rows = _chunk_rows(self.columns, rate_hint)
        self._chunk_bytes = {
            name: self.chunk_rows * _row_bytes(column) for name, column in self.columns.items()
        }
        self.level = compression_level
        self._pool = pool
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
        self.total_rows = 0
        # The chunk being filled (number self._open_index): one buffer per column,
        # self._fill rows used.
        self._buffer = {n: self._empty_chunk(n) for n in self.columns}
        self._fill = 0
        self._open_index = 0
        # Full chunks not yet written: (chunk index, column, compressed bytes or future).
        self._full: list[_ChunkWrite] = []

    def _empty_chunk(self, name: str) -> np.ndarray:
        column = self.columns[name]
        return np.empty((self.chunk_rows, *column.row_shape), column.dtype)

    def append(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Queue rows; ``arrays`` maps every column name to an array of equal length.

        Arrays are cast to the column types (``same_kind``) and copied.
        """
        if set(arrays) != set(self.columns):
            raise ValueError(f"columns={sorted(arrays)!r} must be {sorted(self.columns)!r}")
        converted = {}
        for name, column in self.columns.items():
            array = np.asarray(arrays[name])
            if array.ndim == 0:
                raise ValueError(f"{name} must be an array of rows, got a scalar")
            if array.shape[1:] != column.row_shape:
                raise ValueError(
                    f"{name} rows have shape {array.shape[1:]}, expected {column.row_shape}"
                )
            if not np.can_cast(array.dtype, column.dtype, casting="same_kind"):
                raise ValueError(
                    f"{name} of dtype {array.dtype} cannot be stored as {column.dtype}"
                )
            if column.dtype.kind == "f" and (bad := first_unfit(array, column.dtype)) is not None:
                row = bad // max(1, int(np.prod(column.row_shape, dtype=np.int64)))
                raise ValueError(
                    f"{name} value {float(array.reshape(-1)[bad]):.6g} at row {row} is out of "
                    f"the range of {column.dtype}"
                )
            converted[name] = array
        lengths = sorted({a.shape[0] for a in converted.values()})
        if len(lengths) != 1:
            raise ValueError(f"columns of one append must have equal lengths, got {lengths}")
        n, done = lengths[0], 0
        while done < n:
            take = min(n - done, self.chunk_rows - self._fill)
            for name, array in converted.items():
                self._buffer[name][self._fill : self._fill + take] = array[done : done + take]
            self._fill += take
            done += take
            if self._fill == self.chunk_rows:
                self._seal_chunk()
        self.total_rows += n

    def _seal_chunk(self) -> None:
        """The open chunk is full: start compressing it and open a new one."""
        for name in self.columns:
            chunk = self._chunk_write(name, self._open_index, self._buffer[name], compress=True)
            self._full.append(chunk)
            self._buffer[name] = self._empty_chunk(name)
        self._fill = 0
        self._open_index += 1

    @property
    def pending_rows(self) -> int:
        """Rows appended since the last flush."""
        return self.total_rows - self.rows_written

    @property
    def row_bytes(self) -> int:
        """Bytes of one row, uncompressed (every column)."""
        return sum(_row_bytes(column) for column in self.columns.values())

    @property
    def chunk_bytes(self) -> int:
        """Bytes of one chunk of every column, uncompressed."""
        return sum(self._chunk_bytes.values())

    def flush_bytes(self, *, final: bool = False) -> int:
        """The most a :meth:`flush` with ``final`` adds to the file, bytes: every chunk it
        writes at its uncompressed size (compressed ones are smaller), as if none reused the
        space of an earlier version of it."""
        if self.pending_rows == 0 and not (final and self.close_bytes):
            return 0
        full = sum(self._chunk_bytes[write.column] for write in self._full)
        return full + (self.chunk_bytes if self._fill else 0)

    @property
    def close_bytes(self) -> int:
        """What the final flush adds once everything else is flushed, bytes: the open chunk
        rewritten compressed (0 when it is empty or the table is not compressed)."""
        return self.chunk_bytes if self.level is not None and self._fill else 0

    def _chunk_write(
        self, name: str, index: int, chunk: np.ndarray, *, compress: bool
    ) -> _ChunkWrite:
        offset = (index * self.chunk_rows, *(0 for _ in self.columns[name].row_shape))
        if self.level is None:
            return _ChunkWrite(name, offset, (chunk.tobytes(), 0))
        if not compress:
            return _ChunkWrite(name, offset, (chunk.tobytes(), self._masks[name]))
        if self._pool is None:
            return _ChunkWrite(name, offset, _encode_chunk(chunk, self.level, self._masks[name]))
        job = self._pool.submit(_encode_chunk, chunk, self.level, self._masks[name])
        return _ChunkWrite(name, offset, job)

    def flush(self, *, final: bool = False) -> None:
        """Write every appended row: resize, write chunks, flush columns, then ``rows``.

        With ``final`` the open chunk is written compressed (the table is complete).
        Does nothing when no row was appended since the last flush, unless
        ``final`` and the open chunk on disk is still uncompressed.
        """
        tail_raw = self.level is not None and self._fill > 0
        if self.pending_rows == 0 and not (final and tail_raw):
            return
        writes = self._full
        if self._fill:
            for buffer in self._buffer.values():
                buffer[self._fill :] = 0  # rows past the extent: zeros, not leftover memory
            writes += [
                self._chunk_write(n, self._open_index, self._buffer[n], compress=final)
                for n in self.columns
            ]
        for dataset in self._datasets.values():
            dataset.resize(self.total_rows, axis=0)
        for write in writes:
            encoded = write.encoded
            data, mask = encoded.result() if isinstance(encoded, Future) else encoded
            self._datasets[write.column].id.write_direct_chunk(write.offset, data, filter_mask=mask)
        for dataset in self._datasets.values():
            dataset.flush()
        self._rows_dataset[()] = self.total_rows
        self._rows_dataset.flush()
        self.rows_written = self.total_rows
        self._full = []


@dataclass
class _ChunkWrite:
    column: str
    offset: tuple[int, ...]
    encoded: tuple[bytes, int] | Future[tuple[bytes, int]]  # chunk bytes and filter mask
