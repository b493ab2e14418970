"""Tightening (solver/stages/paths/tighten.py) against the closed-form shortest path over a
wall, a brute-force shortest path among cylinders from above and the certified bound from below,
and dense sampling of the clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.geometry import Box, Cylinder
from solver.stages.paths.model import path_length
from solver.stages.paths.tighten import tighten
from solver.stages.schedule.bound import length_bound
from tests.oracles import densify, min_clearance
from tests.stages.test_bound import _brute_force

WORLD = (np.array([-100.0, -150.0, 0.0]), np.array([100.0, 150.0, 60.0]))


def test_over_a_wall_it_is_the_shortest_path_round_the_clearance_of_its_top_edges():
    c = 5.0
    wall = (Box((-10.0, -100.0, 0.0), (10.0, 100.0, 20.0)),)
    start, goal = np.array([-50.0, 0.0, 5.0]), np.array([50.0, 0.0, 5.0])
    given = np.array([start, [-15.0, 0.0, 40.0], [15.0, 0.0, 40.0], goal])
    out = tighten(given, wall, c, WORLD)
    assert np.allclose(out[0], start) and np.allclose(out[-1], goal)
    assert min_clearance(wall, densify(out, 0.02)) >= c - 1e-6
    # in the x-z plane: a tangent from the start to the circle of radius c round the top edge
    # (-10, 20), its arc up to the top, along the top, and the same down
    d = math.hypot(-50 + 10, 5 - 20)
    phi = math.atan2(5 - 20, -50 + 10) % (2 * math.pi)
    tangent_angle = phi - math.acos(c / d)
    exact = 2 * (math.sqrt(d * d - c * c) + c * (tangent_angle - math.pi / 2)) + 20.0
    # a polyline turns each arc of angle theta in one corner at best, 2 c tan(theta / 2) long
    theta = tangent_angle - math.pi / 2
    corner = 2 * c * math.tan(theta / 2) - c * theta
    assert exact - 1e-6 <= path_length(out) <= exact + 2 * corner + 1e-3
    assert path_length(out) < path_length(given)


@pytest.mark.parametrize("seed", [1, 3, 5])
def test_among_tall_cylinders_it_lies_between_the_certified_bound_and_a_brute_force_path(seed):
    rng = np.random.default_rng(seed)
    # cylinders across the straight line but mostly below it: the shortest way is above them
    centers = np.column_stack([rng.uniform(-40.0, 40.0, 3), rng.uniform(-12.0, -6.0, 3)])
    radii = rng.uniform(8.0, 12.0, 3)
    c = 3.0
    obstacles = tuple(Cylinder(tuple(p), float(r), 0.0, 60.0) for p, r in zip(centers, radii))
    start, goal = np.array([-90.0, 0.0, 20.0]), np.array([90.0, 5.0, 20.0])
    given = np.array([start, [-60.0, 60.0, 20.0], [60.0, 60.0, 20.0], goal])  # a clear detour
    assert min_clearance(obstacles, densify(given, 0.05)) >= c
    out = tighten(given, obstacles, c, WORLD)
    assert min_clearance(obstacles, densify(out, 0.02)) >= c - 1e-6
    assert np.allclose(out[:, 2], 20.0)
    bound, _ = length_bound(start, goal, centers, radii + c)
    brute = _brute_force(start[:2], goal[:2], centers, radii + c)
    assert bound - 1e-6 <= path_length(out) <= brute * 1.003  # brute: a path that exists


def test_a_polyline_that_does_not_keep_the_clearance_is_given_back_unchanged():
    wall = (Box((-10.0, -100.0, 0.0), (10.0, 100.0, 20.0)),)
    through = np.array([[-50.0, 0.0, 5.0], [0.0, 0.0, 22.0], [50.0, 0.0, 5.0]])
    assert np.array_equal(tighten(through, wall, 5.0, WORLD), through)


def test_it_stays_inside_the_world_under_a_low_ceiling():
    wall = (Box((-10.0, -100.0, 0.0), (10.0, 100.0, 20.0)),)
    low = (WORLD[0], np.array([100.0, 150.0, 27.0]))
    given = np.array([[-50.0, 0.0, 5.0], [-15.0, 0.0, 26.0], [15.0, 0.0, 26.0], [50.0, 0.0, 5.0]])
    out = tighten(given, wall, 5.0, low)
    assert np.all(out[:, 2] <= 27.0 + 1e-9)
    assert min_clearance(wall, densify(out, 0.02)) >= 5.0 - 1e-6
    assert path_length(out) < path_length(given)
