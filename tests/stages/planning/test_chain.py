"""The one planning chain, ``plan``, and the planning distances it takes."""

from __future__ import annotations

import numpy as np
import pytest

from solver.scenario import load_scenario
from solver.stages.conflicts import ConflictsConfig
from solver.stages.distances import Distances, station_room
from solver.stages.paths import PathsConfig
from solver.stages.planning import plan
from solver.stages.schedule import ScheduleConfig
from solver.stages.schedule.bound import certified_bounds
from solver.stages.trajectory import TrajectoryConfig
from tests.conftest import DATA

CONFIGS = {
    "paths": PathsConfig(workers=1),
    "conflicts": ConflictsConfig(),
    "schedule": ScheduleConfig(workers=1, compare=False),
    "trajectory": TrajectoryConfig(workers=1),
}


def test_the_chain_plans_for_the_distances_and_bounds_with_the_problem_s_own():
    problem = load_scenario(DATA / "sanity.yaml")
    distances = Distances(clearance_buffer=0.5, separation_buffer=1.0, smoothing=0.03)
    made = plan(problem, distances, CONFIGS)
    # the trajectories are verified against the buffers; the schedule keeps the allowance too
    assert made.trajectories.verification.ok
    assert made.trajectories.verification.min_separation >= problem.separation + 1.0 - 1e-6
    assert made.schedule.verification.min_separation >= problem.separation + 1.0 + 0.06 - 1e-6
    assert np.array_equal(made.schedule.bounds, certified_bounds(problem)[1])
    # stopped early, the rest is None; paths and conflicts given are used as they are
    early = plan(problem, distances, CONFIGS, until="conflicts")
    assert early.schedule is None and early.trajectories is None
    again = plan(problem, distances, CONFIGS, "schedule", early.paths, early.conflicts)
    assert again.paths is early.paths and again.conflicts is early.conflicts
    with pytest.raises(ValueError, match="until must be one of"):
        plan(problem, distances, CONFIGS, until="fidelity")


def test_the_clearance_buffer_is_held_at_the_room_the_stations_leave():
    problem = load_scenario(DATA / "swap.yaml")
    room = station_room(problem)
    assert 0 < room < float("inf")
    wide = Distances(clearance_buffer=room + 3.0, separation_buffer=2.0, smoothing=0.0)
    held = wide.held(problem)
    assert held.clearance_buffer == room and held.separation_buffer == 2.0
    assert Distances(clearance_buffer=room / 2).held(problem).clearance_buffer == room / 2
    timing = held.timing(problem)
    assert timing.obstacle_clearance == pytest.approx(problem.obstacle_clearance + room)
    assert Distances().planning(problem) is problem


def test_the_chain_is_what_the_stages_compute(tmp_path):
    # the same problem, distances and settings through the runner's stages (given buffers, so
    # that no loop flies) and through plan(): the same paths, timetable and flights
    from solver.pipeline import Runner

    problem = load_scenario(DATA / "sanity.yaml")
    run = Runner(problem, tmp_path, overrides=["safety.margin=0.5,1.0", "schedule.compare=false"], log=None)
    staged = run.run(until="trajectory").results
    distances = staged["safety"].distances
    assert (distances.clearance_buffer, distances.separation_buffer) == (0.5, 1.0) and distances.smoothing > 0
    made = plan(problem, distances, run.configs)
    for i in range(len(problem.drones)):
        assert all(np.array_equal(a, b) for a, b in zip(made.paths.routes(i), staged["paths"].routes(i), strict=True))
        assert np.array_equal(made.schedule.timetable.t[i], staged["schedule"].timetable.t[i])
        mine, theirs = made.trajectories.drones[i], staged["trajectory"].drones[i]
        assert np.array_equal(mine.breaks, theirs.breaks) and np.array_equal(mine.coeffs, theirs.coeffs)
