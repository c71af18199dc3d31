"""Comparison of measured and simulated results, figures, HTML report and Rerun views.

Reports read results files (:mod:`torsionlab.processing.results`) and never reprocess a
measurement or rerun a simulation; the one computation they make is the model's modal analysis
(natural frequencies, mode shapes and Campbell crossings, from the model description: exact
and fast), drawn beside the results.

Modules
-------
compare
    Measured against simulated curves of the same quantity: resonance pairs and their errors.
report
    The self-contained HTML validation report and its static figures.
view
    Run and results files in the Rerun viewer.
"""
