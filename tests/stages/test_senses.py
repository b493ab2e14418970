"""One sense round the obstacles (solver/stages/schedule/senses.py): the winding against an
unwrapped dense angle, the route sets, and a prioritized plan that keeping to one side shortens."""

from __future__ import annotations

import numpy as np
import pytest

from solver.scenario import parse_scenario
from solver.scenario.generate import generate
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule, senses, strategies
from solver.stages.schedule.problem import make_problem
from tests.oracles import densify


@pytest.mark.parametrize(
    "polyline, centre",
    [
        ([[-10, -1], [10, -1]], [0, 0]),  # eastwards, the centre on the left: about +pi
        ([[10, 1], [0, 3], [-10, 1]], [0, 0]),  # westwards above it: on the left again, about +pi
        ([[5, 0], [0, 5], [-5, 0], [0, -5], [5, 0]], [0, 0]),  # once round: 2 pi
        ([[-10, 4], [-2, 4], [3, -6], [10, -6]], [1, 1]),  # crossing over it
    ],
)
def test_the_winding_is_the_angle_swept_round_the_centre(polyline, centre):
    # oracle: the polar angle of densely sampled points, unwrapped
    p = np.asarray(polyline, dtype=float)
    dense = np.concatenate([np.linspace(a, b, 2001)[:-1] for a, b in zip(p[:-1], p[1:])] + [p[-1:]])
    angle = np.unwrap(np.arctan2(dense[:, 1] - centre[1], dense[:, 0] - centre[0]))
    got = senses.winding(p, np.array([centre], dtype=float))
    assert got == pytest.approx(angle[-1] - angle[0], abs=1e-9)


def test_the_sense_sets_give_each_drone_the_route_that_keeps_the_pillar_on_its_left_or_right():
    scenario = parse_scenario(generate("swap", 8, None, 1))
    paths = plan_paths(scenario, PathsConfig(flight_levels=False))  # (one route each side)
    prob = make_problem(scenario, paths, find_conflicts(scenario, paths, ConflictsConfig()), ScheduleConfig())
    left, right = senses.one_sense_routes(prob, None)
    pillar = senses.centres(scenario.obstacles)
    assert set(left) == set(right) == {i for i in range(8) if len(paths.routes(i)) > 1}
    for i in left:
        (a,), (b,) = left[i], right[i]
        assert a != b
        wa, wb = (senses.winding(paths.routes(i)[r], pillar) for r in (a, b))
        assert wa > 0 > wb  # anticlockwise round the pillar, and clockwise
    # within allowed routes only, and none where the routes left do not differ
    only = {i: {0} for i in range(8)}
    assert senses.one_sense_routes(prob, only) == []


def test_a_prioritized_pass_keeping_to_one_side_lands_the_swap_earlier(monkeypatch):
    # eight drones swapping round a pillar: placed one by one each on its quickest route they
    # pass it on both sides (74.34 s); all anticlockwise, 72.62 s (the bound is 70.09 s)
    scenario = parse_scenario(generate("swap", 8, None, 1))
    paths = plan_paths(scenario, PathsConfig(flight_levels=False))  # (one route each side)
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    cfg = ScheduleConfig(strategy="prioritized", priority_passes=1, compare=False)
    kept = plan_schedule(scenario, paths, conflicts, cfg)
    monkeypatch.setattr(strategies, "one_sense_routes", lambda prob, allowed: [])
    both = plan_schedule(scenario, paths, conflicts, cfg)
    assert kept.verification.ok and both.verification.ok
    assert kept.makespan < both.makespan - 1.0
    routes = [senses.winding(paths.routes(i)[int(r)], senses.centres(scenario.obstacles)) for i, r in
              enumerate(kept.routes) if len(paths.routes(i)) > 1]
    assert all(w > 0 for w in routes) or all(w < 0 for w in routes)


def test_a_route_and_its_flight_level_keep_to_one_sense_together():
    # with flight levels each drone's route 0 has a twin at its level (the same plan view): a
    # sense set holds both or neither, and only routes on one side of the pillar
    scenario = parse_scenario(generate("swap", 8, None, 1))
    paths = plan_paths(scenario, PathsConfig())
    prob = make_problem(scenario, paths, find_conflicts(scenario, paths, ConflictsConfig()), ScheduleConfig())
    left, right = senses.one_sense_routes(prob, None)

    def side(route):  # signed area against the chord, > 0: the route passes left of it
        chord, rel = route[-1, :2] - route[0, :2], route[:, :2] - route[0, :2]
        return float(np.sum(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]))

    twins = 0
    for i in left:
        routes = paths.routes(i)
        plan0 = densify(np.column_stack([routes[0][:, :2], np.zeros(len(routes[0]))]), step=0.05)[:, :2]
        for r in range(1, len(routes)):
            far = np.min(np.linalg.norm(routes[r][:, None, :2] - plan0[None], axis=2), axis=1)
            if far.max() < 0.05 and np.ptp(routes[r][:, 2]) > 1.0:  # route 0's plan view, at a level
                twins += 1
                assert (0 in left[i]) == (r in left[i]) and (0 in right[i]) == (r in right[i])
        # (keeping the pillar on its left, a route passes right of the chord through it)
        for chosen, sign in ((left[i], -1), (right[i], 1)):
            assert all(sign * side(routes[r]) > 0 for r in chosen)
    assert twins >= 4
