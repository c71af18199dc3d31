"""Commands on driveline models: ``modal``, ``simulate``, ``calibrate``."""

from __future__ import annotations

import dataclasses
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from torsionlab._files import claim_output
from torsionlab.cli._common import (
    Force,
    MeasuredResults,
    ModelName,
    RpmGrid,
    RpmRange,
    Tolerance,
    fraction,
    naming_options,
    positive,
    print_json,
    print_peaks,
    rpm_grid,
    rpm_range,
)
from torsionlab.cli._progress import shown_progress
from torsionlab.errors import TorsionlabError

PANEL = "Model"

#: Defaults of ``--rpm``: the paper's speed range.
CAMPBELL_RPM = RpmRange(1000.0, 3500.0)
SWEEP_RPM = RpmGrid(1000.0, 3500.0, 10.0)
#: The options of ``simulate`` that give each argument of the sweep (its ``rpm``: the
#: grid's size or step against the model's stiffness, docs/model.md "Limits").
SIMULATE_OPTIONS = {
    "rpm_grid": "--rpm",
    "rpm": "--rpm",
    "rpm_start": "--rpm",
    "rpm_stop": "--rpm",
    "duration_s": "--duration",
    "spectrum_rpm": "--spectrum-rpm",
    "torque_amplitude": "--td2",
}

app = typer.Typer()


@app.command(rich_help_panel=PANEL)
def modal(
    model: ModelName = "paper-2020",
    rigid_mesh: Annotated[
        bool, typer.Option("--rigid-mesh", help="Gear meshes rigid (the paper's chain checks).")
    ] = False,
    fix: Annotated[
        list[str] | None, typer.Option("--fix", help="Hold a node at rest (repeatable).")
    ] = None,
    rpm: Annotated[
        RpmRange,
        typer.Option(
            "--rpm",
            parser=rpm_range,
            metavar="LOW:HIGH",
            help="Input speed range of the Campbell crossings, rpm.",
        ),
    ] = CAMPBELL_RPM,
    as_json: Annotated[bool, typer.Option("--json", help="Print the modes as JSON.")] = False,
) -> None:
    """Natural frequencies, damping ratios and mode shapes of a driveline model.

    With the speeds where the excitation lines cross them (Campbell diagram).
    """
    from torsionlab.model.description import load_driveline
    from torsionlab.model.modal import campbell, modes

    driveline = load_driveline(model)
    found = modes(driveline, rigid_meshes=rigid_mesh, fixed=fix or ())
    crossings = campbell(driveline, found, rpm_range=(rpm.low, rpm.high))
    if as_json:
        print_json(
            {
                "model": driveline.name,
                "modes": [m.as_dict() for m in found],
                "crossings": [dataclasses.asdict(c) for c in crossings],
            }
        )
        return
    print(f"{driveline.name}: {len(found)} modes (linearized; U-joints at ratio 1)")
    for m in found:
        print(
            f"  {m.frequency_hz:9.2f} Hz  zeta {m.damping_ratio:.4f}  "
            f"{', '.join(m.dominant_stations)}"
        )
    print(f"excitation lines crossing them, {rpm.low:g} - {rpm.high:g} rpm:")
    for c in crossings:
        print(f"  {c.line:<32} x{c.order:<8.4g} {c.frequency_hz:8.2f} Hz at {c.rpm:6.0f} rpm")


class SimulationMode(StrEnum):
    """How ``simulate`` sweeps the speeds."""

    stepped = "stepped"
    runup = "runup"


@app.command(rich_help_panel=PANEL)
def simulate(
    out: Annotated[Path, typer.Option("-o", "--out", help="File to write (.h5).")],
    model: ModelName = "paper-2020",
    rpm: Annotated[
        RpmGrid,
        typer.Option(
            "--rpm",
            parser=rpm_grid,
            metavar="START:STOP:STEP",
            help="Input speeds, rpm (a run-up: from START to STOP).",
        ),
    ] = SWEEP_RPM,
    td2: Annotated[
        float | None,
        typer.Option(
            "--td2",
            callback=positive("torque amplitude in N m", or_zero=True),
            help="Amplitude of the input torque's harmonic, N m (the model's).",
        ),
    ] = None,
    mode: Annotated[
        SimulationMode,
        typer.Option("--mode", help="stepped (steady state per speed) or runup (a ramp)."),
    ] = SimulationMode.stepped,
    duration: Annotated[
        float,
        typer.Option(
            "--duration", callback=positive("number of seconds"), help="Length of a run-up, s."
        ),
    ] = 60.0,
    spectrum_rpm: Annotated[
        float | None,
        typer.Option(
            "--spectrum-rpm",
            callback=positive("speed in rpm"),
            help="Also the stations' spectra at this speed (stepped), rpm.",
        ),
    ] = 1500.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print peaks and cost as JSON.")] = False,
    force: Force = False,
) -> None:
    """Simulated sweep of a driveline model: a results file (stepped) or a run file (runup)."""
    from torsionlab.model.description import load_driveline
    from torsionlab.workflows import simulate_sweep

    driveline = load_driveline(model)
    # the limits of the sweep named by their option; its progress on stderr
    with naming_options(SIMULATE_OPTIONS), shown_progress() as progress:
        result = simulate_sweep(
            driveline, rpm.speeds(), out, mode=mode.value, duration_s=duration,
            spectrum_rpm=spectrum_rpm, torque_amplitude=td2, force=force, progress=progress,
        )  # fmt: skip
    if as_json:
        print_json(result.summary())
        return
    print_peaks(result.results.summary(), out)
    print(f"cost: {result.wall_s:.1f} s, {result.rhs_evaluations:,} RHS evaluations")
    print(f"written: {out}")


@app.command(rich_help_panel=PANEL)
def calibrate(
    measured: MeasuredResults,
    params: Annotated[str, typer.Option("--params", help="Shafts to fit, e.g. k1,k11.")],
    out: Annotated[
        Path, typer.Option("-o", "--out", help="Calibrated model description to write (.toml).")
    ],
    model: ModelName = "paper-2020",
    tolerance: Tolerance = 15.0,
    min_mac: Annotated[
        float,
        typer.Option(
            "--min-mac",
            callback=fraction,
            help="Least shape MAC of a pair, 0-1 (0: pair by frequency alone).",
        ),
    ] = 0.8,
    as_json: Annotated[bool, typer.Option("--json", help="Print the fit as JSON.")] = False,
    force: Force = False,
) -> None:
    """Fit the shaft stiffnesses the measured resonances determine; the others stay fixed."""
    from torsionlab.model.calibrate import calibrate as fit
    from torsionlab.model.calibrate import report_lines, write_calibrated
    from torsionlab.model.description import load_driveline
    from torsionlab.processing.results import read_results

    names = [p.strip() for p in params.split(",") if p.strip()]
    if not names:
        raise TorsionlabError("name at least one shaft", where="--params")
    claim_output(out, force=force)
    driveline = load_driveline(model)
    result = fit(
        driveline, read_results(measured), names, tolerance=tolerance / 100, min_mac=min_mac
    )
    write_calibrated(result, out, force=force)
    for name in result.at_bound:
        print(f"warning: {name} ended on a bound (x{result.factors[name]:.4f})", file=sys.stderr)
    if as_json:
        print_json(result.summary() | {"out": str(out)})
        return
    print("factors: " + ", ".join(f"{n} x{f:.4f}" for n, f in result.factors.items()))
    for line in report_lines(result):
        print(line)
    print(f"written: {out}")
