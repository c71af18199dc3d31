"""Signal processing over numpy arrays and run files.

Speed and angle from encoders, torsional vibration, order tracking, rpm binning,
resonance picking and spectra (see the processing issue). Functions take the
signal first, then ``fs`` in Hz, with keyword-only options.
"""
