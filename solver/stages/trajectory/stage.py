"""The ``trajectory`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage, shown_clearance
from ..conflicts import ConflictSet
from ..paths import PathSet
from ..safety import SafetyResult
from ..schedule import ScheduleResult
from . import TrajectoryConfig, TrajectorySet, plan_trajectories
from .artifacts import read_trajectory, write_trajectory


def compute(
    scenario,
    cfg: TrajectoryConfig,
    *,
    paths: PathSet,
    conflicts: ConflictSet,
    schedule: ScheduleResult,
    safety: SafetyResult,
    progress=None,
) -> TrajectorySet:
    return plan_trajectories(
        safety.planning(scenario), paths, conflicts, schedule, cfg, progress, timing=safety.timing(scenario)
    )


def summary(r: TrajectorySet) -> str:
    ver = r.verification
    qp = sum(1 for d in r.drones if d.method == "qp")
    makespan = max(d.breaks[-1] for d in r.drones)
    extra = []
    if r.stretch > 1:
        extra.append(f"times stretched x{r.stretch:.3f}")
    if r.repair_rounds:
        extra.append(f"{r.repair_rounds} repair rounds")
    if r.time_gap > r.schedule.config.time_gap - 1e-12 and r.time_gap > 0:
        extra.append(f"schedule time gap {r.time_gap:g} s")
    limits = sum(d.iteration_limits for d in r.drones)
    if limits:
        extra.append(f"{limits} stretches counted infeasible at Clarabel's iteration limit")
    if r.fallback:
        extra.append(f"not smoothed: {r.fallback}")
    note = f" ({', '.join(extra)})" if extra else ""
    arcs = sum(1 for d in r.drones if d.method.startswith("dubins"))
    flown = sum(1 for d in r.drones if d.method in ("topp", "corners"))
    smooth = sum(1 for d in r.drones if d.method == "smooth")
    kinds = []
    if smooth:
        kinds.append(f"{smooth} smooth, delayed {r.delay:.3f} s")
    if flown:
        kinds.append(f"{flown} time-optimal along their paths")
    if qp or len(r.drones) - qp - arcs - flown - smooth:
        kinds += [f"{qp} QP", f"{len(r.drones) - qp - arcs - flown - smooth} closed form"]
    if arcs:
        kinds.append(f"{arcs} line-and-arc")
    checks = [
        f"min separation {ver.min_separation:.2f} m",
        f"min clearance {shown_clearance(ver.min_clearance):.2f} m",
        f"max |v|/v_max {ver.max_speed_ratio:.3f}",
    ]
    if ver.max_accel_ratio == ver.max_accel_ratio:
        checks.append(f"max |a|/a_max {ver.max_accel_ratio:.3f}")
    if ver.max_jerk_ratio == ver.max_jerk_ratio:
        checks.append(f"max |j|/j_max {ver.max_jerk_ratio:.3f}")
    if ver.max_curvature_ratio == ver.max_curvature_ratio:
        checks.append(f"max curvature x R_min {ver.max_curvature_ratio:.3f}")
    if ver.min_sight_depth < float("inf"):
        checks.append(f"line of sight blocked by >= {ver.min_sight_depth:.2f} m")
    return (
        f"{len(r.drones)} trajectories ({', '.join(kinds)}), makespan "
        f"{makespan:.2f} s{note}; verified: {', '.join(checks)}"
    )


STAGE = Stage(
    name="trajectory",
    config=TrajectoryConfig,
    requires=("scenario", "paths", "conflicts", "schedule", "safety"),
    compute=compute,
    write=write_trajectory,
    read=read_trajectory,
    summary=summary,
    volatile=("timing.csv",),
)
