"""The ``trajectory`` stage's artifacts."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from ...errors import ArtifactError
from ...files import read_csv, write_csv, write_json
from ...scenario import Scenario
from ..base import StageContext
from ..schedule import ScheduleResult, Timetable
from ..schedule.artifacts import (
    holds_frame,
    plans_frame,
    read_plans,
    read_verification,
    write_verification,
)
from . import DroneTrajectory, TrajectorySet
from .smoothing import deviation_bound
from .stats import trajectory_stats

SAMPLE_COLUMNS = ["drone", "t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]


def write_trajectory(result: TrajectorySet, folder: Path, ctx: StageContext) -> None:
    """``samples.csv`` (the contract), ``polynomials.json``, ``stats.csv``, ``verification.csv``,
    ``summary.json``, ``timing.csv``, and the timetable the curves pass through;
    ``ctx.scenario`` gives the limits and obstacles."""
    scenario: Scenario = ctx.scenario
    samples = [result.samples(i) for i in range(len(result.drones))]
    frames = []
    for tr, (t, p, v, a) in zip(result.drones, samples):
        frame = pd.DataFrame(np.column_stack([t, p, v, a]), columns=SAMPLE_COLUMNS[1:])
        frame.insert(0, "drone", tr.drone)
        frames.append(frame)
    write_csv(pd.concat(frames, ignore_index=True), folder / "samples.csv")
    write_json(_polynomials_record(result), folder / "polynomials.json")
    ver = result.verification
    stats = trajectory_stats(result, scenario, samples)
    write_csv(stats, folder / "stats.csv")
    write_csv(
        pd.DataFrame(
            {
                "drone": [tr.drone for tr in result.drones],
                "solve_time_s": [tr.solve_time_s for tr in result.drones],
            }
        ),
        folder / "timing.csv",
    )
    summary = write_verification(ver, folder)
    write_json(_summary_record(result, scenario, summary), folder / "summary.json")
    if result.schedule.plans:  # a repair may have re-solved the schedule: the plans flown
        write_csv(plans_frame(result.schedule), folder / "plans.csv")
        write_csv(holds_frame(result.schedule), folder / "holds.csv")
    write_csv(_timetable_frame(result), folder / "timetable.csv")


def _polynomials_record(result: TrajectorySet) -> dict:
    """``polynomials.json``: every drone's pieces, their convention stated."""
    return {
        "convention": "p(t) = sum_j c[k][j] * tau**j with tau = (t - breaks[k]) / durations[k]; "
        "c[k][j] = [x, y, z] in metres",
        "drones": [
            {
                "drone": tr.drone,
                "degree": int(tr.coeffs.shape[1] - 1),
                "breaks": tr.breaks.tolist(),
                "durations": np.diff(tr.breaks).tolist(),
                "coefficients": tr.coeffs.tolist(),
                "cost": tr.cost,
                "method": tr.method,
                "iteration_limits": tr.iteration_limits,
            }
            for tr in result.drones
        ],
    }


def _summary_record(result: TrajectorySet, scenario: Scenario, summary: dict) -> dict:
    """``summary.json``: the stretch, the repairs, the smooth flights' delay and windows, the verification."""
    return {
        "stretch": result.stretch,
        "time_gap_s": result.time_gap,
        "repair_rounds": result.repair_rounds,
        "qp_iteration_limits": sum(tr.iteration_limits for tr in result.drones),
        "sample_dt_s": result.sample_dt,
        "widened_pairs": [{"drone_i": a, "drone_j": b, "extra_m": e} for a, b, e in result.widened],
        "routes": [int(r) for r in result.schedule.routes],
        # the least flight times of the timetable handed on (a fixed-speed drone's: its flown curve)
        "own_times_s": [float(b) for b in result.schedule.own_times],
        # the smooth flights: their common delay against the schedule, each window, or why not
        "delay_s": result.delay,
        "deviation_m": deviation_bound(scenario, result.windows, result.schedule.config.accel_reserve),
        "windows": [{"drone": d, "tau1_s": t1, "tau2_s": t2} for d, t1, t2 in result.windows],
        "fallback": result.fallback,
        "verification": summary,
    }


def _timetable_frame(result: TrajectorySet) -> pd.DataFrame:
    """``timetable.csv``: the key points the curves pass through, at their flown times."""
    tt = result.schedule.timetable
    return pd.concat(
        [
            pd.DataFrame(
                {
                    "drone": d, "k": np.arange(len(s)), "s": s, "t": t * result.stretch + result.delay,
                    "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                }
            )
            for d, s, t, p in zip(tt.drone_ids, tt.s, tt.t, tt.points)
        ],
        ignore_index=True,
    )


def read_trajectory(folder: Path, ctx: StageContext) -> TrajectorySet:
    """The trajectories ``write_trajectory`` stored, with the schedule they fly (the upstream
    schedule with this stage's own timetable, routes, plans and time gap)."""
    scenario = ctx.scenario
    try:
        poly = json.loads((folder / "polynomials.json").read_text())
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable trajectory artifact ({exc})") from None
    timing = read_csv(folder / "timing.csv", dtype={"drone": str}).set_index("drone")
    by_id = {d["drone"]: d for d in poly["drones"]}
    drones = []
    for drone in scenario.drone_ids:
        if drone not in by_id:
            raise ArtifactError(f"{folder / 'polynomials.json'}: no trajectory for drone {drone}")
        d = by_id[drone]
        drones.append(
            DroneTrajectory(
                drone=drone,
                breaks=np.array(d["breaks"], dtype=float),
                coeffs=np.array(d["coefficients"], dtype=float),
                cost=float(d["cost"]),
                method=d["method"],
                solve_time_s=float(timing.loc[drone, "solve_time_s"]),
                iteration_limits=int(d.get("iteration_limits", 0)),
            )
        )
    sched: ScheduleResult = ctx.upstream["schedule"]
    # The trajectory stage may have re-solved the schedule (a larger time gap, wider boxes for some
    # pairs): its own timetable.csv holds the key points the curves pass and their times
    # (stretched).
    stretch = float(summary["stretch"])
    delay = float(summary.get("delay_s", 0.0))
    table = read_csv(folder / "timetable.csv", dtype={"drone": str})
    ss, times, points = [], [], []
    for drone in scenario.drone_ids:
        rows = table[table["drone"] == drone].sort_values("k")
        if len(rows) < 2:
            raise ArtifactError(f"{folder / 'timetable.csv'}: no key points for drone {drone}")
        ss.append(rows["s"].to_numpy(dtype=float))
        times.append((rows["t"].to_numpy(dtype=float) - delay) / stretch)
        points.append(rows[["x", "y", "z"]].to_numpy(dtype=float).reshape(-1, 3))
    routes = sched.routes
    if "routes" in summary:  # a repair may have re-solved the schedule onto other routes
        routes = np.array(summary["routes"], dtype=np.int64)
    own = sched.own_times
    if "own_times_s" in summary:
        own = np.array(summary["own_times_s"], dtype=float)
    sched = replace(
        sched,
        timetable=Timetable(scenario.drone_ids, tuple(ss), tuple(times), tuple(points)),
        config=replace(sched.config, time_gap=float(summary["time_gap_s"])),
        routes=routes,
        plans=read_plans(folder, scenario.drone_ids, tuple(points)) or sched.plans,
        own_times=own,
    )
    return TrajectorySet(
        drones=tuple(drones),
        stretch=float(summary["stretch"]),
        time_gap=float(summary["time_gap_s"]),
        repair_rounds=int(summary["repair_rounds"]),
        verification=read_verification(folder, summary["verification"]),
        schedule=sched,
        sample_dt=float(summary["sample_dt_s"]),
        widened=tuple(
            (w["drone_i"], w["drone_j"], float(w["extra_m"])) for w in summary.get("widened_pairs", [])
        ),
        delay=delay,
        windows=tuple(
            (w["drone"], float(w["tau1_s"]), float(w["tau2_s"])) for w in summary.get("windows", [])
        ),
        fallback=str(summary.get("fallback", "")),
    )


