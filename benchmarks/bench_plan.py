"""The quality of the flown plan: makespan over its lower bound, against the baseline.

    .venv/bin/python benchmarks/bench_plan.py [--quick] [--only NAME ...] [--set section.key=value ...]

For each scenario (the bundled multirotor datasets and generated ones of several kinds and
sizes) the pipeline runs through ``trajectory`` and one row gives:

* ``bound``: the makespan's lower bound for any path (:mod:`solver.stages.schedule.bound`);
  ``own_path``: the largest of every drone's time-optimal flight alone along its own flight
  path at its own limits (plus its earliest departure), no bound for other paths;
* ``timetable`` and ``flown``: the schedule's makespan and the verified trajectories' (the
  default method), and their ratios to the bound and to each other;
* ``topp`` and ``flown/topp``: the same schedule flown as it is (``trajectory.method=topp``, the
  time-optimal flights whose acceleration steps), side by side;
* ``a_step``: the largest change of acceleration between evaluations 1 ms apart (take-off
  and landing included), over ``j_max x 1 ms``; ``j/j_max``: the largest jerk on the pieces
  over ``j_max`` (from the verifier, exact on the polynomials);
* ``baseline``: the plan anyone could make by hand from the same paths (each polyline flown
  stopping at every corner, giving way only by leaving later), verified the same way: its
  timetable's makespan, and ``timetable / baseline`` (like with like: the baseline is not
  flown);
* ``alone``: the worst ratio, over the drones that no box touches, of their arrival to their
  own time-optimal flight;
* the solve times of ``schedule`` and ``trajectory`` [s], and the MILP's status and gap.

Same inputs, same numbers (the times aside): ratios are what to compare between versions.
``--quick`` leaves out the 100-drone forest.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.config import parse_overrides  # noqa: E402
from solver.scenario import load_scenario, parse_scenario  # noqa: E402
from solver.scenario.generate import generate  # noqa: E402
from solver.stages.conflicts import ConflictsConfig, find_conflicts  # noqa: E402
from solver.stages.paths import PathsConfig, plan_paths  # noqa: E402
from solver.stages.planning.margins import plan_margins  # noqa: E402
from solver.stages.safety import SafetyConfig  # noqa: E402
from solver.stages.schedule import ScheduleConfig, plan_schedule  # noqa: E402
from solver.stages.schedule.bound import certified_bounds  # noqa: E402
from solver.stages.trajectory import TrajectoryConfig, plan_trajectories  # noqa: E402

SCENARIOS = [
    ("city", lambda: load_scenario(ROOT / "data" / "city.yaml")),
    ("swap", lambda: load_scenario(ROOT / "data" / "swap.yaml")),
    ("plane", lambda: load_scenario(ROOT / "data" / "plane.yaml")),
    ("sanity", lambda: load_scenario(ROOT / "data" / "sanity.yaml")),
    ("forest_10", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "forest_10.yaml")),
    ("forest_20", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "forest_20.yaml")),
    ("forest_50", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "forest_50.yaml")),
    ("swap_16_s1", lambda: parse_scenario(generate("swap", 16, None, 1))),
    ("swap_12_s3", lambda: parse_scenario(generate("swap", 12, None, 3))),
    ("city_12_s2", lambda: parse_scenario(generate("city", 12, None, 2))),
    ("city_20_s5", lambda: parse_scenario(generate("city", 20, None, 5))),
    ("forest_30_s7", lambda: parse_scenario(generate("forest", 30, 60, 7))),
    ("window_6", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "window_6.yaml")),
    ("forest_100", lambda: load_scenario(ROOT / "benchmarks" / "inputs" / "forest_100.yaml")),
]


def run(name: str, make, overrides: dict) -> dict:
    scenario = make()
    cfgs = {
        "paths": PathsConfig(),
        "conflicts": ConflictsConfig(),
        "schedule": ScheduleConfig(),
        "trajectory": TrajectoryConfig(),
    }
    for stage, values in overrides.items():
        cfgs[stage] = dataclasses.replace(cfgs[stage], **values)
    # as the stages plan with safety.margin=0: the paths, conflicts and schedule keep the
    # smoothing allowance (the timing scenario), the trajectories are verified at the problem's
    # distances, and the bound is the problem's own
    safety = plan_margins(scenario, SafetyConfig(margin="0"), cfgs)
    timing, planning = safety.timing(scenario), safety.planning(scenario)
    paths = plan_paths(timing, cfgs["paths"])
    conflicts = find_conflicts(timing, paths, cfgs["conflicts"])
    t0 = time.perf_counter()
    sched = plan_schedule(timing, paths, conflicts, cfgs["schedule"], bounds=certified_bounds(scenario)[1])
    t1 = time.perf_counter()
    traj = plan_trajectories(planning, paths, conflicts, sched, cfgs["trajectory"], timing=timing)
    t2 = time.perf_counter()
    as_is = dataclasses.replace(cfgs["trajectory"], method="topp")
    topp = plan_trajectories(planning, paths, conflicts, sched, as_is, timing=timing)
    topp_flown = max(tr.breaks[-1] for tr in topp.drones)
    rows = {r.strategy: r for r in sched.comparison}
    flown = max(tr.breaks[-1] for tr in traj.drones)
    bound = sched.makespan_bound
    touched = set(conflicts.pairs.ravel().tolist()) | {i for c in scenario.couplings for i in c.drones}
    alone = [
        (tr.breaks[-1] - sched.earliest[i]) / sched.own_times[i]
        for i, tr in enumerate(traj.drones)
        if i not in touched
    ]
    base = rows["baseline"].makespan if "baseline" in rows else float("nan")
    steps = [
        accel_step(tr) / (d.j_max * 1e-3) for tr, d in zip(traj.drones, scenario.drones) if not d.fixed_speed
    ]
    return {
        "scenario": name,
        "drones": len(scenario.drones),
        "boxes": len(conflicts),
        "bound": bound,
        "own_path": sched.own_makespan,
        "topp": topp_flown,
        "flown/topp": flown / topp_flown,
        "a_step": max(steps, default=float("nan")),
        "j/j_max": traj.verification.max_jerk_ratio,
        "fallback": "yes" if traj.fallback else "-",
        "timetable": sched.makespan,
        "flown": flown,
        "flown/bound": flown / bound,
        "flown/timetable": flown / sched.makespan,
        "baseline": base,
        "timetable/baseline": sched.makespan / base,
        "alone": max(alone) if alone else float("nan"),
        "status": sched.stats.status + (f" {sched.stats.gap:.1e}" if np.isfinite(sched.stats.gap) else ""),
        "schedule_s": t1 - t0,
        "trajectory_s": t2 - t1,
        "repairs": traj.repair_rounds,
    }


def accel_step(tr, dt: float = 1e-3) -> float:
    """The largest ``|a(t + dt) - a(t)|`` [m/s^2] on a grid ``dt`` apart from ``dt`` before
    take-off to ``dt`` after landing (at rest outside the flight)."""
    t = np.arange(tr.breaks[0] - dt, tr.breaks[-1] + 2 * dt, dt)
    a = tr.evaluate(np.clip(t, tr.breaks[0], tr.breaks[-1]), 2)
    a[(t < tr.breaks[0]) | (t > tr.breaks[-1])] = 0.0
    return float(np.linalg.norm(np.diff(a, axis=0), axis=1).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    args = ap.parse_args()
    sections = {"paths": PathsConfig, "conflicts": ConflictsConfig, "schedule": ScheduleConfig,
                "trajectory": TrajectoryConfig}
    overrides = parse_overrides(args.overrides, sections)
    names = [n for n, _ in SCENARIOS]
    todo = [
        (n, f) for n, f in SCENARIOS
        if (args.only is None or n in args.only) and not (args.quick and n == "forest_100")
    ]
    if args.only:
        unknown = set(args.only) - set(names)
        if unknown:
            raise SystemExit(f"unknown scenario {sorted(unknown)}; one of {names}")
    cols = [
        "scenario", "drones", "boxes", "bound", "own_path", "timetable", "flown", "flown/bound", "topp",
        "flown/topp", "a_step", "j/j_max", "baseline", "timetable/baseline", "alone", "status", "schedule_s",
        "trajectory_s", "repairs", "fallback",
    ]
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for name, make in todo:
        r = run(name, make, overrides)
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, float):
                cells.append(f"{v:.3f}" if "/" in c or c in ("alone", "a_step") else f"{v:.2f}")
            else:
                cells.append(str(v))
        print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
