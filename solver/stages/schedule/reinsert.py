"""Reinsertion: a prioritized plan improved by placing again the drone that lands last and the
drones it waits for, the others fixed.

Each round takes the drone ``c`` the objective turns on (the one that lands last, for a
makespan; the one that lost most against its own flight alone, for a sum) and a neighbourhood
of it: first the drones ahead of it at a box whose row binds it (it enters as soon as the row
lets it), then also those that bind them, then every drone ahead of it at a box. Those are
taken out, ``c`` is placed first among the drones left, then the others in the order of the
first pass, each with the earliest arrival it can have (:func:`.place.place`, or the
single-drone MILP where that does not apply). The new plan is kept when it is better (its
objective lower by more than ``TIE_TOLERANCE``, or the same and the sum of arrivals lower): a
round never ends worse. A centre whose every neighbourhood fails is set aside until a round
succeeds, and the next drone the objective turns on is tried (for a makespan the next to land:
a better sum of arrivals lets the rounds go on). The rounds stop after
``schedule.reinsert_rounds``, at the budget's end (but not before :data:`SURE_ROUNDS`, made
with the sweep alone), when no drone left to try lost time, or with a makespan objective once
the plan lands when its latest drone would alone (:func:`.problem.least_makespan`: optimal,
and what is left to gain is the tie-break's).

It is the large-neighbourhood search of :mod:`.lns` with each neighbourhood solved greedily
instead of by the MILP: a round costs a few single-drone placements (milliseconds each), so
hundreds fit where a MILP neighbourhood takes seconds.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from ...errors import InfeasibleError, RunFailure, SearchStopped
from .milp import TIE_TOLERANCE, objective_value
from .model import TrackPlan
from .place import FixedTimes, applies, place, place_one
from .problem import Problem, least_makespan

SURE_ROUNDS = 25
"""Rounds made whatever is left of the budget, as the first prioritized pass is, but past it with
the sweep alone (a round one of whose placements would need the MILP is dropped): on the
200-drone forest the problem's setup (its bound, key points and timing models) spends most of
the default budget before the passes, and these rounds, each a few sweeps of milliseconds, are
then the same on every machine. (With MILP placements, 25 rounds of a generated 50-drone swap
took 63 s.)"""
LEVELS = 3
"""Neighbourhoods tried around one centre: the drones whose rows bind it, theirs too, every
drone ahead of it."""


def reinsert(
    prob: Problem, plans: dict[int, TrackPlan], first: NDArray[np.int8], order: list[int],
    allowed: dict[int, set[int]] | None, rounds: int, until: float,
) -> tuple[dict[int, TrackPlan], NDArray[np.int8], int]:
    """The plans and passing orders after at most ``rounds`` rounds (see the module docstring),
    and how many rounds improved them. ``order``: the first pass's order (the rank in which the
    drones of a neighbourhood go back in after its centre)."""
    n = len(prob.scenario.drones)
    everyone = list(range(n))
    rank = {i: r for r, i in enumerate(order)}
    plans, first = dict(plans), first.copy()
    score = round_score(prob, plans, everyone)
    makespan = "makespan" in prob.weights
    set_aside: set[int] = set()
    gains = 0
    times = FixedTimes(prob)
    floor = least_makespan(prob) if set(prob.weights) == {"makespan"} else -np.inf
    for done in range(rounds):
        past = time.perf_counter() >= until  # the budget spent: sweeps only
        if past and done >= SURE_ROUNDS or score[0] <= floor + TIE_TOLERANCE:
            break
        prob.tick()
        lost = prob.lost(plans)
        centre = _centre(plans, lost, set_aside, makespan)
        if centre is None:
            break
        for level in range(1, LEVELS + 1):
            out = _neighbourhood(prob, plans, first, times, centre, level)
            trial = _placed_again(prob, plans, first, centre, out, rank, allowed, times, past)
            if trial is None:
                continue
            new_score = round_score(prob, trial[0], everyone)
            if better(new_score, score):
                plans, first, score = trial[0], trial[1], new_score
                gains += 1
                set_aside.clear()
                break
        else:
            set_aside.add(centre)
    return plans, first, gains


def round_score(prob: Problem, plans, everyone) -> tuple[float, float]:
    """What a round improves: the objective, then the sum of arrivals [s] (see :func:`better`)."""
    return objective_value(prob, plans, everyone), float(sum(plans[i].arrival for i in everyone))


def better(new: tuple[float, float], old: tuple[float, float]) -> bool:
    """Whether the score ``new`` beats ``old`` by more than ``TIE_TOLERANCE``: a lower objective,
    or the same and a lower sum of arrivals."""
    if new[0] < old[0] - TIE_TOLERANCE:
        return True
    return new[0] <= old[0] + TIE_TOLERANCE and new[1] < old[1] - TIE_TOLERANCE


def _centre(plans, lost, set_aside: set[int], makespan: bool) -> int | None:
    """The drone the objective turns on, among those not set aside (None: it lost nothing)."""
    free = [i for i in plans if i not in set_aside]
    if not free:
        return None
    free = [i for i in free if lost[i] > 1e-6]
    if not free:
        return None
    if makespan:
        return max(free, key=lambda i: (plans[i].arrival, -i))
    return max(free, key=lambda i: (lost[i], -i))


def _behind(pairs: NDArray[np.int64], first: NDArray[np.int8], drone: int) -> NDArray[np.bool_]:
    """(n_boxes,) the boxes where ``drone`` passes second."""
    return ((pairs[:, 0] == drone) & (first == -1)) | ((pairs[:, 1] == drone) & (first == 1))


def _ahead(prob: Problem, first: NDArray[np.int8], drone: int) -> set[int]:
    """The drones that pass before ``drone`` at a box of the routes flown."""
    pairs = prob.conflicts.pairs
    if not len(pairs):
        return set()
    other = pairs[_behind(pairs, first, drone)]
    return set(np.where(other[:, 0] == drone, other[:, 1], other[:, 0]).tolist())


def _blockers(prob: Problem, plans, first: NDArray[np.int8], times: FixedTimes, drone: int) -> set[int]:
    """The drones ahead of ``drone`` at a box whose row binds it: it enters that box within
    :data:`TIGHT` of when the row lets it (their exit and the time gap)."""
    pairs, keys = prob.conflicts.pairs, prob.keys
    if not len(pairs):
        return set()
    k = keys.track(drone, plans[drone].route)
    _, lo_c = times.of(k, plans[drone])
    tau = prob.cfg.time_gap
    out = set()
    for b in np.flatnonzero(_behind(pairs, first, drone)):
        i, j = (int(x) for x in pairs[b])
        other = j if i == drone else i
        ko = keys.track(other, plans[other].route)
        if tuple(keys.box_tracks[b]) not in ((k, ko), (ko, k)):
            continue
        up_o, _ = times.of(ko, plans[other])
        a1, a2, b1, b2 = (int(x) for x in keys.box_keys[b])
        mine, theirs = (a1, b2) if i == drone else (b1, a2)
        if lo_c[mine] - (up_o[theirs] + tau) <= TIGHT:
            out.add(other)
    return out


TIGHT = 1e-3
"""[s] A row binds a drone when it enters the box at most this much later than the row lets it."""


def _neighbourhood(prob: Problem, plans, first, times, centre: int, level: int) -> list[int]:
    """The drones taken out with ``centre`` at ``level`` (1: those whose rows bind it; 2: and
    those whose rows bind them; 3: every drone ahead of it)."""
    if level == 3:
        out = _ahead(prob, first, centre)
    else:
        out = _blockers(prob, plans, first, times, centre)
        if level == 2:
            for j in list(out):
                out |= _blockers(prob, plans, first, times, j)
    out.discard(centre)
    return sorted(out)


def _placed_again(prob, plans, first, centre, out, rank, allowed, times, sweeps_only: bool):
    """The plan with ``centre`` and ``out`` placed again (see the module docstring); None when
    one of them finds no placement, or, with ``sweeps_only``, needs the MILP for it."""
    again = [centre] + sorted(out, key=lambda i: rank[i])
    fixed = {i: p for i, p in plans.items() if i not in again}
    orders = first.copy()
    pairs = prob.conflicts.pairs
    if len(pairs):
        orders[np.isin(pairs, again).any(axis=1)] = 0
    for i in again:
        if sweeps_only:
            placed = place(prob, i, fixed, allowed, times) if applies(prob, i) else None
        else:
            try:
                placed = place_one(prob, i, fixed, allowed, times, prob.limit())
            except (InfeasibleError, RunFailure, SearchStopped):
                placed = None
        if placed is None:
            return None
        fixed[i], picked, _ = placed
        orders = np.where(picked != 0, picked, orders)
    return fixed, orders
