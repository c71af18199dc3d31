"""Lumped-mass driveline models.

Driveline description (TOML), assembly, equations of motion, integrators, modal
analysis and sweeps; the paper's powertrain is the built-in description
``paper-2020`` (see docs/model.md).
"""
