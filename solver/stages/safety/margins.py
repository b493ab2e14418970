"""The margin loop: plan, fly the closed loop, size the buffers, plan again (the ``safety``
stage's entry point, :func:`plan_margins`).

Round ``r`` plans with the buffers ``b_r`` (``b_1 = 0``) and flies the plan ``safety.runs``
times, on the draws of ``fidelity.stream`` ``r`` (fresh ones each round). When the share of
runs that breach the problem's own distances is at most ``safety.target_violation``, the round's
plan is the plan. Otherwise every distance gets the
buffer :func:`~.sizing.size_buffer` of the deficits of all rounds so far, at the quantile
``1 - design_share * target / 2`` (see :mod:`.sizing`), and the next round plans with it. The
stages after this one plan with :meth:`SafetyResult.planning`; every check and table still
measures against the problem's distances. The ``fidelity`` stage then flies the accepted plan on
draws of its own (stream 0), none of which sized the buffers: its violation probability is
measured out of sample.

**Validation.** The accepted plan is then flown ``safety.validation_runs`` times on draws of
their own (stream :data:`~.config.VALIDATION_STREAM`), none of which any round flew. ``k``
breaching runs of ``n`` bound the violation probability by the exact one-sided
Clopper-Pearson bound (:func:`~.sizing.upper_bound`) at 95 % confidence: the claim the tables
and the report make (``safety.target_violation`` is shown when that bound is at most the
target). The validation measures the plan and changes nothing in it: sizing on its draws as
well would make its figure an in-sample one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, NoPathError
from ...motion.smooth import allowance
from ...scenario import Scenario
from ..distances import Distances, station_room
from .config import VALIDATION_STREAM, SafetyConfig
from .sizing import clopper_pearson, runs_for_claim, size_buffer, upper_bound

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SafetyRound:
    """One round of the loop: the plan made with these buffers, flown ``runs`` times."""

    round: int
    clearance_buffer: float
    """[m]"""
    separation_buffer: float
    """[m]"""
    runs: int
    violating_runs: int
    """Runs with a breach of the problem's clearance or separation."""
    clearance_runs: int
    """Runs that breach the clearance."""
    separation_runs: int
    """Runs that breach the separation."""
    probability: float
    """``violating_runs / runs``."""
    ci_low: float
    """Clopper-Pearson 95 % interval of the probability."""
    ci_high: float
    makespan: float
    """Latest arrival of the verified trajectories [s]."""
    clearance_deficit_max: float
    """Largest run deficit against the planning clearance [m] (-inf without obstacles)."""
    separation_deficit_max: float
    """Largest run deficit against the planning separation [m] (-inf with one drone)."""


@dataclass(frozen=True)
class SafetyValidation:
    """The accepted plan flown on draws that sized nothing (see the module docstring)."""

    runs: int
    violating_runs: int
    """Runs with a breach of the problem's clearance or separation."""
    clearance_runs: int
    separation_runs: int
    probability: float
    """``violating_runs / runs``."""
    upper: float
    """The exact one-sided 95 % upper bound of the violation probability (Clopper-Pearson)."""
    clearance_deficit_max: float
    """Largest run deficit against the planning clearance [m] (-inf without obstacles)."""
    separation_deficit_max: float
    """Largest run deficit against the planning separation [m] (-inf with one drone)."""

    def claims(self, target: float) -> bool:
        """Whether the runs show the violation probability at most ``target`` at 95 %."""
        return self.upper <= target + 1e-12


@dataclass(frozen=True)
class SafetyResult:
    """Output of the ``safety`` stage."""

    mode: str
    """``auto`` (sized by the loop), ``fixed`` (given buffers), ``off`` (no buffer),
    ``fixed-speed`` (``auto`` on a problem with fixed-speed drones: no buffer) or ``unsized``
    (``auto`` in a run that stops before the closed loop: no buffer, :func:`provisional_margins`)."""
    clearance_buffer: float
    """Added to the problem's obstacle clearance for planning [m]."""
    separation_buffer: float
    """Added to the problem's separation for planning [m]."""
    target: float
    """``safety.target_violation``."""
    rounds: tuple[SafetyRound, ...] = ()
    """The loop's rounds (``auto``), the last one the plan handed on."""
    note: str = ""
    """What limited the buffers, or why there are none."""
    deficits: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)), compare=False)
    """(runs of all rounds, 4): round, run, clearance deficit and separation deficit [m] of each
    run against its round's planning distances (-inf where there is nothing to measure)."""
    smoothing: float = 0.0
    """The smoothing allowance [m] (:func:`solver.motion.smooth.allowance`; 0 unless
    ``trajectory.method`` is ``smooth``): the time-optimal plan keeps it on top of the buffered
    clearance (as far as the stations allow) and twice on the separation, so that the smooth
    flights averaged from it keep the buffered distances (:meth:`timing`)."""
    validation: SafetyValidation | None = None
    """The accepted plan's validation runs (``auto`` with ``safety.validation_runs`` > 0)."""
    handover: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    """The last round's stage results (name -> result), computed here and handed to the stages
    that would compute them again with the same inputs; never written. Not ``fidelity``'s: that
    stage flies draws of its own, none of which sized the buffers."""

    @property
    def distances(self) -> Distances:
        """The planning distances: the buffers and the smoothing allowance."""
        return Distances(self.clearance_buffer, self.separation_buffer, self.smoothing)

    def planning(self, scenario: Scenario) -> Scenario:
        """The scenario the trajectories are verified against (:meth:`Distances.planning`)."""
        return self.distances.planning(scenario)

    def timing(self, scenario: Scenario) -> Scenario:
        """The scenario the paths, the conflicts and the schedule plan with
        (:meth:`Distances.timing`)."""
        return self.distances.timing(scenario)

    @property
    def met(self) -> bool | None:
        """Whether the last round met the target (None without rounds)."""
        if not self.rounds:
            return None
        return self.rounds[-1].probability <= self.target + 1e-12

    @property
    def runs_for_claim(self) -> int:
        """Runs, none of them breaching, that would show the target at 95 % confidence."""
        return runs_for_claim(self.target)


class Pipeline(Protocol):
    """What the runner lends this stage: the stages after it, computed in memory."""

    def fly(
        self, trial: SafetyResult, round_: int, settings: dict[str, dict[str, Any]],
        given: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """The results of the planning stages and ``fidelity`` with ``trial``'s buffers, the
        stages' settings changed as ``settings`` says (stage -> field -> value); the stages of
        ``given`` (name -> result) are taken from it, not computed."""

    def say(self, line: str) -> None:
        """A progress line."""


def smoothing_allowance(scenario: Scenario, configs: dict[str, Any] | None) -> float:
    """:attr:`SafetyResult.smoothing` for the run's settings (0 without them, or unless the
    trajectories are ``smooth``)."""
    traj, sched = (configs or {}).get("trajectory"), (configs or {}).get("schedule")
    if traj is None or sched is None or traj.method != "smooth":
        return 0.0
    return allowance(scenario.drones, sched.accel_reserve, traj.jerk_reserve, traj.window_share)


def provisional_margins(
    scenario: Scenario, cfg: SafetyConfig, configs: dict[str, Any] | None = None
) -> SafetyResult | None:
    """The buffers of a run that stops before the closed loop (``fidelity``): ``auto`` is not
    sized (mode ``unsized``: the problem's own distances, and the smoothing's allowance); None
    for the other settings, which :func:`plan_margins` decides without flying anything."""
    e = smoothing_allowance(scenario, configs)
    if _without_loop(scenario, cfg, configs, e) is not None:
        return None
    return SafetyResult(
        "unsized", 0.0, 0.0, cfg.target_violation,
        note="the buffers are sized with the closed loop, which a run that stops before fidelity does "
        "not fly: planned with the problem's own distances",
        smoothing=e,
    )


def _without_loop(
    scenario: Scenario, cfg: SafetyConfig, configs: dict[str, Any] | None, e: float
) -> SafetyResult | None:
    """The buffers decided without the loop (given ones, fixed-speed drones, nobody
    coordinated), with the smoothing allowance ``e`` [m], or None where the loop sizes them."""
    fixed = cfg.buffers()
    if fixed is not None:
        mode = "off" if fixed == (0.0, 0.0) else "fixed"
        return SafetyResult(mode, fixed[0], fixed[1], cfg.target_violation, smoothing=e)
    if any(d.fixed_speed for d in scenario.drones):
        return SafetyResult(
            "fixed-speed", 0.0, 0.0, cfg.target_violation,
            note="fixed-speed drones fly their own model: no buffers", smoothing=e,
        )
    schedule = (configs or {}).get("schedule")
    if schedule is not None and schedule.strategy == "none":
        return SafetyResult(
            "off", 0.0, 0.0, cfg.target_violation,
            note="schedule.strategy=none coordinates nobody: no buffers are sized for it", smoothing=e,
        )
    return None


def plan_margins(
    scenario: Scenario, cfg: SafetyConfig, pipeline: Pipeline | None, configs: dict[str, Any] | None = None
) -> SafetyResult:
    """The buffers of the plan (see the module docstring).

    Raises
    ------
    InfeasibleError
        When ``auto`` does not reach the target within ``safety.rounds`` rounds (the message
        names the probability reached), or the buffers it needs leave no plan.
    """
    e = smoothing_allowance(scenario, configs)
    decided = _without_loop(scenario, cfg, configs, e)
    if decided is not None:
        return decided
    if pipeline is None:
        raise ValueError("safety.margin=auto needs the pipeline")  # pragma: no cover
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
        pipeline.say(
            f"round {r}/{cfg.rounds}: planning with buffers of {b_c:.2f} m on the clearance and "
            f"{b_s:.2f} m on the separation, then flying it"
        )
        results = _fly(pipeline, trial, r, cfg, rounds)
        measured, runs_table, m_c, m_s, breach_c, breach_s = _measure(scenario, results, r, b_c, b_s)
        rounds.append(measured)
        table.append(runs_table)
        pipeline.say(f"round {r}/{cfg.rounds}: {_said(rounds[-1])}")
        n, k = measured.runs, measured.violating_runs
        if n and k / n <= cfg.target_violation + 1e-12:
            plan = {k: v for k, v in results.items() if k != "fidelity"}
            return SafetyResult(
                "auto", b_c, b_s, cfg.target_violation, tuple(rounds), note, np.concatenate(table),
                smoothing=e, validation=_validated(scenario, pipeline, trial, plan, cfg), handover=plan,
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
    pipeline: Pipeline, trial: SafetyResult, r: int, cfg: SafetyConfig, rounds: list[SafetyRound]
) -> dict[str, Any]:
    """Round ``r``'s plan with ``trial``'s buffers, flown ``safety.runs`` times on the round's own
    draws (``fidelity.stream`` ``r``).

    Raises
    ------
    NoPathError, InfeasibleError
        In round 1 as the planner raised it; later, as an ``InfeasibleError`` (status
        ``unsafe``) that says the buffers the last round asked for leave no plan.
    """
    try:
        return pipeline.fly(trial, r, {"fidelity": {"runs": cfg.runs, "stream": r, "record_runs": 0}})
    except (NoPathError, InfeasibleError) as exc:
        if r == 1:
            raise
        raise InfeasibleError(
            f"safety.target_violation {cfg.target_violation:g}: {_said(rounds[-1])}; the buffers "
            f"it needs ({trial.clearance_buffer:.2f} m on the clearance, {trial.separation_buffer:.2f} m "
            f"on the separation) leave no plan: {exc}",
            status="unsafe",
        ) from None


def _validated(
    scenario: Scenario, pipeline: Pipeline, trial: SafetyResult, plan: dict[str, Any], cfg: SafetyConfig
) -> SafetyValidation | None:
    """The accepted plan ``plan`` (stage -> result, with ``trial``'s buffers) flown
    ``safety.validation_runs`` times on the validation draws (None for none)."""
    n = cfg.validation_runs
    if n == 0:
        return None
    pipeline.say(f"validation: flying the accepted plan {n} times on draws that sized nothing")
    flown = pipeline.fly(
        trial, VALIDATION_STREAM,
        {"fidelity": {"runs": n, "stream": VALIDATION_STREAM, "record_runs": 0}}, given=plan,
    )
    r = _measure(scenario, flown, 0, trial.clearance_buffer, trial.separation_buffer)[0]
    out = SafetyValidation(
        r.runs, r.violating_runs, r.clearance_runs, r.separation_runs, r.probability,
        upper_bound(r.violating_runs, r.runs), r.clearance_deficit_max, r.separation_deficit_max,
    )
    pipeline.say(f"validation: {_validation_said(out, cfg.target_violation)}")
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

