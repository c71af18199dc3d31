"""Signal processing over numpy arrays and run files.

Speed and angle from encoders, torsional vibration, order tracking, rpm binning,
resonance picking and spectra (docs/processing.md, docs/results-format.md). Functions take the
signal first, then ``fs`` in Hz, with keyword-only options.
"""
