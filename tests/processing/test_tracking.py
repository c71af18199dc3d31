"""Order tracks of a channel on another shaft than the input: its cuts at the input's orders
are evaluated at those very orders of its shaft, so they keep their amplitude and a phase held
to the shaft angle (the demo's bench: every station responds alike)."""

from __future__ import annotations

import numpy as np
import pytest

from torsionlab.processing.results import read_results
from torsionlab.reports.figures.cuts import phase_turns


def test_cuts_on_other_shafts_match_the_input_shafts(demo):
    """The stand-in bench gives every station one response: the order-2 resonances of the
    encoders at speed ratio 1/1.35 match the input tacho's within 1 %, where the nearest order
    line lost 12 % (scalloping) before; the half shaft's (1/5.5) within 5 %: a block of 8 of its
    revolutions spans 44 of the input, 66 rpm of the run-up at 1660 rpm, which flattens the
    peak a little (it lost 21 % before)."""
    results = read_results(demo.results_path)
    reference = {round(p.frequency_hz): p.amplitude
                 for p in results.stations["tacho_input"].order_peaks if not p.at_edge}  # fmt: skip
    for name, tolerance in (("enc_transmission_output", 0.01), ("enc_rear_axle_input", 0.01),
                            ("tacho_half_shaft_left", 0.05)):  # fmt: skip
        curve = results.stations[name]
        found = [p for p in curve.order_peaks if not p.at_edge]
        assert {round(p.frequency_hz) for p in found} >= {55, 88}, name
        for peak in found:
            expected = reference.get(round(peak.frequency_hz))
            if expected is not None:
                assert peak.amplitude == pytest.approx(expected, rel=tolerance), (name, peak)
            # a resonance turns the phase by about half a turn, not by many
            assert phase_turns(curve, peak) < 1.0, (name, peak)
        assert np.all(np.isfinite(curve.order_phase))
