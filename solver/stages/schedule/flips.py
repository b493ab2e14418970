"""Passing orders improved by flips on the critical path: a tabu search over the orders of a
plan's box groups, each set of orders timed exactly.

With every drone on its route and every group's passing order fixed, the model of
:mod:`.place` is a system of difference constraints in the delays ``D^i_h`` (drone ``i``'s
delay after its hold ``h``, ``D^i_0`` its departure)::

    D^i_0 >= earliest departure,   D^i_h <= D^i_{h+1},
    i first at box b:  D^j_{L(b1)} >= D^i_{U(a2)} + tau_up_i(a2) + tau - tau_lo_j(b1)

(and the same with ``i`` and ``j`` exchanged where ``j`` passes first; ``tau`` the time gap
and :data:`~.milp.GUARD`, the key times on the grid, outward), with the upper bounds
``D^i_0 <= latest departure`` and ``D^i_m + T_i <= min(H, latest arrival)``. Its least
solution, every delay as small as it can be at once, is the earliest timetable of those
orders: it gives every drone its earliest arrival together, so the least makespan and the
least sum of arrivals the orders allow. It is the longest path from the earliest departures
in the graph of the constraints, found by label correcting (:func:`_longest`); orders whose
constraints push a delay past its upper bound (a positive cycle among them, or a deadline) are
infeasible.

The makespan is that of a *critical path*: a chain of tight constraints back from the last
arrival to a departure. Only flipping a group on it (the drone that gave way passes first)
can shorten it. Each iteration times the flip of every group on a critical path of the drones
that land last, and of all the groups of the same sense of that pair at once, and makes the
best that is not tabu (flipped in the last :data:`TENURE` iterations), unless a tabu one beats
the best plan found: a step may be worse, so that the search leaves a local optimum. Plans
are compared by their arrivals sorted latest first (the first :data:`LEXICAL` of them, then
the sum), so that of two plans of one makespan the one with fewer drones at it wins. The
search stops after :data:`STALL` iterations without a better plan, at its time limit, or
when no flip is feasible.

The best orders are then timed as late as their arrivals allow (the greatest solution with
each arrival at its least: a drone waits on the ground rather than in the air where it can),
realized, and checked row by row against the realized plans' model times; a plan that would
fail a row is not returned. The search keeps each drone's route: it applies to multirotors
whose holds are in order (:func:`applies`), with a makespan objective.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numba
import numpy as np
from numpy.typing import NDArray

from ...pool import forked_map
from .milp import GUARD
from .model import TrackPlan
from .problem import Problem, on_grid, pool_workers
from .tracks import held_losses, model_times, realize

FloatArray = NDArray[np.float64]
TENURE = 10
"""Iterations for which a flipped group may not be flipped back (unless that beats the best)."""
LEXICAL = 5
"""Latest arrivals compared one by one before the sum of arrivals."""
STALL = 300
"""Iterations without a better plan after which the search stops (on the 200-drone forest it
finds its best within 20 iterations and then wanders)."""
PUSHES = 20
"""Label updates per node after which a timing gives up and counts its orders infeasible (a
positive cycle of tiny weight would otherwise go round until it passed an upper bound)."""


@numba.njit(cache=True)
def _longest(value, upper, boundary, step, indptr, nbr, weight, group, side, sense, queue, waiting, cap):
    """Longest paths by label correcting, in place: ``value`` (n,) starts at each node's least
    value and ends at its least value under the constraints ``value[nbr[e]] >= value[x] +
    weight[e]`` of every edge ``e`` of node ``x`` (CSR ``indptr``) whose ``side`` is its group's
    ``sense``, and ``value[x + step] >= value[x]`` unless ``boundary[x]`` (a drone's last node
    forward, its first backward). False when a value passes ``upper`` or the updates pass
    ``cap``."""
    n = len(value)
    for x in range(n):
        queue[x] = x
        waiting[x] = True
    head, tail, count, pushes = 0, 0, n, 0
    while count > 0:
        x = queue[head]
        head = head + 1 if head + 1 < n else 0
        count -= 1
        waiting[x] = False
        vx = value[x]
        for e in range(indptr[x], indptr[x + 1] + (0 if boundary[x] else 1)):
            if e < indptr[x + 1]:
                if sense[group[e]] != side[e]:
                    continue
                y, v = nbr[e], vx + weight[e]
            else:
                y, v = x + step, vx  # the chain: delays do not fall along the path
            if v > value[y]:
                value[y] = v
                if v > upper[y]:
                    return False
                if not waiting[y]:
                    waiting[y] = True
                    queue[tail] = y
                    tail = tail + 1 if tail + 1 < n else 0
                    count += 1
                    pushes += 1
        if pushes > cap:
            return False
    return True


@dataclass
class OrderGraph:
    """The difference constraints of a plan's tracks (see the module docstring): a node per
    drone and delay, ``offsets[i] + h``; two edges per box, one per passing order."""

    prob: Problem
    tracks: NDArray[np.int64]
    """(n_drones,) the track each drone flies."""
    offsets: NDArray[np.int64]
    """(n_drones + 1,) first node of each drone."""
    least: FloatArray
    """(n_nodes,) [s] each delay's least value (the drone's earliest departure)."""
    upper: FloatArray
    """(n_nodes,) [s] each delay's greatest value."""
    durations: FloatArray
    """(n_drones,) [s] each track's flight time alone, on the grid."""
    boxes: NDArray[np.int64]
    """The boxes of the tracks flown."""
    forward: tuple
    """(indptr, nbr, weight, group, side) of the edges by source."""
    backward: tuple
    """The same by target (``nbr`` the source)."""
    sense: NDArray[np.int8]
    """(n_groups,) each group's order: 1 the boxes' drone i first, -1 their drone j first."""
    pair_groups: dict[int, NDArray[np.int64]]
    """Group -> the groups of the tracks flown of its drone pair."""
    value: FloatArray = field(init=False, repr=False)
    """(n_nodes,) [s] the delays the last call of :meth:`arrivals` left."""

    @property
    def ends(self) -> NDArray[np.int64]:
        return self.offsets[1:] - 1

    def arrivals(self, cutoff: float = np.inf) -> FloatArray | None:
        """(n_drones,) [s] the least arrivals of the graph's orders, the least delays left in
        :attr:`value`; None: the orders are infeasible, or a drone would land after ``cutoff``."""
        n = len(self.least)
        self.value = self.least.copy()
        upper = self.upper if cutoff == np.inf else np.minimum(self.upper, cutoff - self._durations)
        ok = _longest(
            self.value, upper, self._last, 1, *self.forward, self.sense, *self._work, PUSHES * n
        )
        return self.value[self.ends] + self.durations if ok else None

    def latest(self) -> FloatArray:
        """(n_nodes,) [s] the greatest delays of the graph's orders with each drone's arrival at
        its least (after :meth:`arrivals`; at least the least delays, which are a solution)."""
        n = len(self.least)
        cap = np.repeat(self.value[self.ends], np.diff(self.offsets))
        negated = -np.minimum(cap, self.upper)
        slack = -self.value + 1e-9  # (the backward sums may round an ulp below the forward ones)
        ok = _longest(negated, slack, self._first, -1, *self.backward, self.sense, *self._work, PUSHES * n)
        if not ok:  # (its updates past the cap: the least delays are a solution too)
            return self.value.copy()
        return np.maximum(-negated, self.value)

    def critical(
        self, arrivals: FloatArray, value: FloatArray, within: float = 0.0, tol: float = 1e-9
    ) -> set[int]:
        """The groups of the tight edges (within ``tol``) of the delays ``value`` on the paths
        back from the drones whose ``arrivals`` are within ``within`` of the last."""
        indptr, source, weight, group, side = self.backward
        stack = self.ends[arrivals >= arrivals.max() - within - tol].tolist()
        seen, out = set(stack), set()
        while stack:
            y = stack.pop()
            if not self._first[y] and value[y - 1] >= value[y] - tol and y - 1 not in seen:
                seen.add(y - 1)
                stack.append(y - 1)
            for e in range(indptr[y], indptr[y + 1]):
                if self.sense[group[e]] == side[e] and value[source[e]] + weight[e] >= value[y] - tol:
                    out.add(int(group[e]))
                    if source[e] not in seen:
                        seen.add(int(source[e]))
                        stack.append(int(source[e]))
        return out

    def __post_init__(self) -> None:
        n = len(self.least)
        self._last = np.zeros(n, dtype=np.bool_)
        self._last[self.ends] = True
        self._first = np.zeros(n, dtype=np.bool_)
        self._first[self.offsets[:-1]] = True
        self._durations = np.repeat(self.durations, np.diff(self.offsets))
        self._work = np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.bool_)


def applies(prob: Problem, plans: dict[int, TrackPlan]) -> bool:
    """Whether the flip search can time ``plans``' tracks: every drone a multirotor with its
    holds' zones in order (the model of :mod:`.place`), no line-of-sight coupling, a makespan
    objective, HiGHS as the MILP's solver (CBC's model keeps more slack at each row)."""
    if set(prob.weights) != {"makespan"} or prob.scenario.couplings or prob.cfg.solver != "highs":
        return False  # (CBC's model asks each row for more slack than GUARD)
    for i, plan in plans.items():
        tm = prob.timings.get(prob.keys.track(i, plan.route))
        if tm is None or plan.flight is None or tm.hold_counts() is None:
            return False
    return True


def order_graph(prob: Problem, plans: dict[int, TrackPlan], first: NDArray[np.int8]) -> OrderGraph:
    """The graph of ``plans``' tracks with the passing orders ``first`` (n_boxes,) of the boxes
    of those tracks (see :func:`applies`)."""
    keys, n = prob.keys, len(plans)
    tracks = np.array([keys.track(i, plans[i].route) for i in range(n)], dtype=np.int64)
    offsets, least, upper, durations = _nodes(prob, tracks)
    flown = np.zeros(len(keys.tracks), dtype=bool)
    flown[tracks] = True
    bt = keys.box_tracks
    boxes = np.flatnonzero(flown[bt[:, 0]] & flown[bt[:, 1]]) if len(bt) else np.zeros(0, dtype=np.int64)
    source, target, weight, side = _edges(prob, tracks, offsets, boxes)
    group = np.repeat(np.asarray(prob.conflicts.group, dtype=np.int64)[boxes], 2)
    n_groups = int(prob.conflicts.group.max()) + 1 if len(prob.conflicts) else 0
    sense = np.zeros(n_groups, dtype=np.int8)
    sense[group[::2]] = first[boxes]
    if np.any(first[boxes] == 0) or np.any(sense[group[::2]] != first[boxes]):
        raise ValueError("order_graph: every box of the tracks flown needs one order per group")
    pairs = prob.conflicts.pairs[boxes] if len(boxes) else np.zeros((0, 2), dtype=np.int64)
    by_pair: dict[tuple[int, int], set[int]] = {}
    for (i, j), g in zip(pairs.tolist(), group[::2].tolist()):
        by_pair.setdefault((i, j), set()).add(g)
    pair_groups = {g: np.array(sorted(gs), dtype=np.int64) for gs in by_pair.values() for g in gs}
    return OrderGraph(
        prob, tracks, offsets, least, upper, durations, boxes,
        _csr(source, target, weight, group, side, len(least)),
        _csr(target, source, weight, group, side, len(least)),
        sense, pair_groups,
    )


def _nodes(prob: Problem, tracks: NDArray[np.int64]):
    """(offsets, least, upper, durations) of the drones flying ``tracks`` (see
    :class:`OrderGraph`)."""
    timings = [prob.timings[int(k)] for k in tracks]
    offsets = np.r_[0, np.cumsum([len(tm.holds) + 1 for tm in timings])].astype(np.int64)
    least, upper = np.empty(offsets[-1]), np.empty(offsets[-1])
    durations = np.array([on_grid(tm.duration, 1) for tm in timings]).reshape(len(tracks))
    for i, T in enumerate(durations.tolist()):
        d = prob.scenario.drones[i]
        last = min(prob.horizon, d.latest_arrival) - T  # D_m at most
        latest_dep = max(min(prob.horizon - T, d.latest_departure, d.latest_arrival - T),
                         d.earliest_departure)
        least[offsets[i]:offsets[i + 1]] = d.earliest_departure
        upper[offsets[i]:offsets[i + 1]] = last
        upper[offsets[i]] = min(latest_dep, last)
    return offsets, least, upper, durations


def _edges(prob: Problem, tracks: NDArray[np.int64], offsets: NDArray[np.int64], boxes: NDArray[np.int64]):
    """(source, target, weight, side) of the two edges of each of ``boxes``, one after the other:
    side 1 the box's drone i first, -1 its drone j first (see the module docstring)."""
    keys = prob.keys
    up_n, lo_n, tau_up, tau_lo, at = _flat_keys(prob, tracks, offsets)
    tau = prob.cfg.time_gap + GUARD
    ti, tj = keys.box_tracks[boxes, 0], keys.box_tracks[boxes, 1]
    a1, a2, b1, b2 = (at[t] + keys.box_keys[boxes, c] for t, c in ((ti, 0), (ti, 1), (tj, 2), (tj, 3)))
    source = np.stack([up_n[a2], up_n[b2]], axis=1).ravel()
    target = np.stack([lo_n[b1], lo_n[a1]], axis=1).ravel()
    weight = np.stack([tau_up[a2] + tau - tau_lo[b1], tau_up[b2] + tau - tau_lo[a1]], axis=1).ravel()
    side = np.tile(np.array([1, -1], dtype=np.int8), len(boxes))
    return source, target, weight, side


def _flat_keys(prob: Problem, tracks: NDArray[np.int64], offsets: NDArray[np.int64]):
    """The keys of the tracks flown in one row: each key's node of its latest and its earliest
    time (its drone's first node plus ``U(q)``, ``L(q)``), its ``tau`` on the grid up and down,
    and ``at`` (n_tracks,), the row of each flown track's key 0 (-1 for a track not flown)."""
    at = np.full(len(prob.keys.tracks), -1, dtype=np.int64)
    parts: list[list[NDArray]] = [[], [], [], []]
    row = 0
    for i, k in enumerate(tracks.tolist()):
        tm = prob.timings[k]
        counts = tm.hold_counts()
        assert counts is not None  # (applies)
        at[k] = row
        row += len(tm.tau)
        for part, x in zip(parts, (offsets[i] + counts[0], offsets[i] + counts[1],
                                   on_grid(tm.tau, 1), on_grid(tm.tau, -1))):
            part.append(np.asarray(x))
    up_n, lo_n, tau_up, tau_lo = (np.concatenate(p) if p else np.zeros(0) for p in parts)
    return up_n.astype(np.int64), lo_n.astype(np.int64), tau_up, tau_lo, at


def _csr(by, other, weight, group, side, n: int) -> tuple:
    """The edges sorted by ``by`` (stable): (indptr (n + 1,), the other ends, weights, groups,
    sides)."""
    o = np.argsort(by, kind="stable")
    indptr = np.searchsorted(by[o], np.arange(n + 1)).astype(np.int64)
    return indptr, other[o], weight[o], group[o], side[o]


WIDEN = 0.5
"""[s] Where no flip on the critical paths is feasible and free, the search takes those of
the drones landing within this much of the last, then twice this, and so on (up to
:data:`WIDENINGS` times)."""
WIDENINGS = 20
REALIZE_S = 0.01
"""[s] Time per drone that realizing the search's plan may take after its steps (its dips'
speed caps bisected: 161 of the 200-drone forest's plans in 2.5-4.5 s on one core), for a
caller that must end by a time."""
CUTOFF = 0.05
"""A step whose makespan would pass the best plan's by more than this share of it (counted from
the first departure) is not taken (its timing stops there, which ends the long timings of
orders with a cycle early)."""


def flip_search(
    prob: Problem, plans: dict[int, TrackPlan], first: NDArray[np.int8], until: float, steps: int
) -> tuple[dict[int, TrackPlan], NDArray[np.int8], int]:
    """The plans and passing orders after at most ``steps`` steps of the flip search (see the
    module docstring) until ``until`` (a ``time.perf_counter()``; the better plan is then
    realized, see :data:`REALIZE_S`), and how many of them found a better plan; the plans as
    given where nothing better was found, or where a box of the tracks flown has no order or its
    group two (see :func:`applies`)."""
    try:
        graph = order_graph(prob, plans, first)
    except ValueError:
        return plans, first, 0
    arrivals = graph.arrivals()
    if arrivals is None:  # (the plan's own orders: feasible but for rounding)
        return plans, first, 0
    best, best_sense = _score(arrivals), graph.sense.copy()
    start = best
    tabu: dict[int, int] = {}
    step = since = gains = 0
    while step < steps and since < STALL and time.perf_counter() < until:
        step += 1
        since += 1
        move = _best_move(graph, arrivals, tabu, step, best, until)
        if move is None:
            break
        flipped, score = move
        graph.sense[flipped] *= -1
        for g in flipped.tolist():
            tabu[g] = step + TENURE
        arrivals = graph.arrivals()
        if score < best:
            best, best_sense, since = score, graph.sense.copy(), 0
            gains += 1
    if not best < start:
        return plans, first, 0
    graph.sense = best_sense
    graph.arrivals()
    out = _realized(graph, plans)
    orders = np.zeros_like(first)
    orders[graph.boxes] = graph.sense[np.asarray(prob.conflicts.group)[graph.boxes]]
    if not _rows_kept(prob, out, graph.boxes, orders):
        return plans, first, 0
    return out, orders, gains


def plan_rank(plans: dict[int, TrackPlan]) -> tuple[float, ...]:
    """What the search lowers, of ``plans`` (see :func:`_score`)."""
    return _score(np.array([p.arrival for p in plans.values()], dtype=float))


def _score(arrivals: FloatArray) -> tuple[float, ...]:
    """The latest :data:`LEXICAL` arrivals, latest first, then their sum, rounded to the
    microsecond (smaller is better, compared in that order)."""
    top = np.sort(arrivals)[::-1][:LEXICAL]
    return tuple(np.round(top, 6).tolist()) + (round(float(arrivals.sum()), 6),)


def _best_move(graph: OrderGraph, arrivals: FloatArray, tabu: dict[int, int], step: int, best, until: float):
    """(groups flipped, score) of the best step from the graph's orders (its :attr:`value` their
    least delays, as again on return): a flip of one group on a critical path, or of all the
    groups of that sense of its pair; not tabu unless it beats ``best``. Where no such step is
    free, the candidates are looked for again from the drones landing within :data:`WIDEN`
    more of the last each time, among the edges tight for the delays the last timing left
    (the orders one flip away, a timing perhaps stopped at the cutoff): a heuristic that
    reaches groups off the critical paths (on the generated 40- and 50-drone swaps it found
    84.28 s and 87.87 s where the critical paths of the graph's own delays gave 85.97 s and
    89.24 s), every step still timed exactly. None: no step is feasible (after
    :data:`WIDENINGS` widenings), or the time is up (``until``)."""
    sense = graph.sense
    delays = graph.value.copy()
    # the cutoff as a share of the makespan from the first departure, not of the clock's time
    cutoff = best[0] + CUTOFF * max(best[0] - float(graph.least.min()), 0.0)
    choice = None
    seen_from = delays  # the delays whose tight edges give the candidates (see the docstring)
    for widening in range(WIDENINGS + 1):
        if time.perf_counter() >= until:
            break
        for g in sorted(graph.critical(arrivals, seen_from, WIDEN * widening)):
            same = graph.pair_groups[g]
            same = same[sense[same] == sense[g]]
            for flipped in (np.array([g]),) + ((same,) if len(same) > 1 else ()):
                sense[flipped] *= -1
                trial = graph.arrivals(cutoff)
                sense[flipped] *= -1
                seen_from = graph.value
                if trial is None:
                    continue
                score = _score(trial)
                if any(tabu.get(h, 0) >= step for h in flipped.tolist()) and not score < best:
                    continue
                if choice is None or score < choice[1]:
                    choice = (flipped, score)
        if choice is not None:
            break
    graph.value = delays  # (the least delays of the graph's own orders again, for the caller)
    return choice


def _realized(graph: OrderGraph, plans: dict[int, TrackPlan]) -> dict[int, TrackPlan]:
    """The plans of the graph's orders, timed as late as their least arrivals allow; a drone whose
    departure and holds are those of its plan in ``plans`` keeps that plan. The others are
    realized in a forked pool where there are many (``schedule.workers``): most of the time is
    their dips' bisections."""
    prob = graph.prob
    delays = graph.latest()
    out, jobs = dict(plans), []
    for i, plan in plans.items():
        k = int(graph.tracks[i])
        d = delays[graph.offsets[i]:graph.offsets[i + 1]]
        departure, losses = float(d[0]), np.maximum(np.diff(d), 0.0)
        if departure != plan.departure or not np.array_equal(losses, held_losses(prob.timings[k], plan)):
            jobs.append((i, k, plan.route, departure, losses))

    def made(job) -> TrackPlan:
        _, k, route, departure, losses = job
        return realize(prob, k, route, departure, losses)

    workers = pool_workers(prob.cfg, len(jobs))
    chunk = max(1, len(jobs) // (4 * workers))
    for job, plan in zip(jobs, forked_map(made, jobs, workers, "schedule.workers", chunk)):
        out[job[0]] = plan
    return out


def _rows_kept(prob: Problem, plans: dict[int, TrackPlan], boxes, orders: NDArray[np.int8]) -> bool:
    """Whether every box of ``boxes`` keeps its order ``orders`` in the model times of ``plans``
    (the one who passes first leaves it ``time_gap`` before the other enters)."""
    keys = prob.keys
    at = np.full(len(keys.tracks), -1, dtype=np.int64)  # each flown track's key 0 in the rows
    ups, los, row = [], [], 0
    for i, plan in plans.items():
        k = keys.track(i, plan.route)
        up, lo = model_times(prob, k, plan, on_grid)
        at[k], row = row, row + len(up)
        ups.append(up)
        los.append(lo)
    up, lo = np.concatenate(ups), np.concatenate(los)
    ti, tj = keys.box_tracks[boxes, 0], keys.box_tracks[boxes, 1]
    a1, a2, b1, b2 = (at[t] + keys.box_keys[boxes, c] for t, c in ((ti, 0), (ti, 1), (tj, 2), (tj, 3)))
    gap = prob.cfg.time_gap
    i_first, j_first = orders[boxes] == 1, orders[boxes] == -1
    return bool(np.all(up[a2][i_first] + gap <= lo[b1][i_first])
                and np.all(up[b2][j_first] + gap <= lo[a1][j_first]))
