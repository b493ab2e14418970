"""The ``tables`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..conflicts import ConflictSet
from ..fidelity import FidelityResult
from ..paths import PathSet
from ..safety import SafetyResult
from ..schedule import ScheduleResult
from ..sensitivity import SensitivityResult
from ..study import StudyResult
from ..trajectory import TrajectorySet
from ..trajectory.stats import trajectory_stats
from . import TablesConfig, TableSet, make_tables
from .artifacts import read_tables, write_tables


def compute(
    scenario,
    cfg: TablesConfig,
    *,
    paths: PathSet,
    conflicts: ConflictSet,
    schedule: ScheduleResult,
    trajectory: TrajectorySet,
    fidelity: FidelityResult,
    sensitivity: SensitivityResult,
    study: StudyResult,
    safety: SafetyResult,
    progress=None,
) -> TableSet:
    stats = trajectory_stats(trajectory, scenario, distances=False)
    return make_tables(
        scenario, paths, conflicts, schedule, trajectory, fidelity, sensitivity, cfg, stats, study, safety
    )


def summary(r: TableSet) -> str:
    return f"{len(r.tables)} tables (csv, tex, md; {r.lang})"


STAGE = Stage(
    name="tables",
    config=TablesConfig,
    requires=(
        "scenario", "paths", "conflicts", "schedule", "trajectory", "fidelity", "sensitivity", "study",
        "safety",
    ),
    compute=compute,
    write=write_tables,
    read=read_tables,
    summary=summary,
    volatile=tuple(f"{name}.{ext}" for name in ("solver", "strategies") for ext in ("csv", "tex", "md")),
    scenario_blocks=("report", "sensitivity", "study"),
)
