"""Stage ``trajectory``: the flown trajectories, verified and repaired.

**Method** ``topp`` (the default). The schedule has decided how each multirotor flies its flight
path: its departure and holds, on the time-optimal profile (:mod:`solver.stages.schedule.holds`). This
stage writes that flight as polynomial pieces (:func:`solver.motion.flight.fly`: exact on lines,
Hermite to about 1e-9 m on arcs) and verifies all drones together, the speed, acceleration and
world bounds exactly on the polynomials. The flight meets the timetable by construction, so
no time is stretched. Should two drones still come too close (the samples between the
schedule's checks), their boxes are rebuilt wider and the schedule solved again, as below.

**Method** ``minsnap`` (an ablation, the earlier default): a minimum-snap curve through the
timetable's key points at their times, as follows.

**Pieces.** Drone ``i``'s trajectory is a piecewise polynomial of degree ``D`` (7) per axis, one
piece between consecutive key points of the schedule, piece ``k`` lasting ``T_k = t_{k+1} -
t_k``. Each piece is written in scaled time ``tau = (t - t_k) / T_k in [0, 1]``:
``p_k(t) = sum_j c_{k,j} tau^j``, so ``d^r p / dt^r = T_k^{-r} d^r p / dtau^r`` and the problem
stays well conditioned whatever the durations.

**Cost.** ``J = sum_k int (d^r p_k / dt^r)^2 dt = sum_k T_k^{1 - 2r} c_k^T G_r c_k`` with
``r = 4`` (snap; 3 for jerk) and the Gram matrix
``G_r[j, l] = j!/(j-r)! l!/(l-r)! / (j + l - 2r + 1)`` of the ``r``-th derivatives on [0, 1].

**Equalities.** Position at every key point at its scheduled time (this carries the
deconfliction over), rest at departure and arrival (velocity, acceleration and jerk zero),
continuity of the first three derivatives at interior key points; a hover piece (two key points
at one place) stays put.

**Closed form.** Without inequalities the problem has a closed form: for degree 7 in endpoint
derivatives (Richter, Bry and Roy), compiled in :mod:`solver.stages.trajectory.minsnap_kernel`; for any degree
from the KKT system ``[[2H, A^T], [A, 0]] [c; lambda] = [0; b]`` in NumPy, which is also the
kernel's test oracle. It is the fast path whenever its solution already satisfies every
inequality below, and the test oracle of the QP.

**Inequalities** at ``samples_per_piece`` points of every piece (second-order cones where a
norm is bounded): ``|v| <= v_max``, ``|a| <= a_max``; the safe corridor of the piece's segment
``[x_k, x_{k+1}]``: a tube ``|(p - x_k) - ((p - x_k) . u) u| <= R``, ``-R <= (p - x_k) . u <= L_k
+ R``, and one half-space ``n . p >= n . q + c`` per obstacle within reach, where ``q`` is the
obstacle point nearest to the segment and ``n`` the outward normal there: the supporting plane
of a convex obstacle, shifted by the clearance ``c``, so every point of the corridor keeps the
clearance from every obstacle, and the segment itself lies inside. Solved with cvxpy and
Clarabel in the free variables of the endpoint form (:func:`free_map`: every equality holds by
construction) on a working set of the sampled rows (:class:`.corridor._QP`).

**Feasibility, verification, repair.** If the limits cannot be met at the scheduled times, all
times are stretched by one common factor (which keeps every pair's relative timing, so the
coordination survives): the least of the grid ``s_0 step^(j/H)`` that every drone meets, found
drone by drone in parallel processes (:class:`Drones`). The sampled trajectories of all drones
are then verified together; where a piece violates clearance or a limit between its samples, it
gets twice the samples and half the tube; where two drones come too close, their conflict boxes
are rebuilt wider (and those of the pairs that came near) and the schedule is re-solved with
every other passing order kept; a line-of-sight violation raises the time gap. After
``repair_rounds`` rounds without success the stage fails with the violation table (exit status
3): an unverified trajectory is never handed out.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure, SearchStopped
from ...motion.flight import fly
from ...scenario import Scenario
from ...verify import Verification
from ..conflicts import ConflictSet, widen_pairs
from ..paths import PathSet
from ..schedule import ScheduleResult, flown_path, plan_schedule
from .checks import verify_all
from .config import TrajectoryConfig
from .drones import Drones, time_term_stretch
from .fixed_speed import fixed_speed_flight, settle_fixed_speed
from .model import DroneTrajectory, TrajectorySet
from .smoothing import missed_windows, smooth_flights, with_room

FloatArray = NDArray[np.float64]


# ----------------------------------------------------------------------------------------------
# The stage
# ----------------------------------------------------------------------------------------------


def plan_trajectories(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    schedule: ScheduleResult,
    cfg: TrajectoryConfig,
    progress=None,
    timing: Scenario | None = None,
) -> TrajectorySet:
    """Verified trajectories of all drones (see the module docstring), checked against
    ``scenario``'s distances; ``timing`` (default ``scenario``) is the scenario the schedule was
    made for, and is solved again for in a repair (``smooth``: with the smoothing allowance,
    :meth:`~solver.stages.safety.SafetyResult.timing`).

    Raises
    ------
    InfeasibleError
        When the limits cannot be met even stretched by ``max_stretch``, or verification still
        fails after ``repair_rounds`` rounds; the message carries the remaining violations.
    RunFailure
        When Clarabel fails (neither a solution nor a certificate), or a worker process dies.
    """
    if cfg.method in ("smooth", "topp") and schedule.plans:
        return _plan_flights(scenario, timing or scenario, paths, conflicts, schedule, cfg, progress)
    with Drones(scenario, cfg, progress) as drones:
        return _plan(scenario, paths, conflicts, schedule, cfg, drones)


def flown(scenario: Scenario, paths: PathSet, sched: ScheduleResult, i: int) -> DroneTrajectory:
    """Multirotor ``i``'s trajectory: its plan flown along its path (:func:`solver.motion.flight.fly`)."""
    d = scenario.drones[i]
    plan = sched.plans[i]
    t0 = time.perf_counter()
    path = flown_path(paths, i, int(sched.routes[i]), plan)
    prof = plan.profile(path)
    breaks, coeffs = fly(path, prof, plan.departure)
    method = "corners" if plan.corners else "topp"
    return DroneTrajectory(d.id, breaks, coeffs, math.nan, method, time.perf_counter() - t0)


def _plan_flights(scenario, timing, paths, conflicts, schedule, cfg, progress) -> TrajectorySet:
    """The ``topp`` and ``smooth`` methods (see the module docstring): fly, verify, and where two
    drones still come too close, widen their boxes and solve the schedule again. ``smooth``
    averages a verified time-optimal plan (:mod:`.smoothing`) and verifies it again. Where its
    flights would miss a time window the schedule is solved once more with room for the delay;
    a drone whose own smooth flight fails a check flies its time-optimal flight; where the
    smooth flights fail otherwise, or the rounds run out, a verified time-optimal plan is handed
    on with the reason (``fallback``)."""
    sched = schedule
    fixed = [i for i, d in enumerate(scenario.drones) if d.fixed_speed]
    option = dict.fromkeys(fixed, 0)
    widened: dict[tuple[int, int], float] = {}
    boxes = conflicts
    last: Verification | None = None
    rounds = 0
    roomy = False  # the schedule was solved again with room for the smoothing in the deadlines
    planning = timing  # the scenario the schedule is solved for (the deadlines with that room)
    kept: TrajectorySet | None = None  # the first verified time-optimal plan (smooth: the fallback)
    why = ""  # why the smooth flights were tried again
    for rounds in range(cfg.repair_rounds + 1):
        trajs, holds = _fly_all(scenario, paths, sched, option, progress)
        check = verify_all(scenario, trajs, cfg.sample_dt, near=cfg.widen_step)
        if check.ok:
            trajs, sched, check = settle_fixed_speed(timing, sched, trajs, option, check, cfg)
            if cfg.method != "smooth":
                return _verified(scenario, trajs, 1.0, sched, rounds, check, widened, cfg)
            if kept is None:
                kept = _verified(scenario, trajs, 1.0, sched, rounds, check, widened, cfg)
            smooth, delay, windows = smooth_flights(
                scenario, trajs, sched.config.accel_reserve, cfg.jerk_reserve, cfg.window_share
            )
            reason = missed_windows(scenario, smooth)
            if reason and not roomy:
                # the schedule again, its deadlines early by what the smoothing adds
                roomy = True
                try:
                    room = with_room(timing, sched.config.accel_reserve, cfg.jerk_reserve, cfg.window_share)
                    sched = plan_schedule(
                        room, paths, boxes, replace(sched.config, compare=False), bounds=sched.bounds
                    )
                    planning, why = room, reason
                    continue
                except (InfeasibleError, RunFailure) as exc:
                    reason += f"; with the smoothing's delay inside the deadlines, no timetable ({exc})"
            if reason:
                return _verified(scenario, trajs, 1.0, sched, rounds, check, widened, cfg, fallback=reason)
            smooth, windows, smooth_check, reverted = _kept_smooth(
                scenario, trajs, smooth, windows, delay, cfg
            )
            if smooth_check.ok:
                return _verified(scenario, smooth, 1.0, sched, rounds, smooth_check, widened, cfg,
                                 delay=delay, windows=windows, fallback=reverted)
            if {row[0] for row in smooth_check.violations} - {"separation"} or rounds == cfg.repair_rounds:
                rows = "; ".join(f"{r[0]} {r[1]}{'/' + r[2] if r[2] else ''} at {r[3]:.2f} s"
                                 for r in smooth_check.violations[:3])
                return _verified(scenario, trajs, 1.0, sched, rounds, check, widened, cfg,
                                 fallback=f"the smooth flights fail verification: {rows}")
            # two smooth flights too close: their pair's boxes widen, as for the flights
            index = {d.id: k for k, d in enumerate(scenario.drones)}
            sched, boxes = _resolve(
                planning, paths, conflicts, boxes, sched, smooth_check, widened, cfg, index
            )
            why = "two smooth flights came too close"
            continue
        last = check
        index = {d.id: k for k, d in enumerate(scenario.drones)}
        moved = _next_holding_patterns(check, holds, option, index)
        if moved:
            continue
        kinds = {row[0] for row in check.violations}
        if not kinds & {"separation", "line_of_sight"}:
            break  # a limit or the clearance: nothing a new timetable changes
        sched, boxes = _resolve(planning, paths, conflicts, boxes, sched, check, widened, cfg, index)
    if kept is not None:  # a time-optimal plan was verified before the smooth flights' rounds
        return replace(kept, fallback=f"{why}, and the rounds after it found no smooth plan")
    assert last is not None
    raise _unverified(last, rounds)


def _fly_all(scenario, paths, sched, option: dict, progress) -> tuple[list[DroneTrajectory], dict]:
    """Every drone's flight of ``sched`` (a fixed-speed drone's with its holding pattern
    ``option``), and the fixed-speed drones' holds ``(start, end)`` [s]."""
    trajs, holds = [], {}
    n = len(scenario.drones)
    for i in range(n):
        if i in option:
            tr, holds[i] = fixed_speed_flight(scenario, sched, i, option)
        else:
            tr = flown(scenario, paths, sched, i)
        trajs.append(tr)
        if progress is not None:
            progress(i + 1, n)
    return trajs, holds


OWN_CHECKS = ("clearance", "bounds", "speed", "min_speed", "acceleration", "jerk", "continuity")
"""Violations of one drone's own flight (not of a pair)."""


def _kept_smooth(scenario, flights, smooth, windows, delay: float, cfg):
    """The smooth flights verified, where one fails a check of its own (the clearance, say,
    where its time-optimal flight touches it exactly) that drone flying its time-optimal flight
    instead, delayed by the same ``delay`` (so that every pair keeps its timing), and verified
    again. Returns the flights, the windows of the drones still smooth, the verification and
    which drones were not smoothed and why (``""``: none)."""
    smooth = list(smooth)
    reverted: dict[str, str] = {}
    while True:
        check = verify_all(scenario, smooth, cfg.sample_dt, near=cfg.widen_step)
        flying_smooth = {tr.drone for tr in smooth if tr.method == "smooth"}
        own = {}
        for row in check.violations:
            if row[0] in OWN_CHECKS and row[1] in flying_smooth:
                own.setdefault(row[1], f"{row[0]} at {row[3]:.2f} s ({row[7]:.6g} against {row[8]:.6g})")
        if check.ok or not own:
            break
        for i, tr in enumerate(smooth):
            if tr.drone in own and tr.method == "smooth":
                smooth[i] = replace(flights[i], breaks=flights[i].breaks + delay)
                reverted[tr.drone] = own[tr.drone]
    kept = tuple(w for w in windows if w[0] not in reverted)
    note = "; ".join(f"{d}: {why}" for d, why in sorted(reverted.items()))
    return smooth, kept, check, (f"flown time-optimal (not smooth): {note}" if note else "")


def _next_holding_patterns(check: Verification, holds: dict, option: dict, index: dict) -> set:
    """A violation during a fixed-speed drone's hold: that drone flies its next holding pattern."""
    moved = set()
    for _kind, drone, other, t, *_ in check.violations:
        for name in (drone, other):
            i = index.get(name)
            start, end = holds.get(i, (0.0, 0.0))
            if i not in moved and start < end and start <= t <= end:
                option[i] += 1
                moved.add(i)
    return moved


def _resolve(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index):
    """The schedule solved again after a pairwise violation: the pairs that came too close get
    boxes wider by their shortfall plus ``widen_step`` (and those that came within
    ``widen_step`` of the separation, by what they lack of it); a line-of-sight violation raises
    the time gap by ``time_gap_step``. Only the widened pairs' passing orders are decided again,
    so the drones away from the trouble keep their timetables. Returns the new schedule and its
    boxes; ``widened`` is updated."""
    new_cfg, new_boxes, orders = _widened(
        scenario, paths, conflicts, boxes, sched, check, widened, cfg, index
    )
    try:  # the problem's bound, not the planning scenario's
        new = plan_schedule(scenario, paths, new_boxes, new_cfg, orders, bounds=sched.bounds)
    except (InfeasibleError, SearchStopped):
        if orders is None:
            raise
        # the kept orders block it, or HiGHS found no timetable with them within its limit: the
        # problem without them starts from the prioritized plan, which it keeps at worst
        new = plan_schedule(scenario, paths, new_boxes, new_cfg, bounds=sched.bounds)
    return new, new_boxes


def _widened(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index):
    """The settings, boxes and kept passing orders of a schedule solved again after a pairwise
    violation (see :func:`_resolve`); ``widened`` is updated."""
    kinds = {row[0] for row in check.violations}
    short: dict[tuple[int, int], float] = {}
    if "separation" in kinds:
        for drone, other, dist in check.close_pairs:
            key = tuple(sorted((index[drone], index[other])))
            short[key] = scenario.separation - dist
    for key, gap in short.items():
        widened[key] = widened.get(key, 0.0) + max(gap + cfg.widen_step, 0.0)
    time_gap = sched.config.time_gap + (cfg.time_gap_step if "line_of_sight" in kinds else 0.0)
    new_cfg = replace(sched.config, time_gap=time_gap, compare=False)
    new_boxes = widen_pairs(scenario, paths, conflicts, widened) if widened else conflicts
    # only the widened pairs' passing orders are decided again: every other box keeps its order,
    # so the drones away from the trouble keep their timetables (and trajectories)
    orders = kept_orders(boxes, sched.box_first, new_boxes, set(short)) if short else None
    return new_cfg, new_boxes, orders


def _verified(
    scenario, trajs, stretch: float, sched, rounds: int, check, widened, cfg, delay: float = 0.0,
    windows: tuple = (), fallback: str = ""
) -> TrajectorySet:
    """The stage's result once ``check`` passed; ``widened`` maps index pairs to their extra [m]."""
    ids = scenario.drone_ids
    return TrajectorySet(
        tuple(trajs), stretch, sched.config.time_gap, rounds, check, sched, cfg.sample_dt,
        widened=tuple((ids[i], ids[j], e) for (i, j), e in sorted(widened.items())),
        delay=delay, windows=windows, fallback=fallback,
    )


def _unverified(last: Verification, rounds: int) -> InfeasibleError:
    rows = "; ".join(
        f"{kind} {drone}{'/' + other if other else ''} at {t:.2f} s: {value:.3f} vs {limit:.3f}"
        for kind, drone, other, t, _x, _y, _z, value, limit in last.violations[:5]
    )
    return InfeasibleError(
        f"trajectories still fail verification after {rounds} repair rounds "
        f"({len(last.violations)} violations): {rows}",
        "unverified",
    )


ARC_SAGITTA = 0.01
"""Largest sagitta [m] of the chords between the key points that ``minsnap`` adds on arcs."""


def dense_on_arcs(paths: PathSet, sched: ScheduleResult) -> ScheduleResult:
    """``sched`` with key points added along the arcs of each multirotor's flight, at the times
    its plan passes them, so that each chord between key points stays within ``ARC_SAGITTA`` of
    the arc (the minimum-snap corridor is built around the chords)."""
    if not sched.plans:
        return sched
    tt = sched.timetable
    ss, ts, ps = list(tt.s), list(tt.t), list(tt.points)
    for i, plan in enumerate(sched.plans):
        if plan is None or plan.corners:
            continue
        path = flown_path(paths, i, int(sched.routes[i]), plan)
        _, sigma, _ = path.chords(ARC_SAGITTA)
        extra = sigma[~np.isin(np.round(sigma, 9), np.round(tt.s[i], 9))]
        if not len(extra):
            continue
        prof = plan.profile(path)
        s_all = np.concatenate([tt.s[i], extra])
        t_all = np.concatenate([tt.t[i], plan.departure + prof.time(extra)])
        order = np.lexsort((s_all, t_all))
        ss[i], ts[i] = s_all[order], t_all[order]
        ps[i] = np.concatenate([tt.points[i], path.position(extra)])[order]
    return replace(sched, timetable=replace(tt, s=tuple(ss), t=tuple(ts), points=tuple(ps)))


def _plan(scenario, paths, conflicts, schedule, cfg, drones: Drones) -> TrajectorySet:
    sched = dense_on_arcs(paths, schedule)
    stretch = 1.0
    per_piece = [np.full(len(t) - 1, cfg.samples_per_piece) for t in sched.timetable.t]
    radius = [np.full(len(t) - 1, cfg.max_deviation) for t in sched.timetable.t]
    last: Verification | None = None
    fixed = [i for i, d in enumerate(scenario.drones) if d.fixed_speed]
    option = dict.fromkeys(fixed, 0)  # which holding pattern each fixed-speed drone flies
    widened: dict[tuple[int, int], float] = {}  # extra separation of the pairs that came too close
    boxes = conflicts  # the boxes the current schedule keeps out of
    for rounds in range(cfg.repair_rounds + 1):
        trajs, stretch = drones.solve_all(sched, per_piece, radius, stretch)
        if cfg.time_weight > 0:
            better = time_term_stretch(sched, stretch, cfg)
            if better > stretch * 1.001:
                trajs, stretch = drones.solve_all(sched, per_piece, radius, better)
        holds = {}
        for i in fixed:
            trajs[i], holds[i] = fixed_speed_flight(scenario, sched, i, option)
        check = verify_all(scenario, trajs, cfg.sample_dt, near=cfg.widen_step)
        if check.ok:
            trajs, sched, check = settle_fixed_speed(scenario, sched, trajs, option, check, cfg)
            return _verified(scenario, trajs, stretch, sched, rounds, check, widened, cfg)
        last = check
        index = {d.id: k for k, d in enumerate(scenario.drones)}
        # a violation during a fixed-speed drone's hold: fly the next holding pattern
        moved = _next_holding_patterns(check, holds, option, index)
        if moved:
            continue
        kinds = {row[0] for row in check.violations}
        pairwise = bool(kinds & {"separation", "line_of_sight"})
        if not pairwise and all(index[row[1]] in option for row in check.violations):
            break  # only fixed-speed drones fail, outside their holds, alone: nothing left to repair
        if pairwise:
            before = sched
            sched, boxes = _resolve(scenario, paths, conflicts, boxes, sched, check, widened, cfg, index)
            sched = _same_where_unchanged(before, dense_on_arcs(paths, sched))
            old_per, old_rad = per_piece, radius
            per_piece = [np.full(len(t) - 1, cfg.samples_per_piece) for t in sched.timetable.t]
            radius = [np.full(len(t) - 1, cfg.max_deviation) for t in sched.timetable.t]
            for i in range(len(per_piece)):  # a drone whose timetable stayed keeps its repairs
                if sched.timetable.t[i] is before.timetable.t[i]:
                    per_piece[i], radius[i] = old_per[i], old_rad[i]
        for kind, drone, _other, t, *_ in check.violations:
            if kind in ("separation", "line_of_sight") or index[drone] in option:
                continue
            i = index[drone]
            k = int(
                np.clip(
                    np.searchsorted(stretch * sched.timetable.t[i], t, side="right") - 1,
                    0,
                    len(per_piece[i]) - 1,
                )
            )
            if k < len(per_piece[i]):
                per_piece[i][k] = min(200, 2 * per_piece[i][k])
                radius[i][k] = radius[i][k] / 2
    assert last is not None
    raise _unverified(last, rounds)


def _same_where_unchanged(before: ScheduleResult, after: ScheduleResult, tol: float = 1e-9) -> ScheduleResult:
    """``after`` with the key points and times of ``before`` for every drone whose timetable the
    re-solve left unchanged (to ``tol`` [s, m]: the LP's rounding), so that its trajectory is
    found in the memo instead of being solved again."""
    a, b = before.timetable, after.timetable
    s, t, p = list(b.s), list(b.t), list(b.points)
    for i in range(len(t)):
        if (
            a.t[i].shape == b.t[i].shape
            and np.abs(a.t[i] - b.t[i]).max() <= tol
            and np.abs(a.points[i] - b.points[i]).max() <= tol
        ):
            s[i], t[i], p[i] = a.s[i], a.t[i], a.points[i]
    return replace(after, timetable=replace(b, s=tuple(s), t=tuple(t), points=tuple(p)))


def kept_orders(
    old: ConflictSet, first: NDArray[np.int8], new: ConflictSet, changed: set
) -> NDArray[np.int8]:
    """Passing orders (1, -1) for the boxes of ``new`` that ``old`` has too, outside the drone
    pairs in ``changed``; 0 (free) for the rest. Boxes are matched by pair, routes, reason and
    extent."""

    def key(cs: ConflictSet, b: int) -> tuple:
        return (
            *map(int, cs.pairs[b]), *map(int, cs.routes[b]), cs.reason[b],
            *np.round(cs.a[b], 9), *np.round(cs.b[b], 9),
        )

    known = {key(old, b): int(first[b]) for b in range(len(old)) if b < len(first)}
    out = np.zeros(len(new), dtype=np.int8)
    for b in range(len(new)):
        if (int(new.pairs[b, 0]), int(new.pairs[b, 1])) in changed:
            continue
        out[b] = known.get(key(new, b), 0)
    return out

# The package's public names that live in its modules (the tests and the benchmarks reach the
# modules' other names through the modules: ``trajectory.corridor.solve_qp``).
from .checks import bounds_excursion as bounds_excursion  # noqa: E402
from .checks import limit_excursions as limit_excursions  # noqa: E402
from .corridor import corridor_halfspaces as corridor_halfspaces  # noqa: E402
from .polynomials import closed_form as closed_form  # noqa: E402
from .polynomials import free_map as free_map  # noqa: E402
from .polynomials import gram as gram  # noqa: E402
