"""The schedule's problem: each drone's tracks (routes), their key points and timings, the
horizon, and what a track's plan is for a departure and its hold losses."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...motion.at_speed import least_time
from ...motion.topp import profile
from ...pool import forked_map
from ...scenario import Scenario, objective_weights
from ..conflicts import ConflictSet
from ..paths import PathSet
from .bound import certified_bounds
from .config import ScheduleConfig
from .holds import TrackTiming, planned_limits, timing
from .keys import Keys, key_points

FloatArray = NDArray[np.float64]
QUANTUM = 2.0**-20
"""[s] Grid of the MILP's data, about 0.95 us. Every time the model takes from the flights (the
key times, durations and bounds of a track, the times of a drone already planned, the horizon)
is a multiple of it, rounded outward where the side matters (an exit a quantum later, an entry
a quantum earlier). The flights' arithmetic can differ between processors in the last bits,
and HiGHS, given numbers that differ at all, may take another path to another of several
equally good timetables; on the grid the numbers are the same unless one lies within those
last bits of a grid midpoint. The model is conservative by 0.5 to 2.5 quanta at a box; the
windows the user gave are kept as given and the bounds derived from them rounded inward, and a
model the grid makes infeasible is solved again on the exact data (docs/determinism.md)."""


AFTER_SHARE = 0.1
"""Share of ``schedule.time_limit`` left after the solves' budget for what follows them (the
last tie-breaking LP, the verification, the plans of the comparison, the artifacts): on the
100-drone forest about 6 s of 60; more for many boxes (:data:`AFTER_BOXES_PER_SECOND`)."""
AFTER_BOXES_PER_SECOND = 15000.0
"""Conflict boxes per second of what follows the solves at least (the timetable, the
verification, the comparison's rows and the artifacts, whose boxes table has a row per box): on
the 200-drone forest (171,686 boxes) 12.9 s of the stage's 66.9 s came after its 54 s of solves
at the 10 % of :data:`AFTER_SHARE`."""
LEAST_LIMIT = 0.5
"""[s] Least time limit of any solve of the stage (see :meth:`Problem.limit`)."""


def on_grid(x, side: int = 0):
    """``x`` rounded to the nearest multiple of :data:`QUANTUM`, then ``side`` quanta up (1) or
    down (-1); a float for a float, an array for an array."""
    out = (np.rint(np.asarray(x, dtype=float) / QUANTUM) + side) * QUANTUM
    return float(out) if np.ndim(out) == 0 else out


@dataclass
class Problem:
    scenario: Scenario
    paths: PathSet
    keys: Keys
    conflicts: ConflictSet
    cfg: ScheduleConfig
    weights: dict[str, float]
    lengths: FloatArray
    """(n_tracks,) [m]"""
    own_times: FloatArray
    """(n_tracks,) [s] least flight time of each track: the time-optimal flight at the drone's
    own limits (the plan keeps a reserve, so it is slower)."""
    durations: FloatArray
    """(n_tracks,) [s] flight time of each track as planned, alone (at the planned limits)."""
    bounds: FloatArray
    """(n_drones,) [s] certified least flight time of each drone along any path
    (:func:`.bound.certified_bounds`)."""
    timings: dict[int, TrackTiming]
    """The timing model of every multirotor track."""
    horizon: float
    unflyable: dict[int, str] = field(default_factory=dict)
    """Tracks a drone cannot fly as the toolkit models it, and why (a least speed above what a
    corner allows)."""
    runs: dict = field(default_factory=dict)
    """Strategy results already computed on this problem (the prioritized plan serves both as
    the MILP's start and as a row of the comparison)."""
    deadline: float = math.inf
    """``time.perf_counter()`` at which the budget of the stage's solves (``schedule.time_limit``
    from the stage's start, or from :func:`make_problem`'s, less what follows them) runs out."""
    finish: float = math.inf
    """``time.perf_counter()`` at which the whole ``schedule.time_limit`` runs out: what a
    tie-breaking LP after the budget may still take."""
    began: float = math.nan
    """``time.perf_counter()`` from which ``schedule.time_limit`` counts (the stage's start)."""
    progress: Callable[[int, int], None] | None = field(default=None, repr=False, compare=False)
    """The stage's progress line, told the seconds used of ``schedule.time_limit`` (:meth:`tick`)."""

    def limit(self, until: float | None = None, share: float = 1.0) -> float:
        """Time limit [s] of a solve that may take ``share`` of the time left until ``until``
        (default: the :attr:`deadline`), and at least :data:`LEAST_LIMIT` (less if
        ``schedule.time_limit`` is less): a solve after the budget is spent still gets a moment
        to take up its start or prove its problem small."""
        left = (self.deadline if until is None else until) - time.perf_counter()
        return max(share * left, min(LEAST_LIMIT, self.cfg.time_limit))

    def tick(self) -> None:
        """Tells the progress line how many seconds of ``schedule.time_limit`` are used (the
        runner prints it at most every 2 s; the stage may end before its budget)."""
        if self.progress is not None and math.isfinite(self.began):
            total = max(int(math.ceil(self.cfg.time_limit)), 2)
            used = int(time.perf_counter() - self.began)
            self.progress(min(max(used, 1), total - 1), total)

    def drone(self, track: int):
        return self.scenario.drones[self.keys.tracks[track][0]]

    def lost(self, plans: dict) -> FloatArray:
        """(n_drones,) [s] each drone's arrival after its earliest departure plus its own flight
        time alone on the route it takes (as planned), for ``plans`` (drone -> TrackPlan)."""
        drones, keys = self.scenario.drones, self.keys
        return np.array([
            plans[i].arrival - drones[i].earliest_departure - self.durations[keys.track(i, plans[i].route)]
            for i in range(len(drones))
        ])


def make_problem(
    scenario: Scenario, paths: PathSet, conflicts: ConflictSet, cfg: ScheduleConfig, bounds=None,
    started: float | None = None, progress: Callable[[int, int], None] | None = None,
) -> Problem:
    """The problem the strategies solve; the budget of its solves runs out ``schedule.time_limit``
    after ``started`` (``time.perf_counter()``; default: now) less what follows them:
    :data:`AFTER_SHARE` of it, or for many boxes :data:`AFTER_BOXES_PER_SECOND`, at most half."""
    began = time.perf_counter() if started is None else started
    after = max(AFTER_SHARE * cfg.time_limit, len(conflicts) / AFTER_BOXES_PER_SECOND)
    after = min(after, 0.5 * cfg.time_limit)
    deadline = began + cfg.time_limit - after
    keys = key_points(paths, conflicts, cfg.key_snap)
    lengths = np.array([s[-1] for s in keys.s])
    timings: dict[int, TrackTiming] = {}
    unflyable: dict[int, str] = {}
    lbs = np.zeros(len(keys.tracks))
    durations = np.zeros(len(keys.tracks))
    flown = [k for k, (i, _) in enumerate(keys.tracks) if not scenario.drones[i].fixed_speed]
    at_speed = set(range(len(keys.tracks))) - set(flown)
    for k, (i, _) in enumerate(keys.tracks):
        if k in at_speed:
            lbs[k] = durations[k] = least_time(scenario.drones[i], lengths[k])
    for k, (tm, least, reason) in zip(flown, _timings(_TimingJob(scenario, paths, keys, cfg), flown)):
        timings[k] = tm
        durations[k] = tm.duration
        lbs[k] = least
        if reason:
            unflyable[k] = reason
    start = max(
        [d.earliest_departure for d in scenario.drones]
        + [d.latest_departure for d in scenario.drones if math.isfinite(d.latest_departure)]
        + [d.latest_arrival for d in scenario.drones if math.isfinite(d.latest_arrival)]
    )
    longest = [max(durations[k] for k in keys.of(i)) for i in range(len(scenario.drones))]
    horizon = start + float(np.sum(longest)) * (2.0 if scenario.couplings else 1.0)
    horizon = on_grid(horizon + cfg.time_gap * len(scenario.drones) + 1.0, 1)
    objective = cfg.objective or scenario.objective
    return Problem(
        scenario,
        paths,
        keys,
        conflicts,
        cfg,
        objective_weights(objective, "objective"),
        lengths,
        lbs,
        durations,
        certified_bounds(scenario)[1] if bounds is None else np.asarray(bounds, dtype=float),
        timings,
        horizon,
        unflyable,
        deadline=deadline,
        finish=began + cfg.time_limit,
        began=began,
        progress=progress,
    )


@dataclass(frozen=True)
class _TimingJob:
    """What a multirotor track's timing model is made of (shared by the forked workers)."""

    scenario: Scenario
    paths: PathSet
    keys: Keys
    cfg: ScheduleConfig

    def track(self, k: int) -> tuple[TrackTiming, float, str]:
        """Track ``k``'s timing model, its least flight time [s] (at the drone's own limits)
        and why the drone cannot fly it ('' when it can)."""
        i, r = self.keys.tracks[k]
        d = self.scenario.drones[i]
        path = self.paths.flight(i, r)
        v, a = planned_limits(d.v_max, d.a_max, self.cfg)
        reason = _least_speed_problem(d, path, v, a, r) if d.v_min > 0 else ""
        tm = timing(path, v, a, self.keys.s[k], self.keys.entries(k), self.cfg.holds and d.v_min <= 0)
        least = profile(path.track(d.v_max, d.a_max), [(s, 0.0) for s in path.stops]).duration
        return tm, least, reason


POOL_JOBS = 16
"""Jobs (multirotor tracks to time, drones to bound) from which the stage's forked pools are
used with ``schedule.workers`` 0."""


def pool_workers(cfg: ScheduleConfig, jobs: int) -> int:
    """The workers of the stage's forked pools for ``jobs`` jobs: ``schedule.workers``, or with
    0 every processor from :data:`POOL_JOBS` jobs on (one below)."""
    return cfg.workers or ((os.cpu_count() or 1) if jobs >= POOL_JOBS else 1)


def _timings(job: _TimingJob, tracks: list[int]) -> list[tuple[TrackTiming, float, str]]:
    """:meth:`_TimingJob.track` of each of ``tracks``, in a forked pool where it pays."""
    return list(forked_map(job.track, tracks, pool_workers(job.cfg, len(tracks)), "schedule.workers"))


def _least_speed_problem(d, path, v: float, a: float, route: int) -> str:
    """Why a multirotor with a least airborne speed cannot fly ``path`` at or above it as the
    toolkit models it ('' when it can): the toolkit does not model a least speed below what a
    corner allows."""
    where = f"drone {d.id} (route {route})"
    if v < d.v_min:
        return (
            f"{where}: its least speed v_min {d.v_min:g} m/s is above the speed the plan may reach, "
            f"{v:g} m/s (schedule.speed_reserve): lower the reserve"
        )
    if path.stops:
        return (
            f"{where}: its path has a corner no arc fits (at {path.stops[0]:.1f} m), where it would "
            f"stop, below its v_min {d.v_min:g} m/s; the toolkit cannot plan that least speed"
        )
    for seg in path.segments:
        if seg.center is not None and math.sqrt(a * seg.radius) < d.v_min:
            return (
                f"{where}: a corner of radius {seg.radius:.1f} m allows {math.sqrt(a * seg.radius):.2f} m/s, "
                f"below its v_min {d.v_min:g} m/s; the toolkit cannot plan that least speed there"
            )
    return ""


def least_makespan(prob: Problem) -> float:
    """[s] The latest over the drones of its earliest departure plus its least usable duration
    as planned: no timetable of the model lands earlier."""
    def least(i: int) -> float:
        return min(float(prob.durations[k]) for k in prob.keys.of(i) if track_feasible(prob, k))

    return max(d.earliest_departure + least(i) for i, d in enumerate(prob.scenario.drones))


def fixed_speed_bounds(prob: Problem, k: int) -> tuple[FloatArray, FloatArray]:
    """Earliest and latest times at the keys of a fixed-speed track."""
    d = prob.drone(k)
    s = prob.keys.s[k]
    L = prob.lengths[k]
    lo = d.earliest_departure + least_time(d, s)
    hi = prob.horizon - least_time(d, L - s)
    if math.isfinite(d.latest_departure):
        hi = np.minimum(hi, d.latest_departure + (s / d.v_min if d.v_min > 0 else np.inf))
        hi[0] = min(hi[0], d.latest_departure)
    if math.isfinite(d.latest_arrival):
        hi = np.minimum(hi, d.latest_arrival - least_time(d, L - s))
    return lo, hi


def track_feasible(prob: Problem, k: int) -> bool:
    """Whether the drone can fly track ``k`` alone within its window (and as modelled)."""
    if k in prob.unflyable:
        return False
    d = prob.drone(k)
    if k not in prob.timings:
        lo, hi = fixed_speed_bounds(prob, k)
        return not np.any(lo > hi + 1e-9)
    T = prob.timings[k].duration
    return min(prob.horizon - T, d.latest_departure, d.latest_arrival - T) >= d.earliest_departure - 1e-9
