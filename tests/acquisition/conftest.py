"""Fixtures of the acquisition tests."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from typer.testing import CliRunner

from torsionlab.cli import app


@pytest.fixture
def starter_round_trip(tmp_path):
    """``import FILE... --starter-config``, then ``import FILE... --config`` with that file
    unchanged: returns the configuration (parsed TOML) and the run file."""

    def round_trip(*files: Path, fs: float | None = None) -> tuple[dict, Path]:
        runner = CliRunner()
        config = tmp_path / "starter.toml"
        rate = ["--fs", str(fs)] if fs is not None else []
        sources = [str(f) for f in files]
        written = runner.invoke(app, ["import", *sources, "--starter-config", str(config), *rate])
        assert written.exit_code == 0, written.output
        out = tmp_path / "starter-run.h5"
        imported = runner.invoke(
            app, ["import", *sources, "--config", str(config), "--out", str(out)]
        )
        assert imported.exit_code == 0, (imported.output, config.read_text())
        return tomllib.loads(config.read_text()), out

    return round_trip
