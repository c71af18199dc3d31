"""Bench configurations parsed in tests (tests import it)."""

from __future__ import annotations

from torsionlab.acquisition.benchconfig import parse_bench_config


def config(tmp_path, text: str):
    return parse_bench_config(text, path=tmp_path / "bench.toml")
