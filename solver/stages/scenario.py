"""The ``scenario`` stage: the validated, resolved scenario, stored as ``scenario.yaml`` and a
table of the drones (``drones.csv``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from ..files import write_csv
from ..scenario import Scenario
from .base import Stage, StageContext


@dataclass(frozen=True)
class ScenarioConfig:
    """The ``scenario`` stage has no settings: it stores the validated, resolved scenario."""


def write_scenario(scenario: Scenario, folder: Path, ctx: StageContext | None = None) -> None:
    text = yaml.safe_dump(scenario.to_dict(), sort_keys=False, allow_unicode=True, width=100)
    (folder / "scenario.yaml").write_text(text, encoding="utf-8")
    rows = []
    for d in scenario.drones:
        rows.append(
            {
                "drone": d.id,
                "start_x": d.start[0],
                "start_y": d.start[1],
                "start_z": d.start[2],
                "goal_x": d.goal[0],
                "goal_y": d.goal[1],
                "goal_z": d.goal[2],
                "straight_m": float(np.linalg.norm(d.goal - d.start)),
                "v_max": d.v_max,
                "a_max": d.a_max,
                "earliest_departure": d.earliest_departure,
            }
        )
    write_csv(pd.DataFrame(rows), folder / "drones.csv")


def read_scenario_stage(folder: Path, ctx: StageContext) -> Scenario:
    return ctx.scenario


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
