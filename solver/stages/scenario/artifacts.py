"""The ``scenario`` stage's artifacts: ``scenario.yaml`` (the validated, resolved scenario) and
``drones.csv`` (a table of the drones)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import yaml

from ...files import write_csv
from ...linalg import vec_norm
from ...scenario import Scenario
from ..base import StageContext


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
                "straight_m": vec_norm(d.goal - d.start),
                "v_max": d.v_max,
                "a_max": d.a_max,
                "earliest_departure": d.earliest_departure,
            }
        )
    write_csv(pd.DataFrame(rows), folder / "drones.csv")


def read_scenario_stage(folder: Path, ctx: StageContext) -> Scenario:
    return ctx.scenario
