# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # torsionlab in a notebook
#
# This tutorial walks through torsionlab's notebook API on the demo's files:
#
# 1. open a run file and read a second of an accelerometer as an xarray `DataArray`;
# 2. read its results as labelled data: the RMS curves (an xarray `Dataset`), the
#    resonances (a pandas `DataFrame`), the rpm-order and rpm-frequency maps, the order cuts;
# 3. plot a map (the measured Campbell diagram) with the model's natural frequencies over it;
# 4. compare the measurement with the `paper-2020` model;
# 5. put two runs side by side: the demo's bench at 100 N m and at 50 N m of torque
#    fluctuation (the paper's Figs. 12-13 in miniature).
#
# It needs the demo's files `run.h5`, `results.h5`, `results-50Nm.h5` and `simulated.h5` in
# one folder. Make them with
#
#     torsionlab demo --out demo-output
#
# (or `python3 scripts/dev.py demo`), then open this file as a notebook (VS Code, or Jupyter
# with jupytext) or run it as a script:
#
#     python docs/tutorial.py [DEMO_FOLDER]      # default: demo-output
#
# Everything it writes goes to `DEMO_FOLDER/tutorial/` (replaced on every run).

# %%
import sys
from pathlib import Path
from typing import Any

import pandas as pd

import torsionlab
from torsionlab.processing.results import ResultsFile


def in_notebook() -> bool:
    """True in Jupyter, VS Code's interactive window or IPython; False as a plain script."""
    ipython = sys.modules.get("IPython")
    return ipython is not None and ipython.get_ipython() is not None


INTERACTIVE = in_notebook()
# a notebook's kernel has arguments of its own: there, edit the folder here instead
DEMO = Path(sys.argv[1] if len(sys.argv) > 1 and not INTERACTIVE else "demo-output")
NEEDED = ("run.h5", "results.h5", "results-50Nm.h5", "simulated.h5")

missing = [name for name in NEEDED if not (DEMO / name).is_file()]
if missing:
    print(
        f"error: {DEMO} lacks the demo's {', '.join(missing)} "
        f"(make them with: torsionlab demo --out {DEMO})",
        file=sys.stderr,
    )
    raise SystemExit(2)

OUT = DEMO / "tutorial"
OUT.mkdir(exist_ok=True)
pd.set_option("display.width", 100)
pd.set_option("display.max_columns", 12)


def save(figure: Any, name: str) -> Path:
    """Write a Plotly figure as a self-contained HTML page (plotly.js inline: it opens
    without a network) under the tutorial's folder; show it too in a notebook."""
    path = OUT / name
    figure.write_html(path, include_plotlyjs=True, full_html=True)
    print(f"wrote {path}")
    if INTERACTIVE:
        figure.show()
    return path


# %% [markdown]
# ## 1. The run file
#
# `torsionlab.open_run` gives a reader of the run's channels: sampled channels
# (accelerometers) and encoders (edge times). Its repr says what the run holds.

# %%
run = torsionlab.open_run(DEMO / "run.h5")
print(repr(run))
accelerometer = run.channels["acc_rear_axle"]
print(repr(accelerometer))

# %% [markdown]
# A sampled channel reads any stretch of time as a `DataArray` over `time` (s), with its
# unit, station and sampling rate in its attributes.

# %%
second = accelerometer.to_xarray(10.0, 11.0)
print(
    f"{second.name}: {second.size} samples from {float(second.time[0]):.3f} s, "
    f"RMS {float((second**2).mean() ** 0.5):.3f} {second.attrs['units']}, "
    f"fs {second.attrs['fs_hz']:g} Hz"
)

# %% [markdown]
# ## 2. The results as labelled data
#
# `torsionlab.read_results` reads a results file of `torsionlab process` (or `simulate`).
# `rms()` is every channel's RMS per speed bin of the run-up, one variable per channel.

# %%
results = torsionlab.read_results(DEMO / "results.h5")
rms = results.rms()
print(rms)

# %% [markdown]
# Each variable says what it measures where: pick the torsional channel (an encoder) at the
# rear axle input by its attributes rather than by name.

# %%
channel = next(
    name
    for name, curve in rms.data_vars.items()
    if curve.attrs["station"] == "rear_axle_input" and curve.attrs["kind"] == "torsional"
)
print(f"rear-axle encoder: {channel} ({rms[channel].attrs['long_name']})")

# %% [markdown]
# `peaks()` lists every resonance of the file. Keep this channel's RMS curve over the whole
# run (`sweep == -1`); `at_edge` marks a maximum at the first or last speed bin, whose
# frequency is only a bound.

# %%
peaks = results.peaks()
resonances = peaks.query("channel == @channel and curve == 'rms' and sweep == -1")[
    ["rpm", "frequency_hz", "amplitude", "damping_ratio", "at_edge"]
]
print(resonances.round({"rpm": 0, "frequency_hz": 1, "damping_ratio": 3}).to_string(index=False))
print(f"resonances of {channel} (Hz): " + ", ".join(f"{f:.1f}" for f in resonances["frequency_hz"]))

# %% [markdown]
# The rpm-order map holds the order spectrum of every speed bin: `.sel` a speed for its
# spectrum, or take the largest order of every bin to see where the channel is loudest.
# Its orders are those of the input shaft; this encoder's shaft turns slower than the input
# (through the transmission), so the map's order lines are closer than the processing's
# block of revolutions alone would give, and order 2 may fall between two of them: the map
# spreads it over both, while the order cuts (`order_cuts`) evaluate it at order 2 itself.

# %%
order_map = results.order_map(channel)
order_step = float(order_map.order[1] - order_map.order[0])
at_2000 = order_map.sel(rpm=2000, method="nearest")
unit = order_map.attrs["units"]
strongest = ", ".join(
    f"{order:.2f} ({value:.2e} {unit})" for order, value in at_2000.to_series().nlargest(2).items()
)
print(f"order lines every {order_step:.4f}; at {float(at_2000.rpm):.0f} rpm strongest: {strongest}")
loudest = order_map.max("order")
print(f"loudest speed bin: {float(loudest.idxmax('rpm')):.0f} rpm")

# %% [markdown]
# The same map against frequency (`f = order * rpm / 60`) is the measured Campbell diagram.
# At each resonance's frequency it is greatest where the 2nd-order torque fluctuation
# crosses it: at `60 * f / 2` rpm.

# %%
frequency_map = results.frequency_map(channel)
for f in resonances.query("not at_edge")["frequency_hz"]:
    row = frequency_map.sel(frequency=f, method="nearest")
    print(
        f"{f:5.1f} Hz is strongest at {float(row.idxmax('rpm')):.0f} rpm "
        f"(order 2 crosses it at {60 * f / 2:.0f} rpm)"
    )

# %% [markdown]
# Order cuts follow each tracked order block by block through the run, with its phase: the
# phase turns through a resonance.

# %%
cuts = results.order_cuts(channel)
second_order = cuts.sel(order=results.order)
top = int(second_order.magnitude.argmax("block"))
print(
    f"order {results.order:g} cut: {cuts.sizes['block']} blocks, largest "
    f"{float(second_order.magnitude[top]):.2e} {second_order.magnitude.attrs['units']} "
    f"at {float(cuts.t[top]):.1f} s, {float(cuts.rpm[top]):.0f} rpm"
)

# %% [markdown]
# ## 3. A map with the model over it
#
# `results.plot` draws the report's figures. With `model=` the frequency map gets the
# model's natural frequencies and excitation orders.

# %%
save(results.plot.frequency_map(channel, model="paper-2020"), "map.html")

# %% [markdown]
# ## 4. Measured against simulated
#
# `torsionlab.compare` pairs each measured curve with the model's curve of the same
# quantity at the same station and matches their resonances by frequency.

# %%
simulated = torsionlab.read_results(DEMO / "simulated.h5")
comparison = torsionlab.compare(results, simulated)
print(comparison)
modes = comparison.modes_frame()
print(
    modes[["station", "channel", "measured_hz", "simulated_hz", "error_pct"]]
    .round({"measured_hz": 1, "simulated_hz": 1, "error_pct": 1})
    .to_string(index=False)
)
save(results.plot.overlay(simulated), "overlay.html")

# %% [markdown]
# ## 5. Two runs side by side
#
# The demo recorded the paper's bench twice more, at 50 and 150 N m of torque fluctuation
# instead of 100 N m (`torsionlab demo` says how: the same run-up from the virtual bench,
# whose stand-in response is linear in the fluctuation, as a linear driveline's would be).
# Read the 50 N m run's results.

# %%
results_50 = torsionlab.read_results(DEMO / "results-50Nm.h5")
print(repr(results_50))

# %% [markdown]
# Each channel's resonances in both runs, matched on the nearest frequency. The stand-in is
# linear, so halving the torque fluctuation halves each resonance, at the same frequency; a
# real bench's nonlinearities (backlash, a softening mount) would show here.

# %%
columns = ["channel", "frequency_hz", "rpm", "amplitude"]


def rms_resonances(found: ResultsFile) -> pd.DataFrame:
    """The resonances of every channel's RMS curve over the whole run (not those at the
    edge of the run-up: their frequency is only a bound), by frequency."""
    table = found.peaks().query("curve == 'rms' and sweep == -1 and not at_edge")[columns]
    return table.sort_values("frequency_hz")


both = pd.merge_asof(
    rms_resonances(results),
    rms_resonances(results_50).rename(columns=lambda c: c if c == "channel" else f"{c}_50Nm"),
    left_on="frequency_hz",
    right_on="frequency_hz_50Nm",
    by="channel",
    direction="nearest",
    tolerance=5.0,  # Hz: further apart, not the same resonance
)
both["amplitude_ratio"] = both["amplitude_50Nm"] / both["amplitude"]
both = both.sort_values(["channel", "frequency_hz"])
print(
    both[["channel", "frequency_hz", "frequency_hz_50Nm", "rpm", "rpm_50Nm", "amplitude_ratio"]]
    .round(
        {"frequency_hz": 1, "frequency_hz_50Nm": 1, "rpm": 0, "rpm_50Nm": 0, "amplitude_ratio": 2}
    )
    .to_string(index=False)
)
station = results.stations[channel].station
print(
    f"amplitude ratio 50 N m / 100 N m at {station}: "
    + ", ".join(
        f"{row.frequency_hz:.1f} Hz {row.amplitude_ratio:.2f}"
        for row in both.query("channel == @channel").itertuples()
    )
)

# %% [markdown]
# And one station's curves in both runs, one panel per quantity.

# %%
save(results.plot.family([results_50], station), "family.html")
run.close()
