"""The flip search over passing orders (solver/stages/schedule/flips.py): its timing of fixed
orders against the whole MILP with those orders fixed, solved by HiGHS (the oracle), and the
search's plans against the verifier."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from solver.errors import InfeasibleError
from solver.scenario import parse_scenario
from solver.scenario.generate import generate
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, make_problem, strategies
from solver.stages.schedule.flips import _rows_kept, applies, flip_search, order_graph
from solver.stages.schedule.milp import solve_milp
from solver.stages.schedule.motions import flight_motions
from solver.verify import verify

TOL = 1e-4
"""[s] HiGHS's timetables are optimal to its tolerances and its tie-breaking LP's: up to 1.4e-5 s
later than the least timing at the end of a chain of 10 drones."""


@functools.cache
def _planned(n: int, seed: int):
    scenario = parse_scenario(generate("swap", n, None, seed))
    # on one level (no flight levels) the swap's first pass is poor: what the search is for
    paths = plan_paths(scenario, PathsConfig(workers=1, flight_levels=False))
    return scenario, paths, find_conflicts(scenario, paths, ConflictsConfig())


def _problem(n: int = 10, seed: int = 4, **cfg):
    return make_problem(*_planned(n, seed), ScheduleConfig(workers=1, **cfg))


@functools.cache
def _first_pass(n: int = 10, seed: int = 4):
    prob = _problem(n, seed)
    return strategies._prioritized_pass(prob, strategies.priority(prob), None, None)[:2]


def _milp_with(prob, plans, orders):
    """HiGHS on the whole MILP with every drone on its route and every box's order fixed."""
    everyone = list(range(len(plans)))
    allowed = {i: {plans[i].route} for i in everyone}
    chosen, _, stats = solve_milp(prob, everyone, {}, orders=orders, time_limit=60.0, allowed=allowed)
    assert stats.status == "optimal"
    return np.array([chosen[i].arrival for i in everyone])


def test_the_least_timing_of_fixed_orders_is_the_milps_optimum_with_them_fixed():
    # the least solution gives every drone its earliest arrival at once: HiGHS's least makespan
    # and least sum of arrivals with the same orders are its largest arrival and its sum; a
    # random flip of a few groups is infeasible exactly when HiGHS finds no timetable
    plans, first = _first_pass()
    rng = np.random.default_rng(0)
    by_makespan, by_sum = _problem(), _problem(objective="sum_of_arrivals")
    graph = order_graph(by_makespan, plans, first)
    groups = np.unique(by_makespan.conflicts.group[graph.boxes])
    infeasible = 0
    for trial in range(10):
        sense = graph.sense.copy()
        if trial:
            flipped = rng.choice(groups, size=3, replace=False)
            graph.sense[flipped] *= -1
        arrivals = graph.arrivals()
        orders = np.zeros_like(first)
        orders[graph.boxes] = graph.sense[by_makespan.conflicts.group[graph.boxes]]
        graph.sense = sense
        if arrivals is None:
            infeasible += 1
            with pytest.raises(InfeasibleError):
                _milp_with(by_makespan, plans, orders)
            continue
        assert _milp_with(by_makespan, plans, orders).max() == pytest.approx(arrivals.max(), abs=TOL)
        assert _milp_with(by_sum, plans, orders).sum() == pytest.approx(arrivals.sum(), abs=TOL * len(plans))
    assert 0 < infeasible < 9  # (both kinds of orders were tried)


def test_the_latest_timing_keeps_each_least_arrival_and_never_leaves_earlier():
    plans, first = _first_pass()
    graph = order_graph(_problem(), plans, first)
    graph.arrivals()
    least = graph.value.copy()
    latest = graph.latest()
    assert np.all(latest >= least)
    assert np.array_equal(latest[graph.ends], least[graph.ends])
    assert np.any(latest[graph.offsets[:-1]] > least[graph.offsets[:-1]] + 1e-3)  # waits on the ground


def test_the_flip_search_lowers_a_pass_and_its_plan_is_verified_and_kept_by_the_milp():
    prob = _problem()
    plans, first = _first_pass()
    assert applies(prob, plans)
    before = max(p.arrival for p in plans.values())
    better, orders, gains = flip_search(prob, plans, first, float("inf"), 3000)
    after = max(p.arrival for p in better.values())
    assert gains >= 1 and after < before - 1.0
    assert verify(prob.scenario, flight_motions(prob, better)).ok
    graph = order_graph(prob, better, orders)
    assert np.all(orders[graph.boxes] != 0) and _rows_kept(prob, better, graph.boxes, orders)
    # the plan is the least makespan of its orders: HiGHS with them fixed does no better
    assert _milp_with(prob, better, orders).max() == pytest.approx(after, abs=TOL)
    assert all(better[i].departure >= prob.scenario.drones[i].earliest_departure for i in better)


def test_a_search_without_a_step_or_time_returns_the_plan_as_given():
    prob = _problem()
    plans, first = _first_pass()
    for until, steps in ((float("inf"), 0), (0.0, 3000)):
        same, orders, gains = flip_search(prob, plans, first, until, steps)
        assert gains == 0 and same is plans and orders is first


def test_the_search_applies_to_a_makespan_objective_and_highs_only():
    plans, _ = _first_pass()
    assert applies(_problem(), plans)
    assert not applies(_problem(objective="sum_of_arrivals"), plans)
    assert not applies(_problem(objective="total_time"), plans)
    assert not applies(_problem(solver="cbc"), plans)  # (its rows keep more slack than GUARD)


def test_orders_missing_on_a_box_flown_leave_the_plan_as_given():
    prob = _problem()
    plans, first = _first_pass()
    graph = order_graph(prob, plans, first)
    holed = first.copy()
    holed[graph.boxes[0]] = 0
    with pytest.raises(ValueError, match="one order per group"):
        order_graph(prob, plans, holed)
    same, orders, gains = flip_search(prob, plans, holed, float("inf"), 3000)
    assert gains == 0 and same is plans and orders is holed
