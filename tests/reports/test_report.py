"""The HTML report: self-contained, opens in headless Chromium with no console errors, shows
what compare found on mixed stations."""

from __future__ import annotations

import html
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from torsionlab.cli import main
from torsionlab.model.description import load_driveline
from torsionlab.processing.results import read_results
from torsionlab.reports.compare import compare

from support.resonances import MEASURED_HZ, results_file

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    folder = tmp_path_factory.mktemp("report")
    measured = results_file(folder / "measured.h5", "rear_axle_input", "rad", MEASURED_HZ,
                            name="enc_rear_axle_input")  # fmt: skip
    simulated = results_file(folder / "simulated.h5", "rear_axle_input", "rad", [33.3, 53.3, 93.3],
                             kind="simulated")  # fmt: skip
    # a second run of the family: the same bench at another torque fluctuation
    other = results_file(folder / "td2-200.h5", "rear_axle_input", "rad",
                         [f * 0.98 for f in MEASURED_HZ], name="enc_rear_axle_input")  # fmt: skip
    out = folder / "report.html"
    assert main(["report", str(measured), str(simulated), "--out", str(out),
                 "--family", str(other)]) == 0  # fmt: skip
    return out


def test_report_is_self_contained(report):
    text = report.read_text()
    # no external scripts, styles, fonts or images
    assert not re.search(r"""<(script|link|img)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", text)
    assert "url(http" not in text and "@import" not in text
    assert "Plotly" in text  # plotly.js inlined
    assert "td2-200: enc_rear_axle_input" in text  # the family figure
    for key in ("overlay", "stations", "campbell", "family-rear_axle_input"):
        assert f'id="{key}"' in text
        for ext in ("png", "svg"):
            assert (report.parent / "report_figures" / f"{key}.{ext}").stat().st_size > 1000
    assert "Matched resonances" in text and "Model assumptions" in text and "SHA-256" in text


def test_report_refuses_to_overwrite(report, capsys):
    measured = report.parent / "measured.h5"
    simulated = report.parent / "simulated.h5"
    assert main(["report", str(measured), str(simulated), "--out", str(report)]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium (Debian package chromium) absent")
def test_report_renders_in_headless_chromium(report, tmp_path):
    flags = [
        "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}", "--enable-logging=stderr", "--v=0",
        "--virtual-time-budget=15000",
    ]  # fmt: skip
    done = subprocess.run(
        [CHROMIUM, *flags, "--dump-dom", report.as_uri()],
        capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    console = [line for line in done.stderr.splitlines() if "CONSOLE" in line]
    assert not [line for line in console if re.search(r"error|uncaught", line, re.I)], console
    # every figure drew its SVG
    for key in ("overlay", "stations", "campbell"):
        block = done.stdout.split(f'id="{key}"', 1)[1][:200_000]
        assert 'class="main-svg"' in block, key
    shot = tmp_path / "report.png"
    subprocess.run([CHROMIUM, *flags, "--window-size=1200,2400", f"--screenshot={shot}",
                    report.as_uri()], capture_output=True, timeout=180)  # fmt: skip
    assert shot.stat().st_size > 10_000
    Path(report.parent / "screenshot.png").write_bytes(shot.read_bytes())


def test_report_shows_the_same(mixed, tmp_path):
    from torsionlab.reports.report import write_report

    measured, simulated = (read_results(p) for p in mixed)
    result = compare(measured, simulated, tolerance=0.1)
    path, _ = write_report(measured, simulated, result, load_driveline("paper-2020"),
                           tmp_path / "report.html")  # fmt: skip
    text = html.unescape(path.read_text())
    assert "Not comparable" in text and "Curves compared" in text
    for lone in result.not_comparable:
        assert lone.reason in text
    assert "acc_gearbox: acceleration (m\\u002fs^2) model" in text  # the overlay's trace
