"""The ``study`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..safety import SafetyResult
from ..schedule import SOLVED
from . import StudyConfig, StudyResult, run_study
from .artifacts import read_study, write_study


def compute(scenario, cfg: StudyConfig, *, configs: dict, safety: SafetyResult, progress=None) -> StudyResult:
    # the buffers and the smoothing allowance the plan keeps, for every problem of the study
    return run_study(scenario, configs, cfg, progress, safety.distances)


def summary(r: StudyResult) -> str:
    if r.empty:
        return "no study block (or study.enabled=false)"
    parts = []
    for row in r.answers.to_dict("records"):
        if row.get("status") in SOLVED:
            parts.append(
                f"{row['label']}: first {row['first_arrival_s']:.2f} s, last {row['last_arrival_s']:.2f} s, "
                f"{row['giving_way']} gives way"
            )
        else:
            parts.append(f"{row['label']}: no solution ({row.get('status')})")
    sweeps = r.sweeps["sweep"].nunique() if len(r.sweeps) else 0
    return f"{'; '.join(parts)}; {sweeps} sweeps, {len(r.sweeps)} rows, {len(r.thresholds)} thresholds"


STAGE = Stage(
    name="study",
    config=StudyConfig,
    requires=("scenario", "configs", "safety"),
    compute=compute,
    write=write_study,
    read=read_study,
    summary=summary,
    volatile=("timing.json",),
    unit="variants",
    scenario_blocks=("study",),
)
