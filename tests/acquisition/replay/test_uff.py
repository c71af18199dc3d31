"""UFF dataset 58: a record bound by its column (the shared UFF58 sample); a file cut inside
a dataset is refused naming its line, a record shorter than its header is noted."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.cli import app
from torsionlab.errors import SourceError

from support.bench import config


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


def _uff58(name: str, values, *, declared: int | None = None, rate: float = 1000.0) -> str:
    """One ASCII dataset 58 (an evenly spaced time record), as the sample file writes it;
    ``declared``: the count its header gives (the values' by default)."""
    n = len(values) if declared is None else declared
    header = [
        "    -1",
        "    58",
        name,
        "NONE",
        "NONE",
        "NONE",
        "NONE",
        f"    1         0    0         0 {name:<10}         0   1 NONE               0   0",
        f"{2:10d}{n:10d}{1:10d}{0.0:13.5E}{1 / rate:13.5E}{0.0:13.5E}",
        "        17    0    0    0 time                 s                   ",
        "        21    0    0    0 Pressure             Pa                  ",
        "         0    0    0    0 NONE                 NONE                ",
        "         0    0    0    0 NONE                 NONE                ",
    ]
    data = ["".join(f"{v:13.5E}" for v in values[k : k + 6]) for k in range(0, len(values), 6)]
    return "\n".join([*header, *data, "    -1"]) + "\n"


MIC = (
    '[[sensor]]\nname = "mic"\nkind = "analog"\nunit = "Pa"\nfs = 1000.0\n'
    "replay = {{ column = {column} }}\n"
)


def test_two_whole_records(tmp_path):
    path = tmp_path / "two.uff"
    path.write_text(_uff58("Mic 01", np.arange(600.0)) + _uff58("Mic 02", np.ones(300)))
    summary = import_files([path], config(tmp_path, MIC.format(column=2)), tmp_path / "r.h5")
    assert summary.counts["mic"] == 300 and summary.notes == []


@pytest.mark.parametrize(
    ("cut", "line"),
    [
        (lambda a, b: a + b[: len(b) // 2], 115),  # inside the second record's data
        (lambda a, b: a + b[:120], 115),  # inside its header
        (lambda a, b: a[: len(a) // 3], 1),  # inside the first
    ],
)
def test_a_file_cut_inside_a_dataset_is_refused(tmp_path, cut, line):
    """pyuff would leave the unclosed dataset out without a word (the sensor's column then
    'out of range')."""
    path = tmp_path / "cut.uff"
    path.write_text(cut(_uff58("Mic 01", np.arange(600.0)), _uff58("Mic 02", np.ones(600))))
    with pytest.raises(SourceError) as info:
        import_files([path], config(tmp_path, MIC.format(column=1)), tmp_path / "r.h5")
    assert str(info.value) == (
        f"truncated UFF file: the dataset opened at line {line} has no closing '    -1' line "
        f"({path})"
    )


def test_a_stray_delimiter_at_the_end_is_no_dataset(tmp_path):
    path = tmp_path / "stray.uff"
    path.write_text(_uff58("Mic 01", np.arange(60.0)) + "    -1\n\n")
    summary = import_files([path], config(tmp_path, MIC.format(column=1)), tmp_path / "r.h5")
    assert summary.counts["mic"] == 60


def test_a_record_shorter_than_its_header_is_read_and_noted(tmp_path):
    path = tmp_path / "short.uff"
    path.write_text(_uff58("Mic 01", np.arange(600.0), declared=1000))
    summary = import_files([path], config(tmp_path, MIC.format(column=1)), tmp_path / "r.h5")
    assert summary.counts["mic"] == 600
    assert summary.notes == [
        f"record 1 ('Mic 01') declares 1000 values, the file holds 600: read as far as it goes "
        f"({path})"
    ]
