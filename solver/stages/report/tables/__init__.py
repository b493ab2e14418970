"""Stage ``tables``: the result tables of a run, each as CSV, LaTeX (booktabs) and Markdown.

Every table is built once as a :class:`Table` of formatted cells (units in the headers, numbers
rounded to what the quantity deserves) and the three formats are written from that one object by
:func:`to_csv`, :func:`to_latex` and :func:`to_markdown`. The report quotes numbers only from
these cells (through :attr:`TableSet.facts`), so the text and the tables cannot disagree.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ....scenario import Scenario
from ...conflicts import ConflictSet
from ...fidelity import FidelityResult
from ...paths import PathSet
from ...safety import SafetyResult
from ...schedule import ScheduleResult
from ...sensitivity import SensitivityResult
from ...study import StudyResult
from ...trajectory import TrajectorySet
from .flight import _fidelity_table, _safety_table, _sensitivity_table, _strategies_table
from .model import TablesConfig, TableSet
from .plan import (
    _conflicts_table,
    _paths_table,
    _scenario_table,
    _schedule_table,
    _trajectory_table,
    _verification_table,
)
from .study import _study_tables
from .summary import _results_table, _solver_table
from .words import _Words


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
    :func:`solver.artifacts.trajectory_stats` (sampled speed and acceleration ratios).
    """
    w = _Words(cfg.lang)
    tables = [
        _scenario_table(scenario, w),
        _paths_table(scenario, paths.chosen(schedule.routes), w),
        _conflicts_table(conflicts, schedule, w),
        _schedule_table(schedule, w),
        _trajectory_table(trajectory_stats, w),
        _verification_table(scenario, schedule, trajectory, fidelity, w, safety),
        _fidelity_table(fidelity, w, safety),
        *([_safety_table(safety, w)] if safety is not None and safety.rounds else []),
        _strategies_table(schedule, w),
        _sensitivity_table(sensitivity, w),
        _solver_table(schedule, trajectory, fidelity, w),
    ]
    tables.insert(
        0,
        _results_table(scenario, paths.chosen(schedule.routes), conflicts, schedule, trajectory, fidelity, w),
    )
    if study is not None and not study.empty:
        tables += _study_tables(scenario, study, w)
    m = fidelity.metrics
    consistent = m["nees_lower_95"] <= m["nees_mean"] <= m["nees_upper_95"]
    motions = {d.motion for d in scenario.drones}
    codes = {
        "nees_consistent": "yes" if consistent else "no",
        "schedule_status": schedule.stats.status,
        "strategy": schedule.stats.strategy,
        "objective": scenario.objective,
        "motion": motions.pop() if len(motions) == 1 else "mixed",
        "couplings": "yes" if scenario.couplings else "no",
        "study": "yes" if study is not None and not study.empty else "no",
        "routes": "yes" if paths.alternatives else "no",
        "flight": "topp" if any(d.method in ("topp", "corners") for d in trajectory.drones) else "minsnap",
        "rerouted": "yes" if np.any(np.asarray(schedule.routes) != 0) else "no",
        "margin": safety.mode if safety is not None else "off",
        "margin_met": "-" if safety is None or safety.met is None else "yes" if safety.met else "no",
        "buffered": "yes" if safety is not None and (safety.clearance_buffer or safety.separation_buffer)
        else "no",
    }
    return TableSet(tuple(tables), cfg.lang, codes)


# The names the report stage, the review page, the comparison and the tests use.
from .formats import sweep_table as sweep_table  # noqa: E402
from .formats import to_csv as to_csv  # noqa: E402
from .formats import to_latex as to_latex  # noqa: E402
from .formats import to_markdown as to_markdown  # noqa: E402
from .model import DASH as DASH  # noqa: E402
from .model import Table as Table  # noqa: E402
from .study import answer_text as answer_text  # noqa: E402
from .summary import _short as _short  # noqa: E402
from .words import OBJECTIVE_WORDS as OBJECTIVE_WORDS  # noqa: E402
from .words import num as num  # noqa: E402
