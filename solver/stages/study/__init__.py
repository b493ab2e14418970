"""Stage ``study``: the questions a problem statement asks, answered by the pipeline.

A contest problem rarely asks for one plan. It asks for the plan under several objectives (the
2023 Shenzhen Cup C: make the *first* arrival early, then the *last*), and how the answer moves
when a parameter moves (B's distance, B's speed, both). The scenario's ``study:`` block says so::

    study:
      objectives:
        - {objective: first_arrival, label: Q1}
        - {objective: makespan, label: Q2}
      sweeps:
        - {label: Q3, parameter: dB, values: "1000:10000:500", tolerance: 1}
        - {label: Q5, parameter: [vB, dB], values: ["10:50:5", "1000:10000:1000"], objectives: [makespan]}

**Answers.** For each objective the base problem runs through ``paths -> conflicts -> schedule
-> trajectory`` with the run's settings (the trajectories verified); a row gives every drone's
arrival, path length, side and hold, the first and last arrival, and the *giving-way* drone:
the one that holds longest (none when nobody holds). A drone's side is where its path runs
relative to its chord from start to goal: ``left`` when ``sum_k (g - s) x (p_k - s) > 0``.

**Sweeps.** Each sweep value (or pair of values, on a grid) is a variant of the problem
(:func:`solver.scenario.variants.make_variant`), run through ``paths -> conflicts -> schedule`` once per
objective (and, with fixed-speed drones, ``trajectory``: their holds shortened to what the flight
needs on the exact geometry, the times those flown). Its *answer* is the giving-way drone
and, for every coupled pair, whether the two pass their obstacle on opposite sides or the same
side (:func:`pass_relation`; unlike left and right it does not flip between the mirror images of
a symmetric problem). Between two neighbouring values of a one-parameter sweep whose answers
differ, the value where the answer changes is located by bisection until the bracket is
narrower than the sweep's
``tolerance``; the bracket ``[lo, hi]`` is reported with the answers on both sides. (The
answer is assumed to change once inside a bracket; the sweep's spacing is what rules out more.)
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ...errors import SolverError
from ...geometry import point_segment_distance
from ...linalg import vec_dot, vec_norm
from ...motion.at_speed import least_time
from ...scenario import Scenario
from ...scenario.study_design import (
    Study,
    StudySweep,
    parse_study,
)
from ...scenario.variants import Assignment, make_variant
from ..conflicts import default_sight_step
from ..distances import Distances
from ..paths import PathSet
from ..planning import plan
from ..schedule import ScheduleResult
from ..schedule.bound import certified_bounds
from .config import StudyConfig

FloatArray = np.ndarray


# ----------------------------------------------------------------------------------------------
# Answers
# ----------------------------------------------------------------------------------------------


def side_of(points: FloatArray) -> str:
    """``left``, ``right`` or ``straight``: where a path (n, 3) runs relative to its chord."""
    chord = points[-1, :2] - points[0, :2]
    rel = points[:, :2] - points[0, :2]
    area = float(np.sum(chord[0] * rel[:, 1] - chord[1] * rel[:, 0]))
    scale = float(np.hypot(*chord)) ** 2 * len(points) * 1e-9
    return "left" if area > scale else "right" if area < -scale else "straight"


def pass_relation(wi: FloatArray, wj: FloatArray, obstacle) -> str:
    """``opposite sides`` or ``same side``: how two paths pass an obstacle, from the directions
    from its centre to each path's closest point (opposite when they are more than 90 degrees
    apart). Unlike left and right, this does not change under a mirror image of the problem."""

    lo, hi = obstacle.aabb()
    finite = np.isfinite(lo) & np.isfinite(hi)
    centre = np.where(finite, 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)), 0.0)
    out = []
    for w in (wi, wj):
        d = point_segment_distance(np.repeat(centre[None, :], len(w) - 1, axis=0), w[:-1], w[1:])
        k = int(np.argmin(d))
        a, b = w[k], w[k + 1]
        t = float(np.clip(vec_dot(centre - a, b - a) / max(vec_dot(b - a, b - a), 1e-12), 0.0, 1.0))
        out.append(a + t * (b - a) - centre)
    cos = vec_dot(out[0][:2], out[1][:2]) / max(vec_norm(out[0][:2]) * vec_norm(out[1][:2]), 1e-12)
    return "opposite sides" if cos < 0 else "same side"


def answer_row(scenario: Scenario, paths: PathSet, sched: ScheduleResult) -> dict[str, Any]:
    """Arrivals, lengths, sides and holds of a solved schedule, and its answer."""
    tt = sched.timetable
    row: dict[str, Any] = {"status": sched.stats.status}
    holds, delays = [], []
    sides = []
    for k, d in enumerate(scenario.drones):
        route = paths.routes(k)[int(sched.routes[k])]
        # a fixed-speed drone flies its route at speed after its hold (its route may be bent,
        # longer than its least flight time); a multirotor's waiting is all it loses
        flight = least_time(d, tt.s[k][-1] - tt.s[k][0]) if d.fixed_speed else sched.own_times[k]
        hold = float(tt.t[k][-1] - tt.t[k][0] - flight)
        hold = hold if hold > 1e-6 else 0.0
        # the delay counts a later take-off too: the drone that gives way is the one delayed most
        delay = float(tt.t[k][-1] - d.earliest_departure - sched.own_times[k])
        side = side_of(route)
        row[f"arrival_{d.id}"] = float(tt.t[k][-1])
        row[f"length_{d.id}"] = float(tt.s[k][-1])
        row[f"hold_{d.id}"] = hold
        row[f"delay_{d.id}"] = delay if delay > 1e-6 else 0.0
        row[f"side_{d.id}"] = side
        # how much longer than its shortest route the drone flies (a bent route, see
        # solver.stages.trajectory.bend): its flight less its least flight time
        extra = float(flight - sched.own_times[k]) * d.v_max if d.fixed_speed else 0.0
        row[f"bend_{d.id}"] = extra if extra > 1e-3 else 0.0
        holds.append(hold)
        delays.append(delay)
        sides.append(f"{d.id}:{side}")
    arrivals = tt.arrivals
    k = int(np.argmax(delays))
    giving = scenario.drones[k].id if delays[k] > 1e-3 else "none"
    relations = []
    for c in scenario.couplings:
        i, j = c.drones
        o = scenario.obstacles[c.obstacle]
        rel = pass_relation(paths.routes(i)[int(sched.routes[i])], paths.routes(j)[int(sched.routes[j])], o)
        relations.append(f"{scenario.drones[i].id}-{scenario.drones[j].id} {rel}")
    row.update(
        first_arrival_s=float(arrivals.min()),
        last_arrival_s=float(arrivals.max()),
        first_drone=scenario.drones[int(np.argmin(arrivals))].id,
        giving_way=giving,
        hold_s=float(holds[k]) if giving != "none" else 0.0,
        added_m=float(holds[k] * scenario.drones[k].v_max) if giving != "none" else 0.0,
        sides=" ".join(sides),
        bent=" ".join(d.id for d in scenario.drones if row[f"bend_{d.id}"] > 0),
        answer=f"{giving} gives way" + "".join(f", {r}" for r in relations),
    )
    return row


def _solve(
    variant: Scenario, configs: dict[str, Any], objectives: tuple[str, ...], coarse: float,
    distances: Distances | None = None,
) -> list[dict]:
    """One variant: paths and conflicts once, a schedule per objective; a row per objective."""
    held = Distances() if distances is None else distances
    cfg_c = configs["conflicts"]
    if coarse > 1:
        chords = [vec_norm(d.goal - d.start) for d in variant.drones]
        base = cfg_c.sight_step or default_sight_step(min(chords), min(chords))
        cfg_c = dataclasses.replace(cfg_c, sight_step=base * coarse)
    configs = {**configs, "conflicts": cfg_c}
    rows = []
    try:
        made = plan(variant, held, configs, until="conflicts")
    except SolverError as exc:
        return [_failed(o, exc) for o in objectives]
    fixed = any(d.fixed_speed for d in variant.drones)
    bounds = certified_bounds(variant)[1]  # one problem, every objective
    for o in objectives:
        # a fixed-speed drone's flight: the holds it needs on the exact geometry, not the
        # cover's, on the shortest routes (no bent-route search: a sweep maps the routes' model)
        cfgs = {
            **configs,
            "schedule": dataclasses.replace(configs["schedule"], objective=o, compare=False),
            "trajectory": dataclasses.replace(configs["trajectory"], bend_evaluations=0),
        }
        try:
            got = plan(
                variant, held, cfgs, "trajectory" if fixed else "schedule", made.paths, made.conflicts, bounds
            )
        except SolverError as exc:
            rows.append(_failed(o, exc))
            continue
        sched = got.trajectories.schedule if fixed else got.schedule
        rows.append({"objective": o, **answer_row(variant, made.paths, sched), "message": ""})
    return rows


def _failed(objective: str, exc: Exception) -> dict[str, Any]:
    status = getattr(exc, "status", None) or ("no_path" if "path" in type(exc).__name__.lower() else "error")
    return {
        "objective": objective,
        "status": status,
        "answer": f"no solution ({status})",
        "message": str(exc),
    }


def _worker(args):
    scenario, assignments, configs, objectives, coarse, distances = args
    # the variants are the parallel level: each solves its drones' trajectories in its process
    configs = {
        **configs,
        "paths": dataclasses.replace(configs["paths"], workers=1),
        "conflicts": dataclasses.replace(configs["conflicts"], workers=1),
        "schedule": dataclasses.replace(configs["schedule"], workers=1),
        "trajectory": dataclasses.replace(configs["trajectory"], workers=1),
    }
    variant, _ = make_variant(scenario, [Assignment(p, v) for p, v in assignments])
    return _solve(variant, configs, objectives, coarse, distances)


@dataclass(frozen=True)
class StudyResult:
    """Output of the ``study`` stage."""

    answers: pd.DataFrame
    """One row per study objective: ``label``, ``objective`` and the columns of
    :func:`answer_row`."""
    plans: dict[str, tuple[FloatArray, ...]]
    """Per objective label, each drone's verified trajectory sampled every second (m, 3) [m]."""
    sweeps: pd.DataFrame
    """One row per sweep, value (pair) and objective: ``sweep``, ``p1``, ``v1`` [, ``p2``,
    ``v2``], ``objective``, ``refined`` (a bisection point) and the answer columns."""
    thresholds: pd.DataFrame
    """``sweep``, ``objective``, ``parameter``, ``lo``, ``hi``, ``before``, ``after``."""
    labels: dict[str, str]
    """Sweep label -> its parameters joined by ``x``; objective -> its label."""
    solve_s: float = dataclasses.field(default=0.0, compare=False)

    @property
    def empty(self) -> bool:
        """True when the scenario has no study (or it was switched off)."""
        return len(self.answers) == 0


def run_study(
    scenario: Scenario,
    configs: dict[str, Any],
    cfg: StudyConfig,
    progress: Callable[[int, int], None] | None = None,
    distances: Distances | None = None,
) -> StudyResult:
    """Answer the ``study:`` block (see the module docstring); an empty result without one.
    ``distances``: the ``safety`` stage's buffers and smoothing allowance
    (:attr:`~solver.stages.safety.SafetyResult.distances`), which every problem of the study is
    planned with, as the stages plan (None: the problems' own)."""
    study = scenario.study
    if study is None or not cfg.enabled:
        return StudyResult(pd.DataFrame(), {}, pd.DataFrame(), pd.DataFrame(), {})
    t_start = time.perf_counter()
    labels = {o.objective: o.label for o in study.objectives}
    grid_total = sum(math.prod(len(v) for v in s.values) for s in study.sweeps)
    total = len(study.objectives) + grid_total

    def tick(done: int) -> None:
        if progress is not None:
            progress(done, total)

    answers, plans = _answers(scenario, configs, study.objectives, tick, distances)
    rows: list[dict[str, Any]] = []
    thresholds: list[dict[str, Any]] = []
    done = len(study.objectives)
    for sw in study.sweeps:
        done = _sweep(scenario, configs, cfg, sw, rows, thresholds, done, tick, distances)
    sweeps = pd.DataFrame(rows)
    if len(sweeps):
        sweeps = sweeps.sort_values(
            ["sweep", "objective", "v1"] + (["v2"] if "v2" in sweeps else []), kind="stable"
        )
        sweeps = sweeps.reset_index(drop=True)
    columns = ["sweep", "objective", "parameter", "lo", "hi", "before", "after"]
    return StudyResult(
        answers=pd.DataFrame(answers),
        plans=plans,
        sweeps=sweeps,
        thresholds=pd.DataFrame(thresholds, columns=columns),
        labels={**labels, **{s.label: " x ".join(s.parameters) for s in study.sweeps}},
        solve_s=time.perf_counter() - t_start,
    )


def _answers(
    scenario: Scenario, configs: dict[str, Any], objectives: tuple, tick: Callable[[int], None],
    distances: Distances | None = None,
) -> tuple[list[dict[str, Any]], dict[str, tuple]]:
    """The base problem under every objective, flown and verified: one answer row each, and the
    flown paths (one sample a second) of those that have a plan."""
    answers, plans = [], {}
    held = Distances() if distances is None else distances
    made = plan(scenario, held, configs, until="conflicts")
    paths, bounds = made.paths, certified_bounds(scenario)[1]
    for done, o in enumerate(objectives, start=1):
        cfg_s = dataclasses.replace(configs["schedule"], objective=o.objective, compare=False)
        cfgs = {**configs, "schedule": cfg_s}
        try:
            traj = plan(scenario, held, cfgs, "trajectory", paths, made.conflicts, bounds).trajectories
        except SolverError as exc:
            answers.append({"label": o.label, **_failed(o.objective, exc)})
        else:
            answers.append(
                {
                    "label": o.label,
                    "objective": o.objective,
                    **answer_row(scenario, paths, traj.schedule),
                    "message": "",
                }
            )
            plans[o.label] = tuple(
                traj.samples(i)[1][:: max(1, int(round(1.0 / traj.sample_dt)))]
                for i in range(len(scenario.drones))
            )
        tick(done)
    return answers, plans


def _sweep(
    scenario: Scenario,
    configs: dict[str, Any],
    cfg: StudyConfig,
    sw: StudySweep,
    rows: list[dict[str, Any]],
    thresholds: list[dict[str, Any]],
    done: int,
    tick: Callable[[int], None],
    distances: Distances | None = None,
) -> int:
    """One sweep: its grid of variants, then bisection where a one-parameter answer changes; adds
    to ``rows`` and ``thresholds`` and returns the progress count after its grid."""
    coarse = cfg.sight_step_factor
    grid = (
        [(v,) for v in sw.values[0]]
        if len(sw.values) == 1
        else [(a, b) for a in sw.values[0] for b in sw.values[1]]
    )
    jobs = [(scenario, tuple(zip(sw.parameters, g)), configs, sw.objectives, coarse, distances) for g in grid]
    results = _map(jobs, cfg.workers, lambda k, _n: tick(done + k))
    for g, res in zip(grid, results):
        for r in res:
            rows.append({"sweep": sw.label, **_values(sw, g), "refined": False, **r})
    if len(sw.parameters) == 1 and sw.tolerance > 0:
        for o in sw.objectives:
            found = _bisect(scenario, configs, sw, o, grid, results, coarse, distances)
            for lo, hi, before, after, extra in found:
                thresholds.append(
                    {
                        "sweep": sw.label,
                        "objective": o,
                        "parameter": sw.parameters[0],
                        "lo": lo,
                        "hi": hi,
                        "before": before,
                        "after": after,
                    }
                )
                for v, r in extra:
                    rows.append({"sweep": sw.label, **_values(sw, (v,)), "refined": True, **r})
    return done + len(grid)


def _values(sw: StudySweep, g: tuple) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, (p, v) in enumerate(zip(sw.parameters, g), start=1):
        out[f"p{k}"] = p
        out[f"v{k}"] = v
    return out


def _map(jobs: list, workers: int, tick) -> list:
    """Run the variant jobs, in order, on a spawn process pool (or here for one worker)."""
    import os

    n = workers or (os.cpu_count() or 1)
    n = max(1, min(n, len(jobs)))
    if n == 1:
        out = []
        for k, job in enumerate(jobs):
            out.append(_worker(job))
            tick(k + 1, len(jobs))
        return out
    import concurrent.futures as cf

    from ...pool import process_pool

    out: list = [None] * len(jobs)
    with process_pool(n, "study.workers", "spawn") as pool:
        futures = {pool.submit(_worker, job): k for k, job in enumerate(jobs)}
        for count, fut in enumerate(cf.as_completed(futures), start=1):
            out[futures[fut]] = fut.result()
            tick(count, len(jobs))
    return out


def _bisect(scenario, configs, sw: StudySweep, objective: str, grid, results, coarse, distances=None):
    """Brackets narrower than the tolerance around every change of answer of ``objective``."""

    def answer_at(res):
        return next(r["answer"] for r in res if r["objective"] == objective)

    found = []
    for (a,), (b,), ra, rb in zip(grid, grid[1:], results, results[1:]):
        before, after = answer_at(ra), answer_at(rb)
        if before == after:
            continue
        lo, hi = float(a), float(b)
        extra = []
        while hi - lo > sw.tolerance:
            mid = 0.5 * (lo + hi)
            res = _worker((scenario, ((sw.parameters[0], mid),), configs, (objective,), coarse, distances))
            extra.append((mid, res[0]))
            if res[0]["answer"] == before:
                lo = mid
            else:
                hi = mid
                after = res[0]["answer"]
        found.append((lo, hi, before, after, extra))
    return found


__all__ = ["Study", "StudyConfig", "StudyResult", "answer_row", "parse_study", "run_study", "side_of"]
