"""Fixed-speed drones: their line-and-arc flights with a holding pattern at the start, the holds
shortened on the exact geometry, routes bent along their circles (:mod:`.bend`), and the
timetable of what they fly."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError
from ...motion import dubins
from ...motion.at_speed import least_time
from ...scenario import Scenario, objective_weights
from ..schedule import ScheduleResult
from . import bend
from .checks import verify_all
from .model import DroneTrajectory
from .polynomials import endpoint_maps

FloatArray = NDArray[np.float64]


def fixed_speed_flight(
    scenario: Scenario, sched: ScheduleResult, i: int, option: dict[int, int]
) -> tuple[DroneTrajectory, tuple[float, float]]:
    """Line-and-arc trajectory of fixed-speed drone ``i`` through its timetable, with the hold
    the schedule gave it at the start flown as holding pattern ``option[i]``
    (:mod:`solver.motion.dubins`); also the time window of the hold.

    The timetable flies every leg at speed after the first key point, and holds for
    ``w = t_1 - t_0 - s_1 / v`` before it: that is ``v w`` metres of extra path at the start.
    """
    d = scenario.drones[i]
    tt = sched.timetable
    t, s, pts = tt.t[i], tt.s[i], tt.points[i]
    t0 = time.perf_counter()
    hold = max(0.0, float(t[1] - t[0] - least_time(d, s[1] - s[0])))
    extra = d.v_max * hold
    try:
        circles = tuple(o.center for o in scenario.obstacles if o.kind == "cylinder")
        segments = dubins.fillet(pts, d.min_turn_radius, circles)
        options = dubins.hold_options(extra, d.min_turn_radius)
        if option[i] >= len(options):
            raise dubins.CurveError(
                f"every holding pattern for its {hold:.1f} s hold at the start breaks a constraint"
            )
        held = dubins.with_hold(segments, extra, d.min_turn_radius, options[option[i]])
    except dubins.CurveError as exc:
        raise InfeasibleError(f"drone {d.id} (fixed speed): {exc}", "infeasible") from None
    breaks, coeffs = dubins.to_pieces(held, d.v_max, float(t[0]), endpoint_maps(4)[0])
    kind = options[option[i]][0]
    method = "dubins" if kind == "none" else f"dubins+{kind}"
    # the holding pattern's own arcs (a loiter: its circles; a bump: its three arcs)
    span = least_time(d, sum(seg.length for seg in held[: {"none": 0, "loiter": 1, "bump": 3}[kind]]))
    tr = DroneTrajectory(d.id, breaks, coeffs, 0.0, method, time.perf_counter() - t0)
    return tr, (float(t[0]), float(t[0]) + span)


HOLD_TOLERANCE = 1e-3
"""[s] A fixed-speed drone's hold is shortened (:func:`_tightened`) to within this of the least
one its verified flight allows."""


def _hold_of(scenario: Scenario, sched: ScheduleResult, i: int) -> float:
    """The hold at the start of fixed-speed drone ``i`` in the timetable (see :func:`fixed_speed_flight`)."""
    t, s = sched.timetable.t[i], sched.timetable.s[i]
    return max(0.0, float(t[1] - t[0] - least_time(scenario.drones[i], s[1] - s[0])))


def _with_hold(scenario: Scenario, sched: ScheduleResult, i: int, hold: float) -> ScheduleResult:
    """``sched`` with fixed-speed drone ``i`` holding ``hold`` at its start (every later key point
    as much earlier or later)."""
    tt = sched.timetable
    t = tt.t[i].copy()
    t[1:] += hold - _hold_of(scenario, sched, i)
    times = list(tt.t)
    times[i] = t
    return replace(sched, timetable=replace(tt, t=tuple(times)))


def settle_fixed_speed(scenario, sched, trajs, option, check, cfg):
    """A verified plan's fixed-speed drones finished: their holds shortened (:func:`_tightened`),
    their routes bent where that serves the objective (:func:`_bent`), and the timetable of the
    flights (:func:`_flown_times`). Returns the trajectories, the schedule and the verification."""
    if not option:
        return trajs, sched, check
    trajs, sched, check = _tightened(scenario, sched, trajs, option, check, cfg)
    shortest = {i: _curve_time(scenario, sched, trajs, i) for i in option}
    trajs, sched, check = _bent(scenario, sched, trajs, option, check, cfg)
    return trajs, _flown_times(scenario, sched, trajs, option, shortest), check


def _tightened(scenario, sched, trajs, option, check, cfg, tol: float = HOLD_TOLERANCE):
    """Each fixed-speed drone that holds, the longest hold first, holds the least its flight
    allows: bisection on the hold (to :data:`HOLD_TOLERANCE`; 0 tried first) between 0 and the
    schedule's, each try flown with every holding pattern in turn and kept only when the whole
    plan verifies. The schedule's hold comes from its conservative cover of the line of sight;
    the verifier checks the flown curves against the exact geometry, so the kept hold is the
    least the exact condition allows (within the tolerance), where the feasible holds form an
    interval. Returns the trajectories, the schedule (holds at the start, as :func:`fixed_speed_flight`
    reads them) and the verification."""
    order = sorted((i for i in option if _hold_of(scenario, sched, i) > tol),
                   key=lambda i: (-_hold_of(scenario, sched, i), i))
    memo: dict = {}
    for i in order:
        best = _try_hold(scenario, sched, trajs, option, i, 0.0, cfg, memo)
        if best is None:
            # the cover's hold is a little long, as a rule: step down from it by 1, 2, 4 s ...
            # to a hold that fails, then bisect between the two
            lo, hi = 0.0, _hold_of(scenario, sched, i)
            step = 1.0
            while hi - step > lo + tol:
                found = _try_hold(scenario, sched, trajs, option, i, hi - step, cfg, memo)
                if found is None:
                    lo = hi - step
                    break
                hi, best = hi - step, found
                step *= 2.0
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                found = _try_hold(scenario, sched, trajs, option, i, mid, cfg, memo)
                if found is None:
                    lo = mid
                else:
                    hi, best = mid, found
        if best is not None:
            sched, trajs, check, option[i] = best
    return trajs, sched, check


def _try_hold(scenario, sched, trajs, option, i: int, hold: float, cfg, memo: dict):
    """Fixed-speed drone ``i`` flown with ``hold`` at its start, each holding pattern in turn
    (the one it flies now first): ``(schedule, trajectories, verification, pattern)`` of the
    first that verifies, or None."""
    d = scenario.drones[i]
    trial_sched = _with_hold(scenario, sched, i, hold)
    count = len(dubins.hold_options(d.v_max * hold, d.min_turn_radius))
    first = option[i] if option[i] < count else 0
    for k in [first, *(k for k in range(count) if k != first)]:
        try:
            tr, (start, end) = fixed_speed_flight(scenario, trial_sched, i, {**option, i: k})
        except InfeasibleError:
            continue
        trial = list(trajs)
        trial[i] = tr
        got = verify_all(scenario, trial, cfg.sample_dt, near=cfg.widen_step, memo=memo)
        if got.ok:
            return trial_sched, trial, got, k
        if not any(start <= row[3] <= end for row in got.violations):
            return None  # it fails after the holding pattern, which the others fly alike
    return None


BEND_TOLERANCE = 0.01
"""[s] The holds of the bent-route search's tries are shortened to within this (the plan it
keeps, to :data:`HOLD_TOLERANCE`)."""


def _bent(scenario, sched, trajs, option, check, cfg):
    """Fixed-speed drones' routes ridden further along their circles where that lowers the
    objective (:mod:`.bend`): when a fixed-speed drone's hold is part of the objective
    (its value with the holds taken out is lower), a search over how far each route's entry
    and exit move (:func:`.bend.search`, ``trajectory.bend_evaluations`` tries), each try
    flown, verified and its holds shortened; a try that does not verify at the holds it starts
    from gets up to 32 s more hold on the drone that holds most. The best try is kept when it
    verifies and lowers the objective by more than :data:`BEND_TOLERANCE`; otherwise the plan
    is the one given. Returns the trajectories, the schedule (holds at the start) and the
    verification."""
    weights = objective_weights(sched.objective, "schedule.objective")
    holds = {i: _hold_of(scenario, sched, i) for i in option}
    arrivals = _arrivals(trajs)
    departures = np.array([float(tr.breaks[0]) for tr in trajs])
    unheld = arrivals - np.array([holds.get(i, 0.0) for i in range(len(trajs))])
    start = _value(weights, arrivals, departures)
    if cfg.bend_evaluations == 0 or start <= _value(weights, unheld, departures) + BEND_TOLERANCE:
        return trajs, sched, check
    circles = tuple(o.center for o in scenario.obstacles if o.kind == "cylinder")
    radius = {i: scenario.drones[i].min_turn_radius for i in option}
    ends = {i: bend.ends(sched.timetable.points[i], radius[i], circles) for i in option}
    axes = [(i, side, limit) for i in sorted(option)
            for side, limit in ((0, ends[i].entry_limit), (1, ends[i].exit_limit)) if limit > 0]
    if not axes:
        return trajs, sched, check

    incumbent = dict(holds)  # the holds of the best try so far, where the next try starts

    def fly(e, tol):
        moved = {}
        for (i, side, _), x in zip(axes, e):
            moved.setdefault(i, [0.0, 0.0])[side] = float(x)
        tried = _bent_try(scenario, sched, trajs, option, ends, radius, holds, incumbent, moved)
        if tried is None:
            return None
        trial, trial_trajs, patterns = tried
        got = verify_all(scenario, trial_trajs, cfg.sample_dt, near=cfg.widen_step)
        trial, trial_trajs, got = _more_hold(
            scenario, trial, trial_trajs, patterns, got, option, incumbent, cfg
        )
        if not got.ok:
            return None
        return (*_tightened(scenario, trial, trial_trajs, patterns, got, cfg, tol), patterns)

    least = [start]

    def value(e) -> float:
        plan = fly(e, BEND_TOLERANCE)
        if plan is None:
            return math.inf
        got = _value(weights, _arrivals(plan[0]), departures)
        if got < least[0]:
            least[0] = got
            incumbent.update({i: _hold_of(scenario, plan[1], i) for i in option})
        return got

    e, best = bend.search([a[2] for a in axes], value, cfg.bend_evaluations)
    if not best < start - BEND_TOLERANCE:
        return trajs, sched, check
    plan = fly(e, HOLD_TOLERANCE)
    if plan is None or not _value(weights, _arrivals(plan[0]), departures) < start:
        return trajs, sched, check
    trajs, sched, check, patterns = plan
    option.update(patterns)
    return trajs, sched, check


def _bent_try(scenario, sched, trajs, option, ends, radius, holds, incumbent, moved):
    """The plan of one try of :func:`_bent`, not yet verified: each fixed-speed drone's route
    with its entry and exit moved by ``moved[i]`` [m] along its circles (:func:`.bend.bent`
    on its ``ends`` and turning ``radius``), at the holds ``incumbent`` of the best try so far (a
    drone neither moved nor held otherwise than in ``holds`` is left as flown). Returns
    ``(schedule, trajectories, holding patterns)``, or None where a route cannot be bent or
    flown."""
    trial, trial_trajs, patterns = sched, list(trajs), dict(option)
    try:
        for i in option:
            e_in, e_out = moved.get(i, (0.0, 0.0))
            if e_in or e_out:
                poly = bend.bent(ends[i], radius[i], e_in, e_out)
                trial = _with_route(scenario, trial, i, poly)
            if e_in or e_out or incumbent[i] != holds[i]:
                trial = _with_hold(scenario, trial, i, incumbent[i])
                trial_trajs[i], _ = fixed_speed_flight(scenario, trial, i, patterns)
    except (dubins.CurveError, InfeasibleError):
        return None
    return trial, trial_trajs, patterns


def _more_hold(scenario, trial, trial_trajs, patterns, got, option, incumbent, cfg):
    """A try of :func:`_bent` that does not verify, flown with 2, 8 and then 32 s more hold on
    the drone of ``option`` that holds most (``patterns`` updated to the holding pattern it
    flies), until one verifies: ``(schedule, trajectories, verification)``, as given when none
    does."""
    most = max(option, key=lambda i: (incumbent[i], -i))
    for more in (2.0, 8.0, 32.0):
        if got.ok:
            break
        found = _try_hold(scenario, trial, trial_trajs, patterns, most, incumbent[most] + more, cfg, {})
        if found is not None:
            trial, trial_trajs, got, patterns[most] = found
    return trial, trial_trajs, got


def _arrivals(trajs) -> FloatArray:
    """(n,) [s] when each trajectory ends."""
    return np.array([float(tr.breaks[-1]) for tr in trajs])


def _value(weights: dict[str, float], arrivals: FloatArray, departures: FloatArray) -> float:
    """The objective (:mod:`solver.stages.schedule`) of these arrivals and departures [s]."""
    return float(
        weights.get("makespan", 0.0) * arrivals.max()
        + weights.get("total_time", 0.0) * (arrivals - departures).sum()
        + weights.get("sum_of_arrivals", 0.0) * arrivals.sum()
        + weights.get("first_arrival", 0.0) * arrivals.min()
    )


def _with_route(scenario: Scenario, sched: ScheduleResult, i: int, points: FloatArray) -> ScheduleResult:
    """``sched`` with fixed-speed drone ``i`` flying the polyline ``points`` (n, 3), with the
    hold it has at its start."""
    tt = sched.timetable
    d = scenario.drones[i]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = float(tt.t[i][0]) + np.concatenate([[0.0], _hold_of(scenario, sched, i) + least_time(d, s[1:])])
    rows = {name: list(getattr(tt, name)) for name in ("s", "t", "points")}
    rows["s"][i], rows["t"][i], rows["points"][i] = s, t, np.asarray(points, dtype=float)
    return replace(sched, timetable=replace(tt, **{k: tuple(v) for k, v in rows.items()}))


def _curve_time(scenario: Scenario, sched: ScheduleResult, trajs, i: int) -> float:
    """[s] Fixed-speed drone ``i``'s flight time less its hold: its flown curve over its speed."""
    return float(trajs[i].breaks[-1] - trajs[i].breaks[0]) - _hold_of(scenario, sched, i)


def _flown_times(scenario, sched, trajs, option, shortest: dict[int, float]) -> ScheduleResult:
    """The timetable the fixed-speed drones fly: their key points at their arc lengths along
    the flown curve (its arcs are shorter than the polyline's chords the schedule timed) and
    the times they pass them, so that arrivals, lengths and holds are those flown
    (``t_k = t_0 + w + s_k / v`` after a hold ``w``); their least flight time ``shortest``
    [s], the curve of the unbent route over the speed."""
    if not option:
        return sched
    tt = sched.timetable
    times, lengths, own = list(tt.t), list(tt.s), sched.own_times.copy()
    for i in option:
        d = scenario.drones[i]
        t, s = tt.t[i], tt.s[i]
        hold = _hold_of(scenario, sched, i)
        curve = d.v_max * _curve_time(scenario, sched, trajs, i)
        flown = (s - s[0]) / (s[-1] - s[0]) * curve
        out = t.copy()
        out[1:] = t[0] + hold + least_time(d, flown[1:])
        out[-1] = trajs[i].breaks[-1]  # the flown arrival
        times[i], lengths[i] = out, s[0] + flown
        own[i] = shortest[i]
    return replace(sched, timetable=replace(tt, t=tuple(times), s=tuple(lengths)), own_times=own)


