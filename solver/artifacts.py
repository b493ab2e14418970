"""Artifact files: how each stage's typed result is written to and read from its folder.

Floats are written with Python's shortest round-trip representation, so a result read back is
bit-for-bit the result written, and the same result always gives the same bytes.

Writes go to a temporary folder that replaces the stage's folder in two renames
(:class:`AtomicDir`); an interrupted run leaves the last good folder (or its backup, restored by
:func:`recover`) and never a half-written file.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import os
import re
import shutil
import zipfile
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from .config import build_config
from .errors import ArtifactError, ReportError
from .geometry import segment_clearance
from .scenario import Scenario
from .stages.conflicts import ConflictSet
from .stages.fidelity import FidelityConfig, FidelityResult
from .stages.figures import AnimationSet, FigureSet
from .stages.figures.animation import render as render_animation
from .stages.figures.style import Labels, paper_style
from .stages.paths import PathSet
from .stages.report import (
    TEX_HINT,
    ReportDoc,
    Table,
    TableSet,
    build_pdf,
    tex_available,
    to_csv,
    to_latex,
    to_markdown,
)
from .stages.report.docx import build_docx
from .stages.report.review import DOCX_LINK, PLOTLY_JS, plotly_script, without_pdf
from .stages.safety import SafetyResult, SafetyRound
from .stages.schedule import ScheduleConfig, ScheduleResult, SolverStats, StrategyRow, Timetable
from .stages.sensitivity import COLUMNS as SENSITIVITY_COLUMNS
from .stages.sensitivity import SensitivityResult
from .stages.study import StudyResult
from .stages.trajectory import DroneTrajectory, TrajectorySet
from .verify import VIOLATION_COLUMNS, Motion, Verification, pair_min_distance


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """CSV with round-trip floats and ``\\n`` line ends."""
    text = df.to_csv(index=False, lineterminator="\n")
    path.write_text(text, encoding="utf-8")


def read_csv(path: Path, **kwargs: Any) -> pd.DataFrame:
    if not path.exists():
        raise ArtifactError(f"{path}: missing artifact")
    try:
        return pd.read_csv(path, keep_default_na=False, **_ROUND_TRIP, **kwargs)
    except (ValueError, pd.errors.ParserError) as exc:
        raise ArtifactError(f"{path}: unreadable artifact ({exc})") from None


# pandas 3 parses floats exactly by default and deprecates the option that pandas 2 needs.
_ROUND_TRIP = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


def write_json(obj: Any, path: Path) -> None:
    path.write_text(json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n")


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


class AtomicDir:
    """A stage folder written whole or not at all.

    ``with AtomicDir(final) as tmp: ...write into tmp...`` then, on success, the old folder (if
    any) is moved aside, ``tmp`` takes its name, and the old one is deleted. On an exception
    ``tmp`` is removed and the old folder is untouched.
    """

    def __init__(self, final: Path) -> None:
        self.final = final
        self.tmp = final.parent / f".{final.name}.tmp-{os.getpid()}"
        self.old = final.parent / f".{final.name}.old-{os.getpid()}"

    def __enter__(self) -> Path:
        self.final.parent.mkdir(parents=True, exist_ok=True)
        if self.tmp.exists():
            shutil.rmtree(self.tmp)
        self.tmp.mkdir()
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        for f in self.tmp.rglob("*"):
            if f.is_file():
                _fsync(f)
        if self.final.exists():
            os.replace(self.final, self.old)
        os.replace(self.tmp, self.final)
        shutil.rmtree(self.old, ignore_errors=True)


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def recover(out_dir: Path) -> None:
    """Undo what an interrupted commit left: restore a moved-aside folder, drop temporaries."""
    if not out_dir.is_dir():
        return
    for entry in sorted(out_dir.iterdir()):
        name = entry.name
        if name.startswith(".") and ".old-" in name:
            final = out_dir / name[1:].split(".old-")[0]
            if not final.exists():
                os.replace(entry, final)
            else:
                shutil.rmtree(entry, ignore_errors=True)
        elif name.startswith(".") and ".tmp-" in name:
            shutil.rmtree(entry, ignore_errors=True)


# ----------------------------------------------------------------------------------------------
# scenario
# ----------------------------------------------------------------------------------------------


def write_scenario(scenario: Scenario, folder: Path, inputs: dict | None = None) -> None:
    text = yaml.safe_dump(scenario.to_dict(), sort_keys=False, allow_unicode=True, width=100)
    (folder / "scenario.yaml").write_text(text, encoding="utf-8")
    rows = []
    for d in scenario.drones:
        rows.append(
            {
                "drone": d.id,
                "start_x": d.start[0],
                "start_y": d.start[1],
                "start_z": d.start[2],
                "goal_x": d.goal[0],
                "goal_y": d.goal[1],
                "goal_z": d.goal[2],
                "straight_m": float(np.linalg.norm(d.goal - d.start)),
                "v_max": d.v_max,
                "a_max": d.a_max,
                "earliest_departure": d.earliest_departure,
            }
        )
    write_csv(pd.DataFrame(rows), folder / "drones.csv")


def read_scenario_stage(folder: Path, scenario: Scenario) -> Scenario:
    return scenario


# ----------------------------------------------------------------------------------------------
# paths
# ----------------------------------------------------------------------------------------------


def _points_frame(ids: tuple[str, ...], paths: tuple[np.ndarray, ...]) -> pd.DataFrame:
    frames = []
    for drone, pts in zip(ids, paths):
        frames.append(
            pd.DataFrame(
                {"drone": drone, "k": np.arange(len(pts)), "x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2]}
            )
        )
    return pd.concat(frames, ignore_index=True)


def write_paths(paths: PathSet, folder: Path, inputs: dict | None = None) -> None:
    write_csv(_points_frame(paths.drone_ids, paths.waypoints), folder / "waypoints.csv")
    write_csv(_points_frame(paths.drone_ids, paths.grid_paths), folder / "grid_paths.csv")
    if paths.alternatives:
        rows = []
        for i, drone in enumerate(paths.drone_ids):
            for r, w in enumerate(paths.routes(i)):
                rows.append(
                    pd.DataFrame(
                        {"drone": drone, "route": r, "k": np.arange(len(w)), "x": w[:, 0], "y": w[:, 1],
                         "z": w[:, 2]}
                    )
                )
        write_csv(pd.concat(rows, ignore_index=True), folder / "routes.csv")
    if paths.flights:
        write_csv(_flight_frame(paths), folder / "flight.csv")
    flights = [paths.flight(i) for i in range(len(paths.drone_ids))]
    stats = pd.DataFrame(
        {
            "drone": list(paths.drone_ids),
            "raw_length_m": paths.raw_lengths,
            "length_m": paths.lengths,
            "flight_length_m": [f.length for f in flights],
            "arcs": [sum(seg.center is not None for seg in f.segments) for f in flights],
            "stops": [len(f.stops) for f in flights],
            "straight_m": [float(np.linalg.norm(w[-1] - w[0])) for w in paths.waypoints],
            "waypoints": [len(w) for w in paths.waypoints],
            "grid_points": [len(w) for w in paths.grid_paths],
            "expansions": paths.expansions,
            "astar_cost_m": paths.astar_cost,
        }
    )
    write_csv(stats, folder / "stats.csv")
    write_csv(pd.DataFrame({"drone": list(paths.drone_ids), "time_s": paths.time_s}), folder / "timing.csv")


FLIGHT_COLUMNS = [
    "drone", "route", "k", "kind", "x", "y", "z", "length", "dx", "dy", "dz",
    "cx", "cy", "cz", "nx", "ny", "nz",
]


def _flight_frame(paths: PathSet) -> pd.DataFrame:
    """Every line and arc of every flight path (start, length, heading; centre and the normal
    towards it for an arc), then its stops (``length``: their arc length) and its goal."""
    nan3 = [math.nan] * 3
    rows = []
    for i, drone in enumerate(paths.drone_ids):
        for r, f in enumerate(paths.flights[i]):
            k = 0
            for seg in f.segments:
                arc = seg.center is not None
                rows.append(
                    [drone, r, k, "arc" if arc else "line", *seg.start, seg.length, *seg.direction,
                     *(seg.center if arc else nan3), *(seg.normal if arc else nan3)]
                )
                k += 1
            for stop in f.stops:
                rows.append([drone, r, k, "stop", *nan3, stop, *nan3, *nan3, *nan3])
                k += 1
            rows.append([drone, r, k, "goal", *f.goal, 0.0, *nan3, *nan3, *nan3])
    return pd.DataFrame(rows, columns=FLIGHT_COLUMNS)


def _read_flights(path: Path, ids: tuple[str, ...], routes: list[int]) -> tuple:
    """Flight paths per drone and route from ``flight.csv``; () without the file."""
    from .dubins import Segment
    from .flightpath import FlightPath

    if not path.exists():
        return ()
    df = read_csv(path, dtype={"drone": str, "kind": str})
    for col in FLIGHT_COLUMNS[4:]:
        df[col] = pd.to_numeric(df[col], errors="coerce")
    out = []
    for drone, count in zip(ids, routes):
        mine = []
        for r in range(count):
            rows = df[(df["drone"] == drone) & (df["route"] == r)].sort_values("k")
            segs, stops, goal = [], [], None
            for row in rows.itertuples(index=False):
                if row.kind in ("line", "arc"):
                    arc = row.kind == "arc"
                    segs.append(
                        Segment(
                            np.array([row.x, row.y, row.z]),
                            float(row.length),
                            np.array([row.dx, row.dy, row.dz]),
                            np.array([row.cx, row.cy, row.cz]) if arc else None,
                            np.array([row.nx, row.ny, row.nz]) if arc else None,
                        )
                    )
                elif row.kind == "stop":
                    stops.append(float(row.length))
                elif row.kind == "goal":
                    goal = np.array([row.x, row.y, row.z])
            if not segs or goal is None:
                raise ArtifactError(f"{path}: no flight path for drone {drone}, route {r}")
            mine.append(FlightPath(tuple(segs), tuple(stops), goal))
        out.append(tuple(mine))
    return tuple(out)


def _read_points(path: Path, ids: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    df = read_csv(path, dtype={"drone": str})
    out = []
    for drone in ids:
        rows = df[df["drone"] == drone].sort_values("k")
        if len(rows) < 2:
            raise ArtifactError(f"{path}: no path for drone {drone}")
        out.append(rows[["x", "y", "z"]].to_numpy(dtype=float))
    return tuple(out)


def read_paths(folder: Path, scenario: Scenario) -> PathSet:
    ids = scenario.drone_ids
    stats = read_csv(folder / "stats.csv", dtype={"drone": str}).set_index("drone")
    timing = read_csv(folder / "timing.csv", dtype={"drone": str}).set_index("drone")
    missing = [d for d in ids if d not in stats.index or d not in timing.index]
    if missing:
        raise ArtifactError(f"{folder / 'stats.csv'}: no row for drone {missing[0]}")
    alternatives = _read_routes(folder / "routes.csv", ids)
    counts = [1 + (len(alternatives[k]) if alternatives else 0) for k in range(len(ids))]
    return PathSet(
        drone_ids=ids,
        waypoints=_read_points(folder / "waypoints.csv", ids),
        grid_paths=_read_points(folder / "grid_paths.csv", ids),
        expansions=stats.loc[list(ids), "expansions"].to_numpy(dtype=np.int64),
        astar_cost=stats.loc[list(ids), "astar_cost_m"].to_numpy(dtype=float),
        time_s=timing.loc[list(ids), "time_s"].to_numpy(dtype=float),
        alternatives=alternatives,
        flights=_read_flights(folder / "flight.csv", ids, counts),
    )


def _read_routes(path: Path, ids: tuple[str, ...]) -> tuple[tuple[np.ndarray, ...], ...]:
    """Alternative routes (route >= 1) per drone from ``routes.csv``; () without the file."""
    if not path.exists():
        return ()
    df = read_csv(path, dtype={"drone": str})
    out = []
    for drone in ids:
        mine = df[(df["drone"] == drone) & (df["route"] >= 1)]
        out.append(
            tuple(
                g.sort_values("k")[["x", "y", "z"]].to_numpy(dtype=float)
                for _, g in sorted(mine.groupby("route"), key=lambda item: item[0])
            )
        )
    return tuple(out)


# ----------------------------------------------------------------------------------------------
# conflicts
# ----------------------------------------------------------------------------------------------

CONFLICT_COLUMNS = [
    "drone_i",
    "drone_j",
    "box",
    "a1",
    "a2",
    "b1",
    "b2",
    "min_distance",
    "x",
    "y",
    "z",
    "reason",
    "route_i",
    "route_j",
    "group",
]


def write_conflicts(conflicts: ConflictSet, folder: Path, inputs: dict | None = None) -> None:
    ids = conflicts.drone_ids
    df = pd.DataFrame(
        {
            "drone_i": [ids[i] for i in conflicts.pairs[:, 0]],
            "drone_j": [ids[j] for j in conflicts.pairs[:, 1]],
            "box": np.arange(len(conflicts)),
            "a1": conflicts.a[:, 0],
            "a2": conflicts.a[:, 1],
            "b1": conflicts.b[:, 0],
            "b2": conflicts.b[:, 1],
            "min_distance": conflicts.min_distance,
            "x": conflicts.location[:, 0],
            "y": conflicts.location[:, 1],
            "z": conflicts.location[:, 2],
            "reason": list(conflicts.reason),
            "route_i": conflicts.routes[:, 0],
            "route_j": conflicts.routes[:, 1],
            "group": conflicts.group,
        },
        columns=CONFLICT_COLUMNS,
    )
    write_csv(df, folder / "conflicts.csv")
    rows = []
    for i, j in sorted({(int(i), int(j)) for i, j in conflicts.pairs}):
        sel = (conflicts.pairs[:, 0] == i) & (conflicts.pairs[:, 1] == j)
        rows.append(
            {
                "drone_i": ids[i],
                "drone_j": ids[j],
                "boxes": int(sel.sum()),
                "min_distance": float(conflicts.min_distance[sel].min()),
            }
        )
    summary = pd.DataFrame(rows, columns=["drone_i", "drone_j", "boxes", "min_distance"])
    write_csv(summary, folder / "summary.csv")
    write_json(
        {
            "boxes": len(conflicts),
            "conflicting_pairs": len(rows),
            "pairs_checked": conflicts.pairs_checked,
            "segment_pairs_checked": conflicts.segment_pairs_checked,
            "distance_m": conflicts.distance,
            "merged": conflicts.merged,
            "cover": conflicts.cover,
            "strip_m": conflicts.strip,
        },
        folder / "counts.json",
    )


def read_conflicts(folder: Path, scenario: Scenario) -> ConflictSet:
    ids = scenario.drone_ids
    index = {d: k for k, d in enumerate(ids)}
    df = read_csv(folder / "conflicts.csv", dtype={"drone_i": str, "drone_j": str, "reason": str})
    try:
        counts = json.loads((folder / "counts.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder / 'counts.json'}: unreadable artifact ({exc})") from None
    unknown = set(df["drone_i"]).union(df["drone_j"]) - set(ids)
    if unknown:
        raise ArtifactError(f"{folder / 'conflicts.csv'}: unknown drone {sorted(unknown)[0]}")
    m = len(df)
    return ConflictSet(
        drone_ids=ids,
        pairs=np.array(
            [[index[a], index[b]] for a, b in zip(df["drone_i"], df["drone_j"])], dtype=np.int64
        ).reshape(m, 2),
        a=df[["a1", "a2"]].to_numpy(dtype=float).reshape(m, 2),
        b=df[["b1", "b2"]].to_numpy(dtype=float).reshape(m, 2),
        min_distance=df["min_distance"].to_numpy(dtype=float).reshape(m),
        location=df[["x", "y", "z"]].to_numpy(dtype=float).reshape(m, 3),
        reason=tuple(df["reason"]),
        pairs_checked=int(counts["pairs_checked"]),
        segment_pairs_checked=int(counts["segment_pairs_checked"]),
        routes=df[["route_i", "route_j"]].to_numpy(dtype=np.int64).reshape(m, 2) if "route_i" in df else None,
        group=df["group"].to_numpy(dtype=np.int64).reshape(m) if "group" in df else None,
        distance=None if counts.get("distance_m") is None else float(counts["distance_m"]),
        merged=bool(counts.get("merged", True)),
        cover=str(counts.get("cover", "box")),
        strip=float(counts.get("strip_m", 0.0)),
    )


# ----------------------------------------------------------------------------------------------
# schedule
# ----------------------------------------------------------------------------------------------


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
    )


def write_schedule(result: ScheduleResult, folder: Path, inputs: dict) -> None:
    """Writes the timetable, per-drone times, the boxes with their order, the solver record,
    the verification and the strategy comparison; ``inputs["conflicts"]`` gives the boxes."""
    conflicts: ConflictSet = inputs["conflicts"]
    tt = result.timetable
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
    write_csv(pd.concat(frames, ignore_index=True), folder / "schedule.csv")
    dep, arr = tt.departures, tt.arrivals
    write_csv(
        pd.DataFrame(
            {
                "drone": list(tt.drone_ids),
                "route": result.routes,
                "length_m": [s[-1] for s in tt.s],
                "earliest_departure_s": result.earliest,
                "departure_s": dep,
                "arrival_s": arr,
                "flight_time_s": arr - dep,
                "lower_bound_s": result.lower_bounds,
                "delay_s": arr - (result.earliest + result.lower_bounds),
                "waiting_s": (arr - dep) - result.lower_bounds,
            }
        ),
        folder / "drones.csv",
    )
    ids = conflicts.drone_ids
    write_csv(
        pd.DataFrame(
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
        ),
        folder / "boxes.csv",
    )
    summary = write_verification(result.verification, folder)
    st = result.stats
    write_json(
        {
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
            "makespan_bound_s": result.makespan_bound,
            "makespan_over_bound": result.makespan / result.makespan_bound
            if result.makespan_bound > 0
            else None,
            "verification": summary,
        },
        folder / "solver.json",
    )
    rows = [r.__dict__ for r in result.comparison]
    write_csv(pd.DataFrame(rows, columns=list(StrategyRow.__dataclass_fields__)), folder / "strategies.csv")
    if result.plans:
        write_csv(_plans_frame(result), folder / "plans.csv")
        write_csv(_holds_frame(result), folder / "holds.csv")


def _plans_frame(result: ScheduleResult) -> pd.DataFrame:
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


def _holds_frame(result: ScheduleResult) -> pd.DataFrame:
    """Every hold: where [m], a dip or a stop, what it costs [s], its least speed and hover."""
    rows = []
    for drone, plan in zip(result.timetable.drone_ids, result.plans):
        for h in plan.holds if plan is not None else ():
            rows.append(
                [drone, h.s, "stop" if h.cap <= 0 else "dip", h.loss, math.sqrt(h.cap), h.hover, h.cap]
            )
    return pd.DataFrame(rows, columns=HOLD_COLUMNS)


def _read_plans(folder: Path, ids: tuple[str, ...]) -> tuple:
    """The plans of ``plans.csv`` and ``holds.csv``; () without them."""
    from .stages.holds import FlightPlan, HeldAt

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
                corners=row["flight"] == "corners",
            )
        )
    return tuple(out)


def read_schedule(folder: Path, scenario: Scenario) -> ScheduleResult:
    ids = scenario.drone_ids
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
        lower_bounds=drones.loc[list(ids), "lower_bound_s"].to_numpy(dtype=float),
        earliest=drones.loc[list(ids), "earliest_departure_s"].to_numpy(dtype=float),
        stats=stats,
        verification=read_verification(folder, info["verification"]),
        config=config,
        comparison=comparison,
        routes=drones.loc[list(ids), "route"].to_numpy(dtype=np.int64) if "route" in drones else None,
        plans=_read_plans(folder, ids),
    )


# ----------------------------------------------------------------------------------------------
# trajectory
# ----------------------------------------------------------------------------------------------

SAMPLE_COLUMNS = ["drone", "t", "x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az"]


def write_trajectory(result: TrajectorySet, folder: Path, inputs: dict) -> None:
    """``samples.csv`` (the contract), ``polynomials.json``, ``stats.csv``, ``verification.csv``,
    ``summary.json``, ``timing.csv``, and the timetable the curves pass through;
    ``inputs["scenario"]`` gives the limits and obstacles."""
    scenario: Scenario = inputs["scenario"]
    samples = [result.samples(i) for i in range(len(result.drones))]
    frames = []
    for tr, (t, p, v, a) in zip(result.drones, samples):
        frame = pd.DataFrame(np.column_stack([t, p, v, a]), columns=SAMPLE_COLUMNS[1:])
        frame.insert(0, "drone", tr.drone)
        frames.append(frame)
    write_csv(pd.concat(frames, ignore_index=True), folder / "samples.csv")
    write_json(
        {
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
        },
        folder / "polynomials.json",
    )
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
    write_json(
        {
            "stretch": result.stretch,
            "buffer_s": result.buffer,
            "repair_rounds": result.repair_rounds,
            "qp_iteration_limits": sum(tr.iteration_limits for tr in result.drones),
            "sample_dt_s": result.sample_dt,
            "widened_pairs": [{"drone_i": a, "drone_j": b, "extra_m": e} for a, b, e in result.widened],
            "routes": [int(r) for r in result.schedule.routes],
            # the least flight times of the timetable handed on (a fixed-speed drone's: its flown curve)
            "lower_bounds_s": [float(b) for b in result.schedule.lower_bounds],
            "verification": summary,
        },
        folder / "summary.json",
    )
    if result.schedule.plans:  # a repair may have re-solved the schedule: the plans flown
        write_csv(_plans_frame(result.schedule), folder / "plans.csv")
        write_csv(_holds_frame(result.schedule), folder / "holds.csv")
    tt = result.schedule.timetable
    write_csv(
        pd.concat(
            [
                pd.DataFrame(
                    {
                        "drone": d, "k": np.arange(len(s)), "s": s, "t": t * result.stretch,
                        "x": p[:, 0], "y": p[:, 1], "z": p[:, 2],
                    }
                )
                for d, s, t, p in zip(tt.drone_ids, tt.s, tt.t, tt.points)
            ],
            ignore_index=True,
        ),
        folder / "timetable.csv",
    )


def trajectory_stats(
    result: TrajectorySet, scenario: Scenario, samples: list | None = None, distances: bool = True
) -> pd.DataFrame:
    """Per drone: times, pieces, largest speed and acceleration ratios, snap cost, method, and
    (with ``distances``) least clearance and separation, exact per sampled chord, and repair
    rounds. The separation is O(n^2) in the drones: leave it out where it is not shown."""
    if samples is None:
        samples = [result.samples(i) for i in range(len(result.drones))]
    rows = []
    for tr, d, (_, _, v, a) in zip(result.drones, scenario.drones, samples):
        rows.append(
            {
                "drone": tr.drone,
                "departure_s": tr.breaks[0],
                "arrival_s": tr.breaks[-1],
                "pieces": len(tr.breaks) - 1,
                "max_speed_ratio": float(np.linalg.norm(v, axis=1).max() / d.v_max),
                "max_accel_ratio": float(np.linalg.norm(a, axis=1).max() / d.a_max),
                "snap_cost": tr.cost,
                "method": tr.method,
                "qp_iteration_limits": tr.iteration_limits,
            }
        )
    stats = pd.DataFrame(rows)
    if distances:
        stats["least_clearance_m"] = _per_drone_clearance(scenario, samples)
        stats["least_separation_m"] = _per_drone_separation(result, samples)
    stats["repair_rounds"] = result.repair_rounds
    return stats


def _per_drone_clearance(scenario: Scenario, samples: list) -> list[float]:
    """Least obstacle clearance of each drone's sampled trajectory (exact per chord) [m]."""
    if not scenario.obstacles:
        return [float("inf")] * len(samples)
    out = []
    for _, p, _, _ in samples:
        c, _ = segment_clearance(scenario.obstacles, p[:-1], p[1:])
        out.append(float(c.min()))
    return out


def _per_drone_separation(result: TrajectorySet, samples: list) -> list[float]:
    """Least distance of each drone to any other while both are airborne [m]."""
    motions = [Motion(tr.drone, t, p) for tr, (t, p, _, _) in zip(result.drones, samples)]
    out = [float("inf")] * len(motions)
    for i in range(len(motions)):
        for j in range(i + 1, len(motions)):
            d, _, _ = pair_min_distance(motions[i], motions[j])
            out[i] = min(out[i], d)
            out[j] = min(out[j], d)
    return out


def read_trajectory(folder: Path, scenario: Scenario) -> TrajectorySet:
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
    sched = read_schedule(folder.parent / "schedule", scenario)
    # The trajectory stage may have re-solved the schedule (a larger buffer, wider boxes for some
    # pairs): its own timetable.csv holds the key points the curves pass and their times
    # (stretched).
    stretch = float(summary["stretch"])
    table = read_csv(folder / "timetable.csv", dtype={"drone": str})
    ss, times, points = [], [], []
    for drone in scenario.drone_ids:
        rows = table[table["drone"] == drone].sort_values("k")
        if len(rows) < 2:
            raise ArtifactError(f"{folder / 'timetable.csv'}: no key points for drone {drone}")
        ss.append(rows["s"].to_numpy(dtype=float))
        times.append(rows["t"].to_numpy(dtype=float) / stretch)
        points.append(rows[["x", "y", "z"]].to_numpy(dtype=float).reshape(-1, 3))
    routes = sched.routes
    if "routes" in summary:  # a repair may have re-solved the schedule onto other routes
        routes = np.array(summary["routes"], dtype=np.int64)
    bounds = sched.lower_bounds
    if "lower_bounds_s" in summary:
        bounds = np.array(summary["lower_bounds_s"], dtype=float)
    sched = replace(
        sched,
        timetable=Timetable(scenario.drone_ids, tuple(ss), tuple(times), tuple(points)),
        config=replace(sched.config, buffer=float(summary["buffer_s"])),
        routes=routes,
        plans=_read_plans(folder, scenario.drone_ids) or sched.plans,
        lower_bounds=bounds,
    )
    return TrajectorySet(
        drones=tuple(drones),
        stretch=float(summary["stretch"]),
        buffer=float(summary["buffer_s"]),
        repair_rounds=int(summary["repair_rounds"]),
        verification=read_verification(folder, summary["verification"]),
        schedule=sched,
        sample_dt=float(summary["sample_dt_s"]),
        widened=tuple(
            (w["drone_i"], w["drone_j"], float(w["extra_m"])) for w in summary.get("widened_pairs", [])
        ),
    )


# ----------------------------------------------------------------------------------------------
# safety
# ----------------------------------------------------------------------------------------------


def write_safety(result: SafetyResult, folder: Path, inputs: dict | None = None) -> None:
    """``summary.json`` (the buffers, the mode, the target) and ``rounds.csv`` (one row per
    round of the loop: its buffers, runs, breaches, probability with its 95 % interval and the
    makespan of its plan)."""
    write_json(
        _finite_or_none(
            {
                "mode": result.mode,
                "clearance_buffer_m": result.clearance_buffer,
                "separation_buffer_m": result.separation_buffer,
                "target_violation": result.target,
                "met": result.met,
                "runs_for_claim": result.runs_for_claim,
                "note": result.note,
            }
        ),
        folder / "summary.json",
    )
    columns = [f.name for f in dataclasses.fields(SafetyRound)]
    rows = [dataclasses.asdict(r) for r in result.rounds]
    write_csv(pd.DataFrame(rows, columns=columns), folder / "rounds.csv")
    d = np.asarray(result.deficits, dtype=float).reshape(-1, 4)
    write_csv(
        pd.DataFrame(
            {
                "round": d[:, 0].astype(np.int64),
                "run": d[:, 1].astype(np.int64),
                "clearance_deficit_m": d[:, 2],
                "separation_deficit_m": d[:, 3],
            }
        ),
        folder / "deficits.csv",
    )


def read_safety(folder: Path, scenario: Scenario) -> SafetyResult:
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable safety artifact ({exc})") from None
    table = read_csv(folder / "rounds.csv")
    rounds = tuple(
        SafetyRound(
            **{
                f.name: (int(row[f.name]) if f.type in ("int", int) else float(row[f.name]))
                for f in dataclasses.fields(SafetyRound)
            }
        )
        for _, row in table.iterrows()
    )
    d = read_csv(folder / "deficits.csv")
    deficits = np.column_stack(
        [d[c].to_numpy(dtype=float) for c in ("round", "run", "clearance_deficit_m", "separation_deficit_m")]
    ) if len(d) else np.zeros((0, 4))
    return SafetyResult(
        summary["mode"],
        float(summary["clearance_buffer_m"]),
        float(summary["separation_buffer_m"]),
        float(summary["target_violation"]),
        rounds,
        summary.get("note", ""),
        deficits,
    )


# ----------------------------------------------------------------------------------------------
# fidelity
# ----------------------------------------------------------------------------------------------


def _finite_or_none(obj: Any) -> Any:
    """JSON has no NaN or infinity: they become null."""
    if isinstance(obj, dict):
        return {k: _finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite_or_none(v) for v in obj]
    if isinstance(obj, (float, np.floating)) and not math.isfinite(float(obj)):
        return None
    return obj


def write_npz(arrays: dict[str, np.ndarray], path: Path) -> None:
    """``.npz`` that is the same bytes for the same arrays (``numpy.savez`` stamps the time)."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, buf.getvalue())


def read_npz(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ArtifactError(f"{path}: unreadable artifact ({exc})") from None


def write_fidelity(result: FidelityResult, folder: Path, inputs: dict | None = None) -> None:
    """``metrics.json`` (its ``mpc_*_ms_*`` keys are wall times), ``per_drone.csv``,
    ``per_run.csv``, ``histories.npz`` and ``timing.npz`` (every MPC solve time)."""
    write_json(_finite_or_none(result.metrics), folder / "metrics.json")
    write_csv(result.per_drone, folder / "per_drone.csv")
    write_csv(result.per_run, folder / "per_run.csv")
    write_npz(result.histories, folder / "histories.npz")
    write_npz({"mpc_solve_ms": result.solve_ms}, folder / "timing.npz")


def read_fidelity(folder: Path, scenario: Scenario) -> FidelityResult:
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
        config = build_config(FidelityConfig, json.loads((folder / "config.json").read_text()), "fidelity")
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable fidelity artifact ({exc})") from None
    metrics = {k: (math.nan if v is None else v) for k, v in metrics.items()}
    per_drone = read_csv(folder / "per_drone.csv", dtype={"drone": str})
    per_run = read_csv(folder / "per_run.csv", dtype={"seed": str, "min_separation_pair": str,
                                                       "min_clearance_drone": str})
    if not (folder / "timing.npz").is_file():
        raise ArtifactError(
            f"{folder / 'timing.npz'}: missing artifact (made by an older version: rerun the stage)"
        )
    solve_ms = read_npz(folder / "timing.npz").get("mpc_solve_ms")
    histories = read_npz(folder / "histories.npz")
    needed = ("t", "reference_p", "tracking_err", "estimation_err", "nees", "nees_avg", "truth_p")
    missing = [k for k in needed if k not in histories]
    if missing or solve_ms is None:
        raise ArtifactError(
            f"{folder}: fidelity artifacts without {', '.join(missing) or 'mpc_solve_ms'} "
            f"(made by an older version: rerun the stage)"
        )
    return FidelityResult(metrics, per_drone, per_run, histories, config, solve_ms)


# ----------------------------------------------------------------------------------------------
# figures and animations
# ----------------------------------------------------------------------------------------------


def write_study(result: StudyResult, folder: Path, inputs: dict | None = None) -> None:
    """``answers.csv``, ``sweeps.csv``, ``thresholds.csv``, ``plans.npz``, ``info.json`` and
    ``timing.json`` (volatile)."""
    write_csv(result.answers, folder / "answers.csv")
    write_csv(result.sweeps, folder / "sweeps.csv")
    write_csv(result.thresholds, folder / "thresholds.csv")
    arrays = {f"{label}__{k}": p for label, plan in result.plans.items() for k, p in enumerate(plan)}
    write_npz(arrays, folder / "plans.npz")
    write_json({"labels": result.labels, "plans": list(result.plans)}, folder / "info.json")
    write_json({"solve_s": result.solve_s}, folder / "timing.json")


def read_study(folder: Path, scenario: Scenario) -> StudyResult:
    def frame(name: str) -> pd.DataFrame:
        path = folder / name
        if path.exists() and not path.read_text(encoding="utf-8").strip():
            return pd.DataFrame()  # no study: the frame had no columns
        return read_csv(path, na_values=[""])

    try:
        info = json.loads((folder / "info.json").read_text())
        arrays = read_npz(folder / "plans.npz")
        plans = {
            label: tuple(arrays[f"{label}__{k}"] for k in range(len(scenario.drones)))
            for label in info["plans"]
        }
        answers, sweeps, thresholds = frame("answers.csv"), frame("sweeps.csv"), frame("thresholds.csv")
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable study artifact ({exc})") from None
    text = {
        "label", "sweep", "objective", "status", "answer", "message", "giving_way", "first_drone", "sides",
        "parameter", "before", "after", "p1", "p2",
    }
    for df in (answers, sweeps, thresholds):
        for col in df.columns:
            if col in text or col.startswith("side_"):  # labels such as "3" stay text
                df[col] = df[col].astype(object).where(df[col].notna(), "").astype(str)
    return StudyResult(answers, plans, sweeps, thresholds, dict(info["labels"]))


def write_figures(result: FigureSet, folder: Path, inputs: dict | None = None) -> None:
    """``<name>.pdf`` and ``<name>.png`` per figure, and ``index.json`` (names, files, captions)."""
    index = []
    with paper_style(Labels(result.lang)):
        for name in result.names:
            fig = result.figures[name]
            files = []
            for fmt in result.formats:
                path = folder / f"{name}.{fmt}"
                meta = {"CreationDate": None} if fmt == "pdf" else {}
                fig.savefig(path, format=fmt, dpi=result.dpi, metadata=meta)
                files.append(path.name)
            index.append({"name": name, "files": files, "caption": result.captions[name]})
    write_json({"lang": result.lang, "figures": index}, folder / "index.json")


def read_figures(folder: Path, scenario: Scenario) -> FigureSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        names = tuple(item["name"] for item in data["figures"])
        captions = {item["name"]: item["caption"] for item in data["figures"]}
        formats = tuple(Path(f).suffix[1:] for f in data["figures"][0]["files"]) if names else ()
    except (OSError, ValueError, KeyError, IndexError) as exc:
        raise ArtifactError(f"{folder / 'index.json'}: unreadable artifact ({exc})") from None
    return FigureSet(names, captions, data["lang"], formats=formats)


def write_animations(result: AnimationSet, folder: Path, inputs: dict) -> None:
    """``flight.mp4`` and ``flight.gif``, and ``index.json``."""
    scenario: Scenario = inputs["scenario"]
    labels = Labels(result.lang)
    with paper_style(labels):
        frames = render_animation(
            scenario, result.animation, labels, folder / "flight.mp4", folder / "flight.gif", result.gif_width
        )
    index = {"lang": result.lang, "frames": frames, "files": ["flight.mp4", "flight.gif"]}
    write_json(index, folder / "index.json")


def read_animations(folder: Path, scenario: Scenario) -> AnimationSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        return AnimationSet(None, int(data["frames"]), str(data["lang"]), 0)
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder / 'index.json'}: unreadable artifact ({exc})") from None


# ----------------------------------------------------------------------------------------------
# sensitivity, tables, report
# ----------------------------------------------------------------------------------------------


def write_sensitivity(result: SensitivityResult, folder: Path, inputs: dict | None = None) -> None:
    """``sensitivity.csv`` (one row per variant), ``info.json`` and ``timing.csv`` (volatile)."""
    write_csv(result.table, folder / "sensitivity.csv")
    write_json({"parameters": list(result.parameters), "source": result.source}, folder / "info.json")
    timing = result.table[["parameter", "value"]].copy()
    timing["wall_time_s"] = list(result.solve_s) if len(result.solve_s) == len(timing) else np.nan
    write_csv(timing, folder / "timing.csv")


def read_sensitivity(folder: Path, scenario: Scenario) -> SensitivityResult:
    try:
        info = json.loads((folder / "info.json").read_text())
        table = read_csv(
            folder / "sensitivity.csv",
            dtype={"parameter": str, "value": str, "status": str, "message": str},
            na_values={c: [""] for c in SENSITIVITY_COLUMNS[3:-1]},
        )
        table["message"] = table["message"].fillna("")
        return SensitivityResult(table, tuple(info["parameters"]), str(info["source"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable sensitivity artifact ({exc})") from None


def write_tables(result: TableSet, folder: Path, inputs: dict | None = None) -> None:
    """``<name>.csv``, ``<name>.tex`` (booktabs) and ``<name>.md`` per table, and ``index.json``
    (titles, alignment, row keys)."""
    index = []
    for t in result.tables:
        (folder / f"{t.name}.csv").write_text(to_csv(t), encoding="utf-8")
        (folder / f"{t.name}.tex").write_text(to_latex(t), encoding="utf-8")
        (folder / f"{t.name}.md").write_text(to_markdown(t), encoding="utf-8")
        index.append({"name": t.name, "title": t.title, "align": t.align, "volatile": t.volatile,
                      "keys": list(t.keys)})
    write_json({"lang": result.lang, "codes": result.codes, "tables": index}, folder / "index.json")


def read_tables(folder: Path, scenario: Scenario) -> TableSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        tables = []
        for item in data["tables"]:
            frame = pd.read_csv(folder / f"{item['name']}.csv", dtype=str, keep_default_na=False)
            tables.append(
                Table(
                    name=item["name"],
                    title=item["title"],
                    header=tuple(frame.columns),
                    rows=tuple(tuple(r) for r in frame.itertuples(index=False, name=None)),
                    align=item["align"],
                    volatile=bool(item["volatile"]),
                    keys=tuple(item["keys"]),
                )
            )
        return TableSet(tuple(tables), str(data["lang"]), dict(data["codes"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable tables artifact ({exc})") from None


def write_report(result: ReportDoc, folder: Path, inputs: dict) -> str | None:
    """``report.md``, ``report.tex``, ``figures/`` (PNG and PDF of every figure, and the GIF),
    ``report.docx`` (unless ``report.docx=false``) and, with TeX, ``report.pdf``. Returns a line
    for the user (whether the PDF was built, the review page's size)."""
    out_dir: Path = inputs["run"].out_dir
    figs = folder / "figures"
    figs.mkdir()
    for name in result.figures:
        for ext in ("png", "pdf"):
            src = out_dir / "figures" / f"{name}.{ext}"
            if src.is_file():
                shutil.copyfile(src, figs / src.name)
    for stem in result.sweep_figures:
        for ext in ("png", "pdf"):
            src = Path(f"{stem}.{ext}")
            if src.is_file():
                shutil.copyfile(src, figs / f"sweep_{src.name}")
    if result.animation and (out_dir / "animations" / "flight.gif").is_file():
        shutil.copyfile(out_dir / "animations" / "flight.gif", figs / "flight.gif")
    (folder / "report.md").write_text(result.markdown, encoding="utf-8")
    (folder / "report.tex").write_text(result.latex, encoding="utf-8")
    line, built = _write_pdf(result, folder)
    if result.docx:
        docx = build_docx(folder, result.lang)
        line = (f"{line}; " if line else "") + f"report.docx ({docx.stat().st_size // 1024} kB)"
    if result.review:
        shutil.copyfile(plotly_script(), folder / PLOTLY_JS)
        page = result.review if built else without_pdf(result.review, result.lang)
        page = page if result.docx else page.replace(DOCX_LINK, "", 1)
        (out_dir / "index.html").write_text(page, encoding="utf-8")
        size = sum(f.stat().st_size for f in _page_files(out_dir, folder, page)) // 1024
        line = (f"{line}; " if line else "") + f"review page index.html ({size} kB with what it shows)"
    return line


def _page_files(out_dir: Path, folder: Path, page: str) -> list[Path]:
    """The files the review page links or loads that exist, the page included (``report/...``
    in this stage's own folder, which the runner moves into place after the write)."""
    refs = sorted(set(re.findall(r'(?:src|href)="([^"#:]+)"', page)))
    files = [out_dir / "index.html"]
    for r in refs:
        f = folder / r[len("report/"):] if r.startswith("report/") else out_dir / r
        if f.is_file():
            files.append(f)
    return files


def _write_pdf(result: ReportDoc, folder: Path) -> tuple[str | None, bool]:
    """Build ``report.pdf`` as the setting says: a line for the user and whether it was built."""
    if result.pdf == "off":
        return None, False
    if not tex_available():
        if result.pdf == "on":
            raise ReportError(TEX_HINT.replace("report.pdf not built", "report.pdf=on"))
        return TEX_HINT, False
    try:
        pdf = build_pdf(folder)
    except ReportError as exc:
        if result.pdf == "on":
            raise
        return f"report.pdf not built: {exc} (report.log in the report folder has the details)", False
    return f"report.pdf built ({pdf.stat().st_size // 1024} kB)", True


def read_report(folder: Path, scenario: Scenario) -> ReportDoc:
    try:
        md = (folder / "report.md").read_text(encoding="utf-8")
        tex = (folder / "report.tex").read_text(encoding="utf-8")
        cfg = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable report artifact ({exc})") from None
    names = tuple(sorted(p.stem for p in (folder / "figures").glob("*.png")))
    gif = (folder / "figures" / "flight.gif").is_file()
    page = folder.parent / "index.html"
    review = page.read_text(encoding="utf-8") if page.is_file() else ""
    return ReportDoc(
        md, tex, cfg.get("lang", "en"), names, gif, cfg.get("pdf", "auto"), (), review, cfg.get("docx", True)
    )


# ----------------------------------------------------------------------------------------------
# sweeps
# ----------------------------------------------------------------------------------------------


def write_sweep(
    frame: pd.DataFrame, params: list[str], out: Path, until: str, lang: str = "en", scenario_digest: str = ""
) -> None:
    """``results.csv``, ``index.json`` (parameters, last stage, the figures) and the plots
    ``metrics.pdf|png`` and ``heatmap.pdf|png`` (two parameters), beside ``variants/`` and
    ``cache/``; written through temporary files, so an interrupted write keeps the last ones.
    ``scenario_digest`` is the base problem's (the report shows only a sweep of its own problem)."""
    from .stages.figures.style import Labels, paper_style
    from .stages.figures.sweep_plot import plot_sweep

    out.mkdir(parents=True, exist_ok=True)
    figs = plot_sweep(frame, params, lang)
    names = []
    with paper_style(Labels(lang)):
        for name, fig in figs.items():
            for fmt in ("pdf", "png"):
                tmp = out / f".{name}.{fmt}.tmp"
                fig.savefig(tmp, format=fmt, dpi=200, metadata={"CreationDate": None} if fmt == "pdf" else {})
                os.replace(tmp, out / f"{name}.{fmt}")
            names.append(name)
    tmp = out / ".results.csv.tmp"
    write_csv(frame, tmp)
    os.replace(tmp, out / "results.csv")
    index = {"parameters": params, "until": until, "figures": names, "scenario": scenario_digest}
    write_json(index, out / "index.json")


def read_sweep(folder: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The results and index of a sweep folder.

    Raises
    ------
    ArtifactError
        When the folder holds no readable sweep.
    """
    try:
        index = json.loads((folder / "index.json").read_text())
        frame = read_csv(folder / "results.csv", dtype={"status": str, "message": str})
    except (OSError, ValueError, ArtifactError) as exc:
        raise ArtifactError(f"{folder}: not a readable sweep ({exc})") from None
    from .sweep_columns import METRICS, TIMING

    for c in METRICS + TIMING:
        if c in frame and c not in ("status", "message"):
            frame[c] = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce")
    frame["message"] = frame["message"].fillna("")
    return frame, index
