"""One multirotor placed among fixed drones by the sweep (solver/stages/schedule/place.py), against
the single-drone MILP solved by HiGHS (the oracle), and the reinsertion that builds on it
(solver/stages/schedule/reinsert.py)."""

from __future__ import annotations

import functools
import time

import numpy as np
import pytest

from solver.scenario import parse_scenario
from solver.scenario.generate import generate
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, make_problem, plan_schedule, strategies
from solver.stages.schedule.milp import solve_milp
from solver.stages.schedule.motions import flight_motions
from solver.stages.schedule.place import FixedTimes, applies, place
from solver.stages.schedule.reinsert import reinsert
from solver.verify import verify
from tests.conftest import bundled


@functools.cache
def _planned(kind: str, n: int, seed: int):
    """``(scenario, paths, conflicts)`` of a bundled dataset (``n`` 0) or a generated one."""
    if not n:
        return bundled(kind)
    scenario = parse_scenario(generate(kind, n, None, seed))
    # on one level (no flight levels) the swap's first pass is poor: what the searches are for
    paths = plan_paths(scenario, PathsConfig(workers=1, flight_levels=False))
    return scenario, paths, find_conflicts(scenario, paths, ConflictsConfig())


def _problem(kind: str, n: int = 0, seed: int = 0, **cfg):
    return make_problem(*_planned(kind, n, seed), ScheduleConfig(workers=1, **cfg))


@pytest.mark.parametrize("kind, n, seed", [("city", 0, 0), ("swap", 10, 4), ("swap", 8, 1)])
def test_each_placement_lands_when_the_single_drone_milp_does(kind, n, seed):
    # the drones placed one by one in priority order, each by the sweep and by HiGHS on the same
    # drones fixed (HiGHS's plan kept, so both see the same fixed drones): the same least arrival
    prob = _problem(kind, n, seed)
    fixed, times = {}, FixedTimes(prob)
    waited = 0
    for i in strategies.priority(prob):
        assert applies(prob, i)
        plan, first, stats = place(prob, i, fixed, None, times)
        chosen, picked, milp_stats = solve_milp(prob, [i], fixed, objective_drones=[i], time_limit=60.0)
        assert milp_stats.status == "optimal"
        assert plan.arrival == pytest.approx(chosen[i].arrival, abs=1e-6)
        # the same boxes ordered (those of its route with the drones placed before it)
        assert np.array_equal(first != 0, picked != 0) or plan.route != chosen[i].route
        waited += plan.arrival - prob.durations[prob.keys.track(i, plan.route)] > 1e-3
        fixed[i] = chosen[i]
    assert waited >= 1  # (a drone gave way: the case is not trivial)


def test_a_pass_of_placements_is_a_verified_plan_and_a_solution_of_the_whole_milp():
    prob = _problem("swap", 10, 4)
    plans, first, _ = strategies._prioritized_pass(prob, strategies.priority(prob), None, None)
    assert verify(prob.scenario, flight_motions(prob, plans)).ok
    # HiGHS takes it as its start on the whole MILP, stopped at once: it keeps the start
    everyone = list(range(len(plans)))
    _, _, stats = solve_milp(prob, everyone, {}, start=(plans, first), time_limit=60.0)
    assert stats.objective <= strategies.objective_value(prob, plans, everyone) + 1e-6


def test_reinsertion_lowers_the_makespan_of_a_poor_pass_and_never_raises_it():
    # the first pass in priority order makes three drones of this swap wait, the last 3.7 s
    prob = _problem("swap", 10, 4)
    order = strategies.priority(prob)
    plans, first, _ = strategies._prioritized_pass(prob, order, None, None)
    everyone = list(range(len(plans)))
    before = strategies.objective_value(prob, plans, everyone)
    better, orders, gains = reinsert(prob, plans, first, order, None, 200, float("inf"))
    after = strategies.objective_value(prob, better, everyone)
    assert gains >= 1 and after < before - 3.0
    assert verify(prob.scenario, flight_motions(prob, better)).ok
    # every box of the routes flown has its order, as a pass gives it
    keys = prob.keys
    flown = {keys.track(i, p.route) for i, p in better.items()}
    on = np.array([set(map(int, t)) <= flown for t in keys.box_tracks])
    assert np.all((orders != 0) == on)


def test_reinsertion_stops_once_the_plan_lands_when_its_latest_drone_would_alone(monkeypatch):
    # city's pass lands at its least makespan (the longest flight alone, from its earliest
    # departure): no round is made for the sum of arrivals alone; with a sum objective they are
    from solver.stages.schedule import reinsert as R
    from solver.stages.schedule.problem import least_makespan

    prob = _problem("city")
    order = strategies.priority(prob)
    better, first, _ = strategies._prioritized_pass(prob, order, None, None)
    everyone = list(range(len(better)))
    assert strategies.objective_value(prob, better, everyone) <= least_makespan(prob) + 1e-6
    rounds = []
    real = R._centre
    monkeypatch.setattr(R, "_centre", lambda *a: rounds.append(1) or real(*a))
    reinsert(prob, better, first, order, None, 200, float("inf"))
    assert rounds == []
    monkeypatch.setattr(prob, "weights", {"sum_of_arrivals": 1.0})  # no such floor: rounds run
    reinsert(prob, better, first, order, None, 3, float("inf"))
    assert rounds


def test_the_prioritized_strategy_with_reinsertion_is_never_worse_than_without():
    scenario, paths, conflicts = _planned("swap", 10, 4)
    runs = [
        plan_schedule(scenario, paths, conflicts,
                      ScheduleConfig(strategy="prioritized", reinsert_rounds=r, compare=False, workers=1))
        for r in (0, 300)
    ]
    assert all(r.verification.ok for r in runs)
    assert runs[1].makespan <= runs[0].makespan + 1e-6


def test_a_start_that_lands_by_the_latest_earliest_arrival_is_optimal_without_a_search():
    # city: its prioritized plan lands when its longest drone alone would; with warm_start 1
    # (every problem started from that plan) the MILP is not built and the plan is said optimal,
    # the makespan HiGHS proves optimal without the start
    scenario, paths, conflicts = _planned("city", 0, 0)
    started = plan_schedule(scenario, paths, conflicts, ScheduleConfig(warm_start=1, compare=False))
    searched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(warm_start=0, compare=False))
    assert searched.stats.status == "optimal" and searched.stats.solves >= 1
    assert started.stats.status == "optimal" and started.stats.solves == 0
    assert started.makespan == pytest.approx(searched.makespan, abs=1e-6)
    assert started.stats.best_bound <= started.makespan + 1e-6
    assert started.verification.ok


def test_the_rounds_and_the_flip_search_stop_when_a_turn_does_no_better(monkeypatch):
    # a search that says it gained but hands the plan back as it was: the rounds then find
    # nothing more, and the turns end (they went on until a quarter of the budget was left)
    prob = _problem("swap", 10, 4)
    order = strategies.priority(prob)
    best = strategies._prioritized_pass(prob, order, None, None)
    turns = []

    def search(prob, plans, first, until, steps):
        turns.append(until)
        return plans, first, 1

    monkeypatch.setattr(strategies, "flip_search", search)
    monkeypatch.setattr(strategies, "flips_apply", lambda prob, plans: True)
    plans, _, _ = strategies._reinserted(prob, best, order, None, time.perf_counter() + 30.0, False)
    assert 1 <= len(turns) <= 2
    assert verify(prob.scenario, flight_motions(prob, plans)).ok
