"""The ``baseline`` strategy: the plan anyone could make by hand from the paths (every corner a
stop, way given only by leaving later), the floor every other strategy is judged against."""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from ...errors import RunFailure
from ...motion.at_speed import least_time
from ...motion.flight import evaluate, fly
from ...motion.flightpath import polyline_path
from ..paths.shorten import shorten
from .holds import FlightPlan, planned_limits
from .milp import objective_value
from .model import Result, TrackPlan, unbounded_stats
from .motions import flight_motions
from .problem import Problem

FloatArray = NDArray[np.float64]
CHECK_DT = 0.05
"""Sample spacing of the baseline's separation checks [s]."""


def baseline_polylines(prob: Problem) -> list[FloatArray]:
    """The polyline (k, 3) [m] each drone flies in the ``baseline``: a multirotor its grid path
    shortened (string pulling and pulling tight, :func:`~solver.stages.paths.shorten.shorten`:
    the any-angle path, whatever the paths stage refines after it), stopping at every corner; a
    fixed-speed drone its route-0 polyline as planned. A multirotor's polyline is its corners
    (points on a straight leg dropped): the key points of its timetable, from which a run that
    resumes after the schedule rebuilds the same path."""
    sc = prob.scenario
    out = []
    for i, d in enumerate(sc.drones):
        if d.fixed_speed:
            out.append(prob.paths.waypoints[i])
            continue
        path = polyline_path(
            shorten(prob.paths.grid_paths[i], sc.obstacles, sc.obstacle_clearance), stop_at_corners=True
        )
        out.append(path.corners)
    return out


def baseline(prob: Problem) -> Result:
    """The plan anyone could make by hand from the paths: every multirotor flies its polyline
    and stops at every corner (a rest-to-rest trapezoid per leg, on the clear polyline within
    the limits), a fixed-speed drone flies its route at speed; they give way only by leaving
    later. Longest flight first, each next drone takes the least delay, in steps of
    ``schedule.baseline_step``, that keeps the separation (and the line-of-sight couplings)
    from every drone placed before it, checked on samples every ``CHECK_DT``; a pair that the
    verifier still finds too close moves the later drone on by a step."""

    from ...verify import verify

    t_start = time.perf_counter()
    scenario, cfg = prob.scenario, prob.cfg
    n = len(scenario.drones)
    slow = [d.id for d in scenario.drones if not d.fixed_speed and d.v_min > 0]
    if slow:
        raise RunFailure(
            f"baseline: drone {slow[0]} has a least speed, which a flight that stops at every "
            "corner cannot keep"
        )
    polylines = baseline_polylines(prob)
    paths = [polyline_path(p, stop_at_corners=not d.fixed_speed) for p, d in zip(polylines, scenario.drones)]
    flights = []
    for i, d in enumerate(scenario.drones):
        if d.fixed_speed:
            flights.append(None)
            continue
        plan = FlightPlan(d.earliest_departure, *planned_limits(d.v_max, d.a_max, cfg), polyline=polylines[i])
        flights.append(plan.profile(paths[i]))
    placer = _Placer(prob, paths, flights)
    for i in placer.order:
        placer.place(i, 0.0)
    chosen = _baseline_plans(prob, paths, flights, placer.delays)
    for _ in range(n):  # the exact check of the sampled chords; rarely moves anyone
        check = verify(scenario, flight_motions(prob, chosen))
        late = {}
        for kind, a, b, *_ in check.violations:
            if kind in ("separation", "line_of_sight") and b:
                ia, ib = scenario.drone_ids.index(a), scenario.drone_ids.index(b)
                later = ia if placer.order.index(ia) > placer.order.index(ib) else ib
                late[later] = True
        if not late:
            break
        for i in late:
            del placer.placed[i]
            placer.place(i, placer.delays[i] + cfg.baseline_step)
        chosen = _baseline_plans(prob, paths, flights, placer.delays)
    stats = unbounded_stats(
        "baseline",
        "-",
        "feasible",
        objective_value(prob, chosen, list(range(n))),
        time.perf_counter() - t_start,
    )
    return chosen, np.zeros(len(prob.conflicts), dtype=np.int8), stats


class _Placer:
    """The drones of the ``baseline`` placed one at a time, longest flight first (``order``):
    each takes the least delay (``delays`` [s]) whose flight, sampled every ``CHECK_DT``, keeps
    clear of the drones placed before it (``placed``: their sample times and positions)."""

    def __init__(self, prob: Problem, paths: list, flights: list) -> None:
        scenario = prob.scenario
        self.prob, self.paths, self.flights = prob, paths, flights
        self.duration = [
            least_time(d, paths[i].length) if d.fixed_speed else flights[i].duration
            for i, d in enumerate(scenario.drones)
        ]
        duration = self.duration
        self.order = sorted(range(len(scenario.drones)), key=lambda i: (-duration[i], scenario.drones[i].id))
        self.placed: dict[int, tuple[FloatArray, FloatArray]] = {}  # drone -> (times, positions)
        self.boxes: dict[int, tuple[int, FloatArray, FloatArray]] = {}  # drone -> _window_boxes
        self.delays: dict[int, float] = {}
        self.coupled: dict[int, list[tuple[int, int]]] = {}  # drone -> (other drone, obstacle)
        for c in scenario.couplings:
            self.coupled.setdefault(c.drones[0], []).append((c.drones[1], c.obstacle))
            self.coupled.setdefault(c.drones[1], []).append((c.drones[0], c.obstacle))

    def motion(self, i: int, departure: float) -> tuple[FloatArray, FloatArray]:
        """Drone ``i``'s flight from ``departure``, sampled every ``CHECK_DT`` and at its end:
        times (k,) [s] and positions (k, 3) [m]."""
        d = self.prob.scenario.drones[i]
        path = self.paths[i]
        if d.fixed_speed:
            t = departure + least_time(d, path.starts)
            corners = path.corners
            ts = np.append(np.arange(t[0], t[-1], CHECK_DT), t[-1])
            return ts, np.stack([np.interp(ts, t, corners[:, c]) for c in range(3)], axis=1)
        breaks, coeffs = fly(path, self.flights[i], departure)
        ts = np.arange(breaks[0], breaks[-1], CHECK_DT)
        ts = np.append(ts, breaks[-1])
        return ts, evaluate(breaks, coeffs, ts)

    def near(self, ts: FloatArray, ps: FloatArray) -> set[int]:
        """The drones placed that may come within the separation of the samples ``ts``, ``ps``:
        all but those whose samples' box lies farther than it (plus 1e-6 m) from theirs in every
        :data:`WINDOW` both fly in (the chords between samples lie within the boxes of their
        window and its two neighbours, :func:`_window_boxes`), so :meth:`clear`'s answer is the
        same with or without them."""
        if not self.placed:
            return set()
        w0, lo_i, hi_i = _window_boxes(ts, ps)
        nw = len(lo_i)
        js = list(self.placed)
        lo_j, hi_j = np.full((len(js), nw, 3), np.inf), np.full((len(js), nw, 3), -np.inf)
        for n, j in enumerate(js):
            wj, lj, hj = self.boxes[j]
            a, b = max(w0, wj), min(w0 + nw, wj + len(lj))
            if a < b:
                lo_j[n, a - w0:b - w0], hi_j[n, a - w0:b - w0] = lj[a - wj:b - wj], hj[a - wj:b - wj]
        gap = np.maximum(np.maximum(lo_i[None] - hi_j, lo_j - hi_i[None]), 0.0)
        least = np.einsum("nwk,nwk->nw", gap, gap).min(axis=1)
        reach = self.prob.scenario.separation + 1e-6
        return {js[n] for n in np.flatnonzero(least < reach * reach)}

    def clear(self, i: int, ts: FloatArray, ps: FloatArray) -> bool:
        """Whether drone ``i``'s samples keep the separation from every drone placed, and the
        segment to a coupled one stays blocked by its obstacle, on their common times (checked
        sample by sample against the drones :meth:`near` them and the coupled ones)."""
        scenario = self.prob.scenario
        near = self.near(ts, ps) | {j for j, _ in self.coupled.get(i, [])}
        for j, (tj, pj) in self.placed.items():
            if j not in near:
                continue
            lo, hi = max(ts[0], tj[0]), min(ts[-1], tj[-1])
            if hi - lo <= 1e-9:
                continue
            grid = np.union1d(ts[(ts >= lo) & (ts <= hi)], tj[(tj >= lo) & (tj <= hi)])
            grid = grid[(grid > lo) & (grid < hi)] if len(grid) > 2 else grid
            if len(grid) == 0:
                continue
            a = np.stack([np.interp(grid, ts, ps[:, c]) for c in range(3)], axis=1)
            b = np.stack([np.interp(grid, tj, pj[:, c]) for c in range(3)], axis=1)
            if np.linalg.norm(a - b, axis=1).min() < scenario.separation:
                return False
            for other, obstacle in self.coupled.get(i, []):
                if other == j:
                    g = scenario.obstacles[obstacle].segment_distance(a, b)
                    if np.any(g > -1e-9):
                        return False
        return True

    def place(self, i: int, start: float) -> None:
        """Place drone ``i`` at the least delay from ``start`` on, in steps of
        ``schedule.baseline_step``, that keeps it clear.

        Raises
        ------
        RunFailure
            When no delay within its window (or four times the horizon) keeps it clear.
        """
        d = self.prob.scenario.drones[i]
        delay = start
        latest = d.latest_departure - d.earliest_departure
        duration = self.duration[i]
        while True:
            if delay > latest + 1e-9 or d.earliest_departure + delay + duration > self.prob.horizon * 4:
                raise RunFailure(
                    f"baseline: drone {d.id} finds no departure within its window that keeps clear "
                    "of the drones before it"
                )
            ts, ps = self.motion(i, d.earliest_departure + delay)
            if ts[-1] > d.latest_arrival + 1e-9:
                raise RunFailure(
                    f"baseline: drone {d.id} cannot leave late enough to keep clear of the drones "
                    f"before it and still land by its latest_arrival {d.latest_arrival:g} s"
                )
            if self.clear(i, ts, ps):
                self.placed[i], self.delays[i] = (ts, ps), delay
                self.boxes[i] = _window_boxes(ts, ps)
                return
            delay += self.prob.cfg.baseline_step


WINDOW = 1.0
"""[s] Time windows of the baseline's look for drones near a candidate (:meth:`_Placer.near`)."""


def _window_boxes(ts: FloatArray, ps: FloatArray) -> tuple[int, FloatArray, FloatArray]:
    """The first :data:`WINDOW` (``floor(t / WINDOW)``) of the samples ``ts`` (k,) [s], ``ps``
    (k, 3) [m], and per window from it (w, 3) the least and the largest coordinates of the
    samples in it and in its two neighbours (a chord between two samples crossing a window's
    edge lies within them)."""
    wid = np.floor(ts / WINDOW).astype(np.int64)
    w0 = int(wid[0])
    starts = np.r_[0, np.flatnonzero(np.diff(wid)) + 1]
    nw = int(wid[-1]) - w0 + 1
    lo, hi = np.full((nw, 3), np.inf), np.full((nw, 3), -np.inf)
    lo[wid[starts] - w0] = np.minimum.reduceat(ps, starts, axis=0)
    hi[wid[starts] - w0] = np.maximum.reduceat(ps, starts, axis=0)
    lo2, hi2 = lo.copy(), hi.copy()
    lo2[1:], hi2[1:] = np.minimum(lo2[1:], lo[:-1]), np.maximum(hi2[1:], hi[:-1])
    lo2[:-1], hi2[:-1] = np.minimum(lo2[:-1], lo[1:]), np.maximum(hi2[:-1], hi[1:])
    return w0, lo2, hi2


def _baseline_plans(prob: Problem, paths, flights, delays: dict[int, float]) -> dict[int, TrackPlan]:
    out = {}
    for i, d in enumerate(prob.scenario.drones):
        dep = d.earliest_departure + delays[i]
        s = paths[i].starts
        if d.fixed_speed:
            times = dep + least_time(d, s)
            out[i] = TrackPlan(0, s, paths[i].position(s), times, times.copy())
            continue
        corners = paths[i].corners
        times = dep + flights[i].time(s)
        plan = FlightPlan(dep, *planned_limits(d.v_max, d.a_max, prob.cfg), polyline=corners)
        out[i] = TrackPlan(0, s, corners, times, times.copy(), plan, flights[i])
    return out
