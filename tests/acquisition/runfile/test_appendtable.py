"""Growing tables written in whole chunks: incompressible chunks stored raw with their filter
mask, open chunks rewritten compressed read back identically."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.runfile.appendtable import AppendTable, Column, _encode_chunk


def test_incompressible_chunks_are_stored_raw_with_their_mask():
    chunk = np.random.default_rng(0).standard_normal(64)
    data, mask = _encode_chunk(chunk, 1, skip_mask=3)
    assert (data, mask) == (chunk.tobytes(), 3)
    smooth = np.zeros(64)
    data, mask = _encode_chunk(smooth, 1, skip_mask=3)
    assert mask == 0 and len(data) < smooth.nbytes


@pytest.mark.parametrize("level", [1, 9, None])
def test_rewritten_chunks_read_back_for_any_data(tmp_path, level):
    """Open chunks written raw, then rewritten compressed (or raw), read back identically."""
    rng = np.random.default_rng(42)
    path = tmp_path / "t.h5"
    written = {}
    with h5py.File(path, "w", libver="latest") as f:
        tables = {}
        for k in range(60):
            columns = {"x": Column(np.dtype("f8"), "1"), "b": Column(np.dtype("u1"), "1", (5,))}
            tables[k] = AppendTable(
                f.create_group(str(k)), columns, rate_hint=1.0, compression_level=level
            )
            written[k] = ([], [])
        f.swmr_mode = True
        for _ in range(4):
            for k, table in tables.items():
                n = int(rng.integers(1, 50))
                x = rng.standard_normal(n) if k % 2 else np.round(rng.standard_normal(n), 1)
                b = rng.integers(0, 256, (n, 5), dtype=np.uint8)
                table.append({"x": x, "b": b})
                written[k][0].append(x)
                written[k][1].append(b)
                table.flush()
        for table in tables.values():
            table.flush(final=True)
    with h5py.File(path, "r") as f:
        for k, (xs, bs) in written.items():
            np.testing.assert_array_equal(f[str(k)]["x"][:], np.concatenate(xs))
            np.testing.assert_array_equal(f[str(k)]["b"][:], np.concatenate(bs))
