"""A track in the schedule's MILP: its variables (a multirotor's departure and hold losses, a
fixed-speed drone's take-off and first key time) and its key times as linear expressions in
them (:class:`Track`); the same times for a plan given as data (:func:`model_times`), and the
plan its solved variables give (:func:`realize`)."""

from __future__ import annotations

import numpy as np
import pulp
from numpy.typing import NDArray

from ...linalg import mat_mul
from ...motion.at_speed import least_time
from .model import TrackPlan
from .problem import QUANTUM, Problem, fixed_speed_bounds, on_grid

FloatArray = NDArray[np.float64]


def exact(x, side: int = 0):
    """The data as they are (the model without the grid): a float for a float."""
    return float(x) if np.ndim(x) == 0 else np.asarray(x, dtype=float)


class Track:
    """The variables of one track in the model and its key times as (variables, constant):
    ``up(q)`` the latest time at key ``q`` (an exit), ``lo(q)`` the earliest (an entry), with the bounds the
    big-M constants need. Every time taken from the flights goes through ``rnd``
    (:func:`.problem.on_grid`, or :func:`exact` for the model without the grid), outward; the
    windows the user gave are taken as they are, and bounds derived from them inward.

    A multirotor: its departure ``t_0`` and hold losses ``W_h``; key ``q`` at
    ``t_0 + tau*(s_q) + sum_h W_h``. A fixed-speed drone: its take-off ``t_0`` and its time
    ``t_1`` at the first key after it (``t_1 - t_0 >= s_1 / v``: a wait is a hold at the start,
    a loiter or a longer first leg, made by the trajectory stage), and at speed all the way
    after that: key ``q >= 1`` at ``t_1 + (s_q - s_1) / v``."""

    def __init__(self, model: pulp.LpProblem, prob: Problem, k: int, guard: float, rnd=on_grid) -> None:
        self.k = k
        d = prob.drone(k)
        i, r = prob.keys.tracks[k]
        name = f"{i}_{r}"
        self.tm = prob.timings.get(k)
        H = prob.horizon
        if self.tm is None:
            self._fixed_speed(model, prob, k, name, guard, rnd)
            return
        tm = self.tm
        self.T = T = rnd(tm.duration, 1)
        self.tau_up, self.tau_lo = rnd(tm.tau, 1), rnd(tm.tau, -1)
        latest_dep = max(min(H - T, d.latest_departure, d.latest_arrival - T), d.earliest_departure)
        self.departure = model.add_variable(f"dep_{name}", lowBound=d.earliest_departure, upBound=latest_dep)
        self.holds = [
            model.add_variable(f"w_{name}_{j}", lowBound=0.0, upBound=H) for j in range(len(tm.holds))
        ]
        self.arrival = self.departure + T + pulp.lpSum(self.holds)
        model += self.arrival <= min(H, d.latest_arrival), f"arrive_{name}"
        self.lb_lo = d.earliest_departure + self.tau_lo
        self.ub_up = H - (T - self.tau_up)

    def _fixed_speed(self, model: pulp.LpProblem, prob: Problem, k: int, name: str, guard: float, rnd):
        d = prob.drone(k)
        lo, hi = fixed_speed_bounds(prob, k)
        hi = np.maximum(hi, lo)
        s = prob.keys.s[k]
        up, down, self.after = _fixed_speed_offsets(prob, k, rnd)
        self.first_leg = float(least_time(d, s[1] - s[0]))
        # the window inward: the take-off at the user's earliest departure exactly, the latest
        # times the flight derives from the window rounded into it (as flown, t_1 is at most half
        # a quantum later than solved, and never earlier; a window too tight for that leaves the
        # model infeasible, and solve_milp then solves the exact one). The earliest t_1 is
        # e + s_1 / v, which the first leg's speed (see plan) keeps as flown.
        t0_hi = max(rnd(hi[0], -1), lo[0])
        t1_lo = rnd(np.max(lo[1:] - self.after[1:]))
        t1_hi = rnd(np.min(hi[1:] - self.after[1:]), -1)
        self.t0 = model.add_variable(f"t_{name}_0", lowBound=float(lo[0]), upBound=t0_hi)
        self.t1 = model.add_variable(f"t_{name}_1", lowBound=t1_lo, upBound=t1_hi)
        model += self.t1 - self.t0 >= rnd(self.first_leg) + guard, f"speed_{name}_0"
        self.off_up, self.off_lo = up, down
        self.lb_lo = np.r_[self.t0.lowBound, t1_lo + down[1:]]
        self.ub_up = np.r_[self.t0.upBound, t1_hi + up[1:]]
        self.departure, self.arrival = self.t0, self.t1 + float(up[-1])
        self.holds: list = []

    def up(self, q: int) -> tuple[tuple, float]:
        """The latest time at key ``q`` as (variables, each with coefficient 1; constant [s])."""
        if self.tm is None:
            return self._at(q, self.off_up)
        return self._held(self.tm.up_coef[q]), float(self.tau_up[q])

    def lo(self, q: int) -> tuple[tuple, float]:
        """The earliest time at key ``q``, as :meth:`up`."""
        if self.tm is None:
            return self._at(q, self.off_lo)
        return self._held(self.tm.lo_coef[q]), float(self.tau_lo[q])

    def _at(self, q: int, offsets: FloatArray) -> tuple[tuple, float]:
        return ((self.t0,), 0) if q == 0 else ((self.t1,), float(offsets[q]))

    def _held(self, coefficients: FloatArray) -> tuple:
        return (self.departure, *(w for w, c in zip(self.holds, coefficients) if c))

    def tie_terms(self) -> list:
        """This track's share of the tie-breaking objective (:func:`_break_ties`)."""
        if self.tm is None:
            # sum_q t_q + n (t_1 - t_0), less its constant
            n = len(self.after)
            return [self.t0 + (n - 1) * self.t1, n * (self.t1 - self.t0)]
        return [self.arrival + pulp.lpSum(self.holds)]

    def arrival_of(self, plan: TrackPlan) -> float:
        """The arrival the model gives the plan ``plan`` of this track (its start values)."""
        if self.tm is None:
            return float(plan.arrive[1]) + float(self.off_up[-1])
        held = sum(h.loss for h in plan.flight.holds) if plan.flight is not None else 0.0
        return plan.departure + self.T + held

    def start_values(self, plan: TrackPlan) -> dict[str, float]:
        if self.tm is None:
            if len(plan.arrive) != len(self.after):
                return {}
            return {self.t0.name: float(plan.arrive[0]), self.t1.name: float(plan.arrive[1])}
        out = {self.departure.name: plan.departure}
        if plan.flight is not None:
            out.update((var.name, float(w)) for var, w in zip(self.holds, held_losses(self.tm, plan)))
        return out

    def idle_values(self) -> dict[str, float]:
        """A start for a route not taken: the earliest flight, no holds."""
        if self.tm is None:
            return {self.t0.name: float(self.t0.lowBound), self.t1.name: float(self.t1.lowBound)}
        out = {self.departure.name: float(self.departure.lowBound)}
        out.update({w.name: 0.0 for w in self.holds})
        return out

    def plan(self, prob: Problem, route: int) -> TrackPlan:
        if self.tm is None:
            t0 = float(self.t0.value())
            # the first leg at speed at least (the solved t_1 may be half a quantum early)
            t1 = max(float(self.t1.value()), t0 + self.first_leg)
            times = np.r_[t0, t1 + self.after[1:]]
            return TrackPlan(route, prob.keys.s[self.k], prob.keys.points[self.k], times, times.copy())
        departure = float(self.departure.value())
        losses = np.array([max(float(w.value() or 0.0), 0.0) for w in self.holds])
        return realize(prob, self.k, route, departure, losses)


def _fixed_speed_offsets(prob: Problem, k: int, rnd) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A fixed-speed track's latest and earliest key times after ``t_1`` in the model, and the
    exact ones (n,) [s]: ``(s_q - s_1) / v`` rounded outward (key 1 is ``t_1`` itself, but for
    the speed, see :meth:`Track.plan`). On the grid the latest are a quantum later: ``t_1`` as
    flown may be up to half a quantum later than ``t_1`` as solved (the first leg at speed), and
    the exits one quantum later still cover it."""
    s = prob.keys.s[k]
    after = (s - s[1]) / prob.drone(k).v_max  # from key 1; exact, for the plan
    up, down = rnd(after, 1), rnd(after, -1)
    up[1] = 0.0
    down[1] = 0.0
    if rnd is on_grid:
        up[1:] += QUANTUM
    return up, down, after


def held_losses(tm, plan: TrackPlan) -> FloatArray:
    """The loss [s] of each of the timing model ``tm``'s holds in the multirotor plan ``plan``
    (0 where it does not hold): the values its hold variables take for that plan."""
    by_s = {round(h.s, 9): h.loss for h in plan.flight.holds}
    return np.array([by_s.get(round(hold.s, 9), 0.0) for hold in tm.holds], dtype=float)


def model_times(prob: Problem, k: int, plan: TrackPlan, rnd=on_grid) -> tuple[FloatArray, FloatArray]:
    """Track ``k``'s latest and earliest times [s] at its keys in the model, for its plan
    ``plan``: what its expressions (:meth:`Track.up`, :meth:`Track.lo`) give with its
    variables at the plan's values (:meth:`Track.start_values`). A drone fixed as data is seen
    through these, as it would be free: so a plan made with some drones fixed (a prioritized
    pass, a neighbourhood) is a solution of a model with them free, to the last bit but for
    the sums' rounding, and HiGHS takes it as its start (with the sums rounded onto the grid as
    a whole, a drone wedged between others came a quantum, 1e-6 s, short, and HiGHS set the
    start aside)."""
    tm = prob.timings.get(k)
    if tm is None:
        up, down, _ = _fixed_speed_offsets(prob, k, rnd)
        t0, t1 = float(plan.arrive[0]), float(plan.arrive[1])
        return np.r_[t0, t1 + up[1:]], np.r_[t0, t1 + down[1:]]
    if plan.flight is None:  # (a plan not made by the model: its own times, rounded outward)
        return rnd(plan.arrive, 1), rnd(plan.leave, -1)
    w = held_losses(tm, plan)
    return (plan.departure + rnd(tm.tau, 1) + mat_mul(tm.up_coef, w),
            plan.departure + rnd(tm.tau, -1) + mat_mul(tm.lo_coef, w))


def realize(prob: Problem, k: int, route: int, departure: float, losses: FloatArray) -> TrackPlan:
    """The track plan of a multirotor from its departure and hold losses."""
    tm = prob.timings[k]
    flight = tm.plan(departure, losses)
    prof = flight.profile(tm.path)
    arrive = departure + prof.time(tm.keys)
    leave = departure + prof.time(tm.keys, leave=True)
    return TrackPlan(route, tm.keys, prob.keys.points[k], arrive, leave, flight, prof)
