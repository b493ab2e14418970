"""The ``paths`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..safety import SafetyResult
from . import PathsConfig, PathSet, plan_paths
from .artifacts import read_paths, write_paths


def compute(scenario, cfg: PathsConfig, *, safety: SafetyResult, progress=None) -> PathSet:
    return plan_paths(safety.timing(scenario), cfg, progress)


def summary(p: PathSet) -> str:
    lengths = p.lengths
    raw = p.raw_lengths
    return (
        f"{len(p.drone_ids)} paths, {lengths.sum():.0f} m in all (grid {raw.sum():.0f} m), "
        f"{int(sum(len(w) for w in p.waypoints))} waypoints, {int(p.expansions.sum())} expansions"
    )


STAGE = Stage(
    name="paths",
    config=PathsConfig,
    requires=("scenario", "safety"),
    compute=compute,
    write=write_paths,
    read=read_paths,
    summary=summary,
    volatile=("timing.csv",),
)
