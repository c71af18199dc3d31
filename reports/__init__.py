"""Comparison of measured and simulated results, figures, HTML report and Rerun views.

Reports read results only; they never recompute physics.
"""
