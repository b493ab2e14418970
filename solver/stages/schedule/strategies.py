"""The strategies: ``milp`` (by components), ``prioritized``, ``baseline`` and ``none``."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure, SearchStopped
from ...motion.at_speed import least_time
from .baseline import baseline
from .flips import REALIZE_S, flip_search, plan_rank
from .flips import applies as flips_apply
from .lns import improve, stats_after
from .milp import TIE_TOLERANCE, objective_value, solve_milp
from .model import STOPPED, Result, SolverStats, TrackPlan, relative_gap, unbounded_stats
from .place import FixedTimes, place_one
from .problem import Problem, least_makespan, track_feasible
from .reinsert import better, reinsert, round_score
from .senses import one_sense_routes
from .tracks import realize

FloatArray = NDArray[np.float64]
SEPARABLE = {"makespan", "total_time", "sum_of_arrivals"}
"""Objectives whose optimum over the whole fleet is the optimum of each component: the largest
of their makespans, or the sum of their sums."""


def run_strategy(prob: Problem, strategy: str, orders: NDArray[np.int8] | None = None) -> Result:
    if strategy == "none":
        return _none(prob)
    if strategy == "milp":
        return milp_then_lns(prob, orders)
    if strategy == "baseline":
        if "baseline" not in prob.runs:
            prob.runs["baseline"] = baseline(prob)
        return prob.runs["baseline"]
    if "prioritized" not in prob.runs:
        prob.runs["prioritized"] = prioritized(prob)
    return _outcome(prob.runs["prioritized"])


START_SHARE = 0.7
"""Share of the time budget left that the prioritized start of a large MILP may take."""
LNS_SHARE = 0.5
"""Share of the budget that the large-neighbourhood search after the MILP may take
(``schedule.lns_size`` above 0)."""
ROUND_SHARE = 0.5
"""Share of the time budget left that the first route round (every drone on route 0) may
take; the second round has the rest."""


def _prioritized_start(
    prob: Problem, allowed: dict[int, set[int]] | None, until: float, share: float = START_SHARE
) -> Result:
    """The prioritized plan on the routes ``allowed`` (a start for the MILP of those routes),
    within ``share`` of the time left until ``until``."""
    now = time.perf_counter()
    until = now + share * max(until - now, 0.0)
    key = "prioritized"  # the comparison's row, when every route is allowed
    if allowed is not None:
        key = ("prioritized", tuple(sorted((i, tuple(sorted(r))) for i, r in allowed.items())))
    if key not in prob.runs:
        try:
            prob.runs[key] = prioritized(prob, allowed, until)
        except (InfeasibleError, RunFailure) as exc:
            prob.runs[key] = exc  # (so that a failed start is not made twice)
    return _outcome(prob.runs[key])


def _outcome(run):
    """A strategy's result kept in ``Problem.runs``, or the failure kept there raised again."""
    if isinstance(run, Exception):
        raise run
    return run


def _none(prob: Problem) -> Result:
    """Everyone leaves at its earliest departure and flies its fastest: shows what goes wrong."""
    n = len(prob.scenario.drones)
    chosen = {}
    for i in range(n):
        k = prob.keys.of(i)[0]
        d = prob.scenario.drones[i]
        if k in prob.timings:
            chosen[i] = realize(prob, k, 0, d.earliest_departure, np.zeros(len(prob.timings[k].holds)))
        else:
            times = d.earliest_departure + least_time(d, prob.keys.s[k])
            chosen[i] = TrackPlan(0, prob.keys.s[k], prob.keys.points[k], times, times.copy())
    stats = unbounded_stats("none", "-", "feasible", objective_value(prob, chosen, list(range(n))))
    return chosen, np.zeros(len(prob.conflicts), dtype=np.int8), stats


def priority(prob: Problem) -> list[int]:
    """Drones in the order the prioritized and baseline strategies place them: decreasing least
    flight time (``priority: length``), or scenario order."""
    n = len(prob.scenario.drones)
    if prob.cfg.priority == "order":
        return list(range(n))
    first = [prob.keys.of(i)[0] for i in range(n)]
    return sorted(range(n), key=lambda i: (-prob.durations[first[i]], prob.scenario.drones[i].id))


def prioritized(
    prob: Problem, allowed: dict[int, set[int]] | None = None, until: float | None = None
) -> Result:
    """The ``prioritized`` strategy: drones in priority order, each with the earlier ones fixed
    (seen through the model's bounds of their times, so that the plan is a solution of the whole
    MILP too); on the routes ``allowed`` (default: all). Up to ``priority_passes`` passes, each
    after the first in decreasing order of the time each drone lost in the pass before; the best
    is kept (a tie keeps the earlier). Then the best pass's order is tried on each route set of
    one sense (:func:`~.senses.one_sense_routes`: every drone keeping the obstacles on its left,
    or on its right), and where that does better, up to ``priority_passes - 1`` passes more on
    its routes, as above. The first pass makes the plan: each of its solves gets a whole
    ``time_limit`` of its own, whatever is left of the stage's budget (see
    :func:`_prioritized_pass`).
    The later passes share the time until ``until`` (default: the stage's deadline): one is
    begun only if the one before would fit in what is left, each of its solves gets an even
    share of that time, and a pass one of whose solves stops without a placement is dropped."""
    until = prob.deadline if until is None else until
    n = len(prob.scenario.drones)
    cfg = prob.cfg
    best: Result | None = None
    best_order: list[int] = []
    best_routes = allowed
    last = 0.0  # [s] what the last pass took
    total_time, solves = 0.0, 0

    def one_pass(order: list[int], routes) -> Result | None:
        """A pass if it fits in the time left (None: it would not, or it found no plan)."""
        nonlocal best, best_order, best_routes, last, total_time, solves
        began = time.perf_counter()
        if best is not None and began + last > until and not cfg.node_limit:
            return None  # it would not end within the budget (by count under a node limit)
        try:
            result = _prioritized_pass(prob, order, routes, None if best is None else until)
        except (InfeasibleError, SearchStopped):
            if best is None:
                raise
            return None  # this order cannot meet a deadline that an earlier one met, or not in time
        total_time += result[2].solve_time_s
        solves += result[2].solves
        last = time.perf_counter() - began
        if best is None or result[2].objective < best[2].objective - TIE_TOLERANCE:
            best, best_order, best_routes = result, list(order), routes
        return result

    def reorder(order: list[int], routes, result: Result, passes: int) -> None:
        """Up to ``passes`` more passes on ``routes``, each in decreasing order of the time each
        drone lost in the passes so far (from ``result``, the pass in ``order``)."""
        seen = {tuple(order)}
        waited = np.zeros(n)
        for _ in range(passes):
            lost = prob.lost(result[0])
            if lost.max(initial=0.0) <= 1e-6:
                return  # nobody waits: no order does better
            waited += lost
            order = sorted(order, key=lambda i: -waited[i])  # stable: ties keep the last order
            if tuple(order) in seen:
                return
            seen.add(tuple(order))
            found = one_pass(order, routes)
            if found is None:
                return
            result = found

    order = priority(prob)
    first = one_pass(order, allowed)
    assert first is not None
    reorder(order, allowed, first, cfg.priority_passes - 1)
    # then the best order with one sense for everyone, and passes on the better of them
    nobody_waits = prob.lost(best[0]).max(initial=0.0) <= 1e-6
    for sense in [] if nobody_waits else one_sense_routes(prob, allowed):
        tried = best
        found = one_pass(best_order, sense)
        if found is not None and best is not tried:
            reorder(best_order, sense, found, cfg.priority_passes - 1)
    assert best is not None
    fixed, first_orders, stats = _reinserted(prob, best, best_order, best_routes, until, nobody_waits)
    total_time += stats.solve_time_s - best[2].solve_time_s
    return fixed, first_orders, dataclasses.replace(stats, solve_time_s=total_time, solves=solves)


FLIP_SHARE = 0.35
"""Share of the time left that the flip search after the reinsertion rounds has at least (they
have the rest; the search also has what they leave)."""
CYCLE_SHARE = 0.25
"""Share of the time the rounds and the search began with that must be left after the search
for another round of both (when the search found a better plan)."""


def _reinserted(
    prob: Problem, best: Result, order: list[int], routes, until: float, nobody_waits: bool
) -> Result:
    """The best pass ``best`` (in ``order``, on ``routes``) after ``schedule.reinsert_rounds``
    rounds of :func:`.reinsert.reinsert` (the drones the last waits for placed again: large
    changes) and a flip search (:func:`.flips.flip_search`, ``schedule.flip_steps``: the passing
    orders of the critical paths, timed exactly), and both again while the search finds a better
    plan, the turn set a new best by the rounds' measure (:func:`.reinsert.better`) or the
    search's (:func:`.flips.plan_rank`), and :data:`CYCLE_SHARE` of the time is left; until
    ``until``, its solve time counting them."""
    fixed, first_orders, stats = best
    cfg = prob.cfg
    flips = cfg.flip_steps > 0 and not nobody_waits and flips_apply(prob, fixed)
    if nobody_waits or not (flips or cfg.reinsert_rounds):
        return best
    began = time.perf_counter()
    total = until - began
    everyone = list(range(len(fixed)))
    reached, ranked = round_score(prob, fixed, everyone), plan_rank(fixed)  # the best of each so far
    while True:
        if cfg.reinsert_rounds:
            now = time.perf_counter()
            rounds_until = now + (1.0 - FLIP_SHARE) * max(until - now, 0.0) if flips else until
            fixed, first_orders, _ = reinsert(
                prob, fixed, first_orders, order, routes, cfg.reinsert_rounds, rounds_until
            )
        if not flips:
            break
        # (ending in time: its plan is realized after its steps)
        last = until - REALIZE_S * len(fixed)
        fixed, first_orders, gains = flip_search(prob, fixed, first_orders, last, cfg.flip_steps)
        if not gains or not cfg.reinsert_rounds or until - time.perf_counter() < CYCLE_SHARE * total:
            break
        # the search ranks plans by their latest arrivals, the rounds by the objective and the
        # sum of arrivals: another turn only where the turn set a new best by one of them, or
        # the two can trade one plan for another until the budget ends (window_6 with flight
        # levels: 897 turns, 45 s, for 23 binaries). Each best only falls, on a grid of 1e-6 s
        score, rank = round_score(prob, fixed, everyone), plan_rank(fixed)
        lower = better(score, reached)
        if not (lower or rank < ranked):
            break
        reached = score if lower else reached
        ranked = min(rank, ranked)
    return fixed, first_orders, dataclasses.replace(
        stats, objective=objective_value(prob, fixed, everyone),
        solve_time_s=stats.solve_time_s + time.perf_counter() - began,
    )


def _prioritized_pass(
    prob: Problem, order: list[int], allowed: dict[int, set[int]] | None, until: float | None
) -> Result:
    """One pass of :func:`prioritized`: the drones placed in ``order``, each solve within an
    even share of the time left until ``until``; None, the first pass: each within a whole
    ``time_limit`` of its own, so that the budget spent neither leaves the plan unmade nor
    makes it with placements cut short. (They end when solved, each in under 2 s on the
    200-drone forest; cut to the least limit once the budget was spent, its last placements
    stopped short and the plan came out at 179-209 s as the machine's load went.)"""
    n = len(prob.scenario.drones)
    cfg = prob.cfg
    fixed: dict[int, TrackPlan] = {}
    first = np.zeros(len(prob.conflicts), dtype=np.int8)
    # each placement solved is one drone's optimum, not the plan's: the plan is feasible
    total_time, worst, variables, binaries, constraints = 0.0, "feasible", 0, 0, 0
    times = FixedTimes(prob)
    for k, i in enumerate(order):
        limit = cfg.time_limit if until is None else prob.limit(until, 1.0 / (len(order) - k))
        fixed[i], picked, stats = place_one(prob, i, fixed, allowed, times, limit)
        prob.tick()
        first = np.where(picked != 0, picked, first)
        total_time += stats.solve_time_s
        variables += stats.variables
        binaries += stats.binaries
        constraints += stats.constraints
        if stats.status != "optimal":
            worst = stats.status
    stats = SolverStats(
        "prioritized",
        cfg.solver,
        worst,
        objective_value(prob, fixed, list(range(n))),
        math.nan,
        math.nan,
        total_time,
        variables,
        binaries,
        constraints,
        n,
    )
    return fixed, first, stats


def components(prob: Problem) -> list[list[int]]:
    """The drones joined, directly or through others, by a conflict box or a coupling; each
    component sorted, components in the order of their first drone."""
    n = len(prob.scenario.drones)
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    links = [tuple(map(int, p)) for p in prob.conflicts.pairs] + [c.drones for c in prob.scenario.couplings]
    for i, j in links:
        a, b = root(i), root(j)
        if a != b:
            parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def _separable(prob: Problem) -> bool:
    """Whether the objective's optimum over the fleet is each component's (see SEPARABLE): a max
    and a sum together do not separate (a component off the makespan would trade its own sum
    for a makespan that does not count)."""
    return set(prob.weights) <= SEPARABLE and (len(prob.weights) == 1 or "makespan" not in prob.weights)


def _warm_started(prob: Problem) -> bool:
    """Whether the problem has ``warm_start`` passing orders or more: its MILP is then solved in
    one round, every route open, started from the prioritized plan."""
    orders_total = len(np.unique(prob.conflicts.group)) if len(prob.conflicts) else 0
    return bool(prob.cfg.warm_start) and orders_total >= prob.cfg.warm_start


def milp_then_lns(prob: Problem, orders: NDArray[np.int8] | None) -> Result:
    """The ``milp`` strategy: :func:`milp_by_components`, and where it stops short of proven
    optimality with ``schedule.lns_size`` above 0, the large-neighbourhood search of :mod:`.lns`
    in the last :data:`LNS_SHARE` of what the prioritized start (made first, on its share of the
    whole budget) leaves (not in a repair that keeps passing orders)."""
    cfg = prob.cfg
    if not cfg.lns_size or orders is not None or not _separable(prob):
        return milp_by_components(prob, orders)
    if _warm_started(prob) and cfg.solver == "highs":
        # the prioritized start first, on its share of the whole budget (as without the search):
        # the MILP and the search then share what it leaves. (Split first, the 100-drone
        # forest's third pass, 139.35 s against 157.61 s, no longer fitted)
        try:
            _prioritized_start(prob, None, prob.deadline)
        except (InfeasibleError, RunFailure):
            pass  # kept: milp_rounds then goes on without a start, as ever
    now = time.perf_counter()
    chosen, first, stats = milp_by_components(
        prob, orders, until=now + (1 - LNS_SHARE) * max(prob.deadline - now, 0.0)
    )
    if stats.status == "optimal":
        return chosen, first, stats
    began = time.perf_counter()
    chosen, first, _ = improve(prob, chosen, first, prob.deadline, cfg.lns_size)
    return chosen, first, stats_after(stats, prob, chosen, time.perf_counter() - began)


def milp_by_components(prob: Problem, orders: NDArray[np.int8] | None, until: float | None = None) -> Result:
    """The ``milp`` strategy. With alternative routes, in two rounds that keep the MILP small
    where the routes do not pay: first every drone on its route 0 (a drone of a coupling on any
    of its routes: there the side is the question); then, if some drones lose time against
    their own time-optimal flight, every drone of their components (:func:`components`) may
    take any route, started from the first round's plan, which stays in reach: the better of
    the two is kept. The first round may take :data:`ROUND_SHARE` of the stage's time budget,
    the second the rest; a first round stopped by its limit is kept as it is. A problem with
    ``warm_start`` passing orders or more is solved in one round with every route open, started
    from the prioritized plan on every route (a first round on route 0 stopped by the limit could
    end worse than that plan). Each round is :func:`milp_rounds`."""
    n = len(prob.scenario.drones)
    many = [i for i in range(n) if len(prob.keys.of(i)) > 1]
    if not many or _warm_started(prob):
        # a large problem in one round, every route open, started from the prioritized plan on
        # every route: so that a search the time limit stops is never worse than that plan
        return milp_rounds(prob, orders, until=until)
    coupled = {i for c in prob.scenario.couplings for i in c.drones}
    base = {i: {0} for i in many if i not in coupled}
    now = time.perf_counter()
    until = prob.deadline if until is None else until
    first_until = now + ROUND_SHARE * (until - now)
    try:
        chosen, first, stats = milp_rounds(prob, orders, base, until=first_until)
    except InfeasibleError:
        return milp_rounds(prob, orders, until=until)
    if stats.status != "optimal":
        return chosen, first, stats  # the larger problem would not do better within the limit
    losing = set(np.flatnonzero(prob.lost(chosen) > 1e-3).tolist())
    unlock = {i for part in components(prob) if set(part) & losing for i in part}
    if not unlock & set(base):
        return chosen, first, stats
    wider = {i: r for i, r in base.items() if i not in unlock}
    again, first2, stats2 = milp_rounds(prob, orders, wider, start=(chosen, first), until=until)
    total = stats.solve_time_s + stats2.solve_time_s
    better = stats2.objective < stats.objective - TIE_TOLERANCE  # a tie keeps round 1
    pick = (again, first2, stats2) if better else (chosen, first, stats)
    # the plan kept is a solution of round 2's model (round 1's plan is its start), which is
    # the problem as posed: its status and bound are what is proven of the plan, also when
    # round 1 was optimal on its narrower model
    objective = pick[2].objective
    bound = stats2.best_bound
    merged = SolverStats(
        stats2.strategy, stats2.solver, stats2.status, objective, bound,
        relative_gap(objective, bound), total, stats2.variables, stats2.binaries,
        stats2.constraints, stats.solves + stats2.solves,
    )
    return pick[0], pick[1], merged


BOXES_PER_SECOND = 3000.0
"""Conflict boxes of a MILP per second of what it costs at least once begun, for the rule that
a MILP started from the prioritized plan is not built when less time is left: on the 200-drone
forest (171,686 boxes) 14.5 s of building, 22 s in HiGHS at a limit of 0.5 s (its presolve)
and 27 s of tie-breaking LP, 64 s in all, where 11 s were left and the plan was the start's."""


def milp_rounds(
    prob: Problem,
    orders: NDArray[np.int8] | None,
    allowed: dict[int, set[int]] | None = None,
    start: tuple[dict[int, TrackPlan], NDArray[np.int8]] | None = None,
    until: float | None = None,
) -> Result:
    """One MILP, or one per component (:func:`components`) when ``split`` is on and the
    objective is separable; each started from ``start``, or from the prioritized timetable when
    it has ``warm_start`` binaries or more. The solves share the time until ``until`` (default:
    the stage's deadline): the prioritized start :data:`START_SHARE` of it, each component a
    share of what is left by its passing orders (plus one) against those of the components after
    it; but a component started from the prioritized plan when what is left of the budget would
    not build it (:data:`BOXES_PER_SECOND`; not under a node limit) is not built: the start
    stands for it, status ``time_limit``, no bound. Where what the start's share would leave
    could not build the whole MILP, the start has all of the time."""
    cfg = prob.cfg
    until = prob.deadline if until is None else until
    n = len(prob.scenario.drones)
    parts = components(prob) if cfg.split and _separable(prob) else [list(range(n))]
    big = _warm_started(prob)
    if len(parts) == 1 and not big:
        limit = prob.limit(until)
        return solve_milp(
            prob, list(range(n)), {}, orders=orders, start=start, time_limit=limit, allowed=allowed
        )
    if start is None and big and cfg.solver == "highs" and orders is None:
        # (with passing orders kept, a repair's, the prioritized plan would not fit them: the
        # MILP has the whole budget instead)
        # all of the time where what START_SHARE would leave could not build the MILP
        left = (1.0 - START_SHARE) * max(until - time.perf_counter(), 0.0)
        share = 1.0 if len(prob.conflicts) / BOXES_PER_SECOND > left and not cfg.node_limit else START_SHARE
        try:
            pri, pri_first, _ = _prioritized_start(prob, allowed, until, share)
            start = (pri, pri_first)
        except (InfeasibleError, RunFailure):  # none, or one of its solves stopped at the limit
            start = None
        if start is not None and (proven := _at_least_makespan(prob, start[0])) is not None:
            return start[0], start[1], proven
    box_drones = prob.conflicts.pairs[:, 0] if len(prob.conflicts) else np.zeros(0, dtype=np.int64)
    chosen: dict[int, TrackPlan] = {}
    first = np.zeros(len(prob.conflicts), dtype=np.int8)
    stats_all: list[SolverStats] = []
    weights = [
        1 + len(np.unique(prob.conflicts.group[np.isin(box_drones, part)])) for part in parts
    ]  # passing orders plus one
    for k, part in enumerate(parts):
        mine = np.isin(box_drones, part)
        binaries = weights[k] - 1
        use = start if start is not None and (binaries >= cfg.warm_start or allowed is not None) else None
        limit = prob.limit(until, weights[k] / sum(weights[k:]))
        boxes = int(np.count_nonzero(mine))
        if use is not None and time.perf_counter() + boxes / BOXES_PER_SECOND >= until and not cfg.node_limit:
            # what the start left would not build the model: a search begun now would have the
            # least limit after its building (see BOXES_PER_SECOND): its start stands, proven
            # nothing
            c, f = {i: use[0][i] for i in part}, use[1]
            st = SolverStats(
                strategy="milp", solver=cfg.solver, status="time_limit",
                objective=objective_value(prob, c, part), best_bound=math.nan, gap=math.nan,
                solve_time_s=0.0, variables=0, binaries=binaries, constraints=0, solves=0,
            )  # (its binaries counted: a part without any would count its objective as its bound)
        else:
            c, f, st = solve_milp(
                prob, part, {}, objective_drones=part, orders=orders, start=use, time_limit=limit,
                allowed=allowed,
            )
        chosen.update(c)
        first = np.where(mine, f, first)
        stats_all.append(st)
    if len(stats_all) == 1:
        return chosen, first, stats_all[0]
    return chosen, first, _combined_stats(prob, chosen, stats_all)


def _at_least_makespan(prob: Problem, plans: dict[int, TrackPlan]) -> SolverStats | None:
    """The statistics of ``plans`` proven optimal without a search, or None: with a makespan
    objective, when they land by the latest of the drones' earliest arrivals alone (each at its
    earliest departure on its fastest usable route), which bounds every timetable of the model."""
    if set(prob.weights) != {"makespan"}:
        return None
    n = len(prob.scenario.drones)
    bound = least_makespan(prob)
    objective = objective_value(prob, plans, list(range(n)))
    if objective > bound + TIE_TOLERANCE:
        return None
    binaries = len(np.unique(prob.conflicts.group)) if len(prob.conflicts) else 0
    return SolverStats(
        strategy="milp", solver=prob.cfg.solver, status="optimal", objective=objective,
        best_bound=bound, gap=relative_gap(objective, bound), solve_time_s=0.0, variables=0,
        binaries=binaries, constraints=0, solves=0,
    )


def _combined_stats(prob: Problem, chosen: dict[int, TrackPlan], stats_all: list[SolverStats]) -> SolverStats:
    """The statistics of the components' solves as one: the whole plan's objective, the
    largest (makespan) or summed bound, the worst status, the sums of the rest."""
    objective = objective_value(prob, chosen, list(range(len(prob.scenario.drones))))
    # a component without binaries is an LP: its optimum is its bound
    bounds = [
        st.objective if not math.isfinite(st.best_bound) and st.binaries == 0 else st.best_bound
        for st in stats_all
    ]
    if any(not math.isfinite(b) for b in bounds):
        bound = math.nan
    else:
        bound = max(bounds) if "makespan" in prob.weights else float(sum(bounds))
    order = ("optimal", "feasible", *STOPPED)
    worst = max((st.status for st in stats_all), key=lambda x: order.index(x) if x in order else len(order))
    return SolverStats(
        strategy="milp",
        solver=prob.cfg.solver,
        status=worst,
        objective=objective,
        best_bound=bound,
        gap=relative_gap(objective, bound),
        solve_time_s=sum(st.solve_time_s for st in stats_all),
        variables=sum(st.variables for st in stats_all),
        binaries=sum(st.binaries for st in stats_all),
        constraints=sum(st.constraints for st in stats_all),
        solves=len(stats_all),
    )


__all__ = [
    "SEPARABLE",
    "baseline",
    "components",
    "milp_by_components",
    "prioritized",
    "run_strategy",
    "track_feasible",
]
