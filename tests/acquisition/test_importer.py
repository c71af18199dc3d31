"""Import: replay files into one run file. Bad input to `torsionlab import` is one line naming
file and sensor, exit 2, no output left; recoverable defects are imported, counted and
reported by inspect; values that do not fit the sensor's dtype; the run's time origin; a
full disk (one line, nothing left); a killed import's leftover removed by the rerun, a
recording's kept."""

from __future__ import annotations

import datetime as dt
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from torsionlab.acquisition.acquire import acquire
from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.channels import SampledChannel
from torsionlab.acquisition.export import export_can_log
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.runfile.inspection import inspect_run
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.acquisition.runfile.writer import RunWriter, partial_path
from torsionlab.cli import main
from torsionlab.errors import SourceError

from support.bench import config
from support.cli import assert_one_line_error, run_cli, without_progress
from support.paths import DBC
from support.replay import acc_config, time_file

try:
    import resource
except ImportError:  # pragma: no cover - Windows
    resource = None  # type: ignore[assignment]


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def can_config(tmp_path: Path, database: Path | None = DBC) -> Path:
    line = f'database = "{database}"\n' if database else ""
    return write(tmp_path / "bench.toml", f'[[sensor]]\nname = "can0"\nkind = "can"\n{line}')


def csv_config(tmp_path: Path, **kinds: str) -> Path:
    text = ""
    for name, extra in kinds.items():
        text += f'[[sensor]]\nname = "{name}"\n{extra}\nreplay = {{ channel = "{name}" }}\n'
    return write(tmp_path / "bench.toml", text)


@pytest.fixture(scope="module")
def bus_log(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("log")
    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nduration = 5.0\nrealtime = false\nfiller_frames_per_s = 400\n'
        f'[[sensor]]\nname = "can0"\nkind = "can"\ndatabase = "{DBC}"\nlive = {{ source = "bench" }}\n'
    )
    path, _ = acquire(parse_bench_config(text, path=tmp / "b.toml"), tmp / "bus.h5")
    with open_run(path) as run:
        return export_can_log(run, "can0", tmp / "bus.blf")


def run_import(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["import", *args])
    out, err = capsys.readouterr()
    return code, out, err


def assert_refused(code: int, err: str, out_file: Path, *fragments: str) -> None:
    assert code == 2, err
    err = without_progress(err)  # the lines of the import's progress before the error
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    for fragment in fragments:
        assert fragment in err
    assert not out_file.exists() and not partial_path(out_file).exists()


@pytest.mark.parametrize("fraction", [0.5, 0.97])
def test_truncated_blf(capsys, tmp_path, bus_log, fraction):
    cut = tmp_path / "cut.blf"
    data = bus_log.read_bytes()
    cut.write_bytes(data[: int(len(data) * fraction)])
    out = tmp_path / "run.h5"
    code, _, err = run_import(
        capsys, str(cut), "--config", str(can_config(tmp_path)), "--out", str(out)
    )
    assert_refused(code, err, out, "cut.blf", "truncated BLF")


def test_truncated_asc(capsys, tmp_path, bus_log):
    text = asc_copy(bus_log, tmp_path).read_text()
    cut = write(tmp_path / "cut.asc", text[: len(text) // 2] + "\n   1.23 1 1")
    out = tmp_path / "run.h5"
    code, _, err = run_import(
        capsys, str(cut), "--config", str(can_config(tmp_path)), "--out", str(out)
    )
    assert_refused(code, err, out, "cut.asc", "truncated ASC")


def asc_copy(blf: Path, tmp_path: Path) -> Path:
    """An ASC copy of a BLF log."""
    import can

    path = tmp_path / "bus.asc"
    with can.Logger(path) as logger:
        for message in can.LogReader(blf):
            logger.on_message_received(message)
    return path


def test_corrupt_and_truncated_mdf(capsys, tmp_path, bus_log):
    garbage = tmp_path / "garbage.mf4"
    garbage.write_bytes(b"MDF     4.10" + bytes(range(256)) * 20)
    config = csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 1000.0')
    out = tmp_path / "run.h5"
    code, _, err = run_import(capsys, str(garbage), "--config", str(config), "--out", str(out))
    assert_refused(code, err, out, "garbage.mf4", "MDF")


def test_a_database_that_does_not_match_the_frames(capsys, tmp_path, bus_log):
    wrong = write(
        tmp_path / "wrong.dbc",
        DBC.read_text().replace("BENCH_SPEED: 8", "BENCH_SPEED: 12").replace("0|16@1+", "80|16@1+"),
    )
    out = tmp_path / "run.h5"
    code, _, err = run_import(
        capsys, str(bus_log), "--config", str(can_config(tmp_path, wrong)), "--out", str(out)
    )
    assert_refused(code, err, out, "wrong.dbc", "BENCH_SPEED", "failed to decode")


def test_unknown_ids_are_kept_and_counted(capsys, tmp_path, bus_log):
    out = tmp_path / "run.h5"
    code, _, err = run_import(
        capsys, str(bus_log), "--config", str(can_config(tmp_path)), "--out", str(out)
    )
    assert code == 0, err
    summary = inspect_run(out)
    bus = summary.channel("can0")
    assert bus.count == 500 + 2000 and bus.counters["unknown_frames"] == 2000
    assert any("unknown_frames=2000" in p for p in summary.all_problems)


def test_frames_out_of_order_are_imported_and_reported(capsys, tmp_path):
    log = write(
        tmp_path / "bus.log",
        "(1700000000.000000) can0 100#A00F000000000000\n"
        "(1700000000.020000) can0 100#A00F000000000000\n"
        "(1700000000.010000) can0 100#A00F000000000000\n"
        "(1700000000.010000) can0 7FF#01\n",
    )
    out = tmp_path / "run.h5"
    code, _, err = run_import(
        capsys, str(log), "--config", str(can_config(tmp_path)), "--out", str(out)
    )
    assert code == 0, err
    problems = inspect_run(out).all_problems
    assert any("go back in time" in p for p in problems) and any(
        "duplicated" in p for p in problems
    )


def test_csv_time_that_goes_back(capsys, tmp_path):
    data = write(tmp_path / "data.csv", "time,acc\n0.0,1\n0.001,2\n0.0005,3\n0.002,4\n")
    config = csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 1000.0')
    out = tmp_path / "run.h5"
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert_refused(code, err, out, "data.csv", "sensor 'acc'", "does not increase")


def test_nan_samples_are_imported_and_reported(capsys, tmp_path):
    rows = "\n".join(f"{i / 1000},{'nan' if i in (3, 7) else i}" for i in range(100))
    data = write(tmp_path / "data.csv", "time,acc\n" + rows + "\n")
    config = csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 1000.0')
    out = tmp_path / "run.h5"
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert code == 0, err
    assert "acc: 2 NaN or infinite samples" in inspect_run(out).all_problems


def test_a_channel_the_file_lacks(capsys, tmp_path):
    data = write(tmp_path / "data.csv", "time,acc\n0,1\n0.001,2\n")
    config = csv_config(tmp_path, gyro='kind = "analog"\nfs = 1000.0')
    out = tmp_path / "run.h5"
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert_refused(
        code, err, out, "data.csv", "channel 'gyro' of sensor 'gyro' is not in the file", "acc"
    )


def test_a_sample_rate_that_differs_from_the_configuration(capsys, tmp_path):
    data = write(tmp_path / "data.csv", "time,acc\n0,1\n0.002,2\n0.004,3\n")
    config = csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 1000.0')
    out = tmp_path / "run.h5"
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert_refused(code, err, out, "sampled at 500 Hz", "fs=1000 Hz")


def test_a_tacho_the_sample_rate_cannot_resolve(capsys, tmp_path):
    t = np.arange(2000) / 10000.0
    volts = 2.5 + 2.5 * np.sign(np.sin(2 * np.pi * 3000 * t + 0.1))
    data = write(
        tmp_path / "data.csv",
        "time,tacho\n" + "\n".join(f"{a:.6f},{b}" for a, b in zip(t, volts, strict=True)) + "\n",
    )
    config = csv_config(
        tmp_path,
        tacho='kind = "tacho"\nppr = 60\nfs = 10000.0\nthreshold_low = 1\nthreshold_high = 4',
    )
    out = tmp_path / "run.h5"
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert_refused(code, err, out, "tacho", "not resolved by fs=10000 Hz")


def test_unknown_sensor_kind_and_missing_files(capsys, tmp_path):
    out = tmp_path / "run.h5"
    data = write(tmp_path / "data.csv", "time,acc\n0,1\n0.001,2\n")
    bad = write(tmp_path / "bad.toml", '[[sensor]]\nname = "x"\nkind = "strain"\n')
    code, _, err = run_import(capsys, str(data), "--config", str(bad), "--out", str(out))
    assert_refused(code, err, out, "bad.toml", "sensor 'x'.kind", "unknown sensor kind 'strain'")
    config = csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 1000.0')
    code, _, err = run_import(
        capsys, str(tmp_path / "absent.csv"), "--config", str(config), "--out", str(out)
    )
    assert_refused(code, err, out, "absent.csv", "replay file not found")
    code, _, err = run_import(
        capsys, str(data), "--config", str(tmp_path / "absent.toml"), "--out", str(out)
    )
    assert_refused(code, err, out, "absent.toml", "not found")
    code, _, err = run_import(
        capsys, str(tmp_path / "bench.toml"), "--config", str(config), "--out", str(out)
    )
    assert_refused(code, err, out, "unknown replay format '.toml'")


def test_existing_output_is_not_overwritten(capsys, tmp_path):
    data = write(tmp_path / "data.csv", "time,acc\n0,1\n0.001,2\n")
    config = csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 1000.0')
    out = tmp_path / "run.h5"
    out.write_bytes(b"precious")
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert code == 2 and "output exists" in err and out.read_bytes() == b"precious"
    code, _, err = run_import(
        capsys, str(data), "--config", str(config), "--out", str(out), "--force"
    )
    assert code == 0, err


@pytest.mark.parametrize("keep", [2000, 1_000_000])
def test_truncated_mf4(capsys, tmp_path, shared_data, keep):
    source = shared_data / "mf4" / "canedge-j1939-idle.MF4"
    cut = tmp_path / "cut.MF4"
    cut.write_bytes(source.read_bytes()[:keep])
    out = tmp_path / "run.h5"
    config = can_config(tmp_path, shared_data / "mf4" / "CSS-Electronics-SAE-J1939-DEMO.dbc")
    code, stdout, err = run_import(capsys, str(cut), "--config", str(config), "--out", str(out))
    assert_refused(code, err, out, "cut.MF4")
    assert stdout == ""  # asammdf's own dumps are kept off the terminal


def test_nan_edges_are_counted_not_turned_into_ticks(tmp_path):
    csv = tmp_path / "edges.csv"
    csv.write_text(
        "time,enc\n"
        + "\n".join(f"{i * 0.001},{'nan' if i == 5 else i * 0.001}" for i in range(50))
        + "\n"
    )
    text = '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 10\ntimebase_hz = 1e6\nreplay = { channel = "enc" }\n'
    summary = import_files([csv], config(tmp_path, text), tmp_path / "run.h5")
    with open_run(summary.path) as run:
        edges = run.encoders["enc"].read()
        assert edges.size == 49 and edges.min() >= 0
        assert run.counters()["enc"]["rejected_edges"] == 1


def test_a_tacho_sampled_at_another_rate_is_refused(tmp_path):
    csv = tmp_path / "tacho.csv"
    csv.write_text("time,tacho\n" + "\n".join(f"{i / 1000},{i % 2 * 5}" for i in range(100)) + "\n")
    text = (
        '[[sensor]]\nname = "tacho"\nkind = "tacho"\nppr = 60\nfs = 51200.0\nthreshold_low = 1\n'
        'threshold_high = 4\nreplay = { channel = "tacho" }\n'
    )
    with pytest.raises(SourceError, match=r"sampled at 1000 Hz.*declares fs=51200 Hz"):
        import_files([csv], config(tmp_path, text), tmp_path / "run.h5")


def test_utc_origin_of_an_import(tmp_path):
    import can

    log = tmp_path / "bus.log"
    with can.Logger(log) as logger:
        logger.on_message_received(can.Message(timestamp=1714557600.25, arbitration_id=1, data=b""))
    summary = import_files(
        [log], config(tmp_path, '[[sensor]]\nname = "c"\nkind = "can"\n'), tmp_path / "r.h5"
    )
    expected = dt.datetime.fromtimestamp(1714557600.25, dt.UTC).isoformat(timespec="microseconds")
    assert summary.time_origin_utc == expected.replace("+00:00", "Z")
    assert inspect_run(summary.path).metadata.info.time_origin_utc == summary.time_origin_utc


# -- values that do not fit the sensor's dtype ------------------------------------------------


class TestDtype:
    def test_a_value_beyond_float32_is_one_line_naming_file_line_and_channel(
        self, capsys, tmp_path, recwarn
    ):
        t = np.arange(200) / 2000.0
        values = np.ones(200)
        values[101] = 1e308
        path = time_file(tmp_path / "huge.tsv", t, fmt=".6f", values=values)
        bench = tmp_path / "bench.toml"
        bench.write_text(
            '[[sensor]]\nname = "acc"\nkind = "accelerometer"\nfs = 2000\n'
            'replay = { channel = "acc" }\n'
        )
        out = tmp_path / "run.h5"
        code, _, err = run_cli(
            capsys, "import", str(path), "--config", str(bench), "--out", str(out)
        )
        assert_one_line_error(
            code,
            err,
            "value 1e+308 at line 103 (channel 'acc' of sensor 'acc')",
            "does not fit its dtype float32",
            'set dtype = "float64"',
            "huge.tsv",
        )
        assert not out.exists() and not [w for w in recwarn if "overflow" in str(w.message)]

    def test_float64_keeps_it(self, tmp_path, recwarn):
        values = np.ones(200)
        values[101] = 1e308
        path = time_file(tmp_path / "huge.tsv", np.arange(200) / 2000.0, fmt=".6f", values=values)
        bench = acc_config(tmp_path, 2000.0, 'dtype = "float64"\n')
        with open_run(import_files([path], bench, tmp_path / "run.h5").path) as run:
            np.testing.assert_array_equal(run.sampled["acc"].read().samples, values)
        assert not recwarn.list

    def test_an_integer_dtype_takes_whole_numbers_only(self, tmp_path):
        t = np.arange(100) / 1000.0
        path = time_file(tmp_path / "counts.csv", t, fmt=".3f", values=np.arange(100) - 50.0)
        bench = acc_config(tmp_path, 1000.0, 'dtype = "int16"\n')
        with open_run(import_files([path], bench, tmp_path / "run.h5").path) as run:
            stored = run.sampled["acc"].read().samples
        np.testing.assert_array_equal(stored, np.arange(100) - 50)
        half = time_file(tmp_path / "half.csv", t, fmt=".3f", values=np.arange(100) / 2)
        with pytest.raises(
            SourceError, match=r"value 0.5 at line 3 .* does not fit its dtype int16"
        ):
            import_files([half], bench, tmp_path / "run2.h5")


# -- a full disk, leftovers ------------------------------------------------------------------


def big_csv(tmp_path: Path, n: int = 100_000) -> tuple[Path, Path]:
    """A 10 kHz ``time,acc`` file of ``n`` samples and its configuration."""
    t = np.arange(n) / 10_000.0
    data = write(
        tmp_path / "data.csv",
        "time,acc\n" + "\n".join(f"{a:.4f},{b:.6f}" for a, b in zip(t, np.sin(t), strict=True)),
    )
    return data, csv_config(tmp_path, acc='kind = "accelerometer"\nfs = 10000.0')


# `torsionlab ARGS` in a process whose file size limit (ulimit -f) is LIMIT bytes.
LIMITED = (
    "import resource, sys\n"
    "from torsionlab.cli import main\n"
    "limit = int(sys.argv[1])\n"
    "resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))\n"
    "sys.exit(main(sys.argv[2:]))\n"
)


@pytest.mark.skipif(resource is None, reason="needs the POSIX file size limit")
@pytest.mark.parametrize("limit", [1000, 700_000])
def test_import_at_the_file_size_limit_is_one_line_and_leaves_nothing(tmp_path, limit):
    """Too small to create the run file, or to hold its data (0.4 MB): one line, no output,
    no leftover."""
    data, config = big_csv(tmp_path)
    out = tmp_path / "run.h5"
    args = ["import", str(data), "--config", str(config), "--out", str(out)]
    done = subprocess.run(
        [sys.executable, "-c", LIMITED, str(limit), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert_one_line_error(
        done.returncode, done.stderr, "disk full: ", "left (file size limit), ", f"({out})"
    )
    assert "too little for this import; no run file is written" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.toml", "data.csv"]


KILLED_IMPORT = """
import sys, time
from torsionlab.acquisition import importer
from torsionlab.acquisition.benchconfig import load_bench_config

blocks = importer._sensor_blocks


def first_then_wait(*args):
    for block in blocks(*args):
        yield block
        print("importing", flush=True)
        time.sleep(60)


importer._sensor_blocks = first_then_wait
importer.import_files([sys.argv[1]], load_bench_config(sys.argv[2]), sys.argv[3])
"""


def test_a_killed_import_does_not_block_its_rerun(tmp_path, capsys):
    """While the import runs, a second one is refused (naming the file it writes); once it
    is killed, its leftover is removed by the rerun, with a note on stderr."""
    data, config = big_csv(tmp_path, n=1000)
    out = tmp_path / "run.h5"
    child = subprocess.Popen(
        [sys.executable, "-c", KILLED_IMPORT, str(data), str(config), str(out)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "importing"
        code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
        assert_one_line_error(code, err, "another process is writing this output", f"({out})")
        code, _, err = run_import(
            capsys, str(data), "--config", str(config), "--out", str(out), "--force"
        )
        assert_one_line_error(code, err, "another process is writing this output", f"({out})")
    finally:
        child.kill()
        child.wait(timeout=30)
    assert partial_path(out).exists() and not out.exists()
    code, stdout, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert code == 0, err
    note = f"note: removed {partial_path(out)}, left by an import that did not finish\n"
    assert without_progress(err) == note
    assert "acc: 1000 from data.csv" in stdout
    assert not partial_path(out).exists()
    with open_run(out) as run:
        assert run.sampled["acc"].n_samples == 1000


def test_a_recordings_leftover_in_the_way_is_kept_and_named(tmp_path, capsys):
    data, config = big_csv(tmp_path, n=100)
    out = tmp_path / "run.h5"
    RunWriter(out, [SampledChannel(name="acc", fs=10.0, unit="V")]).close(publish=False)
    code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
    assert_one_line_error(
        code, err, "an unfinished recording is in the way", f"({partial_path(out)})"
    )
    assert partial_path(out).exists() and not out.exists()


def test_an_import_marks_its_file_and_a_refused_tacho_leaves_no_leftover(tmp_path, capsys):
    """A tacho refused for its pulse rate leaves no file, so the corrected import needs no
    --force; the run file says it was made by an import."""
    t = np.arange(2000) / 10000.0
    fast = 2.5 + 2.5 * np.sign(np.sin(2 * np.pi * 3000 * t + 0.1))  # 3.3 samples a pulse
    slow = 2.5 + 2.5 * np.sign(np.sin(2 * np.pi * 300 * t + 0.1))
    config = csv_config(
        tmp_path,
        tacho='kind = "tacho"\nppr = 60\nfs = 10000.0\nthreshold_low = 1\nthreshold_high = 4',
    )
    out = tmp_path / "run.h5"
    for volts, expected in ((fast, 2), (slow, 0)):
        data = write(
            tmp_path / "data.csv",
            "time,tacho\n" + "\n".join(f"{a:.6f},{b}" for a, b in zip(t, volts, strict=True)),
        )
        code, _, err = run_import(capsys, str(data), "--config", str(config), "--out", str(out))
        assert code == expected, err
        assert not partial_path(out).exists()
    with h5py.File(out, "r") as f:
        assert f.attrs["origin"] == "import"
