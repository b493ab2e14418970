"""The pipeline's stage names in order, and the stages with a language: what the command line
needs before it loads any stage (``solver validate`` reads a scenario without numba, pulp or
matplotlib). :mod:`solver.runner` builds its stages in this order (tested)."""

STAGE_NAMES = (
    "scenario", "safety", "paths", "conflicts", "schedule", "trajectory", "fidelity", "sensitivity", "study",
    "tables", "animations", "figures", "report",
)
LANG_SECTIONS = ("tables", "figures", "animations", "report")
"""Stages with a ``lang`` setting; one language choice sets them all."""
