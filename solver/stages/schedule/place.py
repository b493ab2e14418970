"""One multirotor placed among drones fixed as data: the single-drone MILP of a prioritized pass
solved exactly by a sweep over its holds, without a solver.

With the other drones fixed, drone ``i``'s model on a track (one route) has the variables
``t_0`` and ``W_1 .. W_m`` (its holds, in order along the path, their zones disjoint). Write
``D_h = t_0 + W_1 + ... + W_h``, the delay after hold ``h``: nondecreasing, ``D_0 = t_0``, and
``t_0 <= D_0 <= latest departure``, ``D_m + T <= min(H, latest arrival)``. A key ``q``'s
latest time is ``tau_up(q) + D_{U(q)}`` and its earliest ``tau_lo(q) + D_{L(q)}``, with
``U(q)`` and ``L(q)`` the holds whose zone starts before ``q`` and ends at or before it
(:mod:`.holds`). Each box ``b`` with a fixed drone ``j`` is one of two rows, whichever its
group's passing order picks (:mod:`.milp`, ``tau`` the box's time gap and guard)::

    i first:  tau_up(a2) + D_{U(a2)} + tau <= lo_j(b1)   (an upper bound on D_{U(a2)})
    j first:  up_j(b2) + tau <= tau_lo(a1) + D_{L(a1)}   (a lower bound on D_{L(a1)})

So a group's order puts upper bounds on some of the delays or lower bounds on some. Since any
delay can grow at the next hold, the least feasible ``D_h`` dominates every larger one for the
rest of the path: the sweep keeps, at each hold, the least delay of every combination of the
orders of the groups whose rows reach past it (*open* groups, decided at their first hold; a
handful), and a group all of whose rows bind one delay is decided on the spot: it forbids the
open interval between its two bounds, and the least delay outside every such interval is taken.
The least ``D_m`` over the combinations and the routes is the least arrival: the MILP's optimum
(tested against HiGHS). Then, as the MILP's tie-breaking LP does, the drone holds as little as
it can for that arrival (waits on the ground): ``t_0`` as late as the orders allow, each later
delay the larger of ``t_0`` and its least value.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .milp import GUARD, solve_milp
from .model import SolverStats, TrackPlan
from .problem import Problem, on_grid, track_feasible
from .tracks import model_times, realize

FloatArray = NDArray[np.float64]
MOST_LABELS = 1024
"""Most combinations of open groups' orders the sweep makes at one hold; where it would make
more, the MILP places the drone (on a generated 50-drone swap, 9 of a pass's 50 placements)."""


@dataclass(frozen=True)
class _Rows:
    """A group's rows on the free track: (delay index, bound [s]) under each order."""

    first: tuple[tuple[int, float], ...]  # the free drone first: D_index <= bound
    second: tuple[tuple[int, float], ...]  # the fixed drone first: D_index >= bound
    boxes: tuple[tuple[int, int], ...]  # (box, +1 if the free drone is the box's i, else -1)

    def span(self) -> tuple[int, int]:
        idx = [q for q, _ in self.first + self.second]
        return min(idx), max(idx)


class FixedTimes:
    """The model times of the fixed drones' chosen tracks, each computed once (as
    :func:`.milp._add_boxes` sees a fixed drone: :func:`.tracks.model_times` on the grid)."""

    def __init__(self, prob: Problem) -> None:
        self.prob = prob
        self._seen: dict[tuple[int, int], tuple[FloatArray, FloatArray]] = {}
        self._boxes: dict[int, tuple] = {}

    def boxes_of(self, k: int) -> tuple[NDArray[np.int64], ...]:
        """Track ``k``'s boxes in order: their index, the other track, +1 where ``k`` is the
        box's drone i (else -1), ``k``'s lower and upper key (n, 2), the other's (n, 2), and
        the group."""
        if k not in self._boxes:
            keys = self.prob.keys
            bt = keys.box_tracks
            box = np.flatnonzero((bt[:, 0] == k) | (bt[:, 1] == k))
            is_i = bt[box, 0] == k
            bk = keys.box_keys[box]
            own = np.where(is_i[:, None], bk[:, :2], bk[:, 2:])
            oth = np.where(is_i[:, None], bk[:, 2:], bk[:, :2])
            other = np.where(is_i, bt[box, 1], bt[box, 0])
            group = np.asarray(self.prob.conflicts.group, dtype=np.int64)[box]
            self._boxes[k] = (box, other, np.where(is_i, 1, -1), own, oth, group)
        return self._boxes[k]

    def of(self, k: int, plan: TrackPlan) -> tuple[FloatArray, FloatArray]:
        key = (k, id(plan))
        if key not in self._seen:
            self._seen[key] = (model_times(self.prob, k, plan, on_grid), plan)  # (kept alive)
        return self._seen[key][0]


def applies(prob: Problem, i: int) -> bool:
    """Whether :func:`place` can stand for the single-drone MILP of drone ``i``: a multirotor
    on every route, and an objective of its arrival alone (no ``total_time``, which trades a
    later departure against the arrival)."""
    if "total_time" in prob.weights or prob.cfg.solver != "highs":
        return False
    return all(k in prob.timings for k in prob.keys.of(i))


def place_one(
    prob: Problem, i: int, fixed: dict[int, TrackPlan], allowed: dict[int, set[int]] | None,
    times: FixedTimes, limit: float,
) -> tuple[TrackPlan, NDArray[np.int8], SolverStats]:
    """Drone ``i`` placed among ``fixed``: by :func:`place` where it :func:`applies` and decides,
    else by the single-drone MILP within ``limit`` seconds (which raises as
    :func:`.milp.solve_milp` does)."""
    placed = place(prob, i, fixed, allowed, times) if applies(prob, i) else None
    if placed is not None:
        return placed
    chosen, picked, stats = solve_milp(
        prob, [i], fixed, objective_drones=[i], time_limit=limit, allowed=allowed
    )
    return chosen[i], picked, stats


def place(
    prob: Problem, i: int, fixed: dict[int, TrackPlan], allowed: dict[int, set[int]] | None,
    times: FixedTimes,
) -> tuple[TrackPlan, NDArray[np.int8], SolverStats] | None:
    """Drone ``i``'s earliest arrival with the drones ``fixed`` as data, on its routes
    ``allowed`` (missing: all), with the passing order of each box with them (1: the box's
    drone i first, -1: its j first, 0 elsewhere). None when the sweep does not decide it: no
    route feasible on the grid (the MILP then proves it, or solves the exact data), or too many
    open orders at once."""
    began = time.perf_counter()
    keys = prob.keys
    mine = [k for k in keys.of(i) if i not in (allowed or {}) or keys.tracks[k][1] in allowed[i]]
    usable = [k for k in mine if track_feasible(prob, k)]
    fixed_track = {keys.track(j, p.route): p for j, p in fixed.items()}
    best = None
    for k in usable:
        found = _sweep_track(prob, k, fixed_track, times)
        if found is None:
            continue
        if found == "unsure":
            return None
        if best is None or found[0] < best[0]:
            best = found  # a tie keeps the lower route
    if best is None:
        return None
    arrival, k, departure, losses, orders = best
    plan = realize(prob, k, keys.tracks[k][1], departure, losses)
    first = np.zeros(len(prob.conflicts), dtype=np.int8)
    for b, sign in orders:
        first[b] = sign
    stats = SolverStats(
        prob.cfg.strategy, "sweep", "optimal", arrival, arrival, 0.0, time.perf_counter() - began,
        0, 0, 0, 1,
    )
    return plan, first, stats


def _sweep_track(prob: Problem, k: int, fixed_track: dict[int, TrackPlan], times: FixedTimes):
    """(model arrival, k, departure, losses, box orders) of the earliest placement on track
    ``k``; None when there is none on the grid; "unsure" when the sweep cannot decide."""
    tm = prob.timings[k]
    d = prob.drone(k)
    H = prob.horizon
    T = on_grid(tm.duration, 1)
    tau_up, tau_lo = on_grid(tm.tau, 1), on_grid(tm.tau, -1)
    m = len(tm.holds)
    counts = tm.hold_counts()
    if counts is None:
        return "unsure"  # (zones out of order: not the model this sweep solves)
    U, L = counts
    latest_dep = max(min(H - T, d.latest_departure, d.latest_arrival - T), d.earliest_departure)
    last = min(H, d.latest_arrival) - T  # D_m at most
    groups = _groups(prob, k, fixed_track, times, tau_up, tau_lo, U, L)
    simple: dict[int, list[tuple[float, float, int]]] = {}  # index -> (A, B, group)
    opening: dict[int, list[int]] = {}  # index -> open groups decided there
    for g, rows in groups.items():
        lo_i, hi_i = rows.span()
        if lo_i == hi_i:
            a = min((v for _, v in rows.first), default=math.inf)
            b = max((v for _, v in rows.second), default=-math.inf)
            simple.setdefault(lo_i, []).append((a, b, g))
        else:
            opening.setdefault(lo_i, []).append(g)
    for v in simple.values():
        v.sort()
    # labels: the bounds the open orders put on the delays ahead, ((index, lower, upper), ...)
    # by index -> (least delay so far, the open orders decided so far)
    labels: dict[tuple, tuple[float, tuple]] = {(): (float(d.earliest_departure), ())}
    for h in range(m + 1):
        for g in opening.get(h, ()):
            labels = _opened(labels, g, groups[g], last)
            if len(labels) > MOST_LABELS:
                return "unsure"
        upper = min(latest_dep if h == 0 else math.inf, last if h == m else math.inf)
        labels = _settled(labels, h, simple.get(h, ()), upper)
        if not labels:
            return None
    D_m, history = min(labels.values(), key=lambda x: x[0])
    return _timed(groups, simple, dict(history), m, D_m, latest_dep, float(d.earliest_departure), k, T)


def _opened(labels: dict, g: int, rows: _Rows, last: float) -> dict:
    """The labels with group ``g``'s order decided both ways: its rows' bounds merged into each
    label's (the largest lower, the smallest upper bound per delay). A bound that cannot bind is
    left out (a lower one at most the label's delay, which only grows; an upper one at least
    ``last``, the latest any delay may be), so that the orders that make no difference to the
    rest of the path give one label, the one of least delay."""
    # per delay, the least upper bound below last and the largest lower bound of the group's
    # rows: what the rows do to a label, one after another, done at once
    least: dict[int, float] = {}
    for q, v in rows.first:
        if v < last and v < least.get(q, math.inf):
            least[q] = v
    largest: dict[int, float] = {}
    for q, v in rows.second:
        if v > largest.get(q, -math.inf):
            largest[q] = v
    out: dict[tuple, tuple[float, tuple]] = {}
    for key, (D, history) in labels.items():
        for is_first in (True, False):
            bounds = {q: [lo, up] for q, lo, up in key}
            for q, v in (least if is_first else largest).items():
                lo, up = bounds.setdefault(q, [-math.inf, math.inf])
                if is_first and v < up:
                    bounds[q][1] = v
                elif not is_first and v > max(lo, D):
                    bounds[q][0] = v
            binding = ((q, lo, up) for q, (lo, up) in bounds.items() if lo > -math.inf or up < math.inf)
            new_key = tuple(sorted(binding))
            if new_key not in out or D < out[new_key][0]:
                out[new_key] = (D, history + ((g, is_first),))
    return out


def _settled(labels: dict, h: int, simple, upper: float) -> dict:
    """The labels at hold ``h``: each label's least delay ``D_h`` under its bounds there and
    outside the ``simple`` groups' intervals, at most ``upper`` (dropped where none is), the
    bounds at ``h`` taken out of its key, the least delay kept per key."""
    out: dict[tuple, tuple[float, tuple]] = {}
    for key, (D, history) in labels.items():
        lower, top = D, upper
        rest = []
        for q, lo, up in key:
            if q == h:
                lower, top = max(lower, lo), min(top, up)
            else:
                rest.append((q, lo, up))
        D_h = _least_outside(lower, simple)
        if D_h > top:
            continue
        new_key = tuple(rest)
        if new_key not in out or D_h < out[new_key][0]:
            out[new_key] = (D_h, history)
    return out


def _timed(groups, simple, decided: dict[int, bool], m, D_m, latest_dep, earliest, k, T):
    """The placement of the sweep's best orders ``decided`` (open groups) with the least
    arrival ``D_m + T``: the least delays forward, each simple group's order from them, then
    ``t_0`` as late as every upper bound allows and the holds the rest."""
    least = np.zeros(m + 1)
    uppers = np.full(m + 1, math.inf)
    uppers[0] = latest_dep
    orders: dict[int, bool] = dict(decided)
    D = earliest
    for h in range(m + 1):
        lower = D
        for g, is_first in decided.items():
            for q, v in (groups[g].first if is_first else groups[g].second):
                if q == h:
                    if is_first:
                        uppers[h] = min(uppers[h], v)
                    else:
                        lower = max(lower, v)
        D = _least_outside(lower, simple.get(h, ()))
        for a, _, g in simple.get(h, ()):
            orders[g] = D <= a
            if D <= a:
                uppers[h] = min(uppers[h], a)
        least[h] = D
    assert abs(least[-1] - D_m) <= 1e-9 * max(1.0, abs(D_m))
    t0 = max(min(float(uppers.min()), least[-1]), least[0])
    delays = np.maximum(least, t0)
    losses = np.maximum(np.diff(delays), 0.0)
    box_orders = [
        (b, sign if orders[g] else -sign) for g, rows in groups.items() for b, sign in rows.boxes
    ]
    return float(delays[-1] + T), k, float(t0), losses, box_orders


def _least_outside(x: float, forbidden) -> float:
    """The least value ``>= x`` outside every open interval ``(a, b)`` of ``forbidden`` (sorted
    by ``a``; ``(a, b, group)``)."""
    moved = True
    while moved:
        moved = False
        for a, b, _ in forbidden:
            if a < x < b:
                x = b
                moved = True
    return x


def _groups(prob: Problem, k, fixed_track, times: FixedTimes, tau_up, tau_lo, U, L) -> dict[int, _Rows]:
    """The rows of every box of track ``k`` with a fixed drone's chosen track, by group (groups
    in order of their first box, each group's rows in box order)."""
    box, other, sign, own, oth, group = times.boxes_of(k)
    placed = np.array([o in fixed_track for o in other.tolist()], dtype=bool)
    if not placed.any():
        return {}
    box, other, sign, own, oth, group = (x[placed] for x in (box, other, sign, own, oth, group))
    lo_other = np.empty(len(box))  # the fixed drone's earliest time at its lower key of the box
    up_other = np.empty(len(box))  # and its latest at its upper key
    for o in np.unique(other).tolist():
        mine = other == o
        up_o, lo_o = times.of(o, fixed_track[o])
        lo_other[mine] = lo_o[oth[mine, 0]]
        up_other[mine] = up_o[oth[mine, 1]]
    tau = prob.cfg.time_gap + GUARD
    # the free drone first: D_U(own upper) <= the other's earliest at its lower key - tau - tau_up;
    # the fixed drone first: D_L(own lower) >= the other's latest at its upper key + tau - tau_lo
    first = zip(U[own[:, 1]].tolist(), (lo_other - tau - tau_up[own[:, 1]]).tolist())
    second = zip(L[own[:, 0]].tolist(), (up_other + tau - tau_lo[own[:, 0]]).tolist())
    rows: dict[int, tuple[list, list, list]] = {}
    for g, f, sc, b, sg in zip(group.tolist(), first, second, box.tolist(), sign.tolist()):
        fs, ss, bs = rows.setdefault(g, ([], [], []))
        fs.append(f)
        ss.append(sc)
        bs.append((b, sg))
    return {g: _Rows(tuple(f), tuple(sc), tuple(bx)) for g, (f, sc, bx) in rows.items()}
