"""The exact planner among disks against the analytic tangent-arc-tangent length, dense
sampling of its clearance, and the grid planner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.errors import ConfigError
from solver.geometry.tangent import shortest_path_among_disks
from solver.scenario import parse_scenario
from solver.stages.paths import PathsConfig, plan_paths


def _around_one_circle(a: float, b: float, r: float) -> float:
    """Start (-a, 0), goal (b, 0), a circle of radius r at the origin: two tangents, of length
    sqrt(a^2 - r^2) and sqrt(b^2 - r^2), touch the circle at angles acos(r/a) and acos(r/b)
    from the axis, and the arc between the touching points spans pi minus both."""
    return math.sqrt(a * a - r * r) + math.sqrt(b * b - r * r) + r * (math.pi - math.acos(r / a) - math.acos(r / b))


def _min_distance(poly: np.ndarray, center: np.ndarray) -> float:
    t = np.linspace(0.0, 1.0, 400)[:, None]
    return min(np.linalg.norm(p + (q - p) * t - center, axis=1).min() for p, q in zip(poly[:-1], poly[1:]))


@pytest.mark.parametrize(("a", "b", "r"), [(1000, 3500, 500), (600, 600, 100), (51, 2000, 50)])
def test_one_circle_matches_the_closed_form(a, b, r):
    path = shortest_path_among_disks(np.array([-a, 0.0]), np.array([b, 0.0]), np.array([[0.0, 0.0]]), np.array([r]))
    assert path.length == pytest.approx(_around_one_circle(a, b, r), rel=1e-12)
    poly_len = np.linalg.norm(np.diff(path.polyline, axis=0), axis=1).sum()
    assert path.length <= poly_len <= path.length * (1 + 1e-3)
    assert _min_distance(path.polyline, np.zeros(2)) >= r * (1 - 1e-12)


def test_a_clear_line_is_straight_and_random_fields_keep_every_disk():
    path = shortest_path_among_disks(np.zeros(2), np.array([10.0, 0.0]), np.array([[5.0, 5.0]]), np.array([1.0]))
    assert path.length == pytest.approx(10.0) and len(path.polyline) == 2
    rng = np.random.default_rng(4)
    for _ in range(20):
        centers = rng.uniform(10, 90, size=(6, 2))
        radii = rng.uniform(2, 8, size=6)
        start, goal = np.array([0.0, 50.0]), np.array([100.0, 50.0])
        path = shortest_path_among_disks(start, goal, centers, radii)
        assert path is not None
        assert path.length >= 100.0 - 1e-9
        for c, r in zip(centers, radii):
            assert _min_distance(path.polyline, c) >= r * (1 - 1e-9)


def _flat(obstacles, drones, clearance=2.0):
    return parse_scenario({
        "name": "flat",
        "world": {"dimension": 2, "bounds": {"min": [0, 0], "max": [400, 200]}, "resolution": 2.0},
        "safety": {"obstacle_clearance": clearance, "separation": 10.0},
        "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
        "obstacles": obstacles,
        "drones": drones,
    })


def test_the_paths_stage_uses_it_and_it_is_never_longer_than_the_grid_path():
    sc = _flat(
        [{"type": "cylinder", "center": [120, 100], "radius": 30}, {"type": "sphere", "center": [250, 90], "radius": 25}],
        [{"id": "A", "start": [10, 100], "goal": [390, 100]}, {"id": "B", "start": [10, 20], "goal": [390, 180]}],
    )
    exact = plan_paths(sc, PathsConfig(planner="tangent", smoothing_margin=0.0))
    grid = plan_paths(sc, PathsConfig(planner="astar", smoothing_margin=0.0))
    assert np.all(exact.lengths <= grid.lengths + 1e-6)
    assert exact.lengths[0] == pytest.approx(exact.astar_cost[0], rel=1e-3)
    assert np.all(exact.waypoints[0][:, 2] == 0)
    # auto: the grid for multirotors, the exact planner for fixed-speed drones
    auto = plan_paths(sc, PathsConfig(planner="auto", smoothing_margin=0.0))
    assert np.allclose(auto.lengths, grid.lengths)
    fixed = dict(motion="fixed_speed", speed=5.0, min_turn_radius=5.0)
    sc_fixed = _flat(
        [{"type": "cylinder", "center": [120, 100], "radius": 30}, {"type": "sphere", "center": [250, 90], "radius": 25}],
        [{"id": "A", "start": [10, 100], "goal": [390, 100], **fixed}, {"id": "B", "start": [10, 20], "goal": [390, 180], **fixed}],
    )
    auto_fixed = plan_paths(sc_fixed, PathsConfig(planner="auto", smoothing_margin=0.0))
    # a fixed-speed drone's disks are ARC_MARGIN (1 cm) wider, so its routes are a few mm longer
    assert np.all(auto_fixed.lengths >= exact.lengths - 1e-9)
    assert np.allclose(auto_fixed.lengths, exact.lengths, rtol=0, atol=0.02)


def test_it_is_refused_where_it_does_not_apply():
    sc = _flat([{"type": "box", "min": [100, 50], "max": [150, 150]}], [{"id": "A", "start": [10, 100], "goal": [390, 100]}])
    with pytest.raises(ConfigError, match="paths.planner=tangent needs a 2D scenario whose obstacles are all circles"):
        plan_paths(sc, PathsConfig(planner="tangent"))
    assert plan_paths(sc, PathsConfig(planner="auto")).expansions[0] > 100  # A* took it


def test_a_row_of_equal_disks_is_passed_alike_on_either_side():
    # equal disks in a row share their outer bitangents' angles: two tangent points at one
    # place, which must be joined (else one side of the row is cut off and the path detours)
    from solver.geometry.tangent import shortest_path_among_disks

    centers = np.column_stack([np.arange(2.0, 40.0, 2.0), np.zeros(19)])
    radii = np.full(19, 3.0)
    below = shortest_path_among_disks(np.array([-5.0, -1.0]), np.array([45.0, -1.0]), centers, radii)
    above = shortest_path_among_disks(np.array([-5.0, 1.0]), np.array([45.0, 1.0]), centers, radii)
    assert below.length == pytest.approx(above.length, rel=1e-9)
    assert np.all(below.polyline[:, 1] <= 1e-6) and np.all(above.polyline[:, 1] >= -1e-6)
