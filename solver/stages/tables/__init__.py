"""Stage ``tables``: the result tables of a run, each as CSV, LaTeX (booktabs) and Markdown.

Every table is built once as a :class:`Table` of formatted cells (units in the headers, numbers
rounded to what the quantity deserves) and the three formats are written from that one object by
:func:`to_csv`, :func:`to_latex` and :func:`to_markdown`. The report quotes numbers only from
these cells (through :attr:`TableSet.facts`), so the text and the tables cannot disagree.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ...scenario import Scenario
from ..conflicts import ConflictSet
from ..fidelity import FidelityResult
from ..paths import PathSet
from ..safety import SafetyResult
from ..schedule import ScheduleResult
from ..sensitivity import SensitivityResult
from ..study import StudyResult
from ..trajectory import TrajectorySet
from .config import TablesConfig
from .flight import fidelity_table, safety_table, sensitivity_table, strategies_table
from .formats import sweep_table, to_csv, to_latex, to_markdown
from .model import DASH, Table, TableSet
from .plan import (
    conflicts_table,
    paths_table,
    scenario_table,
    schedule_table,
    trajectory_table,
    verification_table,
)
from .study import answer_text, study_tables
from .summary import results_table, short_number, solver_table
from .words import OBJECTIVE_WORDS, Words, num


def make_tables(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    schedule: ScheduleResult,
    trajectory: TrajectorySet,
    fidelity: FidelityResult,
    sensitivity: SensitivityResult,
    cfg: TablesConfig,
    trajectory_stats: pd.DataFrame,
    study: StudyResult | None = None,
    safety: SafetyResult | None = None,
) -> TableSet:
    """Every result table of a run, in report order.

    ``trajectory_stats`` is the per-drone frame of
    :func:`solver.stages.trajectory.stats.trajectory_stats` (sampled speed and acceleration ratios).
    """
    w = Words(cfg.lang)
    tables = [
        scenario_table(scenario, w),
        paths_table(scenario, paths.chosen(schedule.routes), w),
        conflicts_table(conflicts, schedule, w),
        schedule_table(schedule, w),
        trajectory_table(trajectory_stats, w),
        verification_table(scenario, schedule, trajectory, fidelity, w, safety),
        fidelity_table(fidelity, w, safety),
        *([safety_table(safety, w)] if safety is not None and safety.rounds else []),
        strategies_table(schedule, w),
        sensitivity_table(sensitivity, w),
        solver_table(schedule, trajectory, fidelity, w),
    ]
    tables.insert(
        0,
        results_table(scenario, paths.chosen(schedule.routes), conflicts, schedule, trajectory, fidelity, w),
    )
    if study is not None and not study.empty:
        tables += study_tables(scenario, study, w)
    m = fidelity.metrics
    consistent = m["nees_lower_95"] <= m["nees_mean"] <= m["nees_upper_95"]
    motions = {d.motion for d in scenario.drones}
    codes = {
        "nees_consistent": "yes" if consistent else "no",
        "schedule_status": schedule.stats.status,
        "schedule_searched": "no" if schedule.stats.unsearched else "yes",
        "strategy": schedule.stats.strategy,
        "objective": scenario.objective,
        "motion": motions.pop() if len(motions) == 1 else "mixed",
        "couplings": "yes" if scenario.couplings else "no",
        "study": "yes" if study is not None and not study.empty else "no",
        "routes": "yes" if paths.alternatives else "no",
        "flight": "topp" if any(d.method in ("topp", "corners", "smooth") for d in trajectory.drones)
        else "minsnap",
        "smooth": "yes" if any(d.method == "smooth" for d in trajectory.drones) else "no",
        "rerouted": "yes" if np.any(np.asarray(schedule.routes) != 0) else "no",
        "margin": safety.mode if safety is not None else "off",
        "margin_met": "-" if safety is None or safety.met is None else "yes" if safety.met else "no",
        "margin_validated": "-" if safety is None or safety.validation is None
        else "yes" if safety.validation.claims(safety.target) else "no",
        "buffered": "yes" if safety is not None and (safety.clearance_buffer or safety.separation_buffer)
        else "no",
    }
    return TableSet(tuple(tables), cfg.lang, codes)


__all__ = [
    "DASH",
    "OBJECTIVE_WORDS",
    "Table",
    "TableSet",
    "TablesConfig",
    "Words",
    "answer_text",
    "make_tables",
    "num",
    "short_number",
    "sweep_table",
    "to_csv",
    "to_latex",
    "to_markdown",
]
