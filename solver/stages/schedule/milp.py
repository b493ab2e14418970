"""The MILP of the schedule (see the package docstring for the model), on the problem of
:mod:`.problem`: its tracks' variables and key times are in :mod:`.tracks`, its solvers in
:mod:`.highs`."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pulp
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure, SearchStopped
from .config import ScheduleConfig
from .highs import make_solver, solve_status, solver_said, stopped_at
from .model import SolverStats, TrackPlan, relative_gap
from .problem import LEAST_LIMIT, QUANTUM, Problem, on_grid, track_feasible
from .tracks import Track, exact, model_times

FloatArray = NDArray[np.float64]
TIE_LIMIT = 30.0
"""Least time limit of the tie-breaking LP [s], also once the stage's budget is spent, but not
past the whole ``schedule.time_limit`` (:func:`_tie_limit`): an LP, it rarely takes a second,
and one stopped short leaves the ties to the machine; where the stage's limit cuts it (on
large problems, whose search the limit stopped anyway) the plan is as far as that machine
got."""
TIE_TOLERANCE = 1e-6
"""[s] Two timetables whose objectives differ by less than this tie, and the one that stands
(the search's start, the first route round) is kept: which of two equally good plans comes out
does not turn on rounding."""
GUARD = 1e-6
"""Every box constraint of a multirotor keeps this much time to spare [s]: its realized holds
match the model to about 1e-12 s."""



@dataclass
class _Milp:
    """One model of :func:`solve_milp` and the variables its helpers read back."""

    model: pulp.LpProblem
    tracks: dict[int, Track]  # track -> its variables (the usable tracks of the free drones)
    pick: dict[int, object]  # track -> route binary x_{i,r}, or 1 for a drone with one route
    binaries: dict[int, pulp.LpVariable] = field(default_factory=dict)  # group -> its y_g
    box_group: dict[int, int] = field(default_factory=dict)  # box -> group, boxes in the model
    arrival: dict = field(default_factory=dict)  # drone -> t_{i,n}: a track's, or over its routes
    departure: dict = field(default_factory=dict)  # drone -> t_{i,0}, the same way
    chooser: list[pulp.LpVariable] = field(default_factory=list)  # z_i of first_arrival
    primary: object = None  # the objective


def solve_milp(
    prob: Problem,
    free: list[int],
    fixed: dict[int, TrackPlan],
    objective_drones: list[int] | None = None,
    orders: NDArray[np.int8] | None = None,
    start: tuple[dict[int, TrackPlan], NDArray[np.int8]] | None = None,
    time_limit: float | None = None,
    allowed: dict[int, set[int]] | None = None,
) -> tuple[dict[int, TrackPlan], NDArray[np.int8], SolverStats]:
    """Build and solve the MILP for the drones in ``free``, with ``fixed`` drones' plans as data.
    Returns the chosen plan of every free drone.

    ``allowed`` maps a drone to the routes it may take (missing: all of them).
    A drone with several routes has one binary per route (``sum_r x_{i,r} = 1``); a box of two
    routes binds only when both are chosen (its big-M grows by ``M (2 - x_{i,r} - x_{j,q})``).
    Boxes between two fixed drones are ignored (already decided); boxes between a free and a
    fixed drone constrain the free one only, and only on the fixed drone's chosen route.
    ``orders[b]`` 1 or -1 fixes box ``b``'s passing order (its group's binary); 0 leaves it free.
    ``start``: plans per drone and passing orders per box to start HiGHS from.
    """
    cfg = prob.cfg
    who = free if objective_drones is None else objective_drones
    limit = prob.limit() if time_limit is None else time_limit
    called = time.perf_counter()  # the limit counts from here: the model's building is part of it
    grid = on_grid
    m, status, bound, elapsed = _build_and_solve(
        prob, free, fixed, who, orders, start, (called, limit), allowed, grid
    )
    if status == "infeasible":
        # the grid makes the model conservative by a few microseconds: a problem feasible only
        # within them (a deadline at the least flight time) is solved on the exact data, which
        # alone can prove that no timetable exists
        grid = exact
        # (rare, and what alone can prove that there is no timetable: a limit of its own)
        m, status, bound, more = _build_and_solve(
            prob, free, fixed, who, orders, start, (time.perf_counter(), limit), allowed, grid
        )
        elapsed += more
    model = m.model
    if status == "no_solution" and _start_fits(start, free, orders, m.box_group):
        # stopped before it took up its start (the start is a solution of this model): keep it
        if math.isfinite(bound) and grid is on_grid:
            bound -= _grid_slack(prob, who)
        return _start_kept(m, prob, free, fixed, who, start, bound, elapsed)
    if status == "infeasible" or status == "no_solution":
        _raise_no_timetable(model, prob, free, status, limit)
    n_vars, n_cons = len(model.variables()), model.numConstraints()
    route_bins = [v for v in m.pick.values() if not isinstance(v, int)]
    elapsed += _break_ties(m, cfg, _tie_limit(prob, limit), route_bins)
    chosen, first = _read_back(m, prob, free, fixed)
    objective = objective_value(prob, {**fixed, **chosen}, who)
    if _start_fits(start, free, orders, m.box_group):
        # a search stopped short can end worse than the plan it started from (HiGHS may set a
        # start aside): the start is a solution of this model, so it stands then; a tie keeps
        # the search's
        begun = objective_value(prob, {**fixed, **{i: start[0][i] for i in free}}, who)
        if begun < objective - TIE_TOLERANCE:
            chosen = {i: start[0][i] for i in free}
            first = _start_orders(start, len(prob.conflicts), m.box_group)
            objective = begun
    if grid is on_grid:
        bound -= _grid_slack(prob, who)
    stats = SolverStats(
        strategy=cfg.strategy,
        solver=cfg.solver,
        status=status,
        objective=objective,
        best_bound=bound,
        gap=relative_gap(objective, bound),
        solve_time_s=elapsed,
        variables=n_vars,
        binaries=len(m.binaries) + len(route_bins) + len(m.chooser),
        constraints=n_cons,
        solves=1,
    )
    return chosen, first, stats


def _tie_limit(prob: Problem, limit: float) -> float:
    """The tie-breaking LP's time limit [s]: its search's ``limit``, at least :data:`TIE_LIMIT`,
    but not past the whole ``schedule.time_limit`` (:attr:`Problem.finish`), and at least
    :data:`~.problem.LEAST_LIMIT` (``limit`` where that is less). Should it stop short, the
    search's solution stands."""
    return max(min(max(limit, TIE_LIMIT), prob.finish - time.perf_counter()), min(LEAST_LIMIT, limit))


def _start_kept(
    m: _Milp, prob: Problem, free: list[int], fixed: dict[int, TrackPlan], who: list[int], start,
    bound: float, elapsed: float,
) -> tuple[dict[int, TrackPlan], NDArray[np.int8], SolverStats]:
    """The plan of a solve that stopped before it took up its start: the start, with HiGHS's
    dual ``bound`` [s] (it holds for every timetable of the model, the start's included)."""
    cfg, model = prob.cfg, m.model
    chosen = {i: start[0][i] for i in free}
    objective = objective_value(prob, {**fixed, **chosen}, who)
    stats = SolverStats(
        cfg.strategy, cfg.solver, stopped_at(model, cfg.solver), objective, bound,
        relative_gap(objective, bound), elapsed, len(model.variables()), len(m.binaries),
        model.numConstraints(), 1,
    )
    return chosen, _start_orders(start, len(prob.conflicts), m.box_group), stats


def _build_and_solve(
    prob: Problem, free, fixed, who, orders, start, budget: tuple[float, float], allowed, rnd
):
    """The model of :func:`solve_milp` with its data through ``rnd``, solved within ``budget``
    ``(since, limit)``: ``limit`` seconds from ``time.perf_counter()`` ``since``, the model's
    building included and as long again left for the tie-breaking LP (the search at least
    :data:`~.problem.LEAST_LIMIT`, less if the limit is less). Returns (model, status, bound,
    seconds of the solve)."""
    cfg = prob.cfg
    # CBC reports its solution to six decimals; a margin on every time constraint keeps the
    # rounded solution feasible, so that it still verifies. HiGHS reports full precision.
    guard = 1e-5 if cfg.solver == "cbc" else 0.0
    model = pulp.LpProblem("schedule", pulp.LpMinimize)
    m = _Milp(model, *_add_routes(model, prob, free, allowed, guard, rnd))
    _add_boxes(m, prob, fixed, orders, guard, rnd)
    _add_objective(m, prob, who, rnd)
    first_values = _start_values(m, prob, free, who, start)
    t0 = time.perf_counter()
    since, limit = budget
    least = min(LEAST_LIMIT, limit)
    # the tie-breaking LP after the search takes about as long as the model took to build (5.2 s
    # against 6.5 s on the 100-drone forest): the search leaves it that much of the limit
    until = since + limit - (t0 - since)
    model.solve(make_solver(cfg, max(until - t0, least), first_values, (until, least)))
    elapsed = time.perf_counter() - t0
    status, bound = solve_status(model, cfg.solver)
    return m, status, bound, elapsed


ARRIVAL_SLACK = 2.5 * QUANTUM
"""[s] How much later an arrival is in the model than in the flight it stands for (the duration
rounded up to the grid; a fixed-speed drone's last key also covers its first leg's rounding)."""


def _grid_slack(prob: Problem, who: list[int]) -> float:
    """How much the model's objective can exceed the flights' for one plan, so that HiGHS's bound
    on the model, less this, bounds the flights' objective of every timetable of the model."""
    w = prob.weights
    per_drone = w.get("total_time", 0.0) + w.get("sum_of_arrivals", 0.0)
    return ARRIVAL_SLACK * (w.get("makespan", 0.0) + w.get("first_arrival", 0.0) + len(who) * per_drone)


def _add_routes(model, prob: Problem, free: list[int], allowed, guard: float, rnd) -> tuple[dict, dict]:
    """The tracks of the free drones' usable routes (allowed, and flyable alone in the window)
    and their route binaries, ``sum_r x_{i,r} = 1`` (the constant 1 for a single route)."""
    keys = prob.keys
    tracks: dict[int, Track] = {}
    pick: dict[int, object] = {}
    for i in free:
        mine = [k for k in keys.of(i) if i not in (allowed or {}) or keys.tracks[k][1] in allowed[i]]
        usable = [k for k in mine if track_feasible(prob, k)]
        if not usable:
            _raise_unusable(prob, i, mine)
        if len(usable) == 1:
            pick[usable[0]] = 1
        else:
            for k in usable:
                pick[k] = model.add_variable(f"x_{i}_{keys.tracks[k][1]}", cat=pulp.LpBinary)
            model += pulp.lpSum(pick[k] for k in usable) == 1, f"one_route_{i}"
        for k in usable:  # after the route binaries, as the variables have always been made
            tracks[k] = Track(model, prob, k, guard, rnd)
    return tracks, pick


def _raise_unusable(prob: Problem, i: int, mine: list[int]) -> None:
    """Raise for drone ``i`` with none of its tracks ``mine`` usable: RunFailure when one cannot
    be flown as modelled, else InfeasibleError (even alone it misses its window)."""
    d = prob.scenario.drones[i]
    why = [prob.unflyable[k] for k in mine if k in prob.unflyable]
    if why:
        raise RunFailure(why[0])
    raise InfeasibleError(
        f"drone {d.id}: even flying alone at full speed it cannot meet its window "
        f"(earliest departure {d.earliest_departure:g} s, least flight time "
        f"{min(prob.durations[k] for k in mine):.2f} s, "
        f"latest_departure {d.latest_departure:g} s, "
        f"latest_arrival {d.latest_arrival:g} s)",
        status="infeasible",
    )


def _add_boxes(m: _Milp, prob: Problem, fixed: dict[int, TrackPlan], orders, guard: float, rnd) -> None:
    """The disjunction of every box with a free drone, on its group's order binary ``y``:

        up_i(a2) + tau - lo_j(b1) <= M1 (1 - y) + M1 o,   up_j(b2) + tau - lo_i(a1) <= M2 y + M2 o

    ``o = 2 - x_i - x_j``, ``M`` the left side's upper bound (at least 0), ``tau`` the buffer.
    The rows are written as PuLP's expressions would make them (the same terms in the same
    order, the same constants), from the key times' terms (:meth:`Track.up`), without building
    an expression per sum: a hundredfold fewer Python calls on a large model."""
    model, tracks, keys = m.model, m.tracks, prob.keys
    fixed_track = {keys.track(i, p.route): p for i, p in fixed.items()}

    seen: dict[int, tuple[FloatArray, FloatArray]] = {}  # a fixed track's times, once

    def fixed_times(k: int) -> tuple[FloatArray, FloatArray]:
        if k not in seen:
            seen[k] = model_times(prob, k, fixed_track[k], rnd)
        return seen[k]

    def fixed_up(k: int, q: int) -> float:
        return float(fixed_times(k)[0][q])

    def fixed_lo(k: int, q: int) -> float:
        return float(fixed_times(k)[1][q])

    ups: dict[tuple[int, int], tuple] = {}  # a key point's time as (variables, constant), once
    los: dict[tuple[int, int], tuple] = {}

    def up(k: int, q: int) -> tuple:
        if (k, q) not in ups:
            ups[k, q] = tracks[k].up(q) if k in tracks else ((), fixed_up(k, q))
        return ups[k, q]

    def lo(k: int, q: int) -> tuple:
        if (k, q) not in los:
            los[k, q] = tracks[k].lo(q) if k in tracks else ((), fixed_lo(k, q))
        return los[k, q]

    def ub_up(k: int, q: int) -> float:
        return float(tracks[k].ub_up[q]) if k in tracks else fixed_up(k, q)

    def lb_lo(k: int, q: int) -> float:
        return float(tracks[k].lb_lo[q]) if k in tracks else fixed_lo(k, q)

    free_tracks = np.fromiter(tracks, dtype=np.int64, count=len(tracks))
    touched = np.flatnonzero(np.isin(keys.box_tracks, free_tracks).any(axis=1))  # boxes of a free track
    group = prob.conflicts.group
    for b in touched.tolist():
        ti, tj = (int(x) for x in keys.box_tracks[b])
        if ti not in tracks and ti not in fixed_track or tj not in tracks and tj not in fixed_track:
            continue  # a route not chosen, or a drone not scheduled yet (prioritized)
        g = int(group[b])
        if g not in m.binaries:
            m.binaries[g] = model.add_variable(f"y_{g}", cat=pulp.LpBinary)
        y = m.binaries[g]
        if orders is not None and orders[b] != 0:
            y.lowBound = y.upBound = 1 if orders[b] > 0 else 0
        m.box_group[b] = g
        a1, a2, b1, b2 = (int(x) for x in keys.box_keys[b])
        # fixed-speed times are exact; a multirotor's holds are realized to about 1e-12 s
        exact = ti not in prob.timings and tj not in prob.timings
        tau = prob.cfg.time_gap + guard + (0.0 if exact else GUARD)
        m1 = max(ub_up(ti, a2) + tau - lb_lo(tj, b1), 0.0)
        m2 = max(ub_up(tj, b2) + tau - lb_lo(ti, a1), 0.0)
        # o = 2 - x_i - x_j: its route binaries, and its constant (0 when both routes are chosen)
        off = tuple(x for x in (m.pick.get(ti, 1), m.pick.get(tj, 1)) if not isinstance(x, int))
        c_off = len(off)
        _add_row(model, up(ti, a2), lo(tj, b1), tau, (y, m1), (off, m1), m1 + m1 * c_off, f"box_{b}_i_first")
        _add_row(model, up(tj, b2), lo(ti, a1), tau, (y, -m2), (off, m2), m2 * c_off, f"box_{b}_j_first")


def _add_row(model, late: tuple, early: tuple, tau: float, y: tuple, off: tuple, rhs: float, name: str):
    """``late + tau - early + c y + M (x_i + x_j) <= rhs`` (``y = (y, c)``, ``off = ((x_i, x_j),
    M)``, the times as (variables, constant)), the terms of a zero ``M`` left out as PuLP's
    arithmetic leaves them."""
    e = pulp.LpAffineExpression()
    for v in late[0]:
        e[v] = 1
    for v in early[0]:
        e[v] = e[v] - 1 if v in e else -1
    if off[1] != 0:
        e[y[0]] = y[1]
        for x in off[0]:
            e[x] = off[1]
    e.constant = ((late[1] + tau) - early[1]) - rhs
    model.addConstraint(pulp.LpConstraint(e, pulp.LpConstraintLE), name)


def _add_objective(m: _Milp, prob: Problem, who: list[int], rnd) -> None:
    """The arrivals, departures and weighted objective of the drones ``who``:

        w_mk C_max + w_tt sum_i (t_{i,n} - t_{i,0}) + w_sa sum_i t_{i,n} + w_fa C_first

    over several routes ``t_{i,n} >= t_{i,r,n} - ub t_{i,r,n} (1 - x_{i,r})`` (and the departure
    alike, with the horizon); ``C_max >= t_{i,n}``; ``C_first >= t_{i,n} - ub t_{i,n} (1 - z_i)``."""
    model, tracks, pick, keys = m.model, m.tracks, m.pick, prob.keys
    arrival, departure, arrival_ub = m.arrival, m.departure, {}
    for i in who:
        mine = [k for k in keys.of(i) if k in tracks]
        arrival_ub[i] = max(float(tracks[k].ub_up[-1]) for k in mine)
        if len(mine) == 1:
            arrival[i], departure[i] = tracks[mine[0]].arrival, tracks[mine[0]].departure
            continue
        low = rnd(min(float(prob.durations[k]) + prob.drone(k).earliest_departure for k in mine), -1)
        arrival[i] = model.add_variable(f"arrival_{i}", lowBound=low)
        departure[i] = model.add_variable(f"departure_{i}", lowBound=0)
        for k in mine:
            r = keys.tracks[k][1]
            model += (
                arrival[i] >= tracks[k].arrival - float(tracks[k].ub_up[-1]) * (1 - pick[k]),
                f"arrival_{i}_{r}",
            )
            model += departure[i] <= tracks[k].departure + prob.horizon * (1 - pick[k]), f"departure_{i}_{r}"
    terms = []
    w = prob.weights
    if "makespan" in w:
        cmax = model.add_variable("makespan", lowBound=0)
        for i in who:
            model += cmax >= arrival[i], f"makespan_{i}"
        terms.append(w["makespan"] * cmax)
    if "total_time" in w:
        terms.append(w["total_time"] * pulp.lpSum(arrival[i] - departure[i] for i in who))
    if "sum_of_arrivals" in w:
        terms.append(w["sum_of_arrivals"] * pulp.lpSum(arrival[i] for i in who))
    if "first_arrival" in w:
        # min_i t_{i,n}: one binary z_i picks the drone that lands first; cfirst >= t_{i,n} binds
        # only for it (big-M from t_{i,n}'s own upper bound)
        cfirst = model.add_variable("first_arrival", lowBound=0)
        m.chooser = [model.add_variable(f"z_first_{i}", cat=pulp.LpBinary) for i in who]
        model += pulp.lpSum(m.chooser) == 1, "one_lands_first"
        for i, z in zip(who, m.chooser):
            model += cfirst >= arrival[i] - arrival_ub[i] * (1 - z), f"first_arrival_{i}"
        terms.append(w["first_arrival"] * cfirst)
    m.primary = pulp.lpSum(terms)
    model += m.primary


def _start_values(m: _Milp, prob: Problem, free: list[int], who: list[int], start) -> dict[str, float]:
    """HiGHS's first solution by variable name, from ``start`` (empty without one): its orders
    and plans; order binaries it does not set are 0."""
    first_values: dict[str, float] = {}
    if start is None:
        return first_values
    plans0, orders0 = start
    for b, g in m.box_group.items():
        if orders0[b] != 0:
            first_values[m.binaries[g].name] = 1.0 if orders0[b] > 0 else 0.0
    for i in free:
        if i in plans0:
            _start_drone(m, prob, i, plans0[i], first_values)
    for g in m.binaries.values():
        first_values.setdefault(g.name, 0.0)
    arrivals0 = {i: _model_arrival(m, prob, i, plans0[i]) for i in who if i in plans0}
    if len(arrivals0) == len(who):
        if "makespan" in prob.weights:
            first_values["makespan"] = max(arrivals0.values())
        if "first_arrival" in prob.weights:
            lead = min(arrivals0, key=arrivals0.get)
            first_values["first_arrival"] = arrivals0[lead]
            for i, z in zip(who, m.chooser):
                first_values[z.name] = 1.0 if i == lead else 0.0
    return first_values


def _start_drone(m: _Milp, prob: Problem, i: int, p0: TrackPlan, first_values: dict[str, float]) -> None:
    """Drone ``i``'s share of the first solution, from its plan ``p0``: route binaries, the
    variables of every route, its arrival and departure."""
    keys = prob.keys
    for k in keys.of(i):
        if k in m.tracks:
            mine = keys.tracks[k][1] == p0.route
            if not isinstance(m.pick[k], int):
                first_values[m.pick[k].name] = 1.0 if mine else 0.0
            # a route not taken: anything its window allows (its boxes are off)
            first_values.update(m.tracks[k].start_values(p0) if mine else m.tracks[k].idle_values())
    if isinstance(m.arrival[i], pulp.LpVariable) if i in m.arrival else False:
        first_values[m.arrival[i].name] = _model_arrival(m, prob, i, p0)
        first_values[m.departure[i].name] = p0.departure


def _model_arrival(m: _Milp, prob: Problem, i: int, p0: TrackPlan) -> float:
    """Drone ``i``'s arrival in the model for its plan ``p0`` (later than the flown one by the
    grid's rounding): a start must meet the model's own constraints."""
    k = prob.keys.track(i, p0.route)
    return m.tracks[k].arrival_of(p0) if k in m.tracks else p0.arrival


def _start_orders(start, n_boxes: int, box_group: dict[int, int]) -> NDArray[np.int8]:
    """The passing orders of ``start`` on the boxes in the model, 0 on the others."""
    return np.where(np.isin(np.arange(n_boxes), list(box_group)), start[1], 0).astype(np.int8)


def _raise_no_timetable(model, prob: Problem, free: list[int], status: str, limit: float) -> None:
    """Raise for a solve without a timetable: RunFailure when the solver stopped without proving
    that none exists, else InfeasibleError naming the free drones' deadlines."""
    scenario, cfg = prob.scenario, prob.cfg
    deadlines = [
        f"{scenario.drones[i].id} (latest_departure {scenario.drones[i].latest_departure:g} s, "
        f"latest_arrival {scenario.drones[i].latest_arrival:g} s)"
        for i in free
        if math.isfinite(scenario.drones[i].latest_arrival)
        or math.isfinite(scenario.drones[i].latest_departure)
    ]
    if status == "no_solution":
        where = (
            f"at schedule.node_limit {cfg.node_limit}"
            if stopped_at(model, cfg.solver) == "node_limit"
            else f"in {limit:.3g} s of the stage's schedule.time_limit {cfg.time_limit:g} s"
        )
        raise SearchStopped(
            f"{cfg.solver} stopped ({solver_said(model, cfg.solver)}) without a timetable and "
            f"without proving that none exists ({where}): raise the limit or use "
            "schedule.strategy=prioritized"
        )
    what = "conflict boxes" + (" and line-of-sight couplings" if scenario.couplings else "")
    raise InfeasibleError(
        f"no timetable keeps every pair out of its {what} within the deadlines of "
        + (", ".join(deadlines) if deadlines else "the drones (check the time windows)"),
        status=status,
    )


def _break_ties(m: _Milp, cfg: ScheduleConfig, limit: float, route_bins: list) -> float:
    """Second, lexicographic pass; returns its solve time [s]. With the passing orders and routes
    fixed and the objective held at the value found, land every drone as early as it can and
    hold as little as it can (a wait on the ground costs nothing in the air): an LP, which makes
    the timetable unique, hence deterministic. It minimises

        sum_multirotor (t_n + sum_j w_j) + sum_fixed-speed (sum_q t_q + n (t_1 - t_0))

    (a fixed-speed drone's hold in the air costs more than a later take-off)."""
    model, primary = m.model, m.primary
    value = float(pulp.value(primary))
    for y in [*m.binaries.values(), *m.chooser, *route_bins]:
        y.lowBound = y.upBound = round(y.value() or 0.0)
    model += primary <= value + 1e-7 * max(1.0, abs(value)), "hold_objective"
    tie = []
    for tr in m.tracks.values():
        tie += tr.tie_terms()
    model.setObjective(pulp.lpSum(tie))
    found = {v.name: v.varValue for v in model.variables()}
    t0 = time.perf_counter()
    # an LP: it gets _tie_limit; should it stop short, the first pass's solution stands (it
    # meets every constraint; only the ties stay unbroken)
    model.solve(make_solver(cfg, limit, {}))
    elapsed = time.perf_counter() - t0
    tie_status = solve_status(model, cfg.solver)[0]
    kept = False  # the search's own solution stands
    if tie_status == "infeasible":
        # the orders rounded from the solver's binaries (feasible to its tolerance) cannot quite
        # hold its objective: time them afresh, the orders fixed, for the objective alone
        del model.constraints["hold_objective"]
        model.setObjective(primary)
        model.solve(make_solver(cfg, limit, {}))
        tie_status = solve_status(model, cfg.solver)[0]
        if tie_status == "infeasible":
            # still not: a big-M times the binaries' integrality tolerance (1e-9 of them) is
            # what the search's solution can have over the rounded orders (9e-8 s seen at 200
            # drones). Where that is within the GUARD every multirotor's box keeps to spare, the
            # search's solution stands, as when the tie LP stops short, and the verifier checks
            # the plan made of it; a larger miss fails as before
            excess = _rounded_excess(m, found, route_bins)
            if excess > GUARD:
                said = pulp.LpStatus[model.status]
                raise RunFailure(
                    f"the tie-breaking pass of the {cfg.solver} solve failed (status {said}; the "
                    f"search's timetable misses a row by {excess:.3g} s with its orders rounded)"
                )
            kept = True
    if tie_status == "no_solution" or kept:
        for v in model.variables():
            v.varValue = found[v.name]
    return elapsed


def _rounded_excess(m: _Milp, found: dict[str, float], route_bins: list) -> float:
    """The most [s] a row of the model misses by at the values ``found`` with the binaries
    rounded (0 where every row holds)."""
    value = {name: x or 0.0 for name, x in found.items()}
    for y in [*m.binaries.values(), *m.chooser, *route_bins]:
        value[y.name] = float(round(value.get(y.name, 0.0)))
    worst = 0.0
    for row in m.model.constraints():
        lhs = row.constant + sum(c * value[v.name] for v, c in row.items())
        le, ge = row.sense == pulp.LpConstraintLE, row.sense == pulp.LpConstraintGE
        worst = max(worst, lhs if le else -lhs if ge else abs(lhs))
    return worst


def _read_back(m: _Milp, prob: Problem, free: list[int], fixed: dict[int, TrackPlan]):
    """The solution: each free drone's plan on its chosen route, and the passing order of each
    box of the model between chosen tracks (1: ``i`` first, -1: ``j`` first; 0 elsewhere)."""
    keys = prob.keys
    chosen: dict[int, TrackPlan] = {}
    for i in free:
        for k in keys.of(i):
            if k in m.tracks and (isinstance(m.pick[k], int) or round(m.pick[k].value() or 0.0) == 1):
                chosen[i] = m.tracks[k].plan(prob, keys.tracks[k][1])
                break
    first = np.zeros(len(prob.conflicts), dtype=np.int8)
    chosen_tracks = {keys.track(i, p.route) for i, p in {**fixed, **chosen}.items()}
    for b, g in m.box_group.items():
        if set(int(x) for x in keys.box_tracks[b]) <= chosen_tracks:
            first[b] = 1 if (m.binaries[g].value() or 0.0) > 0.5 else -1
    return chosen, first


def _start_fits(start, free: list[int], orders, box_group: dict[int, int]) -> bool:
    """Whether ``start`` is a whole solution of this model: a plan for every free drone, and the
    passing orders that ``orders`` fixes."""
    if start is None or not all(i in start[0] for i in free):
        return False
    if orders is None:
        return True
    return all(orders[b] == 0 or start[1][b] == orders[b] for b in box_group)


def objective_value(prob: Problem, chosen: dict[int, TrackPlan], who: list[int]) -> float:
    arr = np.array([chosen[i].arrival for i in who])
    dep = np.array([chosen[i].departure for i in who])
    w = prob.weights
    return float(
        w.get("makespan", 0.0) * arr.max()
        + w.get("total_time", 0.0) * (arr - dep).sum()
        + w.get("sum_of_arrivals", 0.0) * arr.sum()
        + w.get("first_arrival", 0.0) * arr.min()
    )
