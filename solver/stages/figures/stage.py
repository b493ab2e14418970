"""The ``figures`` stage as the runner sees it: its record, its summary line."""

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
from . import FiguresConfig, FigureSet, make_figures
from .artifacts import read_figures, write_figures


def compute(
    scenario,
    cfg: FiguresConfig,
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
) -> FigureSet:
    return make_figures(
        scenario, paths, conflicts, schedule, trajectory, fidelity, cfg, sensitivity, study, safety
    )


def summary(r: FigureSet) -> str:
    return f"{len(r.names)} figures ({', '.join(r.formats)}; {r.lang})"


STAGE = Stage(
    name="figures",
    config=FiguresConfig,
    requires=(
        "scenario", "paths", "conflicts", "schedule", "trajectory", "fidelity", "sensitivity", "study",
        "safety",
    ),
    compute=compute,
    write=write_figures,
    read=read_figures,
    summary=summary,
    volatile=("solve_times.pdf", "solve_times.png"),
)
