"""The makespan's lower bound for any path (solver/stages/schedule/bound.py) against a
brute-force shortest path, toppra's time-optimal straight flight, and the plans themselves."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from solver.motion.dubins import Segment
from solver.pipeline.runner import Runner
from solver.scenario import parse_scenario
from solver.stages.schedule.bound import certified_bounds, length_bound, rest_to_rest_time
from tests.conftest import bundled
from tests.oracles import toppra_time


def _clear(p, q, centers, radii, step=0.05) -> bool:
    """The segment ``pq`` enters no disk, by dense sampling."""
    n = max(2, int(math.ceil(np.linalg.norm(q - p) / step)) + 1)
    pts = p + np.linspace(0.0, 1.0, n)[:, None] * (q - p)
    d = np.linalg.norm(pts[:, None, :] - centers[None, :, :], axis=2)
    return bool(np.all(d >= radii[None, :]))


def _brute_force(start, goal, centers, radii, per_circle=90) -> float:
    """A feasible path's length: Dijkstra over points just outside every circle (and the two
    stations), joined where a segment is clear by dense sampling. Never below the shortest."""
    pts = [start, goal]
    for c, r in zip(centers, radii):
        th = np.linspace(0.0, 2 * np.pi, per_circle, endpoint=False)
        ring = c + 1.002 * r * np.column_stack([np.cos(th), np.sin(th)])
        pts += [p for p in ring if np.all(np.linalg.norm(centers - p, axis=1) >= radii)]
    pts = np.array(pts)
    rows, cols, vals = [], [], []
    for a in range(len(pts)):
        for b in range(a + 1, len(pts)):
            w = float(np.linalg.norm(pts[b] - pts[a]))
            if _clear(pts[a], pts[b], centers, radii):
                rows += [a, b]
                cols += [b, a]
                vals += [w, w]
    dist = dijkstra(sp.csr_matrix((vals, (rows, cols)), shape=(len(pts),) * 2), indices=0)
    return float(dist[1])


@pytest.mark.parametrize("seed", [1, 3])
def test_the_length_bound_is_the_shortest_path_a_brute_force_search_finds(seed):
    rng = np.random.default_rng(seed)
    centers = np.column_stack([rng.uniform(25.0, 75.0, 3), rng.uniform(40.0, 60.0, 3)])
    radii = rng.uniform(5.0, 12.0, 3)
    start, goal = np.array([5.0, 50.0, 0.0]), np.array([95.0, 45.0, 0.0])
    bound, how = length_bound(start, goal, centers, radii)
    brute = _brute_force(start[:2], goal[:2], centers, radii)
    assert bound <= brute + 1e-9  # a bound: below a path that exists
    assert brute <= bound * 1.004  # and tight: the points on the circles are 4 degrees apart
    assert how == "tangent" and bound > np.linalg.norm(goal - start) + 1.0  # the disks are in the way


def test_the_height_change_adds_as_a_right_angle_and_short_cylinders_are_passed_over():
    centers, radii = np.array([[50.0, 50.0]]), np.array([10.0])
    start, goal = np.array([20.0, 50.0, 5.0]), np.array([80.0, 50.0, 45.0])
    flat, _ = length_bound(start * [1, 1, 0], goal * [1, 1, 0], centers, radii)
    assert flat > 60.0
    assert length_bound(start, goal, centers, radii)[0] == pytest.approx(math.hypot(flat, 40.0))
    doc = {
        "name": "over", "world": {"bounds": {"min": [0, 0, 0], "max": [100, 100, 60]}, "resolution": 5.0},
        "safety": {"obstacle_clearance": 0.0, "separation": 3.0},
        "obstacles": [{"type": "cylinder", "center": [50, 50], "radius": 10, "z_min": 0, "z_max": 40}],
        "drones": [{"id": "A", "start": [20, 50, 5], "goal": [80, 50, 45], "v_max": 10, "a_max": 3}],
    }
    # a cylinder 40 m tall in a world 60 m tall can be flown over: only the straight line is proven
    lengths, _ = certified_bounds(parse_scenario(doc))
    assert lengths[0] == pytest.approx(math.hypot(60.0, 40.0))
    doc["obstacles"][0]["z_max"] = 60
    lengths, _ = certified_bounds(parse_scenario(doc))
    assert lengths[0] == pytest.approx(math.hypot(flat, 40.0))


@pytest.mark.parametrize("length", [3.0, 40.0, 400.0])
def test_the_rest_to_rest_time_is_toppras_on_a_straight_line(length):
    seg = Segment(np.zeros(3), length, np.array([1.0, 0.0, 0.0]))
    slow = toppra_time([seg], 10.0, 3.0, inner=True)
    assert rest_to_rest_time(length, 10.0, 3.0) == pytest.approx(slow, rel=2e-3)
    assert rest_to_rest_time(length, 10.0, 3.0) <= slow * (1 + 1e-9)


def test_on_swap_the_bound_is_below_the_own_path_time_and_every_flight(tmp_path):
    scenario = bundled("swap")[0]
    report = Runner(scenario, tmp_path, overrides=["safety.margin=0"], log=None).run(until="trajectory")
    sched, traj = report.results["schedule"], report.results["trajectory"]
    # strictly below: the own paths keep the clearance plus paths.smoothing_margin
    assert sched.makespan_bound < sched.own_makespan - 0.01
    lengths, times = certified_bounds(scenario)
    for k, tr in enumerate(traj.drones):
        assert tr.breaks[-1] - tr.breaks[0] >= times[k]
        t = np.linspace(tr.breaks[0], tr.breaks[-1], 20001)
        flown = np.linalg.norm(np.diff(tr.evaluate(t, 0), axis=0), axis=1).sum()
        assert flown >= lengths[k] - 1e-6
    assert max(float(tr.breaks[-1]) for tr in traj.drones) >= sched.makespan_bound


def test_a_box_spanning_the_height_is_gone_round_and_one_under_the_ceiling_is_climbed_over():
    doc = {
        "name": "wall", "world": {"bounds": {"min": [0, 0, 0], "max": [100, 100, 40]}, "resolution": 5.0},
        "safety": {"obstacle_clearance": 2.0, "separation": 3.0},
        "obstacles": [{"type": "box", "min": [45, 20, 0], "max": [55, 80, 40]}],
        "drones": [{"id": "A", "start": [10, 50, 20], "goal": [90, 50, 20], "v_max": 10, "a_max": 3}],
    }
    lengths, _ = certified_bounds(parse_scenario(doc))
    # round the wall grown by the clearance, corner to corner: a path that exists, never below the bound
    corner = np.array([[10, 50], [43, 82], [57, 82], [90, 50]], dtype=float)
    around = float(np.linalg.norm(np.diff(corner, axis=0), axis=1).sum())
    assert 80.0 + 1.0 < lengths[0] <= around
    doc["obstacles"][0]["max"][2] = 30  # 10 m under the ceiling: flown over 2 m (the clearance) above it
    lengths, _ = certified_bounds(parse_scenario(doc))
    assert lengths[0] == pytest.approx(math.hypot(80.0, 2 * 32.0 - 20.0 - 20.0))
    # and an over-flight that keeps the clearance exists: up to 2 m before the wall at 32 m, over
    # it and down again (its corner (43, 32) is 2.8 m from the wall's edge)
    assert lengths[0] <= 2 * math.hypot(33.0, 12.0) + 14.0


def test_the_bounds_found_in_a_pool_are_those_found_one_by_one():
    # each drone's bound is its own computation: the forked pool gives the same numbers
    from solver.stages.schedule import bound

    sc, _, _ = bundled("city")
    bound._LENGTHS.clear()  # (so the serial run measures, not the memo)
    serial = certified_bounds(sc, workers=1)
    bound._LENGTHS.clear()
    pooled = certified_bounds(sc, workers=2)
    for a, b in zip(serial, pooled):
        assert a.tobytes() == b.tobytes()
