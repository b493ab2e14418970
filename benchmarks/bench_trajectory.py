"""Benchmarks of the trajectory stage (a script that prints figures, not a timed test).

    .venv/bin/python benchmarks/bench_trajectory.py

1. One drone with 20 pieces (a random 3D zig-zag flown at half its speed limit): the
   constrained solve (closed form, corridor half-spaces, cvxpy problem construction and
   Clarabel) against the closed form alone, and the unconstrained QP in cvxpy against the
   closed form, side by side in one run (median of 5).
2. The whole trajectory stage on every bundled dataset: wall time, stretch, repair rounds.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from solver.scenario import load_scenario, parse_scenario  # noqa: E402
from solver.stages import trajectory as T  # noqa: E402
from solver.stages.conflicts import ConflictsConfig, find_conflicts  # noqa: E402
from solver.stages.paths import PathsConfig, plan_paths  # noqa: E402
from solver.stages.schedule import ScheduleConfig, plan_schedule  # noqa: E402


def _median(fn, repeats=5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def equality_qp(points, times, fixed=None) -> None:
    """The unconstrained minimum-snap problem in cvxpy + Clarabel (the equalities only): what
    the closed form is measured against."""
    import cvxpy as cp

    lay = T.polynomials.layout(points, times, 4, 7, fixed)
    c = cp.Variable((lay.n * lay.N, 3))
    norms = np.abs(lay.a_eq).max(axis=1)
    prob = cp.Problem(
        cp.Minimize(cp.sum_squares(T.corridor.cost_factor(lay) @ c)),
        [(lay.a_eq / norms[:, None]) @ c == lay.b_eq / norms[:, None]],
    )
    prob.solve(solver=cp.CLARABEL)


def per_drone() -> None:
    rng = np.random.default_rng(0)
    steps = rng.uniform(-40, 40, size=(20, 3))
    steps[:, 0] = np.abs(steps[:, 0]) + 20
    pts = np.vstack([[0.0, 0.0, 50.0], 50.0 + np.cumsum(steps, axis=0) * [1, 1, 0.2]])
    pts[0] = [0.0, 0.0, 50.0]
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    times = np.concatenate([[0.0], np.cumsum(lengths / 6.0)])  # 6 m/s against v_max 12
    lo, hi = pts.min(axis=0) - 50, pts.max(axis=0) + 50
    scenario = parse_scenario(
        {
            "name": "bench",
            "world": {"bounds": {"min": lo.tolist(), "max": hi.tolist()}, "resolution": 20.0},
            "safety": {"obstacle_clearance": 2.0, "separation": 5.0},
            "drone_defaults": {"v_max": 12.0, "a_max": 4.0},
            "drones": [{"id": "A", "start": pts[0].tolist(), "goal": pts[-1].tolist()}],
        }
    )
    cfg = T.TrajectoryConfig(max_piece_time=1e9)  # exactly 20 pieces
    n = len(pts) - 1
    planes = T.corridor_halfspaces(scenario, pts, 10.0)
    per, rad = np.full(n, cfg.samples_per_piece), np.full(n, cfg.max_deviation)

    def constrained():
        lay = T.polynomials.layout(pts, times, 4, 7)
        smp = T.corridor.corridor_samples(lay, np.stack([pts[:-1], pts[1:]], axis=1), planes, per, rad)
        T.corridor.solve_qp(scenario, scenario.drones[0], lay, smp, 1.0 - cfg.limit_margin)

    def unconstrained_qp():
        lay = T.polynomials.layout(pts, times, 4, 7)
        none = [(np.zeros((0, 3)), np.zeros(0))] * n
        segments = np.stack([pts[:-1], pts[1:]], axis=1)
        smp = T.corridor.corridor_samples(lay, segments, none, per, np.full(n, 1e6))
        big = parse_scenario(
            {
                **scenario.to_dict(),
                "drone_defaults": {},
                "drones": [{**scenario.to_dict()["drones"][0], "v_max": 1e6, "a_max": 1e6}],
            }
        )
        T.corridor.solve_qp(big, big.drones[0], lay, smp, 1.0)

    def closed():
        T.closed_form(pts, times)

    def equalities_only():
        equality_qp(pts, times)

    def compiled_resolve():
        prob = T.corridor.DroneProblem(scenario, 0, pts, times, cfg, per, rad, planes)
        for alpha in (1.0, 1.1, 1.2, 1.3):
            prob.solve(alpha)

    constrained()  # warm-up imports
    t_con = _median(constrained)
    t_four = _median(compiled_resolve)
    t_qp = _median(unconstrained_qp)
    t_eq = _median(equalities_only)
    t_cf = _median(closed, repeats=21)
    print("one drone, 20 pieces, degree 7, 12 samples per piece")
    print(f"  constrained solve (construction + Clarabel): {t_con * 1e3:8.1f} ms   (goal < 500 ms)")
    print(
        f"  four stretches, problem compiled once:       {t_four * 1e3:8.1f} ms "
        f"({t_four / 4 * 1e3:.1f} ms each, against {t_con * 1e3:.1f} ms built anew)"
    )
    print(f"  QP with inactive inequalities, cvxpy:        {t_qp * 1e3:8.1f} ms")
    print(f"  QP with the equalities only, cvxpy:          {t_eq * 1e3:8.1f} ms")
    print(
        f"  closed form (endpoint form, compiled):       {t_cf * 1e3:8.2f} ms   "
        f"ratios {t_qp / t_cf:.0f}x and {t_eq / t_cf:.0f}x (goal >= 50x)"
    )


def datasets() -> None:
    print()
    print(
        f"{'dataset':>8} {'drones':>6} {'wall s':>7} {'stretch':>7} {'rounds':>6} {'QP':>3} "
        f"{'min sep m':>9} {'min clr m':>9} {'|v|/vmax':>8} {'|a|/amax':>8}"
    )
    for path in sorted((ROOT / "data").glob("*.yaml")):
        scenario = load_scenario(path)
        paths = plan_paths(scenario, PathsConfig())
        conflicts = find_conflicts(scenario, paths, ConflictsConfig())
        sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
        t0 = time.perf_counter()
        r = T.plan_trajectories(scenario, paths, conflicts, sched, T.TrajectoryConfig())
        wall = time.perf_counter() - t0
        v = r.verification
        qp = sum(d.method == "qp" for d in r.drones)
        print(
            f"{scenario.name:>8} {len(r.drones):>6} {wall:>7.1f} {r.stretch:>7.3f} {r.repair_rounds:>6} "
            f"{qp:>3} {v.min_separation:>9.2f} {v.min_clearance:>9.2f} {v.max_speed_ratio:>8.3f} "
            f"{v.max_accel_ratio:>8.3f}"
        )


if __name__ == "__main__":
    per_drone()
    datasets()
