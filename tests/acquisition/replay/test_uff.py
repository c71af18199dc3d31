"""UFF dataset 58: a record bound by its column (the shared UFF58 sample)."""

from __future__ import annotations

from typer.testing import CliRunner

from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.cli import app


def test_a_uff_record_by_its_column(tmp_path, shared_data):
    record = shared_data / "uff" / "Sample_UFF58_ascii.uff"
    result = CliRunner().invoke(app, ["import", str(record), "--list"])
    assert result.exit_code == 0, result.output
    assert 'channel = "Mic 01.0Scalar"' in result.output  # named alone; the column binds too
    assert "65536" in result.output and "79292" in result.output and "Pa" in result.output
    config = tmp_path / "bench.toml"
    config.write_text(
        '[[sensor]]\nname = "mic"\nkind = "analog"\nquantity = "sound_pressure"\nunit = "Pa"\n'
        "fs = 65536.0\nreplay = { column = 1 }\n"
    )
    out = tmp_path / "r.h5"
    result = CliRunner().invoke(
        app, ["import", str(record), "--config", str(config), "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    with open_run(out) as run:
        assert run.sampled["mic"].read().samples.size == 79292
