"""The report's figures, one definition each: the HTML page draws them, the PNG/SVG files are
their export, a notebook gets them from :attr:`torsionlab.reports.plots.Plots`.

Modules
-------
style
    Colours per station, amplitude scales (log, linear, dB re a reference), the base layout.
curves
    RMS against speed: measured (Fig. 10), measured and model per station (Fig. 11), the model
    (Fig. 7), a station over several runs (Figs. 12-13); the input speed against time.
maps
    rpm-order and rpm-frequency colour maps with order lines and natural frequencies
    (the measured Campbell diagram), waterfalls, the model's Campbell diagram.
cuts
    Order cuts with phase (Bode) and around each resonance (Nyquist).
spectra
    Fixed-speed spectra with labelled excitation lines and noise floors (Fig. 6).
campaign
    A campaign's runs: every run's RMS curves per station coloured by tag family, the spread
    of each resonance across the runs.
study
    A parameter study: RMS curves coloured by a parameter, natural frequencies and resonance
    peaks against each parameter, the sensitivity heat map.
"""
