"""Shared fixtures: tiny scenarios built in code."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"

BASE = {
    "name": "tiny",
    "world": {"bounds": {"min": [0, 0, 0], "max": [100, 100, 40]}, "resolution": 5.0},
    "safety": {"obstacle_clearance": 4.0, "separation": 10.0},
    "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
    "obstacles": [
        {"type": "cylinder", "center": [50, 50], "radius": 10, "z_min": 0, "z_max": 40},
        {"type": "box", "min": [10, 70, 0], "max": [30, 90, 20]},
        {"type": "sphere", "center": [75, 25, 20], "radius": 8},
    ],
    "drones": [
        {"id": "A", "start": [5, 50, 20], "goal": [95, 50, 20]},
        {"id": "B", "start": [50, 5, 20], "goal": [50, 95, 20], "v_max": 8.0},
    ],
}


@pytest.fixture
def tiny() -> dict:
    """A valid 3D scenario mapping; tests mutate their own deep copy."""
    return copy.deepcopy(BASE)


SLOW_MODULES = {
    "test_sweep.py", "test_report.py", "test_stage.py", "test_figures.py", "test_scale.py", "test_margins.py",
    "test_interrupt.py", "test_cli.py", "test_runner.py", "test_tables.py", "test_properties.py",
    "test_contest_answers.py", "test_study.py",
}
"""Modules that run the pipeline through several stages (or many variants): marked ``slow``, so
that ``make test-fast`` (``pytest -m "not slow"``) keeps to the unit tests and small scenarios."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)
