"""The level path (solver/stages/paths/level.py) against a brute-force shortest path in the
plane and dense sampling of the clearance."""

from __future__ import annotations

import math

import numpy as np

from solver.scenario import parse_scenario
from solver.stages.paths import PathsConfig
from solver.stages.paths.level import level_path
from solver.stages.paths.model import path_length
from solver.stages.paths.search import plan_paths
from tests.oracles import min_clearance
from tests.stages.test_bound import _brute_force


def _dense(pts: np.ndarray, step: float = 0.05) -> np.ndarray:
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(2, int(math.ceil(np.linalg.norm(b - a) / step)) + 1)
        out.append(a + np.linspace(0.0, 1.0, n)[1:, None] * (b - a))
    return np.concatenate(out)


def _field(obstacles, start, goal, clearance=3.0):
    return parse_scenario({
        "name": "field", "world": {"bounds": {"min": [0, 0, 0], "max": [200, 120, 60]}, "resolution": 4.0},
        "safety": {"obstacle_clearance": clearance, "separation": 5.0},
        "obstacles": obstacles,
        "drones": [{"id": "A", "start": start, "goal": goal, "v_max": 10, "a_max": 3}],
    })


def test_among_cylinders_it_is_the_shortest_path_a_brute_force_search_finds_lifted_evenly():
    cyl = [[60, 55, 12], [100, 70, 10], [140, 50, 14]]
    sc = _field([{"type": "cylinder", "center": c[:2], "radius": c[2], "z_min": 0, "z_max": 60} for c in cyl],
                [10, 60, 10], [190, 60, 30])
    pts = level_path(sc, sc.drones[0], margin=0.0)
    assert pts is not None
    assert min_clearance(sc.obstacles, _dense(pts)) >= 3.0 - 1e-6
    assert np.allclose(pts[0], [10, 60, 10]) and np.allclose(pts[-1], [190, 60, 30])
    centers, radii = np.array(cyl, float)[:, :2], np.array(cyl, float)[:, 2] + 3.0
    flat = _brute_force(np.array([10.0, 60.0]), np.array([190.0, 60.0]), centers, radii)
    flat_level = path_length(pts[:, :2])
    assert flat_level <= flat + 1e-9 and flat <= flat_level * 1.004  # the brute force's 4 degree rings
    # the height changes evenly along the plane length: the 3D length is sqrt(L^2 + dz^2)
    assert math.isclose(path_length(pts), math.hypot(flat_level, 20.0), rel_tol=1e-9)


def test_a_block_below_the_climb_is_flown_over_and_one_in_its_way_is_gone_round():
    low = {"type": "box", "min": [80, 40, 0], "max": [120, 80, 20]}
    sc = _field([low], [10, 60, 30], [190, 60, 30])
    pts = level_path(sc, sc.drones[0], margin=0.0)
    assert len(pts) == 2  # 10 m above a block 20 m tall, clearance 3 m: straight over it
    tall = dict(low, max=[120, 80, 40])
    sc = _field([tall], [10, 60, 30], [190, 60, 30])
    pts = level_path(sc, sc.drones[0], margin=0.0)
    assert pts is not None and len(pts) > 2
    assert min_clearance(sc.obstacles, _dense(pts)) >= 3.0 - 1e-6
    # a detour, and no longer than the polyline through two corners 4.5 m out from the block's
    # in x and y (the outline's disks are sqrt(3^2 + (40 / 6)^2 / 4) = 4.48 m wide)
    assert 180.0 + 1.0 < path_length(pts) <= 2 * math.hypot(65.5, 24.5) + 49.0 + 1e-9


def test_the_paths_stage_keeps_the_shorter_of_the_grid_path_and_the_level_path():
    cyl = [{"type": "cylinder", "center": [100, 60], "radius": 15, "z_min": 0, "z_max": 60}]
    sc = _field(cyl, [10, 62, 20], [190, 58, 20])
    on = plan_paths(sc, PathsConfig(level_path=True))
    off = plan_paths(sc, PathsConfig(level_path=False))
    assert path_length(on.waypoints[0]) <= path_length(off.waypoints[0]) + 1e-9
    assert min_clearance(sc.obstacles, _dense(on.waypoints[0])) >= 3.0 - 1e-6
