"""The ``conflicts`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..paths import PathSet
from ..safety import SafetyResult
from . import ConflictsConfig, ConflictSet, find_conflicts
from .artifacts import read_conflicts, write_conflicts


def compute(
    scenario, cfg: ConflictsConfig, *, paths: PathSet, safety: SafetyResult, progress=None
) -> ConflictSet:
    return find_conflicts(safety.timing(scenario), paths, cfg)


def summary(c: ConflictSet) -> str:
    pairs = len({(int(i), int(j)) for i, j in c.pairs})
    closest = f", closest {c.min_distance.min():.1f} m" if len(c) else ""
    return (
        f"{len(c)} boxes in {pairs} pairs{closest} ({c.pairs_checked} pairs and "
        f"{c.segment_pairs_checked} segment pairs measured)"
    )


STAGE = Stage(
    name="conflicts",
    config=ConflictsConfig,
    requires=("paths", "safety"),
    compute=compute,
    write=write_conflicts,
    read=read_conflicts,
    summary=summary,
)
