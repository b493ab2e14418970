"""The tables that sum a run up: the solvers' sizes and times, and the key results the abstract quotes."""

from __future__ import annotations

import math
from typing import Any

from ...scenario import Scenario
from ..conflicts import ConflictSet
from ..fidelity import FidelityResult
from ..paths import PathSet
from ..schedule import ScheduleResult
from ..trajectory import TrajectorySet
from .model import DASH, Table
from .words import Words, kv_table, num, strategy_words


def short_number(x: Any) -> str:
    """A sweep value: whole numbers without decimals, others to four significant decimals."""
    x = float(x)
    return str(int(round(x))) if abs(x - round(x)) < 1e-9 else f"{x:.4g}" if abs(x) < 1000 else f"{x:.1f}"


def solver_table(sched: ScheduleResult, traj: TrajectorySet, f: FidelityResult, w: Words) -> Table:
    st, m = sched.stats, f.metrics
    qp = sum(1 for d in traj.drones if d.method == "qp")
    return kv_table(
        "solver",
        "Solver statistics",
        w,
        [
            ("strategy", "Strategy", strategy_words(st.strategy, w), ""),
            ("solver", "Solver", st.solver, ""),
            ("status", "Status", w(st.status), ""),
            ("objective", "Objective value", num(st.objective), "s"),
            ("best_bound", "Best bound", num(st.best_bound), "s"),
            ("gap", "Gap", f"{st.gap:.1e}" if math.isfinite(st.gap) else DASH, ""),
            ("variables", "Variables", str(st.variables), ""),
            ("binaries", "Binaries", str(st.binaries), ""),
            ("constraints", "Constraints", str(st.constraints), ""),
            ("milp_time", "MILP solve time", num(st.solve_time_s, 3), "s"),
            ("trajectory_qps", "Trajectory QPs", f"{qp} / {len(traj.drones)}", ""),
            ("repair_rounds", "Repair rounds", str(traj.repair_rounds), ""),
            ("qp_iteration_limits", "Trajectory QPs stopped at the iteration limit",
             str(sum(d.iteration_limits for d in traj.drones)), ""),
            ("mpc_steps", "MPC steps", str(m.get("mpc_steps", 0)), ""),
            ("mpc_median", "MPC solve median", num(m.get("mpc_solve_ms_median"), 3), "ms"),
            ("mpc_max", "MPC solve max", num(m.get("mpc_solve_ms_max"), 1), "ms"),
        ],
        volatile=True,
    )


def smooth_rows(traj: TrajectorySet) -> list[tuple[str, str, str, str]]:
    """The smooth flights' delay and largest jerk over its limit (none where the plan is not
    smoothed), and why not, where it fell back."""
    rows = []
    if traj.windows:
        rows += [
            ("smooth_delay", "Delay of the smooth flights", num(traj.delay, 3), "s"),
            ("max_jerk_ratio", "Largest jerk over j_max", num(traj.verification.max_jerk_ratio, 3), ""),
        ]
    if traj.fallback:
        rows.append(("smooth_fallback", "Not smoothed", traj.fallback, ""))
    return rows


def results_table(
    s: Scenario,
    p: PathSet,
    c: ConflictSet,
    sched: ScheduleResult,
    traj: TrajectorySet,
    f: FidelityResult,
    w: Words,
) -> Table:
    m = f.metrics
    makespan_traj = max(float(d.breaks[-1]) for d in traj.drones)
    pairs = len({(int(i), int(j)) for i, j in c.pairs})
    base = next((row.makespan for row in sched.comparison if row.strategy == "baseline"), math.nan)
    bound = sched.makespan_bound
    return kv_table(
        "results",
        "Key results",
        w,
        [
            ("drones", "Drones", str(len(s.drones)), ""),
            ("obstacles", "Obstacles", str(len(s.obstacles)), ""),
            ("path_total", "Total path length", num(p.lengths.sum(), 1), "m"),
            ("boxes", "Boxes", str(len(c)), ""),
            ("pairs", "Conflicting pairs", str(pairs), ""),
            ("makespan", "Makespan (timetable)", num(sched.makespan), "s"),
            ("bound", "Makespan lower bound", num(sched.makespan_bound), "s"),
            ("ratio", "Makespan over bound", num(sched.makespan / sched.makespan_bound, 3), ""),
            ("own_path", "Own-path time", num(sched.own_makespan), "s"),
            ("ratio_own_path", "Makespan over own-path time",
             num(sched.makespan / sched.own_makespan, 3), ""),
            ("makespan_trajectory", "Makespan (trajectories)", num(makespan_traj), "s"),
            ("ratio_trajectory", "Flown makespan over bound", num(makespan_traj / bound, 3), ""),
            ("baseline", "Baseline makespan", num(base), "s"),
            # like with like: both timetables (the baseline is not flown)
            ("over_baseline", "Timetable over the baseline", num(sched.makespan / base, 3), ""),
            ("stretch", "Time stretch", num(traj.stretch, 3), ""),
            *smooth_rows(traj),
            ("min_separation", "Least separation", num(traj.verification.min_separation), "m"),
            ("min_clearance", "Least clearance", num(traj.verification.min_clearance), "m"),
            ("tracking_rmse", "Tracking RMSE", num(m["tracking_rmse_m"], 3), "m"),
            ("nees_mean", "Mean NEES", num(m["nees_mean"], 2), ""),
            ("violation_probability", "Violation probability", num(100 * m["violation_probability"], 0), "%"),
        ],
    )


