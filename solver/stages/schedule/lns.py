"""Large-neighbourhood search on a timetable the MILP could not close: the makespan's drone and
the drones it waits for solved again by the MILP, every other drone fixed.

Each round takes the drone that lands last (its lost time above zero: it waits) and a
neighbourhood of at most ``size`` drones around it: the drones it gives way to at a box (passing
second), then theirs, breadth first, then the drones it shares any box with. Those drones are
the free drones of :func:`~.milp.solve_milp`, the others fixed as data (seen through the model's
bounds of their times, as in the prioritized strategy), started from the current plan, which
is a solution of that model: a round never ends worse. A round that does not lower the
objective doubles the neighbourhood (up to ``LARGEST``); one that does starts again from
``size``. The rounds stop at ``until``, or when the last drone lands without waiting.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure
from .milp import TIE_TOLERANCE, objective_value, solve_milp
from .model import SolverStats, TrackPlan, relative_gap
from .problem import Problem

LARGEST = 40
"""Most drones in one neighbourhood."""


def neighbourhood(
    prob: Problem, plans: dict[int, TrackPlan], first: NDArray[np.int8], centre: int, size: int
) -> list[int]:
    """At most ``size`` drones around ``centre``: those it gives way to, breadth first, then those
    it shares a box with (see the module docstring), ``centre`` first."""
    pairs = np.asarray(prob.conflicts.pairs, dtype=np.int64).reshape(-1, 2)
    keys = prob.keys
    flown = np.array([plans[i].route for i in range(len(plans))])
    route_of = np.array([r for _, r in keys.tracks], dtype=np.int64)
    tracks = np.asarray(keys.box_tracks, dtype=np.int64).reshape(-1, 2)
    # the boxes of the routes flown
    on = (route_of[tracks[:, 0]] == flown[pairs[:, 0]]) & (route_of[tracks[:, 1]] == flown[pairs[:, 1]])
    chosen = [centre]
    seen = {centre}
    queue = [centre]
    while queue and len(chosen) < size:
        i = queue.pop(0)
        mine = on & ((pairs[:, 0] == i) | (pairs[:, 1] == i))
        ahead = []
        for b in np.flatnonzero(mine):
            a, c = int(pairs[b, 0]), int(pairs[b, 1])
            other = c if a == i else a
            passes_first = (first[b] == 1 and a == other) or (first[b] == -1 and c == other)
            if passes_first and other not in seen:
                ahead.append(other)
        for j in sorted(set(ahead), key=lambda j: -plans[j].arrival):
            if j not in seen and len(chosen) < size:
                seen.add(j)
                chosen.append(j)
                queue.append(j)
    if len(chosen) < size:
        mine = on & np.isin(pairs, chosen).any(axis=1)
        near = {int(x) for x in pairs[mine].ravel()} - seen
        for j in sorted(near, key=lambda j: -plans[j].arrival)[: size - len(chosen)]:
            chosen.append(j)
    return chosen


def improve(
    prob: Problem, plans: dict[int, TrackPlan], first: NDArray[np.int8], until: float, size: int
) -> tuple[dict[int, TrackPlan], NDArray[np.int8], int]:
    """The plans and passing orders after the rounds (see the module docstring), and how many
    rounds lowered the objective."""
    n = len(prob.scenario.drones)
    everyone = list(range(n))
    plans, first = dict(plans), first.copy()
    best = objective_value(prob, plans, everyone)
    width, gains = size, 0
    while time.perf_counter() < until and width <= min(LARGEST, n):
        lost = prob.lost(plans)
        centre = max(everyone, key=lambda i: (plans[i].arrival, -i))
        if lost[centre] <= 1e-6:
            break  # the last drone lands without waiting: no neighbourhood of it does better
        free = neighbourhood(prob, plans, first, centre, width)
        fixed = {i: p for i, p in plans.items() if i not in free}
        limit = max(until - time.perf_counter(), 0.0)
        try:
            free = sorted(free)
            got, picked, _ = solve_milp(
                prob, free, fixed, objective_drones=free, start=(plans, first), time_limit=limit
            )
        except (InfeasibleError, RunFailure):
            width *= 2
            continue
        trial = {**plans, **got}
        value = objective_value(prob, trial, everyone)
        if value < best - TIE_TOLERANCE:
            plans, best, gains, width = trial, value, gains + 1, size
            first = np.where(picked != 0, picked, first)
        else:
            width *= 2
    return plans, first, gains


def stats_after(
    stats: SolverStats, prob: Problem, plans: dict[int, TrackPlan], seconds: float
) -> SolverStats:
    """``stats`` of the MILP with the objective of the improved plans: its best bound still holds
    (it bounds every timetable of the model), its status stays (nothing more is proven)."""
    objective = objective_value(prob, plans, list(range(len(prob.scenario.drones))))
    return dataclasses.replace(
        stats, objective=objective, gap=relative_gap(objective, stats.best_bound),
        solve_time_s=stats.solve_time_s + seconds,
    )
