"""`torsionlab import --list` and `--starter-config`: what each file holds, the kind, name,
binding and rate each channel gets, several files at once, CAN logs; the starter
configuration imports unchanged."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io
import scipy.io.wavfile
from typer.testing import CliRunner

from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.cli import app

from support.cli import assert_one_line_error, run_cli
from support.replay import DEWESOFT_LIKE, EDGES, FS, MATRIX, PCM16, write, write_mat73, write_pcm24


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


def test_the_starter_config_ends_with_a_newline(starter_round_trip, three_files):
    starter_round_trip(three_files[3])
    text = (three_files[3].parent / "starter.toml").read_text()
    assert text.endswith("}\n") and not text.endswith("\n\n")


# -- delimited text ----------------------------------------------------------------------------


def kinds(config: dict) -> dict[str, str]:
    return {s["name"]: s["kind"] for s in config["sensor"]}


class TestStarterConfig:
    def test_headerless_with_the_rate_given(self, starter_round_trip, headerless_runup):
        path, vibration, tacho = headerless_runup
        config, run_path = starter_round_trip(path, fs=FS)
        assert kinds(config) == {"runup_col1": "analog", "runup_col2": "analog"}
        assert [s["replay"] for s in config["sensor"]] == [
            {"column": 1, "file": "runup.txt"},
            {"column": 2, "file": "runup.txt"},
        ]
        with open_run(run_path) as run:
            assert run.sampled["runup_col2"].read().fs == FS
            np.testing.assert_allclose(run.sampled["runup_col2"].read().samples, tacho, rtol=1e-6)
            np.testing.assert_allclose(
                run.sampled["runup_col1"].read().samples, vibration, rtol=1e-6
            )

    def test_headerless_without_a_rate_asks_for_fs(self, capsys, tmp_path, headerless_runup):
        out = tmp_path / "bench.toml"
        code, _, err = run_cli(
            capsys, "import", str(headerless_runup[0]), "--starter-config", str(out)
        )
        assert_one_line_error(code, err, "column 1 has no sample rate", "--fs HZ", "runup.txt")
        assert not out.exists()

    def test_units_make_kinds_and_the_rate_comes_from_the_time_column(
        self, starter_round_trip, tmp_path
    ):
        path = write(tmp_path / "dewe.txt", DEWESOFT_LIKE)
        config, run_path = starter_round_trip(path)
        assert kinds(config) == {"AI_1": "analog", "Acc_X": "accelerometer"}
        volts, acc = config["sensor"]
        assert (volts["quantity"], volts["unit"], volts["fs"]) == ("voltage", "V", 1000.0)
        assert (acc["unit"], acc["replay"]["channel"]) == ("m/s^2", "Acc X")
        with open_run(run_path) as run:
            np.testing.assert_array_equal(
                run.sampled["Acc_X"].read().samples, [-1.5, -1.25, -1.0, -0.75]
            )
            assert run.sampled["AI_1"].spec.unit == "V"

    def test_an_edge_list_becomes_an_encoder(self, starter_round_trip, tmp_path):
        path = write(
            tmp_path / "counter.csv",
            "\n".join(repr(float(e)) for e in EDGES) + "\n",
            newline="\r\n",
        )
        config, run_path = starter_round_trip(path)
        (sensor,) = config["sensor"]
        assert (sensor["kind"], sensor["ppr"], sensor["replay"]) == (
            "encoder",
            1,
            {"column": 1, "file": "counter.csv"},
        )
        with open_run(run_path) as run:
            np.testing.assert_array_equal(run.encoders["counter_col1"].read(), EDGES)

    def test_a_channel_named_tacho_becomes_a_tacho_with_levels(self, starter_round_trip, tmp_path):
        t = np.arange(4000) / 2000.0
        tacho = 2.5 + 2.5 * np.sin(2 * np.pi * 25 * t)  # 0 ... 5 V, 25 rev/s
        rows = "\n".join(f"{a:.4f},{b:.6f},0" for a, b in zip(t, tacho, strict=True))
        path = write(tmp_path / "bench.csv", "time,Tacho [V],acc [g]\n" + rows + "\n")
        config, run_path = starter_round_trip(path)
        assert kinds(config) == {"Tacho_V": "tacho", "acc_g": "accelerometer"}
        sensor = config["sensor"][0]
        assert sensor["ppr"] == 1 and sensor["fs"] == 2000.0
        assert sensor["threshold_low"] == sensor["threshold_high"] == "auto"
        text = (tmp_path / "starter.toml").read_text()
        assert "30 % / 70 % of its range: 1.5 / 3.5" in text  # of 0 ... 5 V
        with open_run(run_path) as run:
            edges = run.encoders["Tacho_V"].read()
        # the pulse train crosses its middle (2.5 V) upwards at k / 25 s
        np.testing.assert_allclose(edges, np.arange(1, 50)[: edges.size] / 25.0, atol=1e-5)
        assert edges.size >= 48

    def test_list_shows_names_columns_rates_units_lengths(self, capsys, tmp_path):
        path = write(tmp_path / "dewe.txt", DEWESOFT_LIKE)
        code, out, err = run_cli(capsys, "import", str(path), "--list")
        assert code == 0, err
        assert "header + unit row; time column 'Time'" in out
        rows = [line for line in out.splitlines() if "Acc X" in line or "AI 1" in line]
        assert len(rows) == 2
        assert all("1000" in r and "4" in r and "samples" in r for r in rows)
        assert 'channel = "Acc X"' in rows[1] and "m/s^2" in rows[1]


# -- kinds guessed from names -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("Drehzahl", "tacho"),
        ("n_motor", "tacho"),
        ("rpm_pulse", "tacho"),
        ("keyphasor", "tacho"),
        ("Tacho", "tacho"),
        ("Impuls", "tacho"),
        ("Drehzahl [rpm]", "analog"),  # a speed signal, not pulses
        ("acc", "analog"),
    ],
)
def test_names_that_say_pulses_or_speed_make_a_tacho(starter_round_trip, tmp_path, name, kind):
    t = np.arange(2000) / 1000.0
    pulses = np.where((t * 20) % 1 < 0.3, 5.0, 0.0)
    rows = "".join(f"{a:.3f},{b:.1f}\n" for a, b in zip(t, pulses, strict=True))
    path = write(tmp_path / "speed.csv", f"time,{name}\n" + rows)
    config, _ = starter_round_trip(path)
    assert [s["kind"] for s in config["sensor"]] == [kind]


def test_a_speed_named_signal_without_pulses_stays_analog(starter_round_trip, tmp_path):
    t = np.arange(2000) / 1000.0
    rows = "".join(f"{a:.3f},{1000 + 500 * a:.1f}\n" for a in t)
    path = write(tmp_path / "speed.csv", "time,speed\n" + rows)
    config, _ = starter_round_trip(path)
    assert [s["kind"] for s in config["sensor"]] == ["analog"]
    assert (tmp_path / "starter.toml").read_text().endswith("}\n")


# -- MAT and WAV files -------------------------------------------------------------------------


@pytest.mark.parametrize("version", ["5", "7.3"])
def test_starter_config_of_a_mat_file_imports_unchanged(starter_round_trip, tmp_path, version):
    path = tmp_path / f"rig{version.replace('.', '')}.mat"
    variables = {"data": MATRIX, "fs": 500.0}
    if version == "5":
        scipy.io.savemat(path, {**variables, "rec": {"speed": np.arange(8.0), "fs": 20.0}})
    else:
        write_mat73(path, variables, structs={"rec": {"speed": np.arange(8.0), "fs": 20.0}})
    config, run_path = starter_round_trip(path)
    sensors = {s["name"]: s for s in config["sensor"]}
    assert set(sensors) == {"data_col1", "data_col2", "data_col3", "rec.speed"}
    assert sensors["data_col2"]["replay"] == {"channel": "data", "column": 2, "file": path.name}
    assert sensors["rec.speed"]["fs"] == 20.0 and sensors["data_col1"]["fs"] == 500.0
    with open_run(run_path) as run:
        for k in (1, 2, 3):
            np.testing.assert_allclose(
                run.sampled[f"data_col{k}"].read().samples, MATRIX[:, k - 1], rtol=1e-6
            )
        np.testing.assert_array_equal(run.sampled["rec.speed"].read().samples, np.arange(8.0))


@pytest.mark.parametrize("bits", [16, 24])
def test_starter_config_of_a_wav_file_imports_unchanged(starter_round_trip, tmp_path, bits):
    path = tmp_path / "handheld.wav"
    if bits == 16:
        scipy.io.wavfile.write(path, 48000, PCM16)
        expected = PCM16 / 2.0**15
    else:
        write_pcm24(path, PCM16.astype(np.int32) << 8, 48000)
        expected = (PCM16.astype(np.int32) << 8) / 2.0**23
    config, run_path = starter_round_trip(path)
    assert [(s["name"], s["kind"], s["unit"], s["fs"]) for s in config["sensor"]] == [
        ("handheld_col1", "analog", "FS", 48000.0),
        ("handheld_col2", "analog", "FS", 48000.0),
    ]
    with open_run(run_path) as run:
        for k in (1, 2):
            np.testing.assert_allclose(
                run.sampled[f"handheld_col{k}"].read().samples, expected[:, k - 1], rtol=1e-6
            )


def test_list_of_a_mat_and_a_wav_file(capsys, tmp_path):
    mat = tmp_path / "rig.mat"
    scipy.io.savemat(mat, {"data": MATRIX, "Fs": 500.0, "vib": np.arange(3000.0)})
    wav = tmp_path / "mic.wav"
    scipy.io.wavfile.write(wav, 48000, PCM16)
    code, out, err = run_cli(capsys, "import", str(mat), str(wav), "--list")
    assert code == 0, err
    assert "MATLAB v5 MAT file (4 channels in 2 variables; rate from Fs)" in out
    assert "WAV (2 channels, 48000 Hz, 16-bit PCM)" in out
    lines = out.splitlines()
    assert any(
        "data column 3" in x and 'channel = "data", column = 3' in x and "3000" in x for x in lines
    )
    assert sum("column = " in x and "48000" in x and "FS" in x for x in lines) == 2
