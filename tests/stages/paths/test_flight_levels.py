"""Flight levels by heading: the levels fit the world, opposite headings get levels the separation
apart, a level route keeps the clearance (dense sampling) and its plan view, and a head-on pair
that would wait for each other passes one over the other."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.scenario import parse_scenario
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.paths.flight_levels import heading_level, level_heights, level_route
from solver.stages.schedule import ScheduleConfig, plan_schedule
from solver.stages.schedule.bound import certified_bounds
from tests.oracles import densify, min_clearance


def _scenario(obstacles=(), drones=None, top=100.0, z=40.0):
    return parse_scenario(
        {
            "name": "levels",
            "world": {"bounds": {"min": [0, 0, 0], "max": [400, 200, top]}, "resolution": 5.0},
            "safety": {"obstacle_clearance": 5.0, "separation": 15.0},
            "drone_defaults": {"v_max": 10.0, "a_max": 4.0},
            "obstacles": list(obstacles),
            "drones": drones or [
                {"id": "A", "start": [20, 100, z], "goal": [380, 100, z]},
                {"id": "B", "start": [380, 100, z], "goal": [20, 100, z]},
            ],
        }
    )


def test_the_levels_fill_the_band_the_separation_apart():
    sc = _scenario()
    z = level_heights(sc, margin=2.0)
    # the band 7..93 m holds floor(86 / 15) + 1 = 6 levels
    assert len(z) == 6 and z[0] == pytest.approx(7.0) and z[-1] == pytest.approx(93.0)
    assert np.all(np.diff(z) >= sc.separation)
    assert len(level_heights(_scenario(top=30.0, z=15.0), margin=2.0)) == 2  # 7..23: two, 16 m apart
    assert len(level_heights(_scenario(top=25.0, z=15.0), margin=2.0)) == 0  # 7..18: one level is none


@pytest.mark.parametrize("count", [2, 3, 5, 6, 8])
def test_headings_more_than_a_sector_apart_get_other_levels(count):
    rng = np.random.default_rng(count)
    sector = 2 * math.pi / count
    def heading(t):
        return type("D", (), {"start": np.zeros(3), "goal": np.array([math.cos(t), math.sin(t), 0.0])})

    for _ in range(500):
        a = rng.uniform(0, 2 * math.pi)
        assert heading_level(heading(a), count) != heading_level(heading(a + math.pi), count)  # head on
        if count > 2:  # (two headings are at most half a turn apart)
            b = a + rng.uniform(sector * 1.0001, 2 * math.pi - sector * 1.0001)
            assert heading_level(heading(a), count) != heading_level(heading(b), count)
    assert heading_level(heading(0.0), count) == 0


def test_a_level_route_keeps_its_plan_view_its_ends_and_the_clearance():
    # a pillar beside the route and a low block under its first ramp (10 m below route 0)
    low = {"type": "box", "min": [60, 90, 0], "max": [100, 140, 30]}
    sc = _scenario(obstacles=[{"type": "cylinder", "center": [200, 100], "radius": 20}, low])
    route = np.array([[20, 100, 40], [200, 128, 40], [380, 100, 40]], dtype=float)
    assert min_clearance(sc.obstacles, densify(route, step=0.05)) >= sc.obstacle_clearance
    assert level_route(sc, route, 20.0) is None  # down into the block's clearance
    out = level_route(sc, route, 70.0)
    assert out is not None
    assert np.array_equal(out[0], route[0]) and np.array_equal(out[-1], route[-1])
    dense = densify(out, step=0.05)
    assert min_clearance(sc.obstacles, dense) >= sc.obstacle_clearance - 1e-9
    # the plan view is the route's: every sample lies on the route's plan polyline
    plan = densify(np.column_stack([route[:, :2], np.zeros(3)]), step=0.01)[:, :2]
    near = np.min(np.linalg.norm(dense[:, None, :2] - plan[None, ::20], axis=2), axis=1)
    assert near.max() < 0.5
    # level over its middle half, ramps of at most 45 degrees
    h = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(out[:, :2], axis=0), axis=1))])
    middle = (h >= 0.25 * h[-1] - 1e-9) & (h <= 0.75 * h[-1] + 1e-9)
    assert np.allclose(out[middle, 2], 70.0)
    steep = np.abs(np.diff(out[:, 2])) / np.maximum(np.diff(h), 1e-12)
    assert steep.max() <= 1.0 + 1e-9


def test_no_level_route_through_a_building_or_at_the_stations_height():
    building = {"type": "box", "min": [150, 50, 0], "max": [250, 150, 60]}
    sc = _scenario(obstacles=[building])
    over = np.array([[20, 100, 70], [380, 100, 70]], dtype=float)  # flies over its roof
    assert level_route(sc, over, 40.0) is None  # down into it
    assert level_route(sc, over, 90.0) is not None  # higher still
    assert level_route(sc, over, 70.5) is None  # the route itself
    short = np.array([[20, 100, 40], [60, 100, 40]], dtype=float)  # 40 m: ramps of 10 m
    assert level_route(sc, short, 60.0) is None  # 20 m up over 10 m: too steep


def test_a_head_on_pair_passes_one_over_the_other():
    """Two drones trading ends along one line at one height: on one level one must wait for the
    other to clear the line; offered the levels of their headings they pass one over the other,
    and land within the ramps' few metres of their certified bound."""
    sc = _scenario()
    spans = {}
    for levels in (False, True):
        paths = plan_paths(sc, PathsConfig(flight_levels=levels, workers=1))
        conflicts = find_conflicts(sc, paths, ConflictsConfig())
        cfg = ScheduleConfig(compare=False, speed_reserve=0.0, accel_reserve=0.0, workers=1)
        spans[levels] = plan_schedule(sc, paths, conflicts, cfg).makespan
    bound = float(np.max(certified_bounds(sc)[1]))
    assert spans[False] > 1.8 * bound  # one after the other
    assert spans[True] < 1.03 * bound
