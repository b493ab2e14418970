"""The ``safety`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ..base import Stage
from ..planning.margins import plan_margins
from . import SafetyConfig, SafetyResult, provisional_margins
from .artifacts import read_safety, write_safety


def compute(scenario, cfg: SafetyConfig, *, configs, console, progress=None) -> SafetyResult:
    return plan_margins(scenario, cfg, configs, console)


def provisional(scenario, cfg: SafetyConfig, *, configs) -> SafetyResult | None:
    return provisional_margins(scenario, cfg, configs)


def summary(r: SafetyResult) -> str:
    buffers = (
        f"buffers {r.clearance_buffer:.2f} m on the clearance, {r.separation_buffer:.2f} m on the "
        "separation"
    )
    if r.smoothing:
        buffers += f" (and the smoothing's {r.smoothing:.3f} m, twice on the separation)"
    if r.mode == "auto":
        last, v = r.rounds[-1], r.validation
        validated = "" if v is None else (
            f"; validated on {v.runs} fresh runs: {v.violating_runs} breach, so at most "
            f"{100 * v.upper:.1f} % at 95 % confidence ({'' if v.claims(r.target) else 'not '}within "
            "the target)"
        )
        return (
            f"{len(r.rounds)} round{'s' if len(r.rounds) > 1 else ''}, {buffers}: "
            f"{last.violating_runs} of {last.runs} closed-loop runs breach (probability "
            f"{last.probability:.2f}, 95 % interval {last.ci_low:.2f}-{last.ci_high:.2f}; target "
            f"{r.target:g}){validated}"
        )
    if r.mode == "unsized":
        smoothing = ""
        if r.smoothing:
            smoothing = f" (and the smoothing's {r.smoothing:.3f} m, twice on the separation)"
        return (
            "buffers not sized: the closed loop that sizes them (fidelity) is beyond this run, so it "
            f"plans with the problem's own distances{smoothing}; a run through fidelity sizes them"
        )
    if r.mode == "fixed-speed":
        smoothing = f"; the smoothing's {r.smoothing:.3f} m, twice on the separation" if r.smoothing else ""
        return f"no buffers ({r.note}{smoothing})"
    return f"{buffers} ({'safety.margin=0' if r.mode == 'off' else 'safety.margin'}, not flown here)"


STAGE = Stage(
    name="safety",
    config=SafetyConfig,
    requires=("scenario", "configs", "console"),
    compute=compute,
    write=write_safety,
    read=read_safety,
    summary=summary,
    unit="runs",
    settings_of=("paths", "conflicts", "schedule", "trajectory", "fidelity"),
    overridden={"fidelity": ("runs", "stream", "record_runs")},
    deferred_until="fidelity",
    provisional=provisional,
)
