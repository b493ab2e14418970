"""Stage ``schedule``: when each drone passes each point of its fixed path.

**Key points.** Drone ``i``'s key points are its waypoints and every boundary of its conflict
boxes (``a1``, ``a2`` as the box's first drone, ``b1``, ``b2`` as its second), sorted by arc
length ``s_{i,0} = 0 < ... < s_{i,n} = L_i``. The decision variables are the times
``t_{i,k}``; between consecutive key points the drone flies straight at constant speed, so
``t_{i,0}`` is its departure and ``t_{i,n}`` its arrival.

**Constraints** of the MILP:

* speed: ``t_{i,k+1} - t_{i,k} >= (s_{i,k+1} - s_{i,k}) / v_max`` (and ``<= .../v_min`` when
  the drone has a least speed); a multirotor may slow down, so by default there is no upper
  bound;
* acceleration (reachability from and to rest under ``a_max``):
  ``t_{i,k} - t_{i,0} >= tau(s_{i,k})``, ``t_{i,n} - t_{i,k} >= tau(L_i - s_{i,k})`` and
  ``t_{i,n} - t_{i,0} >= T(L_i)``, with ``tau(s) = s / v + v / (2 a)`` (``sqrt(2 s / a)`` on the
  accelerating part) and the rest-to-rest trapezoid time ``T(L) = L / v + v / a`` (``2
  sqrt(L / a)`` for short paths). These are necessary conditions; the trajectory stage makes
  and verifies the smooth motion;
* windows: ``earliest_departure <= t_{i,0} <= latest_departure``, ``t_{i,n} <= latest_arrival``;
* every box ``b`` of pair ``(i, j)``, with binary ``y_b`` (1: i passes first) and buffer
  ``tau_b >= 0``::

      t_i(a2) + tau_b - t_j(b1) <= M1_b (1 - y_b)
      t_j(b2) + tau_b - t_i(a1) <= M2_b y_b

  with ``M1_b = ub(t_i(a2)) + tau_b - lb(t_j(b1))`` and ``M2_b`` alike, from the variables'
  own bounds. Those bounds come from the horizon ``H = max(latest departure, deadline or
  earliest departure) + sum_i (T(L_i) + tau_b)``, within which the drones can always fly one
  after another: ``lb(t_{i,k}) = e_i + tau(s_{i,k})``, ``ub(t_{i,k}) = H - tau(L_i - s_{i,k})``.

**Objectives**: ``makespan`` ``max_i t_{i,n}``, ``total_time`` ``sum_i (t_{i,n} - t_{i,0})``,
``sum_of_arrivals`` ``sum_i t_{i,n}``, ``first_arrival`` ``min_i t_{i,n}`` (one more binary per
drone picks the one that lands first: ``F >= t_{i,n} - ub(t_{i,n}) (1 - z_i)``, ``sum_i z_i = 1``),
or a weighted sum. Ties are broken lexicographically:
with the passing orders fixed and the objective held at its optimum, an LP moves every key time
as early as it can go, so the timetable is unique (deterministic) and drones fly early and wait
last.

**Strategies**: ``milp`` (the model above), ``prioritized`` (drones in priority order, each
solved with the earlier ones fixed: the least delay that clears their boxes), ``none``
(everyone leaves at its earliest departure at full speed; shows what goes wrong).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pulp
from numpy.typing import NDArray

from ..errors import ConfigError, InfeasibleError, RunFailure
from ..scenario import OBJECTIVES, Scenario, objective_weights, parse_objective
from ..verify import Motion, Verification, min_time_from_rest, rest_to_rest_time, verify
from .conflicts import ConflictSet
from .paths import PathSet

FloatArray = NDArray[np.float64]
STRATEGIES = ("milp", "prioritized", "none")
_KEY_TOL = 1e-9


@dataclass(frozen=True)
class ScheduleConfig:
    """Settings of the ``schedule`` stage."""

    strategy: Literal["milp", "prioritized", "none"] = "milp"
    """How the timetable is decided (see the module docstring)."""
    objective: str = ""
    """Empty: the scenario's ``objective`` (makespan by default); otherwise ``makespan``,
    ``total_time``, ``sum_of_arrivals``, ``first_arrival`` or a weighted mix such as
    ``makespan:1,total_time:0.1``."""
    buffer: float = 0.0
    """Time buffer ``tau_b`` between one drone leaving a box and the other entering it [s]."""
    solver: Literal["highs", "cbc"] = "highs"
    """MILP solver: HiGHS (through highspy) or CBC (bundled with PuLP)."""
    time_limit: float = 60.0
    """Solver time limit per solve [s]; at the limit the best timetable found is used, and said."""
    mip_gap: float = 1e-4
    """Relative MIP gap at which the solver stops."""
    priority: Literal["length", "order"] = "length"
    """Order of the prioritized strategy: decreasing path length, or scenario order."""
    split: bool = True
    """Solve the MILP of each connected component of the conflict graph (drones joined by a
    box or a coupling) on its own, when the objective allows it (makespan, total time, sum of
    arrivals): the same optimum, in smaller problems."""
    warm_start: int = 100
    """Give HiGHS the prioritized timetable as its first solution when a component has at least
    this many passing-order binaries (box groups; 0: never). Small problems solve to optimality
    without it."""
    compare: bool = True
    """Also compute the other strategies for the comparison table (``strategies.csv``)."""
    key_snap: float = 1.0
    """Box boundaries within this distance of a key point snap onto it, growing the box [m]."""

    def __post_init__(self) -> None:
        if self.objective:
            object.__setattr__(
                self, "objective", parse_objective(self.objective, "schedule.objective", ConfigError)
            )
        if not (self.buffer >= 0 and math.isfinite(self.buffer)):
            raise ConfigError(f"schedule.buffer must be >= 0, got {self.buffer}")
        if self.warm_start < 0:
            raise ConfigError(f"schedule.warm_start must be >= 0 binaries (0: never), got {self.warm_start}")
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise ConfigError(f"schedule.time_limit must be positive, got {self.time_limit}")
        if not (0 <= self.key_snap <= 100):
            raise ConfigError(f"schedule.key_snap must be in [0, 100], got {self.key_snap}")
        if not 0 <= self.mip_gap < 1:
            raise ConfigError(f"schedule.mip_gap must be in [0, 1), got {self.mip_gap}")


@dataclass(frozen=True)
class Timetable:
    """Times at every key point of every drone, in scenario order."""

    drone_ids: tuple[str, ...]
    s: tuple[FloatArray, ...]
    """Per drone, (n_k,) [m] arc length of each key point, from 0 to the path length."""
    t: tuple[FloatArray, ...]
    """Per drone, (n_k,) [s] time at each key point, strictly increasing."""
    points: tuple[FloatArray, ...]
    """Per drone, (n_k, 3) [m] position of each key point."""

    def __post_init__(self) -> None:
        for s, t, p in zip(self.s, self.t, self.points):
            if not (s.shape == t.shape and p.shape == (len(s), 3) and len(s) >= 2):
                raise ValueError("Timetable: s (n,), t (n,) and points (n, 3) per drone")

    @property
    def departures(self) -> FloatArray:
        return np.array([t[0] for t in self.t])

    @property
    def arrivals(self) -> FloatArray:
        return np.array([t[-1] for t in self.t])

    def motions(self) -> list[Motion]:
        return [Motion(d, t, p) for d, t, p in zip(self.drone_ids, self.t, self.points)]


@dataclass(frozen=True)
class SolverStats:
    """How the timetable was found."""

    strategy: str
    solver: str
    """``highs``, ``cbc`` or ``-`` (no solver)."""
    status: str
    """``optimal``, ``time_limit`` (best found at the limit), ``feasible`` or ``infeasible``."""
    objective: float
    """Objective value, tie-break term excluded [s]."""
    best_bound: float
    """Solver's best bound on the objective [s]; NaN where the solver does not report it."""
    gap: float
    """Relative gap ``(objective - bound) / objective``; NaN where unknown."""
    solve_time_s: float
    variables: int
    binaries: int
    constraints: int
    solves: int
    """Number of MILP solves (one per drone for ``prioritized``)."""


@dataclass(frozen=True)
class StrategyRow:
    """One row of the strategy comparison."""

    strategy: str
    makespan: float
    total_time: float
    sum_of_arrivals: float
    delay_over_bound: float
    """Makespan minus its lower bound [s]."""
    solve_time_s: float
    separation_violations: int
    clearance_violations: int
    min_separation: float
    status: str
    sight_violations: int = 0
    """Samples where two coupled drones see each other."""


@dataclass(frozen=True)
class ScheduleResult:
    """Output of the ``schedule`` stage."""

    timetable: Timetable
    objective: str
    """The canonical objective that was minimised."""
    box_first: NDArray[np.int8]
    """(n_boxes,) 1: drone i passes first, -1: drone j first, 0: undecided (strategy none)."""
    box_slack: FloatArray
    """(n_boxes,) [s] slack of the chosen side's constraint (negative: violated)."""
    lower_bounds: FloatArray
    """(n_drones,) [s] least flight time ``T(L_i)`` of each drone's own path."""
    earliest: FloatArray
    """(n_drones,) [s] earliest departures."""
    stats: SolverStats
    verification: Verification
    config: ScheduleConfig
    """The settings that made it (a later stage that re-solves starts from them)."""
    comparison: tuple[StrategyRow, ...] = field(default=())
    routes: NDArray[np.int64] | None = None
    """(n_drones,) route of each drone (index into :meth:`PathSet.routes`); None: all 0."""

    def __post_init__(self) -> None:
        if self.routes is None:
            n = len(self.timetable.drone_ids)
            object.__setattr__(self, "routes", np.zeros(n, dtype=np.int64))

    @property
    def makespan(self) -> float:
        return float(self.timetable.arrivals.max())

    @property
    def makespan_bound(self) -> float:
        """Lower bound of the makespan, ``max_i (e_i + T(L_i))`` [s]."""
        return float(np.max(self.earliest + self.lower_bounds))


# ----------------------------------------------------------------------------------------------
# Key points
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Keys:
    tracks: tuple[tuple[int, int], ...]
    """(drone, route) of every track: one per route of every drone."""
    s: tuple[FloatArray, ...]
    """Per track, key arc lengths [m]."""
    points: tuple[FloatArray, ...]
    """Per track, key positions (n, 3) [m]."""
    box_tracks: NDArray[np.int64]
    """(n_boxes, 2) track of drone i and of drone j of each box."""
    box_keys: NDArray[np.int64]
    """(n_boxes, 4) key indices of a1, a2 (on track i) and b1, b2 (on track j)."""

    def of(self, drone: int) -> list[int]:
        """Tracks of a drone, route 0 first."""
        return [k for k, (i, _) in enumerate(self.tracks) if i == drone]


def _key_points(paths: PathSet, conflicts: ConflictSet, snap: float = 0.0) -> _Keys:
    """Key points of every track (a drone on one of its routes), and the key index of each box
    boundary.

    A box's lower boundary (``a1``, ``b1``) within ``snap`` metres above an existing key point
    moves down onto it, an upper boundary (``a2``, ``b2``) within ``snap`` below one moves up onto
    it: the box only grows, so the schedule stays conservative, and no piece of the later
    trajectory is a sliver of a few millimetres.
    """
    n = len(paths.drone_ids)
    tracks = tuple((i, r) for i in range(n) for r in range(len(paths.routes(i))))
    index = {t: k for k, t in enumerate(tracks)}
    lines = [paths.routes(i)[r] for i, r in tracks]
    arcs = [np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))]) for w in lines]
    keys: list[list[float]] = [list(a) for a in arcs]
    # boundaries per track: (value, is_lower, box, slot)
    bounds: list[list[tuple[float, bool, int, int]]] = [[] for _ in tracks]
    box_tracks = np.zeros((len(conflicts), 2), dtype=np.int64)
    boxes = zip(conflicts.pairs, conflicts.routes, conflicts.a, conflicts.b)
    for b, ((i, j), (ri, rj), a, bb) in enumerate(boxes):
        ti, tj = index[(int(i), int(ri))], index[(int(j), int(rj))]
        box_tracks[b] = ti, tj
        bounds[ti] += [(float(a[0]), True, b, 0), (float(a[1]), False, b, 1)]
        bounds[tj] += [(float(bb[0]), True, b, 2), (float(bb[1]), False, b, 3)]
    snapped = np.zeros((len(conflicts), 4))
    for k in range(len(tracks)):
        length = arcs[k][-1]
        have = np.array(keys[k])
        added: list[float] = []
        for value, lower, b, slot in sorted(bounds[k]):
            value = min(max(value, 0.0), length)
            if added:
                have = np.concatenate([have, added])
                added = []
            if lower:
                below = have[(have <= value + _KEY_TOL) & (have >= value - snap)]
                value = float(below.max()) if below.size else value
            else:
                above = have[(have >= value - _KEY_TOL) & (have <= value + snap)]
                value = float(above.min()) if above.size else value
            if not np.any(np.abs(have - value) <= _KEY_TOL):
                keys[k].append(value)
                added.append(value)
            snapped[b, slot] = value
    s_all, p_all = [], []
    for k in range(len(tracks)):
        length = arcs[k][-1]
        vals = np.unique(np.clip(np.array(keys[k]), 0.0, length))
        vals = vals[np.r_[True, np.diff(vals) > _KEY_TOL]]
        vals[-1] = length
        s_all.append(vals)
        p_all.append(_point_at(lines[k], arcs[k], vals))
    box_keys = np.zeros((len(conflicts), 4), dtype=np.int64)
    for b in range(len(conflicts)):
        owners = (box_tracks[b, 0],) * 2 + (box_tracks[b, 1],) * 2
        box_keys[b] = [_nearest(s_all[owners[q]], snapped[b, q]) for q in range(4)]
    return _Keys(tracks, tuple(s_all), tuple(p_all), box_tracks, box_keys)


def _nearest(values: FloatArray, x: float) -> int:
    return int(np.argmin(np.abs(values - x)))


def _point_at(waypoints: FloatArray, arcs: FloatArray, s: FloatArray) -> FloatArray:
    """Positions (k, 3) at arc lengths ``s`` along a polyline; waypoints are hit exactly."""
    out = np.stack([np.interp(s, arcs, waypoints[:, c]) for c in range(3)], axis=1)
    for idx, value in enumerate(s):
        hit = np.flatnonzero(np.abs(arcs - value) <= _KEY_TOL)
        if hit.size:
            out[idx] = waypoints[hit[0]]
    return out


def least_time(drone, s: FloatArray) -> FloatArray:
    """Least time to cover arc length ``s`` from the start [s]: ``s / v`` for a fixed-speed
    drone (it is at speed from the start), :func:`min_time_from_rest` for a multirotor."""
    if drone.fixed_speed:
        return np.maximum(np.asarray(s, dtype=float), 0.0) / drone.v_max
    return min_time_from_rest(s, drone.v_max, drone.a_max)


def least_flight_time(drone, length: float) -> float:
    """Least flight time over a path of ``length`` [s]: ``L / v`` fixed-speed, else
    :func:`rest_to_rest_time`."""
    if drone.fixed_speed:
        return length / drone.v_max
    return rest_to_rest_time(length, drone.v_max, drone.a_max)


# ----------------------------------------------------------------------------------------------
# The model
# ----------------------------------------------------------------------------------------------


@dataclass
class _Problem:
    scenario: Scenario
    keys: _Keys
    conflicts: ConflictSet
    cfg: ScheduleConfig
    weights: dict[str, float]
    lengths: FloatArray
    """(n_tracks,) [m]"""
    lower_bounds: FloatArray
    """(n_tracks,) [s] least flight time of each track."""
    horizon: float
    runs: dict = field(default_factory=dict)
    """Strategy results already computed on this problem (the prioritized plan serves both as
    the MILP's start and as a row of the comparison)."""

    def drone(self, track: int):
        return self.scenario.drones[self.keys.tracks[track][0]]


def _problem(scenario: Scenario, paths: PathSet, conflicts: ConflictSet, cfg: ScheduleConfig) -> _Problem:
    keys = _key_points(paths, conflicts, cfg.key_snap)
    lengths = np.array([s[-1] for s in keys.s])
    lbs = np.array([least_flight_time(scenario.drones[i], L) for L, (i, _) in zip(lengths, keys.tracks)])
    start = max(
        [d.earliest_departure for d in scenario.drones]
        + [d.latest_departure for d in scenario.drones if math.isfinite(d.latest_departure)]
        + [d.latest_arrival for d in scenario.drones if math.isfinite(d.latest_arrival)]
    )
    longest = [max(lbs[k] for k in keys.of(i)) for i in range(len(scenario.drones))]
    horizon = start + float(np.sum(longest)) * (2.0 if scenario.couplings else 1.0)
    horizon += cfg.buffer * len(scenario.drones) + 1.0
    objective = cfg.objective or scenario.objective
    return _Problem(
        scenario,
        keys,
        conflicts,
        cfg,
        objective_weights(objective, "objective"),
        lengths,
        lbs,
        horizon,
    )


def _bounds(prob: _Problem, k: int) -> tuple[FloatArray, FloatArray]:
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


def _solve_milp(
    prob: _Problem,
    free: list[int],
    fixed: dict[int, tuple[int, FloatArray]],
    objective_drones: list[int] | None = None,
    orders: NDArray[np.int8] | None = None,
    start: tuple[dict[int, tuple[int, FloatArray]], NDArray[np.int8]] | None = None,
    time_limit: float | None = None,
) -> tuple[dict[int, tuple[int, FloatArray]], NDArray[np.int8], SolverStats]:
    """Build and solve the MILP for the drones in ``free``, with ``fixed`` drones' (route,
    times) as data. Returns the chosen (route, key times) of every free drone.

    A drone with several routes has one binary per route (``sum_r x_{i,r} = 1``); a box of two
    routes binds only when both are chosen (its big-M grows by ``M (2 - x_{i,r} - x_{j,q})``).
    Boxes between two fixed drones are ignored (already decided); boxes between a free and a
    fixed drone constrain the free one only, and only on the fixed drone's chosen route.
    ``orders[b]`` 1 or -1 fixes box ``b``'s passing order (its group's binary); 0 leaves it free.
    ``start``: a (route, times) per drone and passing orders per box to start HiGHS from.
    """
    cfg = prob.cfg
    scenario = prob.scenario
    keys = prob.keys
    # CBC reports its solution to six decimals; a margin on every time constraint keeps the
    # rounded solution feasible, so that it still verifies. HiGHS reports full precision.
    guard = 1e-5 if cfg.solver == "cbc" else 0.0
    model = pulp.LpProblem("schedule", pulp.LpMinimize)
    tvar: dict[int, list] = {}
    lbs: dict[int, FloatArray] = {}
    ubs: dict[int, FloatArray] = {}
    pick: dict[int, object] = {}  # track -> route binary, or 1 for a drone with one route
    for i in free:
        mine = keys.of(i)
        usable = []
        for k in mine:
            lo, hi = _bounds(prob, k)
            if np.any(lo > hi + 1e-9):
                continue
            usable.append(k)
            lbs[k], ubs[k] = lo, np.maximum(hi, lo)
        if not usable:
            d = scenario.drones[i]
            raise InfeasibleError(
                f"drone {d.id}: even flying alone at full speed it cannot meet its window "
                f"(earliest departure {d.earliest_departure:g} s, least flight time "
                f"{min(prob.lower_bounds[k] for k in mine):.2f} s, "
                f"latest_departure {d.latest_departure:g} s, "
                f"latest_arrival {d.latest_arrival:g} s)",
                status="infeasible",
            )
        if len(usable) == 1:
            pick[usable[0]] = 1
        else:
            for k in usable:
                pick[k] = model.add_variable(f"x_{i}_{keys.tracks[k][1]}", cat=pulp.LpBinary)
            model += pulp.lpSum(pick[k] for k in usable) == 1, f"one_route_{i}"
        d = scenario.drones[i]
        for k in usable:
            lo, hi = lbs[k], ubs[k]
            tvar[k] = [
                model.add_variable(
                    f"t_{i}_{keys.tracks[k][1]}_{q}", lowBound=float(lo[q]), upBound=float(hi[q])
                )
                for q in range(len(lo))
            ]
            s = keys.s[k]
            L = prob.lengths[k]
            t = tvar[k]
            for q in range(len(s) - 1):
                ds = float(s[q + 1] - s[q])
                name = f"{i}_{keys.tracks[k][1]}_{q}"
                if d.fixed_speed and q > 0:
                    # at speed all the way; a wait is a hold at the start (a loiter or a
                    # longer first leg, made by the trajectory stage)
                    model += t[q + 1] - t[q] == ds / d.v_max, f"speed_{name}"
                    continue
                model += t[q + 1] - t[q] >= ds / d.v_max + guard, f"speed_{name}"
                if d.v_min > 0:
                    model += t[q + 1] - t[q] <= ds / d.v_min - guard, f"minspeed_{name}"
            if d.fixed_speed:
                continue
            tin = least_time(d, s)
            tout = least_time(d, L - s)
            for q in range(1, len(s) - 1):
                model += t[q] - t[0] >= float(tin[q]) + guard, f"from_rest_{i}_{keys.tracks[k][1]}_{q}"
                model += t[-1] - t[q] >= float(tout[q]) + guard, f"to_rest_{i}_{keys.tracks[k][1]}_{q}"
            rest = f"rest_to_rest_{i}_{keys.tracks[k][1]}"
            model += t[-1] - t[0] >= float(prob.lower_bounds[k]) + guard, rest

    fixed_track = {_track(keys, i, r): times for i, (r, times) in fixed.items()}

    def time_of(k: int, q: int):
        return tvar[k][q] if k in tvar else float(fixed_track[k][q])

    def bound_of(k: int, q: int, upper: bool) -> float:
        if k in tvar:
            return float(ubs[k][q] if upper else lbs[k][q])
        return float(fixed_track[k][q])

    n_boxes = len(prob.conflicts)
    binaries: dict[int, pulp.LpVariable] = {}  # group -> binary
    box_group: dict[int, int] = {}
    tau = cfg.buffer + guard
    for b in range(n_boxes):
        ti, tj = (int(x) for x in keys.box_tracks[b])
        if ti not in tvar and tj not in tvar:
            continue
        if ti not in tvar and ti not in fixed_track or tj not in tvar and tj not in fixed_track:
            continue  # a route not chosen, or a drone not scheduled yet (prioritized)
        g = int(prob.conflicts.group[b])
        if g not in binaries:
            binaries[g] = model.add_variable(f"y_{g}", cat=pulp.LpBinary)
        y = binaries[g]
        if orders is not None and orders[b] != 0:
            y.lowBound = y.upBound = 1 if orders[b] > 0 else 0
        box_group[b] = g
        a1, a2, b1, b2 = (int(x) for x in keys.box_keys[b])
        m1 = max(bound_of(ti, a2, True) + tau - bound_of(tj, b1, False), 0.0)
        m2 = max(bound_of(tj, b2, True) + tau - bound_of(ti, a1, False), 0.0)
        off = 2 - pick.get(ti, 1) - pick.get(tj, 1)  # 0 when both routes are chosen
        model += time_of(ti, a2) + tau - time_of(tj, b1) <= m1 * (1 - y) + m1 * off, f"box_{b}_i_first"
        model += time_of(tj, b2) + tau - time_of(ti, a1) <= m2 * y + m2 * off, f"box_{b}_j_first"

    who = free if objective_drones is None else objective_drones
    arrival, departure, arrival_ub = {}, {}, {}
    for i in who:
        mine = [k for k in keys.of(i) if k in tvar]
        arrival_ub[i] = max(float(ubs[k][-1]) for k in mine)
        if len(mine) == 1:
            arrival[i], departure[i] = tvar[mine[0]][-1], tvar[mine[0]][0]
            continue
        arrival[i] = model.add_variable(f"arrival_{i}", lowBound=min(float(lbs[k][-1]) for k in mine))
        departure[i] = model.add_variable(f"departure_{i}", lowBound=0)
        for k in mine:
            r = keys.tracks[k][1]
            model += arrival[i] >= tvar[k][-1] - float(ubs[k][-1]) * (1 - pick[k]), f"arrival_{i}_{r}"
            model += departure[i] <= tvar[k][0] + prob.horizon * (1 - pick[k]), f"departure_{i}_{r}"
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
    chooser: list[pulp.LpVariable] = []
    if "first_arrival" in w:
        # min_i t_{i,n}: one binary z_i picks the drone that lands first; cfirst >= t_{i,n} binds
        # only for it (big-M from t_{i,n}'s own upper bound)
        cfirst = model.add_variable("first_arrival", lowBound=0)
        chooser = [model.add_variable(f"z_first_{i}", cat=pulp.LpBinary) for i in who]
        model += pulp.lpSum(chooser) == 1, "one_lands_first"
        for i, z in zip(who, chooser):
            model += cfirst >= arrival[i] - arrival_ub[i] * (1 - z), f"first_arrival_{i}"
        terms.append(w["first_arrival"] * cfirst)
    primary = pulp.lpSum(terms)
    model += primary

    limit = cfg.time_limit if time_limit is None else time_limit
    first_values: dict[str, float] = {}
    if start is not None:
        times, orders0 = start
        for b, g in box_group.items():
            if orders0[b] != 0:
                first_values[binaries[g].name] = 1.0 if orders0[b] > 0 else 0.0
        for i in free:
            if i not in times:
                continue
            route, t = times[i]
            for k in keys.of(i):
                if k in tvar:
                    mine = keys.tracks[k][1] == route
                    if not isinstance(pick[k], int):
                        first_values[pick[k].name] = 1.0 if mine else 0.0
                    if mine and len(t) == len(tvar[k]):
                        for var, value in zip(tvar[k], t):
                            first_values[var.name] = float(value)

    def make_solver(with_start: bool = False):
        if cfg.solver == "highs":
            _silence_highs_banner()
            options = dict(msg=False, timeLimit=limit, gapRel=cfg.mip_gap, threads=1)
            return _HiGHS(first_values if with_start else {}, **options)
        with warnings.catch_warnings():
            # PuLP 3.3 deprecates its bundled CBC for PuLP 4; it is still the one CBC that
            # installs with PuLP alone, so keep it and keep the warning out of the user's way.
            warnings.simplefilter("ignore", DeprecationWarning)
            return pulp.PULP_CBC_CMD(msg=False, timeLimit=limit, gapRel=cfg.mip_gap, threads=1)

    t0 = time.perf_counter()
    model.solve(make_solver(with_start=True))
    elapsed = time.perf_counter() - t0

    status, bound = _status(model, cfg.solver)
    if status == "infeasible" or status == "no_solution":
        deadlines = [
            f"{scenario.drones[i].id} (latest_departure {scenario.drones[i].latest_departure:g} s, "
            f"latest_arrival {scenario.drones[i].latest_arrival:g} s)"
            for i in free
            if math.isfinite(scenario.drones[i].latest_arrival)
            or math.isfinite(scenario.drones[i].latest_departure)
        ]
        if status == "no_solution":
            raise RunFailure(
                f"{cfg.solver} stopped ({_solver_said(model, cfg.solver)}) without a timetable and "
                f"without proving that none exists (schedule.time_limit {limit:g} s): raise the "
                "limit or use schedule.strategy=prioritized"
            )
        what = "conflict boxes" + (" and line-of-sight couplings" if scenario.couplings else "")
        raise InfeasibleError(
            f"no timetable keeps every pair out of its {what} within the deadlines of "
            + (", ".join(deadlines) if deadlines else "the drones (check the time windows)"),
            status=status,
        )
    n_vars, n_cons = len(model.variables()), model.numConstraints()
    # Second, lexicographic pass: with the passing orders and routes fixed and the objective held
    # at the value found, move every key time as early as it can go (sum of all times, an LP).
    # This makes the timetable unique, hence deterministic, and has drones fly early and wait
    # last. A fixed-speed drone's hold in the air costs more than a later take-off.
    value = float(pulp.value(primary))
    route_bins = [v for v in pick.values() if not isinstance(v, int)]
    for y in [*binaries.values(), *chooser, *route_bins]:
        y.lowBound = y.upBound = round(y.value() or 0.0)
    model += primary <= value + 1e-7 * max(1.0, abs(value)), "hold_objective"
    tie = []
    for k, t in tvar.items():
        tie.append(pulp.lpSum(t))
        if prob.drone(k).fixed_speed and len(t) > 1:
            tie.append(len(t) * (t[1] - t[0]))
    model.setObjective(pulp.lpSum(tie))
    t0 = time.perf_counter()
    model.solve(make_solver())
    elapsed += time.perf_counter() - t0
    if _status(model, cfg.solver)[0] not in ("optimal", "feasible", "time_limit"):
        raise RunFailure(
            f"the tie-breaking pass of the {cfg.solver} solve failed (status {pulp.LpStatus[model.status]})"
        )
    chosen: dict[int, tuple[int, FloatArray]] = {}
    for i in free:
        for k in keys.of(i):
            if k in tvar and (isinstance(pick[k], int) or round(pick[k].value() or 0.0) == 1):
                times = np.array([v.value() for v in tvar[k]], dtype=float)
                # Solver round-off can put a time a hair outside its bounds or order; restore both.
                chosen[i] = (keys.tracks[k][1], np.clip(times, lbs[k], ubs[k]))
                break
    first = np.zeros(n_boxes, dtype=np.int8)
    chosen_tracks = {_track(keys, i, r) for i, (r, _) in {**fixed, **chosen}.items()}
    for b, g in box_group.items():
        if set(int(x) for x in keys.box_tracks[b]) <= chosen_tracks:
            first[b] = 1 if (binaries[g].value() or 0.0) > 0.5 else -1
    objective = _objective_value(prob, {**fixed, **chosen}, who)
    gap = (objective - bound) / objective if math.isfinite(bound) and objective > 0 else math.nan
    stats = SolverStats(
        strategy=cfg.strategy,
        solver=cfg.solver,
        status=status,
        objective=objective,
        best_bound=bound,
        gap=max(gap, 0.0) if math.isfinite(gap) else gap,
        solve_time_s=elapsed,
        variables=n_vars,
        binaries=len(binaries) + len(route_bins) + len(chooser),
        constraints=n_cons,
        solves=1,
    )
    return chosen, first, stats


def _track(keys: _Keys, drone: int, route: int) -> int:
    return keys.tracks.index((drone, route))


_BANNER_DONE = False


class _HiGHS(pulp.HiGHS):
    """PuLP's HiGHS interface with a (partial) first solution, and a solve that Ctrl-C stops.

    ``start`` maps variable names to values; HiGHS completes and uses it as its first
    incumbent. The solve runs in highspy's solver thread while the main thread waits in steps
    of 0.1 s, so that SIGINT and SIGTERM reach Python at once (a plain ``run()`` holds them
    until HiGHS returns, up to ``schedule.time_limit``); on either the solve is cancelled,
    joined, and the interruption goes on up.
    """

    def __init__(self, start: dict[str, float], **options) -> None:
        super().__init__(**options)
        self.start = start

    def callSolver(self, lp) -> None:  # noqa: N802 (PuLP's name)
        highs = lp.solverModel
        index, value = [], []
        for var in lp.variables():
            if var.name in self.start:
                index.append(var.index)
                value.append(float(self.start[var.name]))
        if index:
            highs.setSolution(len(index), np.array(index, dtype=np.int32), np.array(value))
        highs.HandleUserInterrupt = True  # lets cancelSolve() stop it
        highs.startSolve()
        try:
            finished = False
            while not finished:  # short waits, so that a signal is seen within 0.1 s
                finished, _ = highs.wait(0.1)
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (solver.cli.Terminated)
            highs.cancelSolve()
            highs.joinSolve()
            raise


def _silence_highs_banner() -> None:
    """HiGHS prints a copyright banner on stdout when its first instance is built, whatever the
    options; build that first instance with file descriptor 1 pointed at /dev/null."""
    global _BANNER_DONE
    if _BANNER_DONE:
        return
    import os
    import sys

    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _BANNER_DONE = True


def _status(model: pulp.LpProblem, solver: str) -> tuple[str, float]:
    """(status, best bound) after a solve."""
    if solver == "highs":
        import highspy

        h = model.solverModel
        ms = h.getModelStatus()
        info = h.getInfo()
        has_solution = info.primal_solution_status == 2
        bound = float(info.mip_dual_bound) if info.mip_node_count >= 0 else math.nan
        if ms == highspy.HighsModelStatus.kOptimal:
            return "optimal", bound
        if ms in (highspy.HighsModelStatus.kInfeasible, highspy.HighsModelStatus.kUnboundedOrInfeasible):
            return "infeasible", math.nan
        if ms == highspy.HighsModelStatus.kTimeLimit:
            return ("time_limit" if has_solution else "no_solution"), bound
        return ("feasible" if has_solution else "no_solution"), bound
    status = pulp.LpStatus[model.status]
    if model.sol_status == pulp.LpSolutionOptimal:
        return "optimal", math.nan
    if model.sol_status == pulp.LpSolutionIntegerFeasible:
        return "time_limit", math.nan
    if status == "Infeasible":
        return "infeasible", math.nan
    return "no_solution", math.nan


def _solver_said(model: pulp.LpProblem, solver: str) -> str:
    """The solver's own word for how a solve ended, for messages."""
    if solver == "highs":
        h = model.solverModel
        return str(h.modelStatusToString(h.getModelStatus()))
    return pulp.LpStatus[model.status]


def _objective_value(prob: _Problem, chosen: dict[int, tuple[int, FloatArray]], who: list[int]) -> float:
    arr = np.array([chosen[i][1][-1] for i in who])
    dep = np.array([chosen[i][1][0] for i in who])
    w = prob.weights
    return float(
        w.get("makespan", 0.0) * arr.max()
        + w.get("total_time", 0.0) * (arr - dep).sum()
        + w.get("sum_of_arrivals", 0.0) * arr.sum()
        + w.get("first_arrival", 0.0) * arr.min()
    )


def _full_speed(prob: _Problem, k: int) -> FloatArray:
    """Times at the key points of track k flown at its fastest (rest-to-rest for a multirotor)
    from the drone's earliest departure."""
    d = prob.drone(k)
    s = prob.keys.s[k]
    L = prob.lengths[k]
    T = prob.lower_bounds[k]
    rel = np.maximum(least_time(d, s), T - least_time(d, L - s))
    rel[0], rel[-1] = 0.0, T
    return d.earliest_departure + np.maximum.accumulate(rel)


# ----------------------------------------------------------------------------------------------
# Strategies
# ----------------------------------------------------------------------------------------------


def _priority(prob: _Problem) -> list[int]:
    n = len(prob.scenario.drones)
    if prob.cfg.priority == "order":
        return list(range(n))
    first = [prob.keys.of(i)[0] for i in range(n)]
    return sorted(range(n), key=lambda i: (-prob.lengths[first[i]], prob.scenario.drones[i].id))


def _run_strategy(
    prob: _Problem, strategy: str, orders: NDArray[np.int8] | None = None
) -> tuple[dict[int, tuple[int, FloatArray]], NDArray[np.int8], SolverStats]:
    n = len(prob.scenario.drones)
    if strategy == "none":
        chosen = {i: (0, _full_speed(prob, prob.keys.of(i)[0])) for i in range(n)}
        stats = SolverStats(
            "none",
            "-",
            "feasible",
            _objective_value(prob, chosen, list(range(n))),
            math.nan,
            math.nan,
            0.0,
            0,
            0,
            0,
            0,
        )
        return chosen, np.zeros(len(prob.conflicts), dtype=np.int8), stats
    if strategy == "milp":
        return _milp_by_components(prob, orders)
    if "prioritized" not in prob.runs:
        prob.runs["prioritized"] = _prioritized(prob)
    return prob.runs["prioritized"]


def _prioritized(prob: _Problem) -> tuple[dict[int, tuple[int, FloatArray]], NDArray[np.int8], SolverStats]:
    """The ``prioritized`` strategy: drones in priority order, each with the earlier ones fixed."""
    n = len(prob.scenario.drones)
    cfg = prob.cfg
    fixed: dict[int, tuple[int, FloatArray]] = {}
    first = np.zeros(len(prob.conflicts), dtype=np.int8)
    total_time, worst, variables, binaries, constraints = 0.0, "optimal", 0, 0, 0
    for i in _priority(prob):
        chosen, picked, stats = _solve_milp(prob, [i], fixed, objective_drones=[i])
        fixed[i] = chosen[i]
        first = np.where(picked != 0, picked, first)
        total_time += stats.solve_time_s
        variables += stats.variables
        binaries += stats.binaries
        constraints += stats.constraints
        if stats.status != "optimal":
            worst = stats.status
    stats = SolverStats(
        "prioritized",
        cfg.solver,
        worst,
        _objective_value(prob, fixed, list(range(n))),
        math.nan,
        math.nan,
        total_time,
        variables,
        binaries,
        constraints,
        n,
    )
    return fixed, first, stats


SEPARABLE = {"makespan", "total_time", "sum_of_arrivals"}
"""Objectives whose optimum over the whole fleet is the optimum of each component: the largest
of their makespans, or the sum of their sums."""


def components(prob: _Problem) -> list[list[int]]:
    """The drones joined, directly or through others, by a conflict box or a coupling; each
    component sorted, components in the order of their first drone."""
    n = len(prob.scenario.drones)
    parent = list(range(n))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    links = [tuple(map(int, p)) for p in prob.conflicts.pairs] + [c.drones for c in prob.scenario.couplings]
    for i, j in links:
        a, b = root(i), root(j)
        if a != b:
            parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(root(i), []).append(i)
    return sorted(groups.values(), key=lambda g: g[0])


def _milp_by_components(
    prob: _Problem, orders: NDArray[np.int8] | None
) -> tuple[dict[int, tuple[int, FloatArray]], NDArray[np.int8], SolverStats]:
    """The ``milp`` strategy: one MILP, or one per component (:func:`components`) when
    ``split`` is on and the objective is separable; each started from the prioritized
    timetable when it has ``warm_start`` binaries or more. Each solve has the time limit."""
    cfg = prob.cfg
    n = len(prob.scenario.drones)
    # a max and a sum together do not separate: a component off the makespan would trade its
    # own sum for a makespan that does not count
    separable = set(prob.weights) <= SEPARABLE and (len(prob.weights) == 1 or "makespan" not in prob.weights)
    parts = components(prob) if cfg.split and separable else [list(range(n))]
    orders_total = len(np.unique(prob.conflicts.group)) if len(prob.conflicts) else 0
    big = bool(cfg.warm_start) and orders_total >= cfg.warm_start
    if len(parts) == 1 and not big:
        return _solve_milp(prob, list(range(n)), {}, orders=orders)
    start = None
    if big and cfg.solver == "highs":
        try:
            pri, pri_first, _ = _run_strategy(prob, "prioritized")
            start = (pri, pri_first)
        except InfeasibleError:
            start = None
    box_drones = prob.conflicts.pairs[:, 0] if len(prob.conflicts) else np.zeros(0, dtype=np.int64)
    chosen: dict[int, tuple[int, FloatArray]] = {}
    first = np.zeros(len(prob.conflicts), dtype=np.int8)
    stats_all: list[SolverStats] = []
    for part in parts:
        mine = np.isin(box_drones, part)
        binaries = len(np.unique(prob.conflicts.group[mine]))
        use = start if start is not None and binaries >= cfg.warm_start else None
        c, f, st = _solve_milp(prob, part, {}, objective_drones=part, orders=orders, start=use)
        chosen.update(c)
        first = np.where(mine, f, first)
        stats_all.append(st)
    if len(stats_all) == 1:
        return chosen, first, stats_all[0]
    objective = _objective_value(prob, chosen, list(range(n)))
    bounds = [st.best_bound for st in stats_all]
    bound = max(bounds) if "makespan" in prob.weights else float(sum(bounds))
    gap = (objective - bound) / objective if math.isfinite(bound) and objective > 0 else math.nan
    order = ("optimal", "feasible", "time_limit")
    worst = max((st.status for st in stats_all), key=lambda x: order.index(x) if x in order else len(order))
    stats = SolverStats(
        strategy="milp",
        solver=cfg.solver,
        status=worst,
        objective=objective,
        best_bound=bound,
        gap=max(gap, 0.0) if math.isfinite(gap) else gap,
        solve_time_s=sum(st.solve_time_s for st in stats_all),
        variables=sum(st.variables for st in stats_all),
        binaries=sum(st.binaries for st in stats_all),
        constraints=sum(st.constraints for st in stats_all),
        solves=len(stats_all),
    )
    return chosen, first, stats


def plan_schedule(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    cfg: ScheduleConfig,
    orders: NDArray[np.int8] | None = None,
) -> ScheduleResult:
    """Timetable (and route) of every drone that keeps every pair out of its conflict boxes.

    ``orders`` (n_boxes,): 1 or -1 fixes a box's passing order (the ``milp`` strategy; a repair
    that keeps what it does not need to change), 0 leaves it to the solver.

    Raises
    ------
    InfeasibleError
        When no timetable meets the deadlines (names the drones and their deadlines).
    RunFailure
        When the solver stops without a timetable and without proving that none exists (its
        time limit), or its tie-breaking pass fails.
    """
    prob = _problem(scenario, paths, conflicts, cfg)
    chosen, first, stats = _run_strategy(prob, cfg.strategy, orders)
    table = _timetable(prob, chosen)
    check = verify(scenario, table.motions())
    if cfg.strategy != "none" and not check.ok:
        kind, drone, other, t, x, y, z, value, limit = check.violations[0]
        raise InfeasibleError(
            f"the {cfg.strategy} timetable failed verification ({len(check.violations)} "
            f"violations); first: {kind} of drone {drone}{' and ' + other if other else ''} at "
            f"t = {t:.2f} s near ({x:.1f}, {y:.1f}, {z:.1f}): {value:.3f} against {limit:.3f}",
            status="unverified",
        )
    slack = _slack(prob, chosen, first)
    comparison = []
    if cfg.compare:
        for strategy in STRATEGIES:
            if strategy == cfg.strategy:
                c_s, st, ver = chosen, stats, check
            else:
                try:
                    c_s, _, st = _run_strategy(prob, strategy)
                except InfeasibleError as exc:  # a coupling can leave a weaker strategy without a plan
                    comparison.append(_failed_row(strategy, exc))
                    continue
                ver = verify(scenario, _timetable(prob, c_s).motions())
            comparison.append(_row(prob, strategy, c_s, st, ver))
    objective = cfg.objective or scenario.objective
    routes = np.array([chosen[i][0] for i in range(len(scenario.drones))], dtype=np.int64)
    tracks = [_track(prob.keys, i, int(r)) for i, r in enumerate(routes)]
    return ScheduleResult(
        timetable=table,
        objective=objective,
        box_first=first,
        box_slack=slack,
        lower_bounds=prob.lower_bounds[tracks],
        earliest=np.array([d.earliest_departure for d in scenario.drones]),
        stats=stats,
        verification=check,
        config=cfg,
        comparison=tuple(comparison),
        routes=routes,
    )


def _timetable(prob: _Problem, chosen: dict[int, tuple[int, FloatArray]]) -> Timetable:
    ts, ss, ps = [], [], []
    for i in range(len(prob.scenario.drones)):
        route, times = chosen[i]
        k = _track(prob.keys, i, route)
        t = times.copy()
        d = prob.scenario.drones[i]
        s = prob.keys.s[k]
        # Enforce the speed limit exactly against solver round-off (a forward pass only ever
        # delays, and the shift is at the 1e-9 s level).
        for q in range(len(t) - 1):
            t[q + 1] = max(t[q + 1], t[q] + (s[q + 1] - s[q]) / d.v_max)
        ts.append(t)
        ss.append(s)
        ps.append(prob.keys.points[k])
    return Timetable(prob.scenario.drone_ids, tuple(ss), tuple(ts), tuple(ps))


def _slack(prob: _Problem, chosen: dict[int, tuple[int, FloatArray]], first: NDArray[np.int8]) -> FloatArray:
    """Slack of each box's chosen side [s]; NaN for a box of a route that was not chosen."""
    out = np.full(len(prob.conflicts), np.nan)
    tau = prob.cfg.buffer
    keys = prob.keys
    times = {_track(keys, i, r): t for i, (r, t) in chosen.items()}
    for b in range(len(prob.conflicts)):
        ti, tj = (int(x) for x in keys.box_tracks[b])
        if ti not in times or tj not in times:
            continue
        a1, a2, b1, b2 = (int(x) for x in keys.box_keys[b])
        i_first = times[tj][b1] - (times[ti][a2] + tau)
        j_first = times[ti][a1] - (times[tj][b2] + tau)
        if first[b] == 1:
            out[b] = i_first
        elif first[b] == -1:
            out[b] = j_first
        else:
            out[b] = max(i_first, j_first)
    return out


def _row(prob: _Problem, strategy: str, chosen: dict, stats: SolverStats, ver: Verification):
    n = len(prob.scenario.drones)
    arr = np.array([chosen[i][1][-1] for i in range(n)])
    dep = np.array([chosen[i][1][0] for i in range(n)])
    lbs = np.array([prob.lower_bounds[_track(prob.keys, i, chosen[i][0])] for i in range(n)])
    bound = float(np.max(np.array([d.earliest_departure for d in prob.scenario.drones]) + lbs))
    return StrategyRow(
        strategy=strategy,
        makespan=float(arr.max()),
        total_time=float((arr - dep).sum()),
        sum_of_arrivals=float(arr.sum()),
        delay_over_bound=float(arr.max() - bound),
        solve_time_s=stats.solve_time_s,
        separation_violations=ver.count("separation"),
        clearance_violations=ver.count("clearance"),
        min_separation=ver.min_separation,
        status=stats.status,
        sight_violations=ver.count("line_of_sight"),
    )


def _failed_row(strategy: str, exc: InfeasibleError) -> StrategyRow:
    nan = math.nan
    return StrategyRow(strategy, nan, nan, nan, nan, nan, 0, 0, nan, getattr(exc, "status", "infeasible"))


__all__ = ["OBJECTIVES", "STRATEGIES", "ScheduleConfig", "ScheduleResult", "plan_schedule"]
