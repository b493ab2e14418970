"""The ``scenario`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ...scenario import Scenario
from ..base import Stage
from . import ScenarioConfig
from .artifacts import read_scenario_stage, write_scenario


def summary(s: Scenario) -> str:
    return f"{len(s.drones)} drones, {len(s.obstacles)} obstacles, {s.dimension}D"


STAGE = Stage(
    name="scenario",
    config=ScenarioConfig,
    requires=(),
    compute=lambda scenario, cfg, *, progress=None: scenario,
    write=write_scenario,
    read=read_scenario_stage,
    summary=summary,
)
