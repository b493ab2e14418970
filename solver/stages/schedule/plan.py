"""``plan_schedule``: the stage's computation, its verification and its comparison table."""

from __future__ import annotations

import math
import time
from contextlib import ExitStack

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure
from ...motion.at_speed import least_time
from ...pool import forking, process_pool
from ...scenario import Scenario
from ...verify import Verification, verify
from ..conflicts import ConflictSet
from ..paths import PathSet
from .config import ScheduleConfig
from .model import STRATEGIES, ScheduleResult, SolverStats, StrategyRow, Timetable, TrackPlan
from .motions import flight_motions, flown_path
from .problem import AFTER_SHARE, Problem, make_problem
from .strategies import run_strategy

FloatArray = NDArray[np.float64]


def plan_schedule(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    cfg: ScheduleConfig,
    orders: NDArray[np.int8] | None = None,
    bounds: NDArray[np.float64] | None = None,
    started: float | None = None,
    progress=None,
) -> ScheduleResult:
    """Timetable (and route) of every drone that keeps every pair out of its conflict boxes.

    ``orders`` (n_boxes,): 1 or -1 fixes a box's passing order (the ``milp`` strategy; a repair
    that keeps what it does not need to change), 0 leaves it to the solver. ``bounds``
    (n_drones,): the problem's lower bounds for any path, where ``scenario`` is a planning
    version of it (buffered distances, deadlines with room); None: ``scenario``'s own.
    ``started``: the ``time.perf_counter()`` from which ``schedule.time_limit`` counts (the
    stage's start; default: now). ``progress(done, total)``: told the seconds used of the
    budget as the solves go (:meth:`.problem.Problem.tick`).

    Raises
    ------
    InfeasibleError
        When no timetable meets the deadlines (names the drones and their deadlines).
    RunFailure
        When the solver stops without a timetable and without proving that none exists (its
        time limit), or its tie-breaking pass fails.
    """
    prob = make_problem(scenario, paths, conflicts, cfg, bounds, started, progress)
    prob.tick()
    with ExitStack() as aside:
        baseline_row = _baseline_aside(prob, aside)
        return _plan(prob, orders, baseline_row)


def _plan(prob: Problem, orders, baseline_row) -> ScheduleResult:
    scenario, conflicts, cfg = prob.scenario, prob.conflicts, prob.cfg
    chosen, first, stats = run_strategy(prob, cfg.strategy, orders)
    table = timetable(prob, chosen)
    check = verify(scenario, flight_motions(prob, chosen))
    if cfg.strategy != "none" and not check.ok:
        kind, drone, other, t, x, y, z, value, limit = check.violations[0]
        raise InfeasibleError(
            f"the {cfg.strategy} timetable failed verification ({len(check.violations)} "
            f"violations); first: {kind} of drone {drone}{' and ' + other if other else ''} at "
            f"t = {t:.2f} s near ({x:.1f}, {y:.1f}, {z:.1f}): {value:.3f} against {limit:.3f}",
            status="unverified",
        )
    slack = box_slack(prob, chosen, first) if cfg.strategy != "baseline" else np.full(len(conflicts), np.nan)
    comparison = []
    if cfg.compare:
        for strategy in STRATEGIES:
            if strategy == cfg.strategy:
                c_s, st, ver = chosen, stats, check
            elif strategy == "baseline" and baseline_row is not None:
                comparison.append(baseline_row.result())  # computed aside meanwhile
                continue
            else:
                # a budget of its own (not the stage's; alone, its solves would have 90 % of it)
                prob.deadline = time.perf_counter() + cfg.time_limit
                prob.finish = prob.deadline + AFTER_SHARE * cfg.time_limit
                try:
                    c_s, _, st = run_strategy(prob, strategy)
                except (InfeasibleError, RunFailure) as exc:  # a weaker strategy without a plan
                    comparison.append(failed_row(strategy, exc))
                    continue
                ver = verify(scenario, flight_motions(prob, c_s))
            comparison.append(strategy_row(prob, strategy, c_s, st, ver))
    objective = cfg.objective or scenario.objective
    routes = np.array([chosen[i].route for i in range(len(scenario.drones))], dtype=np.int64)
    tracks = [prob.keys.track(i, int(r)) for i, r in enumerate(routes)]
    return ScheduleResult(
        timetable=table,
        objective=objective,
        box_first=first,
        box_slack=slack,
        own_times=prob.own_times[tracks],
        bounds=prob.bounds,
        earliest=np.array([d.earliest_departure for d in scenario.drones]),
        stats=stats,
        verification=check,
        config=cfg,
        comparison=tuple(comparison),
        routes=routes,
        plans=tuple(chosen[i].flight for i in range(len(scenario.drones))),
    )


ASIDE_DRONES = 16
"""Multirotors from which the comparison's baseline is computed in a forked process while the
main strategy solves (HiGHS uses one core; ``schedule.workers`` 1: never)."""
_ASIDE: Problem | None = None
"""The problem of the forked process (set just before the fork)."""


def _baseline_aside(prob: Problem, stack: ExitStack):
    """The comparison's baseline row, computed in a forked process (a future), where it pays;
    None: computed here after the main strategy."""
    cfg = prob.cfg
    multirotors = sum(not d.fixed_speed for d in prob.scenario.drones)
    if (
        not cfg.compare
        or cfg.strategy == "baseline"
        or cfg.workers == 1
        or multirotors < ASIDE_DRONES
        or not forking()
    ):
        return None
    global _ASIDE
    _ASIDE = prob
    try:
        pool = stack.enter_context(process_pool(1, "schedule.workers", "fork"))
        return pool.submit(_baseline_row)
    finally:
        _ASIDE = None


def _baseline_row() -> StrategyRow:
    """The baseline's row of the comparison, in the forked process."""
    prob = _ASIDE
    assert prob is not None
    try:
        c_s, _, st = run_strategy(prob, "baseline")
    except (InfeasibleError, RunFailure) as exc:  # a weaker strategy without a plan
        return failed_row("baseline", exc)
    return strategy_row(prob, "baseline", c_s, st, verify(prob.scenario, flight_motions(prob, c_s)))


def timetable(prob: Problem, chosen: dict[int, TrackPlan]) -> Timetable:
    """Key points and times of every drone; a multirotor also at its holds, twice where it
    hovers (arriving, leaving)."""
    ts, ss, ps = [], [], []
    for i in range(len(prob.scenario.drones)):
        plan = chosen[i]
        if plan.flight is None:
            t = plan.arrive.copy()
            d = prob.scenario.drones[i]
            # the speed exactly, against solver round-off (a forward pass only ever delays)
            for q in range(len(t) - 1):
                t[q + 1] = max(t[q + 1], t[q] + least_time(d, plan.s[q + 1] - plan.s[q]))
            ts.append(t)
            ss.append(plan.s)
            ps.append(plan.points)
            continue
        path = flown_path(prob.paths, i, plan.route, plan.flight)
        s = np.unique(np.concatenate([plan.s, [h.s for h in plan.flight.holds]]))
        dep = plan.flight.departure
        arrive = dep + plan.profile.time(s)
        leave = dep + plan.profile.time(s, leave=True)
        rows_s, rows_t = [], []
        for q in range(len(s)):
            rows_s.append(s[q])
            rows_t.append(arrive[q])
            if leave[q] > arrive[q] + 1e-9:
                rows_s.append(s[q])
                rows_t.append(leave[q])
        s_out, t_out = np.array(rows_s), np.array(rows_t)
        keep = np.r_[True, np.diff(t_out) > 1e-12]
        s_out, t_out = s_out[keep], t_out[keep]
        ts.append(t_out)
        ss.append(s_out)
        ps.append(path.position(s_out))
    return Timetable(prob.scenario.drone_ids, tuple(ss), tuple(ts), tuple(ps))


def box_slack(prob: Problem, chosen: dict[int, TrackPlan], first: NDArray[np.int8]) -> FloatArray:
    """Slack of each box's chosen side [s]: the other drone's entry less this one's exit (less
    the buffer); NaN for a box of a route that was not chosen."""
    out = np.full(len(prob.conflicts), np.nan)
    tau = prob.cfg.time_gap
    keys = prob.keys
    plans = {keys.track(i, p.route): p for i, p in chosen.items()}
    for b in range(len(prob.conflicts)):
        ti, tj = (int(x) for x in keys.box_tracks[b])
        if ti not in plans or tj not in plans:
            continue
        a1, a2, b1, b2 = (int(x) for x in keys.box_keys[b])
        i_first = plans[tj].leave[b1] - (plans[ti].arrive[a2] + tau)
        j_first = plans[ti].leave[a1] - (plans[tj].arrive[b2] + tau)
        if first[b] == 1:
            out[b] = i_first
        elif first[b] == -1:
            out[b] = j_first
        else:
            out[b] = max(i_first, j_first)
    return out


def strategy_row(
    prob: Problem, strategy: str, chosen: dict, stats: SolverStats, ver: Verification
) -> StrategyRow:
    n = len(prob.scenario.drones)
    arr = np.array([chosen[i].arrival for i in range(n)])
    dep = np.array([chosen[i].departure for i in range(n)])
    bound = float(np.max(np.array([d.earliest_departure for d in prob.scenario.drones]) + prob.bounds))
    return StrategyRow(
        strategy=strategy,
        makespan=float(arr.max()),
        total_time=float((arr - dep).sum()),
        sum_of_arrivals=float(arr.sum()),
        delay_over_bound=float(arr.max() - bound),
        solve_time_s=stats.solve_time_s,
        separation_violations=ver.count("separation"),
        clearance_violations=ver.count("clearance"),
        min_separation=ver.min_separation,
        status=stats.status,
        sight_violations=ver.count("line_of_sight"),
    )


def failed_row(strategy: str, exc: Exception) -> StrategyRow:
    """The row of a strategy that found no plan: ``infeasible`` where it proved there is none
    (for its own model), ``not_found`` where it only gave up."""
    nan = math.nan
    status = getattr(exc, "status", "infeasible") if isinstance(exc, InfeasibleError) else "not_found"
    return StrategyRow(strategy, nan, nan, nan, nan, nan, 0, 0, nan, status)
