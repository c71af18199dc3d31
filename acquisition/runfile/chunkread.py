"""Fast reads of the chunked 1-D columns of a run file.

h5py holds one lock for every call into HDF5, so threads reading compressed
datasets wait for each other while one of them inflates. :func:`read_rows`
fetches the stored chunks as they are (``read_direct_chunk``, brief under the
lock) and undoes the filters itself: deflate with ISA-L (which releases the
GIL) and the byte shuffle with a few shifts per byte plane. The result is the
same as ``dataset[start:stop]``, about twice as fast in one thread and in
parallel across threads.

Datasets with other filters, more than one dimension, a byte order other than
the machine's, or chunks not yet allocated are read through h5py.

Examples
--------
>>> import h5py, numpy as np, tempfile, os
>>> path = os.path.join(tempfile.mkdtemp(), "x.h5")
>>> with h5py.File(path, "w") as f:
...     _ = f.create_dataset("x", data=np.arange(100_000, dtype="<f4"), chunks=(4096,),
...                          shuffle=True, compression="gzip")
>>> with h5py.File(path) as f:
...     bool(np.array_equal(read_rows(f["x"], 5000, 90_000), f["x"][5000:90_000]))
True
"""

from __future__ import annotations

import sys
import zlib
from collections.abc import Callable

import h5py
import numpy as np

__all__ = ["read_rows"]

_inflate: Callable[[bytes], bytes]
try:
    from isal import isal_zlib

    _inflate = isal_zlib.decompress
except ImportError:  # pragma: no cover - isal is a dependency; stay correct without it
    _inflate = zlib.decompress

_SHUFFLE, _DEFLATE = h5py.h5z.FILTER_SHUFFLE, h5py.h5z.FILTER_DEFLATE
_UNSIGNED = {1: np.uint8, 2: np.uint16, 4: np.uint32, 8: np.uint64}


def _pipeline(dataset: h5py.Dataset) -> list[int] | None:
    """Filter codes of a dataset if :func:`read_rows` can undo them all, else None."""
    if dataset.ndim != 1 or dataset.chunks is None or dataset.dtype.itemsize not in _UNSIGNED:
        return None
    order = dataset.dtype.byteorder
    if order not in ("=", "|") and order != {"little": "<", "big": ">"}[sys.byteorder]:
        return None
    plist = dataset.id.get_create_plist()
    codes = [plist.get_filter(i)[0] for i in range(plist.get_nfilters())]
    return codes if set(codes) <= {_SHUFFLE, _DEFLATE} else None


def _unshuffle(data: np.ndarray, itemsize: int) -> np.ndarray:
    """Interleave the byte planes of a shuffled buffer (little-endian machine order);
    bytes beyond whole items stay as they are, as HDF5's shuffle filter leaves them."""
    whole = data.size // itemsize
    planes = data[: whole * itemsize].reshape(itemsize, whole)
    kind = _UNSIGNED[itemsize]
    out = planes[0].astype(kind)
    for j in range(1, itemsize):
        out |= planes[j].astype(kind) << kind(8 * j)
    if whole * itemsize == data.size:
        return out.view(np.uint8)
    return np.concatenate([out.view(np.uint8), data[whole * itemsize :]])


def _decode(data: bytes, mask: int, codes: list[int], dtype: np.dtype) -> np.ndarray:
    """The values of one stored chunk: filters undone in reverse order, skipped ones
    (set bits of ``mask``) left out."""
    buffer = np.frombuffer(data, dtype=np.uint8)
    for index in reversed(range(len(codes))):
        if mask & (1 << index):
            continue
        if codes[index] == _DEFLATE:
            buffer = np.frombuffer(_inflate(buffer.tobytes()), dtype=np.uint8)
        elif dtype.itemsize > 1:
            buffer = _unshuffle(buffer, dtype.itemsize)
    return buffer.view(dtype)


def read_rows(dataset: h5py.Dataset, start: int, stop: int) -> np.ndarray:
    """Rows ``[start, stop)`` of a 1-D dataset, as ``dataset[start:stop]`` gives them."""
    stop = min(stop, dataset.shape[0])
    codes = _pipeline(dataset)
    if codes is None or stop <= start:
        return dataset[start:stop]
    rows = dataset.chunks[0]
    out = np.empty(stop - start, dtype=dataset.dtype)
    for first in range(start // rows * rows, stop, rows):
        lo, hi = max(start, first), min(stop, first + rows)
        try:
            mask, data = dataset.id.read_direct_chunk((first,))
        except (KeyError, RuntimeError, OSError):  # not allocated (or not yet, under SWMR)
            out[lo - start : hi - start] = dataset[lo:hi]
            continue
        values = _decode(data, mask, codes, dataset.dtype)
        out[lo - start : hi - start] = values[lo - first : hi - first]
    return out
