"""The ``conflicts`` stage's artifacts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ...errors import ArtifactError
from ...files import read_csv, write_csv, write_json
from ..base import StageContext
from . import ConflictSet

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


def write_conflicts(conflicts: ConflictSet, folder: Path, ctx: StageContext | None = None) -> None:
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


def read_conflicts(folder: Path, ctx: StageContext) -> ConflictSet:
    ids = ctx.scenario.drone_ids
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


