"""The ``schedule`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

import time

from ..base import Stage, shown_clearance
from ..conflicts import ConflictSet
from ..paths import PathSet
from ..safety import SafetyResult
from . import STOPPED, ScheduleConfig, ScheduleResult, plan_schedule
from .artifacts import read_schedule, write_schedule
from .bound import certified_bounds
from .problem import pool_workers


def compute(
    scenario,
    cfg: ScheduleConfig,
    *,
    paths: PathSet,
    conflicts: ConflictSet,
    safety: SafetyResult,
    progress=None,
) -> ScheduleResult:
    started = time.perf_counter()  # schedule.time_limit counts from here
    # the bound for any path of the problem itself: the planning buffers only lengthen paths
    bounds = certified_bounds(scenario, pool_workers(cfg, len(scenario.drones)))[1]
    return plan_schedule(
        safety.timing(scenario), paths, conflicts, cfg, bounds=bounds, started=started, progress=progress
    )


def summary(r: ScheduleResult) -> str:
    st = r.stats
    ver = r.verification
    head = f"{st.strategy}"
    if st.solver != "-":
        head += f" ({st.solver}) {st.status.replace('_', ' ')}"
        if st.status in STOPPED and st.unsearched:
            head += " reached before the search: the prioritized start is used"
        elif st.status in STOPPED:
            head += " reached: the best timetable found is used"
        if st.binaries:
            gap = f", gap {st.gap:.1e}" if st.gap == st.gap else ""
            head += f", {st.binaries} binaries{gap}"
    clearance = shown_clearance(ver.min_clearance)
    checks = (
        f"min separation {ver.min_separation:.2f} m, min clearance {clearance:.2f} m"
        if ver.min_separation < float("inf")
        else f"min clearance {clearance:.2f} m"
    )
    if ver.min_sight_depth < float("inf"):
        checks += f", line of sight blocked by >= {ver.min_sight_depth:.2f} m"
    verdict = "verified" if ver.ok else f"{len(ver.violations)} VIOLATIONS"
    return (
        f"{head}; makespan {r.makespan:.2f} s (lower bound {r.makespan_bound:.2f} s, "
        f"x{r.makespan / r.makespan_bound:.3f}; own-path time {r.own_makespan:.2f} s); {verdict}: {checks}"
    )


STAGE = Stage(
    name="schedule",
    config=ScheduleConfig,
    requires=("paths", "conflicts", "safety"),
    compute=compute,
    write=write_schedule,
    read=read_schedule,
    summary=summary,
    volatile=("solver.json", "strategies.csv"),
    unit="s of its time budget used",
    estimate=False,
)
