"""read_rows gives exactly what h5py's slicing gives, for every filter combination
and for chunks stored raw with their filters skipped (the writer's open chunk)."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.runfile.appendtable import deflate
from torsionlab.acquisition.runfile.chunkread import read_rows


@pytest.mark.parametrize("dtype", ["<f4", "<f8", "<i8", "<i2", "u1"])
@pytest.mark.parametrize(
    "filters",
    [
        {},
        {"shuffle": True},
        {"compression": "gzip"},
        {"shuffle": True, "compression": "gzip"},
        {"compression": "lzf"},  # not handled: read through h5py
    ],
)
def test_read_rows_matches_h5py(tmp_path, dtype, filters):
    rng = np.random.default_rng(1)
    data = (rng.normal(size=10_000) * 1000).astype(dtype)
    with h5py.File(tmp_path / "x.h5", "w") as f:
        f.create_dataset("x", data=data, chunks=(512,), **filters)
    with h5py.File(tmp_path / "x.h5") as f:
        ds = f["x"]
        for start, stop in [(0, 10_000), (1, 513), (511, 512), (700, 9_999), (9_000, 20_000)]:
            got = read_rows(ds, start, stop)
            assert got.dtype == ds.dtype
            np.testing.assert_array_equal(got, ds[start:stop])
        assert read_rows(ds, 5, 5).size == 0


def test_chunks_stored_raw_with_filters_skipped(tmp_path):
    """The writer stores its open chunk raw with a filter mask; full chunks shuffled and deflated."""
    values = np.arange(3 * 256, dtype="<f4") * 0.5
    with h5py.File(tmp_path / "x.h5", "w") as f:
        ds = f.create_dataset(
            "x", shape=(values.size,), dtype="<f4", chunks=(256,), shuffle=True, compression="gzip"
        )
        for k in range(3):
            chunk = values[256 * k : 256 * (k + 1)]
            if k == 1:
                ds.id.write_direct_chunk((256 * k,), chunk.tobytes(), filter_mask=0b11)
            else:
                planes = chunk.view(np.uint8).reshape(-1, 4).T.copy()
                ds.id.write_direct_chunk((256 * k,), deflate(planes.tobytes(), 1), filter_mask=0)
    with h5py.File(tmp_path / "x.h5") as f:
        np.testing.assert_array_equal(read_rows(f["x"], 0, values.size), values)
        np.testing.assert_array_equal(read_rows(f["x"], 100, 700), f["x"][100:700])


def test_unallocated_chunks_read_as_fill(tmp_path):
    with h5py.File(tmp_path / "x.h5", "w") as f:
        ds = f.create_dataset("x", shape=(2048,), dtype="<f8", chunks=(256,), compression="gzip")
        ds[0:256] = 1.0
    with h5py.File(tmp_path / "x.h5") as f:
        got = read_rows(f["x"], 0, 2048)
        np.testing.assert_array_equal(got, f["x"][:])
        assert got[:256].tolist() == [1.0] * 256 and not got[256:].any()


def test_filters_undone_in_their_own_order(tmp_path):
    """A legal pipeline deflate-then-shuffle (written by hand) reads back too."""
    values = np.arange(512, dtype="<i4") * 7
    with h5py.File(tmp_path / "x.h5", "w") as f:
        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_chunk((256,))
        dcpl.set_deflate(4)
        dcpl.set_shuffle()
        space = h5py.h5s.create_simple((512,))
        h5py.h5d.create(f.id, b"x", h5py.h5t.STD_I32LE, space, dcpl=dcpl)
        f["x"][:] = values
    with h5py.File(tmp_path / "x.h5") as f:
        np.testing.assert_array_equal(read_rows(f["x"], 0, 512), values)
