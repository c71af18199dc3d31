"""`torsionlab import --list` and `--starter-config`: several files at once, CAN logs, the
atomic and never-overwriting write, and the option errors."""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.io.wavfile
from typer.testing import CliRunner

from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.cli import app

from support.cli import assert_one_line_error, run_cli


@pytest.fixture
def three_files(tmp_path):
    """A headerless two-column export, an edge list and a stereo WAV, all at 1 kHz."""
    first = tmp_path / "a.txt"
    first.write_text("".join(f"{k}\t{-k}\n" for k in range(100)))
    second = tmp_path / "b.txt"  # the same column names (none): told apart by the file
    second.write_text("".join(f"{k * 2}\t{k * 3}\n" for k in range(100)))
    edges = tmp_path / "edges.csv"
    edges.write_text("t_edge_s\n" + "".join(f"{0.01 * k + 0.001}\n" for k in range(1, 60)))
    wav = tmp_path / "w.wav"
    scipy.io.wavfile.write(wav, 1000, np.zeros((100, 2), np.int16))
    return first, second, edges, wav


def test_several_files_get_unique_names_and_their_file(starter_round_trip, three_files):
    first, second, edges, wav = three_files
    config, run_path = starter_round_trip(first, second, edges, wav, fs=1000.0)
    assert [(s["name"], s["kind"], s["replay"].get("file")) for s in config["sensor"]] == [
        ("a_col1", "analog", "a.txt"),
        ("a_col2", "analog", "a.txt"),
        ("b_col1", "analog", "b.txt"),
        ("b_col2", "analog", "b.txt"),
        ("t_edge_s", "encoder", "edges.csv"),
        ("w_col1", "analog", "w.wav"),
        ("w_col2", "analog", "w.wav"),
    ]
    with open_run(run_path) as run:
        np.testing.assert_array_equal(run.sampled["b_col2"].read().samples, np.arange(100) * 3)
        assert run.encoders["t_edge_s"].read().size == 59


def test_list_needs_no_configuration(three_files):
    result = CliRunner().invoke(app, ["import", *map(str, three_files), "--list"])
    assert result.exit_code == 0, result.output
    for name in ("a.txt", "b.txt", "edges.csv", "w.wav", "edge times", "no header"):
        assert name in result.output


def test_a_can_log_becomes_a_can_sensor(starter_round_trip, tmp_path):
    import can

    log = tmp_path / "bus.log"
    with can.Logger(log) as logger:
        for i in range(10):
            message = can.Message(
                timestamp=1.7e9 + i * 0.01, arbitration_id=0x100 + i, data=b"\x01"
            )
            logger.on_message_received(message)
    config, run_path = starter_round_trip(log)
    (sensor,) = config["sensor"]
    assert (sensor["name"], sensor["kind"]) == ("can_bus", "can")
    with open_run(run_path) as run:
        np.testing.assert_array_equal(
            run.can["can_bus"].frames()["arbitration_id"], 0x100 + np.arange(10)
        )


def test_the_starter_config_is_never_overwritten_without_force(capsys, tmp_path, three_files):
    out = tmp_path / "bench.toml"
    out.write_text("precious")
    args = ["import", str(three_files[3]), "--starter-config", str(out)]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "output exists; use --force", "bench.toml")
    assert out.read_text() == "precious"
    code, stdout, err = run_cli(capsys, *args, "--force")
    assert code == 0, err
    assert "[[sensor]]" in out.read_text() and "check the lines marked CHECK" in stdout
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".bench.toml")] == []


def test_a_failed_starter_config_leaves_nothing(capsys, tmp_path, three_files):
    out = tmp_path / "bench.toml"
    code, _, err = run_cli(capsys, "import", str(three_files[0]), "--starter-config", str(out))
    assert_one_line_error(code, err, "has no sample rate in the file", "--fs")
    assert list(tmp_path.glob("*bench.toml*")) == []


@pytest.mark.parametrize(
    ("extra", "fragments"),
    [
        ([], ("--config is required to import (or --list, --starter-config)",)),
        (["--config", "x.toml"], ("--out is required",)),
        (["--list", "--out", "r.h5"], ("only read the files",)),
        (["--list", "--fs", "-5"], ("must be a positive sample rate in Hz, got -5.0", "--fs")),
    ],
)
def test_option_errors_are_one_line(capsys, three_files, extra, fragments):
    code, _, err = run_cli(capsys, "import", str(three_files[3]), *extra)
    assert_one_line_error(code, err, *fragments)


def test_list_of_mdf_and_tdms_files(tmp_path):
    from asammdf import MDF, Signal
    from nptdms import ChannelObject, TdmsWriter

    t = np.arange(500) / 1000.0
    mdf = MDF(version="4.10")
    mdf.append([Signal(np.sin(t), t, name="acc", unit="m/s^2")])
    mdf.save(tmp_path / "rig.mf4", overwrite=True)
    mdf.close()
    with TdmsWriter(tmp_path / "rig.tdms") as writer:
        channel = ChannelObject(
            "g", "volt", np.zeros(300), properties={"wf_increment": 1 / 2048, "unit_string": "V"}
        )
        writer.write_segment([channel])
    result = CliRunner().invoke(
        app, ["import", str(tmp_path / "rig.mf4"), str(tmp_path / "rig.tdms"), "--list"]
    )
    assert result.exit_code == 0, result.output
    rows = result.output.splitlines()
    assert any("acc" in r and "1000" in r and "m/s^2" in r and "500" in r for r in rows)
    assert any('"g/volt"' in r and "2048" in r and " V " in r and "300" in r for r in rows)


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


def test_an_output_that_cannot_be_written_is_named(capsys, tmp_path, three_files):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where a folder should be")
    out = blocker / "bench.toml"
    args = ["import", str(three_files[3]), "--starter-config", str(out)]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(
        code, err, f"error: cannot write the output: {blocker} is a file, not a folder ({out})"
    )
    assert "Error" not in err.replace("error:", "")  # no exception class
    assert blocker.read_text() == "a file where a folder should be"


def test_an_output_in_a_read_only_file_system(capsys, three_files):
    if not os.path.isdir("/proc/self"):
        pytest.skip("needs /proc (Linux)")
    args = ["import", str(three_files[3]), "--starter-config", "/proc/x.toml"]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "error: cannot write the output: ", "(/proc/x.toml)")


def test_the_starter_config_ends_with_a_newline(starter_round_trip, three_files):
    starter_round_trip(three_files[3])
    text = (three_files[3].parent / "starter.toml").read_text()
    assert text.endswith("}\n") and not text.endswith("\n\n")
