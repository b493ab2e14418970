"""The per-drone minimum-snap problems solved for a common time stretch, in parallel processes."""

from __future__ import annotations

import math
import multiprocessing as mp
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure
from ...pool import may_have_children, start_pool, stop_pool, worker_died
from ...scenario import Scenario
from ..schedule import ScheduleResult
from .config import TrajectoryConfig
from .corridor import DroneProblem, corridor_halfspaces
from .knots import thinned
from .model import DroneTrajectory
from .polynomials import closed_form

FloatArray = NDArray[np.float64]


def time_term_stretch(sched: ScheduleResult, stretch: float, cfg: TrajectoryConfig) -> float:
    """The common stretch that minimises ``J(alpha) + rho sum_i T_i alpha``.

    With durations scaled by ``alpha`` the unconstrained cost is ``J(alpha) = J_1 alpha^(1 - 2r)``
    (``J_1``: the closed forms at the scheduled times), so the minimiser is
    ``alpha* = ((2r - 1) J_1 / (rho T_1))^(1 / 2r)``, taken no lower than the least feasible
    stretch and no higher than ``max_stretch``.
    """
    r = 4 if cfg.order == "snap" else 3
    tt = sched.timetable
    j1 = sum(closed_form(p, t, r, cfg.degree)[1] for p, t in zip(tt.points, tt.t))
    flight = float(np.sum(tt.arrivals - tt.departures))
    if j1 <= 0 or flight <= 0:
        return stretch
    best = ((2 * r - 1) * j1 / (cfg.time_weight * flight)) ** (1.0 / (2 * r))
    return float(min(max(best, stretch), cfg.max_stretch))


def _grid_halvings(step: float) -> int:
    """``H``: the stretch search brackets the least feasible stretch to ``step^(1/H) <= 1.01``
    (``H`` a power of two), so it tries the stretches ``s_0 step^(j/H)``, ``j = 0, 1, ...``."""
    h = 1
    while step ** (1.0 / h) > 1.01:
        h *= 2
    return h


def _grid_top(s0: float, cfg: TrajectoryConfig) -> int:
    """The largest ``j`` with ``s_0 step^(j/H) <= max_stretch`` (-1 when ``s_0`` is beyond it)."""
    if s0 > cfg.max_stretch + 1e-9:
        return -1
    h = _grid_halvings(cfg.stretch_step)
    j = int(math.floor(h * math.log(cfg.max_stretch / s0) / math.log(cfg.stretch_step) + 1e-9))
    while j > 0 and s0 * cfg.stretch_step ** (j / h) > cfg.max_stretch + 1e-9:
        j -= 1
    return max(j, 0)


@dataclass(frozen=True)
class DroneJob:
    """One drone's work on the stretch grid ``s_0 step^(j/H)``: with ``at`` set, its
    trajectory at ``j = at``; with ``start`` set, the least feasible ``j >= floor``, trying
    ``start`` first; with neither, an estimate of that ``j`` (:meth:`DroneProblem.estimate`)."""

    scenario: Scenario
    i: int
    points: FloatArray
    times: FloatArray
    per_piece: NDArray[np.int64]
    radius: FloatArray
    cfg: TrajectoryConfig
    s0: float
    at: int | None = None
    start: int | None = None
    floor: int = 0


def run_drone_job(job: DroneJob) -> tuple[int, DroneTrajectory | None]:
    """``(j, trajectory at j)`` of a :class:`DroneJob` (an estimate: ``(j, None)``); a search raises
    :class:`InfeasibleError` when even ``max_stretch`` is not enough.

    The search tries ``start``; if it is feasible, it bisects ``j`` down to ``floor``; if not,
    it tries ``j + H, j + 2H, ...`` (the factor ``step`` each) until one is feasible and bisects
    between the last infeasible and the first feasible one. A larger stretch only loosens the
    limits, so this finds the least feasible ``j >= floor`` of one grid for every drone, and the
    fleet's stretch, the largest of them, does not depend on the order of the work.
    """
    cfg, scenario = job.cfg, job.scenario
    estimate = job.at is None and job.start is None
    points, times, per_piece, radius = thinned(job.points, job.times, job.per_piece, job.radius)
    if estimate:  # the closed form's speeds and accelerations do not need the corridor
        planes = [(np.zeros((0, 3)), np.zeros(0))] * (len(points) - 1)
    else:
        reach = scenario.obstacle_clearance + math.sqrt(2.0) * cfg.max_deviation + 1e-6
        planes = corridor_halfspaces(scenario, points, reach, cfg.clearance_margin)
    problem = DroneProblem(scenario, job.i, points, times, cfg, per_piece, radius, planes)
    h = _grid_halvings(cfg.stretch_step)

    def stretch(j: int) -> float:
        return job.s0 * cfg.stretch_step ** (j / h) if j else job.s0

    if estimate:
        need = problem.estimate()
        if need <= job.s0:
            return 0, None
        return max(0, math.ceil(h * math.log(need / job.s0) / math.log(cfg.stretch_step) - 1e-9)), None
    if job.at is not None:
        return job.at, problem.solve(stretch(job.at))
    top = _grid_top(job.s0, cfg)  # the last grid point within max_stretch

    def beyond() -> InfeasibleError:
        return InfeasibleError(
            f"drone {scenario.drones[job.i].id}: its speed and acceleration limits cannot be "
            f"met even with every time stretched by trajectory.max_stretch {cfg.max_stretch:g}",
            "infeasible",
        )

    if job.floor > top:
        raise beyond()
    start = min(max(job.start, job.floor), top)
    best = problem.solve(stretch(start))
    if best is not None:
        lo, hi = job.floor - 1, start
    else:
        lo, hi, j = start, None, start
        while hi is None:
            if j >= top:
                raise beyond()
            j = min(j + h, top)
            tr = problem.solve(stretch(j))
            if tr is not None:
                hi, best = j, tr
            else:
                lo = j
    while hi - lo > 1:
        mid = (lo + hi) // 2
        tr = problem.solve(stretch(mid))
        if tr is not None:
            hi, best = mid, tr
        else:
            lo = mid
    if problem.qp is not None:  # the iteration limits met by the solves after the one kept
        best = replace(best, iteration_limits=problem.qp.iteration_limits)
    return hi, best


class Drones:
    """The per-drone problems of the stage, run here or on a process pool, with a memo of the
    trajectories already solved (a repair round re-solves only the drones whose timetable,
    samples or tube changed)."""

    def __init__(self, scenario: Scenario, cfg: TrajectoryConfig, progress=None) -> None:
        self.scenario, self.cfg, self.progress = scenario, cfg, progress
        self.memo: dict[tuple, DroneTrajectory] = {}
        self.pool = None

    def __enter__(self) -> Drones:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if self.pool is not None:
            stop_pool(self.pool, failed=exc_type is not None)
            self.pool = None
        if exc_type is not None and issubclass(exc_type, BrokenProcessPool):
            raise worker_died("trajectory.workers") from None

    LEAD = 2
    """Drones (most in need first) whose least stretch is searched from their own estimate; the
    others start at the largest found so far. Fixed, so that serial and parallel runs try the
    same stretches for them."""
    PARALLEL_FROM = 8
    """With ``workers`` 0, a pool is used from this many multirotors on (a pool's start costs
    more than a few small problems)."""

    def _workers(self) -> int:
        import os

        if not may_have_children():
            return 1
        if self.cfg.workers:
            return self.cfg.workers
        many = sum(not d.fixed_speed for d in self.scenario.drones) >= self.PARALLEL_FROM
        return (os.cpu_count() or 1) if many else 1

    def _map(self, jobs: list[DroneJob], tick) -> list[tuple[int, DroneTrajectory | None]]:
        workers = self._workers()
        if workers == 1 or len(jobs) <= 1:
            out = []
            for job in jobs:
                out.append(run_drone_job(job))
                tick()
            return out
        self._start_pool(workers)
        futures = [self.pool.submit(run_drone_job, job) for job in jobs]
        out = []
        for fut in futures:  # in order, so that the first error is the serial run's
            out.append(fut.result())
            tick()
        return out

    def _chain(self, order: list[int], make, tick) -> dict[int, tuple[int, DroneTrajectory | None]]:
        """Run ``make(i, top)`` for the drones in ``order``, ``top`` the largest ``j`` found so
        far when drone ``i``'s job starts; up to ``workers`` jobs at a time. Which ``top`` a
        job sees depends on timing, its final ``j`` does not (see :meth:`solve_all`)."""
        out: dict[int, tuple[int, DroneTrajectory | None]] = {}
        top = [0]

        def done(i: int, res) -> None:
            out[i] = res
            top[0] = max(top[0], res[0])
            tick()

        workers = self._workers()
        if workers == 1 or len(order) <= 1:
            for i in order:
                done(i, run_drone_job(make(i, top[0])))
            return out
        from concurrent.futures import FIRST_COMPLETED, wait

        self._start_pool(workers)
        pending, queue, errors = {}, list(order), {}
        while queue or pending:
            while queue and len(pending) < workers:
                i = queue.pop(0)
                pending[self.pool.submit(run_drone_job, make(i, top[0]))] = i
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in sorted(finished, key=lambda f: order.index(pending[f])):
                i = pending.pop(fut)
                try:
                    done(i, fut.result())
                except InfeasibleError as exc:
                    errors[i] = exc
            if errors:
                queue.clear()
        if errors:
            raise errors[min(errors, key=order.index)]
        return out

    def _start_pool(self, workers: int) -> None:
        if self.pool is None:
            import cvxpy  # noqa: F401  (imported once here, inherited by the forked workers)

            self.pool = start_pool(workers, "fork" if "fork" in mp.get_all_start_methods() else None)

    def solve_all(self, sched, per_piece, radius, stretch: float):
        """Trajectories of every drone at the least common stretch ``>= stretch`` (on the grid
        of :func:`run_drone_job`) that lets each meet its limits; fixed-speed drones are None here.

        The drones go in the order of the time their closed forms need (most first). The first
        one per worker searches its least feasible ``j``; each later one is tried at the largest
        ``j`` found so far and searches upward only if that is not enough; last, the drones
        solved below the final ``j`` are solved at it. A drone's search returns
        ``max(its least j, the j it started at)``, so the final ``j`` is the largest least
        ``j`` of the fleet whatever the order and timing, and each solve is a function of its
        drone and stretch alone: the result does not depend on the workers.
        """
        scenario, cfg = self.scenario, self.cfg
        tt = sched.timetable
        n = len(scenario.drones)
        todo = [i for i in range(n) if not scenario.drones[i].fixed_speed]
        keys = {
            i: (i, tt.points[i].tobytes(), tt.t[i].tobytes(), per_piece[i].tobytes(), radius[i].tobytes())
            for i in todo
        }
        h = _grid_halvings(cfg.stretch_step)

        def alpha(j: int) -> float:
            return stretch * cfg.stretch_step ** (j / h) if j else stretch

        def job(i: int, **kw) -> DroneJob:
            return DroneJob(scenario, i, tt.points[i], tt.t[i], per_piece[i], radius[i], cfg, stretch, **kw)

        done = [0]

        def tick() -> None:
            done[0] += 1
            if self.progress is not None:
                self.progress(min(done[0], len(todo)), len(todo))

        found: dict[int, int] = {}  # drone -> a feasible j (the least one >= the j it was tried at)
        for i in todo:
            if (*keys[i], alpha(0)) in self.memo:
                found[i] = 0
                tick()
        rest = [i for i in todo if i not in found]

        def run(jobs: list[DroneJob], count: bool = True) -> None:
            for jb, (j, tr) in zip(jobs, self._map(jobs, tick if count else lambda: None)):
                found[jb.i] = j
                if tr is not None:
                    self.memo[(*keys[jb.i], alpha(j))] = tr

        if rest:
            for i, (j, tr) in self._search(rest, job, stretch, tick).items():
                found[i] = j
                if tr is not None:
                    self.memo[(*keys[i], alpha(j))] = tr
        top = max(found.values(), default=0)
        again = [i for i in todo if (*keys[i], alpha(top)) not in self.memo]
        run([job(i, at=top) for i in again], count=False)
        trajs = [self.memo.get((*keys[i], alpha(top))) if i in keys else None for i in range(n)]
        bad = [scenario.drones[i].id for i in todo if trajs[i] is None]
        if bad:
            # A larger stretch only loosens the limits, so this is Clarabel failing numerically.
            raise RunFailure(
                f"drone {bad[0]}: Clarabel failed numerically on the trajectory QP at stretch "
                f"{alpha(top):.3f}; try another trajectory.max_piece_time or samples_per_piece"
            )
        return trajs, alpha(top)

    def _search(
        self, rest: list[int], job, stretch: float, tick
    ) -> dict[int, tuple[int, DroneTrajectory | None]]:
        """The feasible ``j`` and trajectory of each drone in ``rest``, by :meth:`_chain` in the
        order of their estimated need (most first): the first :attr:`LEAD` search from their
        own estimate (from 0 when ``stretch`` was carried over from an earlier round), each
        later one from the largest ``j`` found so far."""
        need = dict(zip(rest, (j for j, _ in self._map([job(i) for i in rest], lambda: None))))
        order = sorted(rest, key=lambda i: (-need[i], i))
        lead = set(order[: self.LEAD])

        def make(i: int, top: int) -> DroneJob:
            if i in lead:  # a stretch carried over from an earlier round was enough then
                return job(i, start=0 if stretch > 1.0 else need[i])
            return job(i, start=top, floor=top)

        return self._chain(order, make, tick)


