"""The margin loop: plan, fly the closed loop, size the buffers, plan again (the ``safety``
stage's entry point, :func:`plan_margins`).

Round ``r`` plans with the buffers ``b_r`` (``b_1 = 0``; :func:`~solver.stages.planning.plan`,
the chain every part that plans calls) and flies the plan ``safety.runs`` times in the closed
loop of the ``fidelity`` stage (:func:`~solver.stages.fidelity.montecarlo.fly_plan`), on the
draws of ``fidelity.stream`` ``r`` (fresh ones each round). When the share of runs that breach
the problem's own distances is at most ``safety.target_violation``, the round's plan is the
plan. Otherwise every distance gets the buffer
:func:`~solver.stages.safety.sizing.size_buffer` of the deficits of all rounds so far, at the
quantile ``1 - design_share * target / 2`` (see :mod:`solver.stages.safety.sizing`), and the
next round plans with it. The stages after this one plan with
:meth:`~solver.stages.safety.SafetyResult.timing`; every check and table still measures against
the problem's distances. The ``fidelity`` stage then flies the accepted plan on draws of its own
(stream 0), none of which sized the buffers: its violation probability is measured out of
sample.

**Validation.** The accepted plan is then flown ``safety.validation_runs`` times on draws of
their own (stream :data:`~solver.stages.safety.config.VALIDATION_STREAM`), none of which any
round flew. ``k`` breaching runs of ``n`` bound the violation probability by the exact
one-sided Clopper-Pearson bound (:func:`~solver.stages.safety.sizing.upper_bound`) at 95 %
confidence: the claim the tables and the report make (``safety.target_violation`` is shown when
that bound is at most the target). The validation measures the plan and changes nothing in it:
sizing on its draws as well would make its figure an in-sample one.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, NoPathError
from ...scenario import Scenario
from ..base import SILENT, Console
from ..distances import station_room
from ..fidelity.montecarlo import fly_plan
from ..safety import SafetyConfig, SafetyResult, SafetyRound, SafetyValidation, clopper_pearson
from ..safety.config import VALIDATION_STREAM
from ..safety.sizing import size_buffer
from ..safety.without_loop import decided_without_loop, smoothing_allowance
from .chain import plan

FloatArray = NDArray[np.float64]


def plan_margins(
    scenario: Scenario, cfg: SafetyConfig, configs: dict[str, Any] | None = None, console: Console = SILENT
) -> SafetyResult:
    """The buffers of the plan (see the module docstring), planned and flown with the stages'
    settings ``configs`` (by stage name: the planning stages' and ``fidelity``'s), the progress
    on ``console``.

    Raises
    ------
    InfeasibleError
        When ``auto`` does not reach the target within ``safety.rounds`` rounds (the message
        names the probability reached), or the buffers it needs leave no plan.
    """
    e = smoothing_allowance(scenario, configs)
    decided = decided_without_loop(scenario, cfg, configs, e)
    if decided is not None:
        return decided
    if configs is None:
        raise ValueError("safety.margin=auto needs the stages' settings")  # pragma: no cover
    share = cfg.design_share * cfg.target_violation
    has_obstacles = bool(scenario.obstacles)
    has_pairs = len(scenario.drones) > 1
    alpha_c = share / (2 if has_pairs else 1)
    alpha_s = share / (2 if has_obstacles else 1)
    room = station_room(scenario)
    b_c = b_s = 0.0
    deficits_c: list[float] = []
    deficits_s: list[float] = []
    rounds: list[SafetyRound] = []
    table: list[FloatArray] = []
    note = ""
    for r in range(1, cfg.rounds + 1):
        trial = SafetyResult("auto", b_c, b_s, cfg.target_violation, tuple(rounds), note, smoothing=e)
        console.say(
            f"round {r}/{cfg.rounds}: planning with buffers of {b_c:.2f} m on the clearance and "
            f"{b_s:.2f} m on the separation, then flying it"
        )
        results = _fly(scenario, configs, console, trial, r, cfg, rounds)
        measured, runs_table, m_c, m_s, breach_c, breach_s = _measure(scenario, results, r, b_c, b_s)
        rounds.append(measured)
        table.append(runs_table)
        console.say(f"round {r}/{cfg.rounds}: {_said(rounds[-1])}")
        n, k = measured.runs, measured.violating_runs
        if n and k / n <= cfg.target_violation + 1e-12:
            planned = {k: v for k, v in results.items() if k != "fidelity"}
            validation = _validated(scenario, configs, console, planned, trial, cfg)
            return SafetyResult(
                "auto", b_c, b_s, cfg.target_violation, tuple(rounds), note, np.concatenate(table),
                smoothing=e, validation=validation, handover=planned,
            )
        deficits_c += [float(x) for x in m_c - b_c]
        deficits_s += [float(x) for x in m_s - b_s]
        b_c = size_buffer(np.array(deficits_c), alpha_c, b_c, bool(breach_c.any()), cfg.step)
        b_s = size_buffer(np.array(deficits_s), alpha_s, b_s, bool(breach_s.any()), cfg.step)
        if b_c > room:
            b_c = room
            note = (
                f"the clearance buffer is held at {room:.2f} m: a start or goal lies that close "
                "to the clearance"
            )
    last = rounds[-1]
    raise InfeasibleError(
        f"safety.target_violation {cfg.target_violation:g} not met after {cfg.rounds} rounds: "
        f"{_said(last)}{'; ' + note if note else ''}. Raise safety.rounds, or improve the flight "
        f"(fidelity settings); safety.margin=0 plans without buffers",
        status="unsafe",
    )


def _fly(
    scenario: Scenario, configs: dict[str, Any], console: Console, trial: SafetyResult, r: int,
    cfg: SafetyConfig, rounds: list[SafetyRound],
) -> dict[str, Any]:
    """Round ``r``'s plan with ``trial``'s buffers (stage -> result), flown ``safety.runs`` times
    on the round's own draws (``fidelity.stream`` ``r``) as ``"fidelity"``.

    Raises
    ------
    NoPathError, InfeasibleError
        In round 1 as the planner raised it; later, as an ``InfeasibleError`` (status
        ``unsafe``) that says the buffers the last round asked for leave no plan.
    """
    try:
        planned = plan(scenario, trial.distances, configs, progress=console.progress)
    except (NoPathError, InfeasibleError) as exc:
        if r == 1:
            raise
        raise InfeasibleError(
            f"safety.target_violation {cfg.target_violation:g}: {_said(rounds[-1])}; the buffers "
            f"it needs ({trial.clearance_buffer:.2f} m on the clearance, {trial.separation_buffer:.2f} m "
            f"on the separation) leave no plan: {exc}",
            status="unsafe",
        ) from None
    results = {
        "paths": planned.paths, "conflicts": planned.conflicts, "schedule": planned.schedule,
        "trajectory": planned.trajectories,
    }
    results["fidelity"] = _flown(scenario, configs, console, planned.trajectories.drones, cfg.runs, r)
    return results


def _flown(scenario: Scenario, configs: dict[str, Any], console: Console, drones, runs: int, stream: int):
    """The closed loop's result for the trajectories ``drones``, flown ``runs`` times on the
    draws of ``fidelity.stream`` ``stream``."""
    fly = dataclasses.replace(configs["fidelity"], runs=runs, stream=stream, record_runs=0)
    return fly_plan(scenario, drones, fly, console.progress("fidelity"))


def _validated(
    scenario: Scenario, configs: dict[str, Any], console: Console, planned: dict[str, Any],
    trial: SafetyResult, cfg: SafetyConfig,
) -> SafetyValidation | None:
    """The accepted plan ``planned`` (stage -> result, with ``trial``'s buffers) flown
    ``safety.validation_runs`` times on the validation draws (None for none)."""
    n = cfg.validation_runs
    if n == 0:
        return None
    console.say(f"validation: flying the accepted plan {n} times on draws that sized nothing")
    drones = planned["trajectory"].drones
    flown = {**planned, "fidelity": _flown(scenario, configs, console, drones, n, VALIDATION_STREAM)}
    r = _measure(scenario, flown, 0, trial.clearance_buffer, trial.separation_buffer)[0]
    out = SafetyValidation(
        r.runs, r.violating_runs, r.clearance_runs, r.separation_runs, r.probability,
        r.clearance_deficit_max, r.separation_deficit_max,
    )
    console.say(f"validation: {_validation_said(out, cfg.target_violation)}")
    return out


def _validation_said(v: SafetyValidation, target: float) -> str:
    shown = "shows" if v.claims(target) else "does not show"
    return (
        f"{v.violating_runs} of {v.runs} runs breach the distances: the violation probability is at "
        f"most {100 * v.upper:.1f} % at 95 % confidence, which {shown} the target {100 * target:g} %"
    )


def _measure(scenario: Scenario, results: dict[str, Any], r: int, b_c: float, b_s: float):
    """Round ``r``'s figures (planned with buffers ``b_c``, ``b_s`` [m]): the round, its runs'
    rows of the deficit table, each run's deficits against the planning clearance and separation
    [m] and whether it breached the problem's."""
    runs = results["fidelity"].per_run
    m_c = scenario.obstacle_clearance + b_c - runs["min_clearance_m"].to_numpy(dtype=float)
    m_s = scenario.separation + b_s - runs["min_separation_m"].to_numpy(dtype=float)
    breach_c = m_c > b_c + 1e-9
    breach_s = m_s > b_s + 1e-9
    n = len(runs)
    k = int(np.sum(breach_c | breach_s))
    lo, hi = clopper_pearson(k, n)
    makespan = max(float(tr.breaks[-1]) for tr in results["trajectory"].drones)
    measured = SafetyRound(
        r, b_c, b_s, n, k, int(breach_c.sum()), int(breach_s.sum()), k / n if n else math.nan,
        lo, hi, makespan, _top(m_c), _top(m_s),
    )
    table = np.column_stack([np.full(n, r), runs["run"].to_numpy(dtype=float), m_c, m_s])
    return measured, table, m_c, m_s, breach_c, breach_s


def _top(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.max()) if len(x) else -math.inf


def _said(r: SafetyRound) -> str:
    return (
        f"{r.violating_runs} of {r.runs} closed-loop runs breach the distances (probability "
        f"{r.probability:.2f}, 95 % interval {r.ci_low:.3f}-{r.ci_high:.3f}) with buffers of "
        f"{r.clearance_buffer:.2f} m on the clearance and {r.separation_buffer:.2f} m on the separation"
    )
