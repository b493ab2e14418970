"""The ``sensitivity`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..paths import PathSet
from ..safety import SafetyResult
from . import SensitivityConfig, SensitivityResult, analyse_sensitivity
from .artifacts import read_sensitivity, write_sensitivity


def compute(
    scenario, cfg: SensitivityConfig, *, paths: PathSet, configs: dict, safety: SafetyResult, progress=None
) -> SensitivityResult:
    # the buffers and the smoothing allowance the plan keeps, on every variant
    return analyse_sensitivity(scenario, paths, configs, cfg, progress, safety.distances)


def summary(r: SensitivityResult) -> str:
    if r.source == "off":
        return "off (sensitivity.enabled=false)"
    t = r.table
    solved = t["makespan_s"].notna()
    parts = []
    for p in r.parameters:
        rows = t[(t["parameter"] == p) & solved]
        m = rows["makespan_s"]
        span = f"{m.min():.1f}-{m.max():.1f} s" if len(rows) else "no solution"
        parts.append(f"{p}: makespan {span}")
    failed = int((~solved).sum())
    note = f", {failed} without solution" if failed else ""
    return f"{len(t)} variants ({r.source}){note}; " + "; ".join(parts)


STAGE = Stage(
    name="sensitivity",
    config=SensitivityConfig,
    requires=("scenario", "paths", "configs", "safety"),
    compute=compute,
    write=write_sensitivity,
    read=read_sensitivity,
    summary=summary,
    volatile=("timing.csv",),
    unit="variants",
    scenario_blocks=("report", "sensitivity", "study"),
)
