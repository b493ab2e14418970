"""Bent routes for fixed-speed drones (``trajectory.bend_evaluations``): the plan on the shortest
routes against the plan the search finds, side by side in one run.

    .venv/bin/python benchmarks/bench_bends.py [--budget 100]

Each scenario is a variant of the 2023 Shenzhen Cup C (two fixed-speed drones that must stay
hidden from each other behind a circle, a 30 m turning radius), run through ``paths ->
conflicts -> schedule (makespan) -> trajectory`` twice: with ``bend_evaluations=0`` (the
shortest route of each side, holds at the start) and with ``--budget`` tries of the search.
A row gives both makespans, their lower bound (each drone alone on its shortest route), whether
both plans verified, and the trajectory stage's wall time of each (the search's cost; the
machine is shared, so read the ratio, not the seconds).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.scenario import parse_scenario  # noqa: E402
from solver.stages.conflicts import ConflictsConfig, find_conflicts  # noqa: E402
from solver.stages.paths import PathsConfig, plan_paths  # noqa: E402
from solver.stages.schedule import ScheduleConfig, plan_schedule  # noqa: E402
from solver.stages.trajectory import TrajectoryConfig, plan_trajectories  # noqa: E402


def contest(d_b: float = 3500.0, v_b: float = 10.0, a=(-1000.0, 0.0), b=None) -> dict:
    b = b if b is not None else (d_b, 0.0)
    return {
        "name": "c",
        "world": {"dimension": 2, "bounds": {"min": [-3000, -3000], "max": [11000, 3000]}, "resolution": 10},
        "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
        "drone_defaults": {"motion": "fixed_speed", "speed": 10.0, "min_turn_radius": 30.0,
                           "earliest_departure": 0.0, "latest_departure": 0.0},
        "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": 500}],
        "couplings": [{"type": "line_of_sight_blocked", "drones": ["A", "B"], "obstacle": 0}],
        "objective": "makespan",
        "drones": [{"id": "A", "start": list(a), "goal": list(b)},
                   {"id": "B", "start": list(b), "goal": list(a), "speed": v_b}],
    }


CASES = {
    "contest (dB 3500 m)": contest(),
    "dB 5000 m": contest(5000.0),
    "vB 14 m/s": contest(3500.0, 14.0),
    "stations off the axis": contest(a=(-1000.0, 300.0), b=(3000.0, -400.0)),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=100)
    args = ap.parse_args()
    print("| scenario | bound [s] | shortest routes [s] | bent routes [s] | verified "
          "| time without / with [s] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, data in CASES.items():
        sc = parse_scenario(data)
        paths = plan_paths(sc, PathsConfig())
        conflicts = find_conflicts(sc, paths, ConflictsConfig())
        sched = plan_schedule(sc, paths, conflicts, ScheduleConfig(objective="makespan", compare=False))
        out = []
        for budget in (0, args.budget):
            t0 = time.perf_counter()
            traj = plan_trajectories(sc, paths, conflicts, sched, TrajectoryConfig(bend_evaluations=budget))
            out.append((traj, time.perf_counter() - t0))
        (a, ta), (b, tb) = out
        ok = a.verification.ok and b.verification.ok
        print(f"| {name} | {a.schedule.makespan_bound:.3f} | {a.schedule.makespan:.3f} "
              f"| {b.schedule.makespan:.3f} | {'yes' if ok else 'no'} | {ta:.1f} / {tb:.1f} |", flush=True)


if __name__ == "__main__":
    main()
