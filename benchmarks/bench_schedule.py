"""Benchmarks of the schedule stage (a script that prints figures, not a timed test).

    .venv/bin/python benchmarks/bench_schedule.py

1. MILP solve time on generated forests (`solver generate --kind forest --drones N --seed S`)
   from 5 to 50 drones, HiGHS and CBC side by side in one run, solved to a gap of 1e-4.
2. The strategy comparison (none / prioritized / milp) on every bundled dataset.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.scenario import load_scenario, parse_scenario  # noqa: E402
from solver.scenario.generate import generate  # noqa: E402
from solver.stages.conflicts import ConflictsConfig, find_conflicts  # noqa: E402
from solver.stages.paths import PathsConfig, plan_paths  # noqa: E402
from solver.stages.schedule import ScheduleConfig, plan_schedule  # noqa: E402


def scaling(sizes=(5, 10, 20, 30, 40, 50), seed=1) -> None:
    print("MILP on forests (45 trees, 1.5 km x 1.5 km x 120 m), makespan objective, gap 1e-4")
    print(
        f"{'drones':>6} {'boxes':>6} {'binaries':>8} {'HiGHS s':>8} {'CBC s':>8} {'CBC/HiGHS':>9} "
        f"{'status':>16} {'makespan s':>10} {'x bound':>7}"
    )
    for n in sizes:
        scenario = parse_scenario(generate("forest", n, 45, seed))
        paths = plan_paths(scenario, PathsConfig())
        conflicts = find_conflicts(scenario, paths, ConflictsConfig())
        times, statuses, result = {}, [], None
        for solver in ("highs", "cbc"):
            cfg = ScheduleConfig(solver=solver, compare=False, time_limit=120.0)
            t0 = time.perf_counter()
            r = plan_schedule(scenario, paths, conflicts, cfg)
            times[solver] = time.perf_counter() - t0
            statuses.append(r.stats.status)
            result = result or r
        print(
            f"{n:>6} {len(conflicts):>6} {result.stats.binaries:>8} "
            f"{times['highs']:>8.2f} {times['cbc']:>8.2f} "
            f"{times['cbc'] / times['highs']:>9.1f} {'/'.join(statuses):>16} {result.makespan:>10.1f} "
            f"{result.makespan / result.makespan_bound:>7.3f}"
        )


def strategies() -> None:
    print()
    print("Strategies on the bundled datasets (makespan objective)")
    print(
        f"{'dataset':>8} {'strategy':>12} {'makespan s':>10} {'total s':>8} {'delay s':>8} {'solve s':>8} "
        f"{'sep. viol.':>10} {'min sep m':>9}"
    )
    for path in sorted((ROOT / "data").glob("*.yaml")):
        scenario = load_scenario(path)
        paths = plan_paths(scenario, PathsConfig())
        conflicts = find_conflicts(scenario, paths, ConflictsConfig())
        r = plan_schedule(scenario, paths, conflicts, ScheduleConfig())
        for row in r.comparison:
            print(
                f"{scenario.name:>8} {row.strategy:>12} {row.makespan:>10.2f} {row.total_time:>8.1f} "
                f"{row.delay_over_bound:>8.2f} {row.solve_time_s:>8.3f} {row.separation_violations:>10} "
                f"{row.min_separation:>9.2f}"
            )


if __name__ == "__main__":
    scaling()
    strategies()
