"""Blocks between a source and the sinks: a tacho with automatic levels in a bench
configuration, imported, streamed and recorded live."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.acquisition.benchconfig import parse_bench_config
from torsionlab.acquisition.blocks import EdgeBlock, EventBlock, SampledBlock
from torsionlab.acquisition.importer import import_files
from torsionlab.acquisition.pipeline import SensorPipeline
from torsionlab.acquisition.runfile.reader import open_run
from torsionlab.errors import SourceError

from support.pickups import Profile, detect, every, white


class TestThroughThePipeline:
    """A tacho with automatic levels in a bench configuration, imported and streamed."""

    fs = 5000.0
    profile = Profile((0.0, 0.0), (1.0, 0.0), (3.0, 1500.0), (4.0, 1500.0))
    config_text = (
        '[[sensor]]\nname = "tacho_in"\nkind = "tacho"\nppr = 1\nfs = 5000.0\n'
        'threshold_low = "auto"\nthreshold_high = "auto"\nreplay = { channel = "keyphasor" }\n'
    )

    def signal(self) -> tuple[np.ndarray, np.ndarray]:
        t = self.profile.samples(self.fs)
        x = 2.0 * np.sin(self.profile.angle(t) - 2.0) + 0.4 + white(0.01, t.size)
        return t, x

    def test_csv_import_writes_every_edge(self, tmp_path):
        t, x = self.signal()
        csv = tmp_path / "export.csv"
        csv.write_text(
            "Time [s];keyphasor\n"
            + "\n".join(f"{a:.6f};{b:.5f}" for a, b in zip(t, x, strict=True))
            + "\n"
        )
        config = parse_bench_config(self.config_text, path=tmp_path / "bench.toml")
        summary = import_files([csv], config, tmp_path / "run.h5")
        truth = every(self.profile, t[-1], 2.0)
        assert summary.counts["tacho_in"] == truth.size == 50
        with open_run(summary.path) as run:
            edges = run.encoders["tacho_in"].read()
        slope = 2.0 * self.profile.speed(truth) / self.fs  # V per sample
        assert (np.abs(edges - truth) * self.fs < 4 * 0.01 / slope + 0.02).all()

    def test_streamed_blocks_give_the_detectors_edges(self, tmp_path):
        _, x = self.signal()
        config = parse_bench_config(self.config_text, path=tmp_path / "bench.toml")
        assert config.sensor("tacho_in").threshold_low is None  # automatic
        pipeline = SensorPipeline(config)
        out = []
        for i in range(0, x.size, 777):
            out += pipeline.process(SampledBlock("tacho_in", i / self.fs, self.fs, x[i : i + 777]))
        out += pipeline.flush()
        out += pipeline.finish()
        assert all(isinstance(b, EdgeBlock) and b.channel == "tacho_in" for b in out)
        edges = np.concatenate([b.edges for b in out])
        np.testing.assert_array_equal(edges, detect(x, self.fs, 777))

    def test_a_tacho_at_rest_refuses_the_import_and_leaves_no_file(self, tmp_path):
        csv = tmp_path / "rest.csv"
        rows = white(0.01, 20000)
        csv.write_text(
            "time,keyphasor\n" + "\n".join(f"{i / self.fs:.6f},{v:.5f}" for i, v in enumerate(rows))
        )
        config = parse_bench_config(self.config_text, path=tmp_path / "bench.toml")
        with pytest.raises(SourceError, match=r"no pulses: .* \(tacho_in\)$"):
            import_files([csv], config, tmp_path / "run.h5")
        assert not (tmp_path / "run.h5").exists()


def test_a_live_recording_keeps_the_edges_held_back(tmp_path):
    """The virtual bench's tacho, automatic levels: 0.4 s (8000 samples, fewer than the 8192
    after which a start is first looked for), so every edge comes out when the recording ends."""
    from torsionlab.acquisition.acquire import acquire

    text = (
        '[[source]]\nname = "bench"\ntype = "virtual"\nrealtime = false\nduration = 0.4\n'
        '[[sensor]]\nname = "kp"\nkind = "tacho"\nppr = 1\nfs = 20000.0\nlive = { source = "bench" }\n'
        '[[sensor]]\nname = "enc"\nkind = "encoder"\nppr = 1\nlive = { source = "bench" }\n'
    )
    path, stats = acquire(parse_bench_config(text, path=tmp_path / "bench.toml"), tmp_path / "r.h5")
    with open_run(path) as run:
        tacho, teeth = run.encoders["kp"].read(), run.encoders["enc"].read()
    assert tacho.size == teeth.size == 15  # 1000 -> 3500 rpm; the encoder gives the truth
    assert np.abs(tacho - teeth).max() * 20000.0 < 1.5  # 20 mV noise on a 0.05 V/sample flank
    assert stats.edges == 30


def test_an_event_from_a_source_passes_to_the_sinks():
    """A source's marker concerns the run, not a declared channel: it is not refused."""
    pipeline = SensorPipeline(parse_bench_config(TestThroughThePipeline.config_text))
    event = EventBlock(1.5, "operator mark", channel="tacho_in")
    assert pipeline.process(event) == [event]
