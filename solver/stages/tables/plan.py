"""The tables of the plan: the scenario, the paths, the conflicts, the schedule, the trajectories
and their verification."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ...linalg import vec_norm
from ...scenario import Scenario
from ..conflicts import ConflictSet
from ..fidelity import FidelityResult
from ..paths import PathSet
from ..safety import SafetyResult
from ..schedule import ScheduleResult
from ..trajectory import TrajectorySet
from .model import DASH, Table
from .words import Words, kv_table, num, objective_words, value_range

# ----------------------------------------------------------------------------------------------
# The tables
# ----------------------------------------------------------------------------------------------


def scenario_table(s: Scenario, w: Words) -> Table:
    dim = s.dimension
    extent = " x ".join(num(hi - lo, 0) for lo, hi in zip(s.bounds_min[:dim], s.bounds_max[:dim]))
    kinds: dict[str, int] = {}
    for o in s.obstacles:
        kinds[o.kind] = kinds.get(o.kind, 0) + 1
    plural = {"box": "boxes", "cylinder": "cylinders", "sphere": "spheres"}
    obstacles = ", ".join(f"{n} {w(plural[k] if n > 1 else k)}" for k, n in kinds.items()) or w("none")
    cells = 1
    for lo, hi in zip(s.bounds_min[:dim], s.bounds_max[:dim]):
        cells *= max(1, int((hi - lo) // s.resolution))
    return kv_table(
        "scenario",
        "Scenario",
        w,
        [
            ("dimension", "Dimension", f"{dim}D", ""),
            ("world", "World", extent, "m"),
            ("resolution", "Grid resolution", num(s.resolution, 1), "m"),
            ("cells", "Grid cells", f"{cells:,}", ""),
            ("drones", "Drones", str(len(s.drones)), ""),
            ("obstacles", "Obstacles", obstacles, ""),
            ("clearance", "Obstacle clearance", num(s.obstacle_clearance, 1), "m"),
            ("separation", "Separation", num(s.separation, 1), "m"),
            ("v_max", "Speed limits", value_range([d.v_max for d in s.drones]), "m/s"),
            ("a_max", "Acceleration limits", value_range([d.a_max for d in s.drones]), "m/s²"),
            ("objective", "Objective", objective_words(s.objective, w), ""),
        ],
    )


def paths_table(s: Scenario, p: PathSet, w: Words) -> Table:
    rows = []
    for k, d in enumerate(s.drones):
        straight = vec_norm(d.goal - d.start)
        rows.append(
            (
                d.id,
                num(straight, 1),
                num(p.raw_lengths[k], 1),
                num(p.lengths[k], 1),
                num(100 * (1 - p.lengths[k] / p.raw_lengths[k]) if p.raw_lengths[k] > 0 else 0, 1),
                str(len(p.waypoints[k])),
                str(int(p.expansions[k])),
            )
        )
    return Table(
        "paths",
        w("Paths"),
        (
            w("Drone"),
            w.head("Straight line", "m"),
            w.head("Grid path", "m"),
            w.head("Shortened", "m"),
            w.head("Shortening", "%"),
            w("Waypoints"),
            w("Expansions"),
        ),
        tuple(rows),
        "lrrrrrr",
    )


def conflicts_table(c: ConflictSet, sched: ScheduleResult, w: Words) -> Table:
    """One row per separation box and one per line-of-sight region (its boxes share one order),
    on the routes the schedule chose."""
    rows = []
    keep = c.on_routes(sched.routes)
    done: set[int] = set()
    for k in np.flatnonzero(keep):
        i, j = (int(x) for x in c.pairs[k])
        first = sched.box_first[k] if k < len(sched.box_first) else 0
        who = c.drone_ids[i] if first == 1 else c.drone_ids[j] if first == -1 else DASH
        box, a, b, dist = str(k), c.a[k], c.b[k], num(c.min_distance[k], 2)
        if c.reason[k] == "line_of_sight":
            g = int(c.group[k])
            if g in done:
                continue
            done.add(g)
            mine = keep & (c.group == g)
            box = f"{k}+{int(mine.sum()) - 1}"
            a = (c.a[mine, 0].min(), c.a[mine, 1].max())
            b = (c.b[mine, 0].min(), c.b[mine, 1].max())
            dist = DASH
        rows.append(
            (
                f"{c.drone_ids[i]}-{c.drone_ids[j]}",
                box,
                f"{num(a[0], 1)}-{num(a[1], 1)}",
                f"{num(b[0], 1)}-{num(b[1], 1)}",
                dist,
                w(c.reason[k]),
                who,
            )
        )
    return Table(
        "conflicts",
        w("Conflict boxes"),
        (
            w("Pair"),
            w("Box"),
            w.head("Arc on i", "m"),
            w.head("Arc on j", "m"),
            w.head("Least distance", "m"),
            w("Reason"),
            w("First"),
        ),
        tuple(rows),
        "lrrrrll",
    )


def schedule_table(r: ScheduleResult, w: Words) -> Table:
    """Per drone: departure, arrival, flight, the certified least flight time along any path
    (:mod:`solver.stages.schedule.bound`), its time-optimal flight alone along its own path
    (own-path time), the delay against that, how much of it is a later start and how much the
    holds on the way (dips and stops, :mod:`solver.stages.schedule.holds`)."""
    tt = r.timetable
    rows = []
    for k, d in enumerate(tt.drone_ids):
        dep, arr = float(tt.t[k][0]), float(tt.t[k][-1])
        flight = arr - dep
        plan = r.plans[k] if r.plans else None
        holds = plan.holds if plan is not None else ()
        rows.append(
            (
                d,
                num(dep),
                num(arr),
                num(flight),
                num(r.bounds[k]) if r.bounds is not None else "-",
                num(r.own_times[k]),
                num(arr - (r.earliest[k] + r.own_times[k])),
                num(dep - r.earliest[k]),
                str(len(holds)),
                num(sum(h.loss for h in holds)),
            )
        )
    return Table(
        "schedule",
        w("Schedule"),
        (
            w("Drone"),
            w.head("Departure", "s"),
            w.head("Arrival", "s"),
            w.head("Flight", "s"),
            w.head("Lower bound", "s"),
            w.head("Own-path time", "s"),
            w.head("Delay", "s"),
            w.head("Late start", "s"),
            w("Holds"),
            w.head("Held", "s"),
        ),
        tuple(rows),
        "lrrrrrrrrr",
    )


def trajectory_table(stats: pd.DataFrame, w: Words) -> Table:
    rows = tuple(
        (
            str(r.drone),
            num(r.departure_s),
            num(r.arrival_s),
            str(int(r.pieces)),
            num(r.max_speed_ratio, 3),
            num(r.max_accel_ratio, 3),
            num(r.max_jerk_ratio, 3),
            f"{float(r.snap_cost):.3g}",
            str(r.method),
        )
        for r in stats.itertuples()
    )
    return Table(
        "trajectory",
        w("Trajectories"),
        (
            w("Drone"),
            w.head("Departure", "s"),
            w.head("Arrival", "s"),
            w("Pieces"),
            "max |v|/v_max",
            "max |a|/a_max",
            "max |j|/j_max",
            w("Snap cost"),
            w("Method"),
        ),
        rows,
        "lrrrrrrrl",
    )


def verification_table(
    s: Scenario,
    sched: ScheduleResult,
    traj: TrajectorySet,
    fid: FidelityResult,
    w: Words,
    safety: SafetyResult | None = None,
) -> Table:
    vs, vt, m = sched.verification, traj.verification, fid.metrics
    closed_violations = m.get("separation_violations", 0) + m.get("clearance_violations", 0)
    b_s = safety.separation_buffer if safety is not None else 0.0
    b_c = safety.clearance_buffer if safety is not None else 0.0

    def limit(value: float, buffer: float) -> str:
        text = ">= " + num(value, 2)
        return text + f" ({w('plan')} {num(value + buffer, 2)})" if buffer else text

    rows = (
        (w.head("Least separation", "m"), limit(s.separation, b_s), num(vs.min_separation),
         num(vt.min_separation), num(m.get("min_separation_m"))),
        (w.head("Least clearance", "m"), limit(s.obstacle_clearance, b_c), num(vs.min_clearance),
         num(vt.min_clearance), num(m.get("min_clearance_m"))),
        ("max |v|/v_max", "<= 1", num(vs.max_speed_ratio, 3), num(vt.max_speed_ratio, 3),
         num(m.get("max_speed_ratio"), 3)),
        ("max |a|/a_max", "<= 1", DASH, num(vt.max_accel_ratio, 3), DASH),
        (w("Violations"), "0", str(len(vs.violations)), str(len(vt.violations)), str(int(closed_violations))),
    )
    return Table(
        "verification",
        w("Verification"),
        (w("Check"), w("Limit"), w("Timetable"), w("Trajectory"), w("Closed loop")),
        rows,
        "lrrrr",
    )


