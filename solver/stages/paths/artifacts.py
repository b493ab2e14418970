"""The ``paths`` stage's artifacts."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ...errors import ArtifactError
from ...files import read_csv, write_csv
from ...linalg import vec_norm
from ..base import StageContext
from . import PathSet


def _points_frame(ids: tuple[str, ...], paths: tuple[np.ndarray, ...]) -> pd.DataFrame:
    frames = []
    for drone, pts in zip(ids, paths):
        frames.append(
            pd.DataFrame(
                {"drone": drone, "k": np.arange(len(pts)), "x": pts[:, 0], "y": pts[:, 1], "z": pts[:, 2]}
            )
        )
    return pd.concat(frames, ignore_index=True)


def write_paths(paths: PathSet, folder: Path, ctx: StageContext | None = None) -> None:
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
            "straight_m": [vec_norm(w[-1] - w[0]) for w in paths.waypoints],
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
    from ...motion.dubins import Segment
    from ...motion.flightpath import FlightPath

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


def read_paths(folder: Path, ctx: StageContext) -> PathSet:
    ids = ctx.scenario.drone_ids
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


