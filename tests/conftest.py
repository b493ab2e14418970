"""Shared fixtures: tiny scenarios built in code."""

from __future__ import annotations

import copy
import functools
import shutil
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
    "test_contest_answers.py", "test_study.py", "test_compare.py",
}
"""Modules that run the pipeline through several stages (or many variants): marked ``slow``, so
that ``make test-fast`` (``pytest -m "not slow"``) keeps to the unit tests and small scenarios."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)


SHARED = ["fidelity.runs=2", "safety.runs=2", "safety.validation_runs=1", "fidelity.workers=1", "animations.max_frames=30", "figures.dpi=100"]
"""Settings of the shared run of ``data/sanity.yaml`` (:func:`sanity_shared`): every stage, each
cheap enough for a test."""


@pytest.fixture(scope="session")
def sanity_shared(tmp_path_factory):
    """``(scenario, folder, run report)`` of one run of ``data/sanity.yaml`` through every stage
    with :data:`SHARED`, made once per test session for the tests that only read its artifacts;
    a test that writes into a run works on :func:`copied_run`."""
    from solver.pipeline import Runner
    from solver.scenario import load_scenario

    out = tmp_path_factory.mktemp("sanity_shared") / "run"
    sc = load_scenario(DATA / "sanity.yaml")
    report = Runner(sc, out, overrides=SHARED, scenario_file=DATA / "sanity.yaml", log=None).run()
    return sc, out, report


def copied_run(shared, dest: Path, overrides: list[str] = (), until: str | None = None):
    """A copy of the shared run in ``dest``, run again (up to ``until``) with :data:`SHARED` and
    ``overrides`` (only the stages they change run): ``(folder, run report)``."""
    from solver.pipeline import Runner

    sc, out, _ = shared
    shutil.copytree(out, dest)
    runner = Runner(sc, dest, overrides=SHARED + list(overrides), scenario_file=DATA / "sanity.yaml", log=None)
    return dest, runner.run(until=until)


@functools.cache
def bundled(name: str):
    """``(scenario, paths, conflicts)`` of ``data/<name>.yaml`` at the default settings, planned
    once per test session (per pytest-xdist worker) for the tests that only read them; the
    results are frozen and no test changes their arrays."""
    from solver.scenario import load_scenario
    from solver.stages.conflicts import ConflictsConfig, find_conflicts
    from solver.stages.paths import PathsConfig, plan_paths

    scenario = load_scenario(DATA / f"{name}.yaml")
    paths = plan_paths(scenario, PathsConfig())
    return scenario, paths, find_conflicts(scenario, paths, ConflictsConfig())
