"""Alternative routes of grid-planned drones (walls on the side rays) and the schedule's choice."""

from __future__ import annotations

import numpy as np
import pytest

from solver.scenario import parse_scenario
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule


def _swap():
    # two multirotors trading places through a pillar on the line between them (3D grid)
    return parse_scenario(
        {
            "name": "pair",
            "world": {"bounds": {"min": [0, 0, 0], "max": [300, 200, 40]}, "resolution": 5.0},
            "safety": {"obstacle_clearance": 5.0, "separation": 15.0},
            "drone_defaults": {"v_max": 10.0, "a_max": 4.0},
            "obstacles": [{"type": "cylinder", "center": [150, 100], "radius": 20}],
            "drones": [
                {"id": "A", "start": [20, 100, 20], "goal": [280, 100, 20]},
                {"id": "B", "start": [280, 100, 20], "goal": [20, 100, 20]},
            ],
        }
    )


def _side(route: np.ndarray) -> float:
    """Signed area of the route against its chord (> 0: it passes on the left)."""
    chord = route[-1, :2] - route[0, :2]
    rel = route[:, :2] - route[0, :2]
    return float(np.sum(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]))


def test_a_grid_drone_gets_a_route_round_each_side_of_the_pillar():
    sc = _swap()
    paths = plan_paths(sc, PathsConfig(candidates=2, flight_levels=False))  # (the sides alone)
    for i in range(2):
        routes = paths.routes(i)
        assert len(routes) == 2
        assert _side(routes[0]) * _side(routes[1]) < 0  # opposite sides
        for r in routes:  # both keep the clearance, checked by dense sampling
            t = np.linspace(0, 1, 50)
            pts = np.concatenate([a + t[:, None] * (b - a) for a, b in zip(r[:-1], r[1:])])
            assert np.min(np.linalg.norm(pts[:, :2] - [150, 100], axis=1)) >= 25 - 1e-6
    one = plan_paths(sc, PathsConfig(candidates=1, flight_levels=False))
    np.testing.assert_allclose(one.waypoints[0], paths.waypoints[0])  # route 0 is today's path


def test_the_schedule_sends_them_round_opposite_sides_and_gains_by_it():
    sc = _swap()
    results = {}
    for k in (1, 2):
        # the grid's route 0 (the level path happens to send them round opposite sides already),
        # on one level (at two, tests/stages/paths/test_flight_levels.py, they pass one over the other)
        paths = plan_paths(sc, PathsConfig(candidates=k, level_path=False, flight_levels=False))
        cfg = ScheduleConfig(compare=False, speed_reserve=0.0, accel_reserve=0.0)  # the bound's own limits
        sched = plan_schedule(sc, paths, find_conflicts(sc, paths, ConflictsConfig()), cfg)
        results[k] = (paths, sched)
    paths, sched = results[2]
    a, b = (paths.routes(i)[int(sched.routes[i])] for i in range(2))
    # flying towards each other, opposite sides of the pillar means both on their own right
    # or both on their left; then nobody waits
    assert _side(a) * _side(b) > 0
    assert sched.makespan == pytest.approx(sched.own_makespan, abs=1e-6)  # nobody waits
    assert sched.makespan_bound <= sched.own_makespan  # the bound for any path
    assert results[1][1].makespan > sched.makespan + 1.0
    assert sched.verification.ok
