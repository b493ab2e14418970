"""The ``schedule`` stage's artifacts."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from ...config import build_config
from ...errors import ArtifactError
from ...files import read_csv, write_csv, write_json
from ...verify import VIOLATION_COLUMNS, Verification
from ..base import StageContext
from ..conflicts import ConflictSet
from . import ScheduleConfig, ScheduleResult, SolverStats, StrategyRow, Timetable
from .holds import FlightPlan, HeldAt


def _json_float(x: float) -> float | str:
    """JSON has no inf or NaN: write them as text (``float()`` reads them back)."""
    return x if np.isfinite(x) else str(x)


def write_verification(ver: Verification, folder: Path) -> dict:
    """``verification.csv`` (every violation) and the summary as a mapping for a JSON file."""
    write_csv(
        pd.DataFrame(list(ver.violations), columns=list(VIOLATION_COLUMNS)), folder / "verification.csv"
    )
    return {
        "ok": ver.ok,
        "min_separation": _json_float(ver.min_separation),
        "min_separation_pair": list(ver.min_separation_pair) if ver.min_separation_pair else None,
        "min_separation_time": _json_float(ver.min_separation_time),
        "min_clearance": _json_float(ver.min_clearance),
        "min_clearance_drone": ver.min_clearance_drone,
        "max_speed_ratio": _json_float(ver.max_speed_ratio),
        "max_accel_ratio": _json_float(ver.max_accel_ratio),
        "min_sight_depth": _json_float(ver.min_sight_depth),
        "max_curvature_ratio": _json_float(ver.max_curvature_ratio),
        "max_jerk_ratio": _json_float(ver.max_jerk_ratio),
        "violations": len(ver.violations),
    }


def read_verification(folder: Path, summary: dict) -> Verification:
    df = read_csv(folder / "verification.csv", dtype={"kind": str, "drone": str, "other": str})
    rows = tuple(
        (
            r.kind,
            r.drone,
            r.other,
            float(r.t),
            float(r.x),
            float(r.y),
            float(r.z),
            float(r.value),
            float(r.limit),
        )
        for r in df.itertuples(index=False)
    )
    pair = summary.get("min_separation_pair")
    return Verification(
        min_separation=float(summary["min_separation"]),
        min_separation_pair=tuple(pair) if pair else None,
        min_separation_time=float(summary["min_separation_time"]),
        min_clearance=float(summary["min_clearance"]),
        min_clearance_drone=summary.get("min_clearance_drone"),
        max_speed_ratio=float(summary["max_speed_ratio"]),
        max_accel_ratio=float(summary["max_accel_ratio"]),
        violations=rows,
        min_sight_depth=float(summary.get("min_sight_depth", "inf")),
        max_curvature_ratio=float(summary.get("max_curvature_ratio", "nan")),
        max_jerk_ratio=float(summary.get("max_jerk_ratio", "nan")),
    )


def write_schedule(result: ScheduleResult, folder: Path, ctx: StageContext) -> None:
    """Writes the timetable, per-drone times, the boxes with their order, the solver record,
    the verification and the strategy comparison; ``ctx.upstream["conflicts"]`` gives the boxes."""
    conflicts: ConflictSet = ctx.upstream["conflicts"]
    write_csv(_timetable_frame(result.timetable), folder / "schedule.csv")
    write_csv(_drones_frame(result), folder / "drones.csv")
    write_csv(_boxes_frame(conflicts, result), folder / "boxes.csv")
    summary = write_verification(result.verification, folder)
    write_json(_solver_record(result, summary), folder / "solver.json")
    rows = [r.__dict__ for r in result.comparison]
    write_csv(pd.DataFrame(rows, columns=list(StrategyRow.__dataclass_fields__)), folder / "strategies.csv")
    if result.plans:
        write_csv(plans_frame(result), folder / "plans.csv")
        write_csv(holds_frame(result), folder / "holds.csv")


def _timetable_frame(tt) -> pd.DataFrame:
    """``schedule.csv``: every drone's key points with their arc length and time."""
    frames = []
    for drone, s, t, p in zip(tt.drone_ids, tt.s, tt.t, tt.points):
        frames.append(
            pd.DataFrame(
                {
                    "drone": drone,
                    "k": np.arange(len(s)),
                    "x": p[:, 0],
                    "y": p[:, 1],
                    "z": p[:, 2],
                    "s": s,
                    "t": t,
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def _drones_frame(result: ScheduleResult) -> pd.DataFrame:
    """``drones.csv``: per drone its route, times, own time, bound and delay."""
    tt = result.timetable
    dep, arr = tt.departures, tt.arrivals
    return pd.DataFrame(
        {
            "drone": list(tt.drone_ids),
            "route": result.routes,
            "length_m": [s[-1] for s in tt.s],
            "earliest_departure_s": result.earliest,
            "departure_s": dep,
            "arrival_s": arr,
            "flight_time_s": arr - dep,
            "own_time_s": result.own_times,
            "lower_bound_s": result.bounds if result.bounds is not None else np.nan,
            "delay_s": arr - (result.earliest + result.own_times),
            "waiting_s": (arr - dep) - result.own_times,
        }
    )


def _boxes_frame(conflicts: ConflictSet, result: ScheduleResult) -> pd.DataFrame:
    """``boxes.csv``: every box with the drone that passes first and the slack."""
    ids = conflicts.drone_ids
    return pd.DataFrame(
        {
            "box": np.arange(len(conflicts)),
            "drone_i": [ids[i] for i in conflicts.pairs[:, 0]],
            "drone_j": [ids[j] for j in conflicts.pairs[:, 1]],
            "a1": conflicts.a[:, 0],
            "a2": conflicts.a[:, 1],
            "b1": conflicts.b[:, 0],
            "b2": conflicts.b[:, 1],
            "first": [
                ids[i] if f == 1 else ids[j] if f == -1 else ""
                for (i, j), f in zip(conflicts.pairs, result.box_first)
            ],
            "slack_s": result.box_slack,
            "reason": list(conflicts.reason),
            "route_i": conflicts.routes[:, 0],
            "route_j": conflicts.routes[:, 1],
            "group": conflicts.group,
        },
        columns=[
            "box", "drone_i", "drone_j", "a1", "a2", "b1", "b2", "first", "slack_s", "reason", "route_i",
            "route_j", "group",
        ],
    )


def _solver_record(result: ScheduleResult, summary: dict) -> dict:
    """``solver.json``: how the timetable was found, its makespan and bound, the verification."""
    st = result.stats
    return {
        "strategy": st.strategy,
        "solver": st.solver,
        "status": st.status,
        "objective_name": result.objective,
        "objective": _json_float(st.objective),
        "best_bound": _json_float(st.best_bound),
        "gap": _json_float(st.gap),
        "solve_time_s": st.solve_time_s,
        "variables": st.variables,
        "binaries": st.binaries,
        "constraints": st.constraints,
        "solves": st.solves,
        "makespan_s": result.makespan,
        "makespan_bound_s": _json_float(result.makespan_bound),
        "own_makespan_s": result.own_makespan,
        "makespan_over_bound": result.makespan / result.makespan_bound
        if result.makespan_bound > 0
        else None,
        "verification": summary,
    }


def plans_frame(result: ScheduleResult) -> pd.DataFrame:
    """How each drone flies: ``topp`` (its flight path), ``corners`` (its polyline, stopping at
    every corner) or ``fixed_speed``; its departure and holds."""
    rows = []
    for drone, plan, t in zip(result.timetable.drone_ids, result.plans, result.timetable.t):
        if plan is None:
            rows.append({"drone": drone, "flight": "fixed_speed", "departure_s": float(t[0]), "holds": 0})
        else:
            kind = "corners" if plan.corners else "topp"
            rows.append(
                {"drone": drone, "flight": kind, "departure_s": plan.departure, "holds": len(plan.holds),
                 "v_plan_m_s": plan.v_max, "a_plan_m_s2": plan.a_max}
            )
    columns = ["drone", "flight", "departure_s", "holds", "v_plan_m_s", "a_plan_m_s2"]
    return pd.DataFrame(rows, columns=columns)


HOLD_COLUMNS = ["drone", "s_m", "kind", "loss_s", "speed_m_s", "hover_s", "cap_m2_s2"]


def holds_frame(result: ScheduleResult) -> pd.DataFrame:
    """Every hold: where [m], a dip or a stop, what it costs [s], its least speed and hover."""
    rows = []
    for drone, plan in zip(result.timetable.drone_ids, result.plans):
        for h in plan.holds if plan is not None else ():
            rows.append(
                [drone, h.s, "stop" if h.cap <= 0 else "dip", h.loss, math.sqrt(h.cap), h.hover, h.cap]
            )
    return pd.DataFrame(rows, columns=HOLD_COLUMNS)


def read_plans(folder: Path, ids: tuple[str, ...], points: tuple[NDArray[np.float64], ...]) -> tuple:
    """The plans of ``plans.csv`` and ``holds.csv``; () without them. A ``corners`` plan flies
    the polyline of its timetable's ``points`` (its corners, one key point each)."""
    if not (folder / "plans.csv").exists():
        return ()
    plans = read_csv(folder / "plans.csv", dtype={"drone": str, "flight": str}).set_index("drone")
    holds = read_csv(folder / "holds.csv", dtype={"drone": str, "kind": str})
    out = []
    for drone in ids:
        if drone not in plans.index:
            raise ArtifactError(f"{folder / 'plans.csv'}: no row for drone {drone}")
        row = plans.loc[drone]
        if row["flight"] == "fixed_speed":
            out.append(None)
            continue
        mine = holds[holds["drone"] == drone]
        held = tuple(
            HeldAt(float(h.s_m), float(h.loss_s), float(h.cap_m2_s2), float(h.hover_s))
            for h in mine.itertuples(index=False)
        )
        out.append(
            FlightPlan(
                float(row["departure_s"]), float(row["v_plan_m_s"]), float(row["a_plan_m_s2"]), held,
                polyline=points[ids.index(drone)] if row["flight"] == "corners" else None,
            )
        )
    return tuple(out)


def read_schedule(folder: Path, ctx: StageContext) -> ScheduleResult:
    ids = ctx.scenario.drone_ids
    df = read_csv(folder / "schedule.csv", dtype={"drone": str})
    s_all, t_all, p_all = [], [], []
    for drone in ids:
        rows = df[df["drone"] == drone].sort_values("k")
        if len(rows) < 2:
            raise ArtifactError(f"{folder / 'schedule.csv'}: no timetable for drone {drone}")
        s_all.append(rows["s"].to_numpy(dtype=float))
        t_all.append(rows["t"].to_numpy(dtype=float))
        p_all.append(rows[["x", "y", "z"]].to_numpy(dtype=float))
    drones = read_csv(folder / "drones.csv", dtype={"drone": str}).set_index("drone")
    boxes = read_csv(folder / "boxes.csv", dtype={"drone_i": str, "drone_j": str, "first": str})
    try:
        info = json.loads((folder / "solver.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder / 'solver.json'}: unreadable artifact ({exc})") from None
    first = np.array(
        [
            1 if f == i else -1 if f == j else 0
            for f, i, j in zip(boxes["first"], boxes["drone_i"], boxes["drone_j"])
        ],
        dtype=np.int8,
    )
    kinds = {f: t for f, t in StrategyRow.__annotations__.items()}
    cast = {"str": str, "int": int, "float": lambda v: float("nan") if v == "" else float(v)}
    comparison = tuple(
        StrategyRow(**{k: cast[kinds[k]](v) for k, v in row.items()})
        for row in read_csv(folder / "strategies.csv", dtype={"strategy": str, "status": str}).to_dict(
            "records"
        )
    )
    stats = SolverStats(
        strategy=info["strategy"],
        solver=info["solver"],
        status=info["status"],
        objective=float(info["objective"]),
        best_bound=float(info["best_bound"]),
        gap=float(info["gap"]),
        solve_time_s=float(info["solve_time_s"]),
        variables=int(info["variables"]),
        binaries=int(info["binaries"]),
        constraints=int(info["constraints"]),
        solves=int(info["solves"]),
    )
    try:
        config = build_config(ScheduleConfig, json.loads((folder / "config.json").read_text()), "schedule")
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder / 'config.json'}: unreadable artifact ({exc})") from None
    return ScheduleResult(
        timetable=Timetable(ids, tuple(s_all), tuple(t_all), tuple(p_all)),
        objective=info["objective_name"],
        box_first=first,
        box_slack=pd.to_numeric(boxes["slack_s"], errors="coerce").to_numpy(dtype=float),
        own_times=drones.loc[list(ids), "own_time_s"].to_numpy(dtype=float),
        bounds=drones.loc[list(ids), "lower_bound_s"].to_numpy(dtype=float),
        earliest=drones.loc[list(ids), "earliest_departure_s"].to_numpy(dtype=float),
        stats=stats,
        verification=read_verification(folder, info["verification"]),
        config=config,
        comparison=comparison,
        routes=drones.loc[list(ids), "route"].to_numpy(dtype=np.int64) if "route" in drones else None,
        plans=read_plans(folder, ids, tuple(p_all)),
    )


