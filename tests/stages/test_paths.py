"""Stage paths: clearance checked independently, exact ends, optimality against geometry."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from solver.errors import ConfigError, NoPathError
from solver.scenario import load_scenario, parse_scenario
from solver.scenario.generate import generate
from solver.stages.paths import PathsConfig, build_grid, path_length, plan_paths
from tests.conftest import DATA, bundled
from tests.oracles import densify, min_clearance


def _check_paths(scenario, paths, tol=1e-6):
    c = scenario.obstacle_clearance
    for drone, short, raw in zip(scenario.drones, paths.waypoints, paths.grid_paths):
        for pts in (short, raw):
            assert np.array_equal(pts[0], drone.start) and np.array_equal(pts[-1], drone.goal)
            dense = densify(pts, step=0.05)
            assert min_clearance(scenario.obstacles, dense) >= c - tol, drone.id
            assert np.all(dense >= scenario.bounds_min - 1e-9) and np.all(dense <= scenario.bounds_max + 1e-9)
        straight = float(np.linalg.norm(drone.goal - drone.start))
        assert straight - 1e-9 <= path_length(short) <= path_length(raw) + 1e-9


@pytest.mark.parametrize("name", ["sanity", "city", "swap", "plane"])
def test_bundled_paths_keep_clearance(name):
    scenario, paths, _ = bundled(name)
    _check_paths(scenario, paths)
    if scenario.dimension == 2:
        assert all(np.all(w[:, 2] == 0.0) for w in paths.waypoints)


@pytest.mark.parametrize("kind,seed", [("forest", 1), ("city", 2), ("swap", 3)])
def test_generated_paths_keep_clearance(kind, seed):
    data = generate(kind, 4, None, seed)
    scenario = parse_scenario(data)
    _check_paths(scenario, plan_paths(scenario, PathsConfig()))


def test_grid_edges_keep_clearance_exactly():
    """Every allowed move between cell centres keeps the clearance (dense sampling)."""
    scenario = load_scenario(DATA / "sanity.yaml")
    grid = build_grid(scenario)
    from solver.stages.paths.astar_kernel import DIRECTIONS

    flat = grid.edges.reshape(-1)
    cells = np.flatnonzero(flat)
    rng = np.random.default_rng(0)
    pick = rng.choice(cells, size=min(3000, len(cells)), replace=False)
    p0s, p1s = [], []
    for n in pick:
        bits = [d for d in range(26) if (int(flat[n]) >> d) & 1]
        d = bits[rng.integers(len(bits))]
        p0 = grid.centres(np.array([n]))[0]
        p0s.append(p0)
        p1s.append(p0 + DIRECTIONS[d] * grid.cell)
    t = np.linspace(0, 1, 41)[:, None]
    pts = np.concatenate([a + t * (b - a) for a, b in zip(p0s, p1s)])
    assert min_clearance(scenario.obstacles, pts) >= scenario.obstacle_clearance - 1e-9
    # and a free cell is exactly one whose centre keeps the clearance
    centres = grid.centres(np.arange(grid.free.size))
    expected = np.array(
        [min_clearance(scenario.obstacles, p[None]) >= scenario.obstacle_clearance for p in centres[::7]]
    )
    assert np.array_equal(grid.free.reshape(-1)[::7], expected)


def _around_circle(radius: float, gap: float, resolution: float, **world) -> dict:
    return {
        "name": "circle",
        "world": {
            "dimension": 2,
            "bounds": {"min": [-200, -200], "max": [200, 200]},
            "resolution": resolution,
            **world,
        },
        "safety": {"obstacle_clearance": gap, "separation": 1.0},
        "drone_defaults": {"v_max": 10.0, "a_max": 2.0},
        "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": radius}],
        "drones": [{"id": "A", "start": [-150, 0], "goal": [150, 0]}],
    }


def test_shortened_path_is_close_to_the_continuous_shortest_path():
    """Around one circle the shortest path is tangent-arc-tangent; derived here:
    ``L* = 2 sqrt(D^2 - R^2) + R (pi - 2 acos(R / D))`` for stations at distance D from the
    centre on opposite sides and an inflated radius R = radius + clearance."""
    radius, gap, dist = 40.0, 10.0, 150.0
    R = radius + gap
    exact = 2 * math.sqrt(dist**2 - R**2) + R * (math.pi - 2 * math.acos(R / dist))
    scenario = parse_scenario(_around_circle(radius, gap, 5.0))
    paths = plan_paths(scenario, PathsConfig())
    short, raw = path_length(paths.waypoints[0]), path_length(paths.grid_paths[0])
    assert short >= exact - 1e-6  # a clearance-keeping path cannot beat the optimum
    assert short <= 1.01 * exact  # and string pulling comes within 1 %
    assert raw > short
    assert len(paths.waypoints[0]) <= 8


def test_unshortened_ablation_keeps_the_grid_path():
    scenario = parse_scenario(_around_circle(40.0, 10.0, 5.0))
    paths = plan_paths(scenario, PathsConfig(shorten=False))
    assert np.array_equal(paths.waypoints[0], paths.grid_paths[0])


def test_walled_off_goal_raises_naming_the_drone(tiny):
    data = copy.deepcopy(tiny)
    # a closed room of boxes around B's goal
    data["obstacles"] = [
        {"type": "box", "min": [30, 75, 0], "max": [70, 80, 40]},
        {"type": "box", "min": [30, 75, 0], "max": [35, 100, 40]},
        {"type": "box", "min": [65, 75, 0], "max": [70, 100, 40]},
    ]
    data["drones"][1]["goal"] = [50, 95, 20]
    with pytest.raises(NoPathError, match=r"drone B: goal \(50.0, 95.0, 20.0\) cannot be reached"):
        plan_paths(parse_scenario(data), PathsConfig())


def test_direct_line_of_sight_skips_the_search(tiny):
    data = copy.deepcopy(tiny)
    data["drones"] = [{"id": "A", "start": [5, 5, 10], "goal": [95, 5, 10]}]
    paths = plan_paths(parse_scenario(data), PathsConfig())
    assert len(paths.waypoints[0]) == 2 and paths.expansions[0] == 0


def test_climb_weight_discourages_climbing():
    data = {
        "name": "hill",
        "world": {"bounds": {"min": [0, 0, 0], "max": [200, 120, 80]}, "resolution": 5.0},
        "safety": {"obstacle_clearance": 3.0, "separation": 5.0},
        "drone_defaults": {"v_max": 10.0, "a_max": 2.0},
        # a low wall across the middle that is shorter to fly over than around
        "obstacles": [{"type": "box", "min": [95, 10, 0], "max": [105, 120, 15]}],
        "drones": [{"id": "A", "start": [10, 60, 10], "goal": [190, 60, 10]}],
    }
    scenario = parse_scenario(data)

    def ascent(w):
        return float(np.maximum(np.diff(w[:, 2]), 0).sum())

    flat = plan_paths(scenario, PathsConfig())
    steep = plan_paths(scenario, PathsConfig(climb_weight=20.0))
    assert ascent(flat.grid_paths[0]) > 0
    assert ascent(steep.grid_paths[0]) < ascent(flat.grid_paths[0])
    _check_paths(scenario, steep)


def test_same_input_same_paths():
    scenario, a, _ = bundled("swap")
    b = plan_paths(scenario, PathsConfig())
    for i in range(len(scenario.drones)):
        # route 0, the other side, and route 0 at its level where that is not its height
        assert len(a.routes(i)) == len(b.routes(i)) in (2, 3)
        assert all(np.array_equal(x, y) for x, y in zip(a.routes(i) + (a.grid_paths[i],), b.routes(i) + (b.grid_paths[i],)))


def test_pushed_waypoints_stay_inside_the_world():
    # a pillar hugging the world's edge: the grazing waypoint would be pushed out of bounds
    data = {
        "name": "edge",
        "world": {"dimension": 2, "bounds": {"min": [0, 0], "max": [200, 60]}, "resolution": 2.0},
        "safety": {"obstacle_clearance": 3.0, "separation": 5.0},
        "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
        "obstacles": [{"type": "cylinder", "center": [100, 25], "radius": 25}],
        "drones": [{"id": "A", "start": [10, 40], "goal": [190, 40]}],
    }
    scenario = parse_scenario(data)
    paths = plan_paths(scenario, PathsConfig(smoothing_margin=10.0))
    _check_paths(scenario, paths)


def _tall_block(top: float) -> dict:
    """A 40 m square block on the diagonal a drone crosses, 5 m clearance: round its corner is
    shorter than over its top when it is tall."""
    return {
        "name": "block", "world": {"bounds": {"min": [0, 0, 0], "max": [200, 200, 80]}, "resolution": 5.0},
        "safety": {"obstacle_clearance": 5.0, "separation": 10.0},
        "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
        "obstacles": [{"type": "box", "min": [80, 80, 0], "max": [120, 120, top]}],
        "drones": [{"id": "A", "start": [10, 10, 10], "goal": [190, 190, 10]}],
    }


def test_a_drone_the_grid_sends_over_a_tall_block_goes_round_its_corner():
    """The grid's straight diagonal over the block is shorter on the grid than the turn round
    its corner, not in space. Oracle: a route by hand round the corner, level at 10 m through a
    point 5.5 m out from the corner's edge (its clearance checked by dense sampling)."""
    sc = parse_scenario(_tall_block(50.0))
    start, goal = np.array([10.0, 10.0, 10.0]), np.array([190.0, 190.0, 10.0])
    corner = np.array([120.0, 80.0, 10.0]) + 5.5 * np.array([1.0, -1.0, 0.0]) / math.sqrt(2.0)
    by_hand = np.stack([start, corner, goal])
    assert min_clearance(sc.obstacles, densify(by_hand, 0.05)) >= 5.0
    grid_only = plan_paths(sc, PathsConfig(overflight_searches=0, candidates=1)).waypoints[0]
    planned = plan_paths(sc, PathsConfig(candidates=1)).waypoints[0]
    assert grid_only[:, 2].max() > 55.0  # the grid's route: over the top (50 m and the clearance)
    assert path_length(grid_only) > 1.03 * path_length(by_hand)
    assert planned[:, 2].max() < 50.0  # round the corner
    assert path_length(planned) <= 1.01 * path_length(by_hand)
    assert min_clearance(sc.obstacles, densify(planned, 0.05)) >= 5.0 - 1e-6


def test_overflight_searches_is_checked():
    with pytest.raises(ConfigError, match=r"paths.overflight_searches must be in 0..8, got 9"):
        PathsConfig(overflight_searches=9)


def test_an_obstacle_a_station_stands_over_is_not_closed_and_the_next_one_is():
    """A drone taking off from a 60 m roof over the tall block's diagonal: the roof is the
    tallest thing its route flies over, but closing it would wall the station off; the search
    closes the 50 m block instead and offers a route round it."""
    from solver.stages.paths.search import _round_instead, overflown

    doc = _tall_block(50.0)
    doc["obstacles"].append({"type": "box", "min": [0, 0, 0], "max": [20, 20, 60]})
    doc["drones"][0]["start"] = [10, 10, 66]
    sc = parse_scenario(doc)
    cfg = PathsConfig(candidates=1)
    first = plan_paths(sc, PathsConfig(overflight_searches=0, candidates=1)).waypoints[0]
    assert overflown(sc, first) == 1  # the roof
    offers = _round_instead(sc, build_grid(sc), sc.drones[0], cfg, first)
    assert offers, "no route was offered"
    pts = densify(offers[0][0], 0.5)
    over_block = np.all((pts[:, :2] >= 75.0) & (pts[:, :2] <= 125.0), axis=1)
    assert not np.any(over_block & (pts[:, 2] >= 50.0))  # round the block, not over it
