"""One planning chain: a problem's paths, conflicts, schedule and trajectories for its planning
distances.

:func:`plan` is what every part that plans a problem outside the stages' own runs calls: the
``safety`` loop's rounds, the ``sensitivity`` variants and the ``study``'s problems. Its
distances are named values (:class:`~solver.stages.distances.Distances`), held at the room each problem's
stations leave, and it plans
as the stages do: the paths, the conflicts and the schedule for :meth:`Distances.timing`, the
trajectories verified against :meth:`Distances.planning`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...scenario import Scenario
from ..conflicts import ConflictSet, find_conflicts
from ..distances import Distances
from ..paths import PathSet, plan_paths
from ..schedule import ScheduleResult, plan_schedule
from ..schedule.bound import certified_bounds
from ..schedule.problem import pool_workers
from ..trajectory import TrajectorySet, plan_trajectories

UNTIL = ("paths", "conflicts", "schedule", "trajectory")
"""Where :func:`plan` may stop."""


@dataclass(frozen=True)
class Plan:
    """A problem planned as far as :func:`plan` was asked (the rest None)."""

    paths: PathSet
    conflicts: ConflictSet | None = None
    schedule: ScheduleResult | None = None
    trajectories: TrajectorySet | None = None


def plan(
    problem: Scenario,
    distances: Distances,
    configs: Mapping[str, Any],
    until: str = "trajectory",
    paths: PathSet | None = None,
    conflicts: ConflictSet | None = None,
    bounds: NDArray[np.float64] | None = None,
    progress: Callable[[str], Callable[[int, int], None] | None] | None = None,
) -> Plan:
    """The plan of ``problem`` for ``distances`` (held at the room its stations leave), with the
    stages' settings ``configs`` (by stage name: those of the stages it computes), through the
    stage ``until``.

    ``paths`` and ``conflicts``: made already for the same problem and distances (a variant
    whose paths the change does not move; one problem scheduled for several objectives), used
    instead of planning them again. The schedule's lower bound is
    ``problem``'s own, for any path (:func:`~solver.stages.schedule.bound.certified_bounds`, or
    ``bounds`` where they are made already): the planning distances only lengthen the paths;
    ``schedule.time_limit`` counts from before it, as in the schedule stage's run. Each piece is
    what the stage of that name computes from the same upstream results (the stages' own runs
    call the same functions: :func:`~solver.stages.paths.plan_paths`,
    :func:`~solver.stages.conflicts.find_conflicts`,
    :func:`~solver.stages.schedule.plan_schedule`,
    :func:`~solver.stages.trajectory.plan_trajectories`).

    ``progress(stage)``: the progress callback ``(done, total)`` of that stage's work, or None.

    Raises whatever the stages raise: :class:`~solver.errors.NoPathError`,
    :class:`~solver.errors.InfeasibleError`, :class:`~solver.errors.RunFailure`.
    """
    if until not in UNTIL:
        raise ValueError(f"plan: until must be one of {UNTIL}, got {until!r}")
    held = distances.held(problem)
    timing = held.timing(problem)
    told = progress or (lambda stage: None)
    paths = plan_paths(timing, configs["paths"], told("paths")) if paths is None else paths
    if until == "paths":
        return Plan(paths)
    conflicts = find_conflicts(timing, paths, configs["conflicts"]) if conflicts is None else conflicts
    if until == "conflicts":
        return Plan(paths, conflicts)
    cfg = configs["schedule"]
    started = time.perf_counter()  # schedule.time_limit counts from here, as in the stage's run
    if bounds is None:
        bounds = certified_bounds(problem, pool_workers(cfg, len(problem.drones)))[1]
    schedule = plan_schedule(
        timing, paths, conflicts, cfg, bounds=bounds, started=started, progress=told("schedule")
    )
    if until == "schedule":
        return Plan(paths, conflicts, schedule)
    trajectories = plan_trajectories(
        held.planning(problem), paths, conflicts, schedule, configs["trajectory"], told("trajectory"),
        timing=timing,
    )
    return Plan(paths, conflicts, schedule, trajectories)


__all__ = ["UNTIL", "Plan", "plan"]
