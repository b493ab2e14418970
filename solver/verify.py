"""Continuous-time verification of timed motions: separation, clearance and limits.

Any stage that emits motion hands it here as :class:`Motion` objects: positions at increasing
times with straight-line, constant-velocity motion in between (a timetable is exactly that;
densely sampled smooth trajectories are that to within their sampling). The checks are:

* **Separation**, exact for piecewise-linear motion: on every common time interval
  ``[tau_k, tau_{k+1}]`` of two drones the relative position ``r(t) = r_k + (t - tau_k) w`` is
  linear, so ``min |r(t)|`` is in closed form at ``t* = clip(tau_k - r_k . w / |w|^2)``. Only
  while both drones are airborne, from departure to arrival; a drone that lands at the instant
  another takes off does not meet it.
* **World bounds**, exact for piecewise-linear motion (the world is a convex box): every point
  within ``world.bounds``; the value of a row is how far outside [m].
* **Clearance**, exact per straight piece (segment-to-obstacle distance,
  :func:`solver.geometry.segment_clearance`).
* **Speed** ``|v| <= v_max`` (and ``>= v_min`` when set) per piece, or at the samples when
  velocities are given (a multirotor's least speed from the first sample that reaches it to
  the last: it takes off and lands at rest).
* **Acceleration** ``|a| <= a_max`` at the samples when accelerations are given; for a
  piecewise-linear timetable, whose speed jumps at its key points, the check is the
  reachability condition the schedule model imposes: from rest, arc length ``s`` takes at least
  ``tau(s)`` (:func:`min_time_from_rest`), and the rest of the path as long again to stop.

Every failure becomes a row of the violation table (kind, drones, time, place, value, limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .geometry import segment_clearance
from .scenario import Scenario

FloatArray = NDArray[np.float64]
TOLERANCE = 1e-6
"""Absolute tolerance [m, m/s, s] of every check: rounding, not a safety margin."""
SIGHT_RESOLUTION = 5e-4
"""[m] The line-of-sight check proves the segment blocked to within this (half the least step
it refines to; :func:`sight_check`)."""
SPEED_TOLERANCE = 1e-4
"""Relative tolerance of a fixed-speed drone's constant speed and curvature: the polynomial
pieces that carry its arcs match them to about 1e-7."""


@dataclass(frozen=True)
class Motion:
    """Timed motion of one drone: straight lines at constant velocity between samples."""

    drone: str
    """Drone id."""
    t: FloatArray
    """(n,) [s] strictly increasing; ``t[0]`` departure, ``t[-1]`` arrival."""
    p: FloatArray
    """(n, 3) [m] positions."""
    v: FloatArray | None = None
    """(n, 3) [m/s] velocities at the samples (smooth trajectories), or None."""
    a: FloatArray | None = None
    """(n, 3) [m/s^2] accelerations at the samples, or None."""

    def __post_init__(self) -> None:
        n = len(self.t)
        if n < 2 or np.shape(self.p) != (n, 3):
            raise ValueError(f"Motion {self.drone}: need t (n >= 2,) and p (n, 3)")
        if np.any(np.diff(self.t) <= 0):
            raise ValueError(f"Motion {self.drone}: times must increase strictly")
        for name in ("v", "a"):
            value = getattr(self, name)
            if value is not None and np.shape(value) != (n, 3):
                raise ValueError(f"Motion {self.drone}: {name} must have shape ({n}, 3)")

    def position(self, t: FloatArray) -> FloatArray:
        """Positions (k, 3) at times (k,) inside ``[t[0], t[-1]]`` (linear interpolation)."""
        return np.stack([np.interp(t, self.t, self.p[:, k]) for k in range(3)], axis=1)


VIOLATION_COLUMNS = ("kind", "drone", "other", "t", "x", "y", "z", "value", "limit")


@dataclass(frozen=True)
class Verification:
    """What the verifier found."""

    min_separation: float
    """Least distance of two airborne drones [m] (+inf with one drone)."""
    min_separation_pair: tuple[str, str] | None
    min_separation_time: float
    """[s]"""
    min_clearance: float
    """Least obstacle clearance of any airborne position [m] (+inf without obstacles)."""
    min_clearance_drone: str | None
    max_speed_ratio: float
    """Largest ``|v| / v_max``."""
    max_accel_ratio: float
    """Largest ``|a| / a_max``; NaN for piecewise-linear motion (checked by reachability)."""
    violations: tuple[tuple, ...]
    """Rows ``(kind, drone, other, t, x, y, z, value, limit)``; kind is ``separation``,
    ``clearance``, ``bounds`` (value: how far outside the world [m], inf at a sample that is not
    finite), ``speed``, ``min_speed``, ``acceleration``, ``line_of_sight`` (value: how far
    outside the obstacle the joining segment passes [m]), ``constant_speed`` (value: ``|v|``) or
    ``curvature`` (value: ``|v x a| / |v|^3`` [1/m]); on polynomial trajectories also ``jerk`` and
    ``continuity`` (value: the largest step of acceleration or jerk at a break over its limit)."""
    min_sight_depth: float = math.inf
    """Least depth by which a coupled pair's joining segment passes through its obstacle,
    ``-max g`` over the common samples [m] (negative: they saw each other; +inf: no coupling)."""
    max_curvature_ratio: float = math.nan
    """Largest curvature times ``min_turn_radius`` of a fixed-speed drone (NaN: none, or a
    timetable)."""
    max_jerk_ratio: float = math.nan
    """Largest ``|jerk| / j_max`` of a smooth flight, exact on its polynomials (NaN: none)."""
    close_pairs: tuple[tuple[str, str, float], ...] = field(default=(), compare=False)
    """Pairs that came within ``separation + near`` of each other, with their least distance
    [m] (only when :func:`verify` was asked for them; not an artifact)."""

    @property
    def ok(self) -> bool:
        return not self.violations

    def count(self, kind: str) -> int:
        return sum(1 for row in self.violations if row[0] == kind)


def min_time_from_rest(s: FloatArray, v_max: float, a_max: float) -> FloatArray:
    """Least time to cover arc length ``s`` from rest under ``|v| <= v_max``, ``|a| <= a_max``.

    ``tau(s) = sqrt(2 s / a)`` for ``s <= v^2 / (2 a)``, else ``s / v + v / (2 a)``.
    """
    s = np.maximum(np.asarray(s, dtype=float), 0.0)
    knee = v_max * v_max / (2.0 * a_max)
    return np.where(s <= knee, np.sqrt(2.0 * s / a_max), s / v_max + v_max / (2.0 * a_max))


def rest_to_rest_time(length: float, v_max: float, a_max: float) -> float:
    """Least time to fly ``length`` from rest to rest (trapezoid or triangle speed profile).

    ``T(L) = L / v + v / a`` for ``L >= v^2 / a``, else ``2 sqrt(L / a)``.
    """
    if length >= v_max * v_max / a_max:
        return length / v_max + v_max / a_max
    return 2.0 * math.sqrt(max(length, 0.0) / a_max)


def verify(
    scenario: Scenario, motions: list[Motion], piecewise_linear: bool = True, near: float = 0.0,
    memo: dict | None = None,
) -> Verification:
    """Check separation, clearance, speed and acceleration of all motions together.

    Parameters
    ----------
    scenario
        Limits and obstacles.
    motions
        One per drone, in scenario order.
    piecewise_linear
        True for a timetable (reachability stands in for the acceleration check); false for
        sampled smooth trajectories (``v`` and ``a`` must be given).
    near
        Also list the pairs closer than ``separation + near`` [m] (``close_pairs``).
    memo
        Keeps each motion's own checks (clearance, speed, acceleration, curvature), keyed by
        the object, for a caller that verifies again, against the same scenario, with one
        motion changed.
    """
    drones = {d.id: d for d in scenario.drones}
    rows: list[tuple] = []
    best, best_pair, best_t, close = _separation(scenario, motions, near, rows)

    min_depth = math.inf
    index = {m.drone: k for k, m in enumerate(motions)}
    for c in scenario.couplings:
        a, b = (motions[index[scenario.drones[k].id]] for k in c.drones)
        depth, row = sight_check(a, b, scenario.obstacles[c.obstacle])
        min_depth = min(min_depth, depth)
        if row is not None:
            rows.append(row)

    # Clearance, speed, acceleration, drone by drone.
    min_clr, min_clr_drone = math.inf, None
    max_v_ratio, max_a_ratio = 0.0, math.nan
    max_kappa_ratio = math.nan
    for m in motions:
        found = memo.get(id(m)) if memo is not None else None
        if found is None or found[0] is not m or found[1] != piecewise_linear:
            found = (m, piecewise_linear, *_motion_checks(scenario, m, drones[m.drone], piecewise_linear))
            if memo is not None:
                memo[id(m)] = found
        _, _, clr, v_ratio, kappa, a_ratio, own = found
        rows.extend(own)
        if clr < min_clr:
            min_clr, min_clr_drone = clr, m.drone
        max_v_ratio = max(max_v_ratio, v_ratio)
        if kappa is not None:
            max_kappa_ratio = kappa if math.isnan(max_kappa_ratio) else max(max_kappa_ratio, kappa)
        if a_ratio is not None:
            max_a_ratio = a_ratio if math.isnan(max_a_ratio) else max(max_a_ratio, a_ratio)
    rows.sort(key=lambda r: (r[0], r[3], r[1], r[2]))
    return Verification(
        min_separation=best,
        min_separation_pair=best_pair,
        min_separation_time=best_t,
        min_clearance=min_clr,
        min_clearance_drone=min_clr_drone,
        max_speed_ratio=max_v_ratio,
        max_accel_ratio=max_a_ratio,
        violations=tuple(
            tuple(float(x) if isinstance(x, (np.floating, float)) else x for x in r) for r in rows
        ),
        min_sight_depth=float(min_depth),
        max_curvature_ratio=float(max_kappa_ratio),
        close_pairs=tuple(close),
    )


def _motion_checks(scenario: Scenario, m: Motion, d, piecewise_linear: bool):
    """One motion's own checks: ``(least clearance [m], max |v| / v_max, largest kappa R of a
    fixed-speed drone or None, max |a| / a_max or None, its violation rows)``."""
    rows: list[tuple] = []
    clr = _bounds_and_clearance(scenario, m, rows)
    speed, times, places = _speeds(m)
    v_ratio = _speed_rows(m, d, speed, times, places, rows)
    if d.fixed_speed and m.v is not None:
        # its a_max is the centripetal v^2 / R: the curvature check
        return clr, v_ratio, _fixed_speed_rows(m, d, speed, times, places, rows), None, rows
    return clr, v_ratio, None, _acceleration_rows(m, d, piecewise_linear, rows), rows


def _separation(scenario: Scenario, motions: list[Motion], near: float, rows: list[tuple]):
    """Separation, pair by pair, a row per pair closer than ``separation``: ``(least distance
    [m], its pair, its time [s], the pairs closer than separation + near)``. A pair whose
    bounding boxes are farther apart than both the least distance so far and
    ``separation + near`` is skipped (the boxes' gap bounds its distance from below)."""
    sep = scenario.separation
    lo, hi = _bucket_boxes(motions)
    best, best_pair, best_t = math.inf, None, math.nan
    close = []
    for i in range(len(motions)):
        # the least gap of the two drones' boxes over the time buckets: below their distance
        gaps = np.maximum(0.0, np.maximum(lo[i] - hi[i + 1 :], lo[i + 1 :] - hi[i]))
        bound = np.sqrt(np.einsum("jbk,jbk->jb", gaps, gaps)).min(axis=1, initial=math.inf)
        for j in range(i + 1, len(motions)):
            if bound[j - i - 1] >= max(best, sep + near):
                continue
            d, t, where = pair_min_distance(motions[i], motions[j])
            if d < best:
                best, best_pair, best_t = d, (motions[i].drone, motions[j].drone), t
            if d < sep - TOLERANCE:
                rows.append(("separation", motions[i].drone, motions[j].drone, t, *where, d, sep))
            if near > 0 and d < sep + near:
                close.append((motions[i].drone, motions[j].drone, float(d)))
    return best, best_pair, best_t, close


BUCKETS = 128
"""Time buckets of :func:`_bucket_boxes`."""


def _bucket_boxes(motions: list[Motion]) -> tuple[FloatArray, FloatArray]:
    """Each motion's bounding box in each of :data:`BUCKETS` equal time buckets over all of
    them, ``lo`` and ``hi`` (n, BUCKETS, 3) [m]: the box of its samples in the bucket and of its
    positions at the bucket's two ends (interpolated, held at its own first and last), so it
    holds every position the piecewise-linear motion takes there; an empty box (``+inf``,
    ``-inf``) where it is not in the air. Two drones' least distance is at least the least
    gap of their boxes over the buckets."""
    n = len(motions)
    lo = np.full((n, BUCKETS, 3), math.inf)
    hi = np.full((n, BUCKETS, 3), -math.inf)
    if not n:
        return lo, hi
    t0 = min(float(m.t[0]) for m in motions)
    t1 = max(float(m.t[-1]) for m in motions)
    edges = np.linspace(t0, t1 if t1 > t0 else t0 + 1.0, BUCKETS + 1)
    for q, m in enumerate(motions):
        first = max(int(np.searchsorted(edges, m.t[0], side="right")) - 1, 0)
        last = min(int(np.searchsorted(edges, m.t[-1], side="left")), BUCKETS)  # one past
        at = np.clip(edges[first : last + 1], m.t[0], m.t[-1])
        ends = np.stack([np.interp(at, m.t, m.p[:, k]) for k in range(3)], axis=1)
        lo[q, first:last] = np.minimum(ends[:-1], ends[1:])
        hi[q, first:last] = np.maximum(ends[:-1], ends[1:])
        inside = np.clip(np.searchsorted(edges, m.t, side="right") - 1, 0, BUCKETS - 1)
        np.minimum.at(lo[q], inside, m.p)
        np.maximum.at(hi[q], inside, m.p)
    return lo, hi


def _bounds_and_clearance(scenario: Scenario, m: Motion, rows: list[tuple]) -> float:
    """World bounds and obstacle clearance of one motion, a row for the worst point outside and
    the worst piece too close; returns its least clearance [m] (+inf: nothing to measure)."""
    clr = scenario.obstacle_clearance
    finite = np.isfinite(m.p).all(axis=1) & np.isfinite(m.t)
    if not finite.all():  # a sample that is nowhere: outside the world, by an infinite amount
        k = int(np.argmin(finite))
        rows.append(("bounds", m.drone, "", float(m.t[k]), *m.p[k], math.inf, 0.0))
    # World bounds: a box is convex, so straight pieces between points inside stay inside.
    out = np.maximum(scenario.bounds_min - m.p, m.p - scenario.bounds_max).max(axis=1)
    k = int(np.argmax(out))
    if out[k] > TOLERANCE:
        rows.append(("bounds", m.drone, "", float(m.t[k]), *m.p[k], float(out[k]), 0.0))
    p0, p1 = m.p[:-1], m.p[1:]
    moving = np.linalg.norm(p1 - p0, axis=1) > 0.0
    if not (scenario.obstacles and moving.any()):
        return math.inf
    c, _ = segment_clearance(scenario.obstacles, p0[moving], p1[moving], reach=clr + 1.0)
    k = int(np.argmin(c))
    if c[k] < clr - TOLERANCE:
        t = float(m.t[:-1][moving][k])
        rows.append(("clearance", m.drone, "", t, *p0[moving][k], float(c[k]), clr))
    return float(c[k])


def _speeds(m: Motion) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``|v|`` with its times and places: at the samples when velocities are given, else per
    straight piece (at its start)."""
    if m.v is not None:
        return np.linalg.norm(m.v, axis=1), m.t, m.p
    p0, p1 = m.p[:-1], m.p[1:]
    return np.linalg.norm(p1 - p0, axis=1) / np.diff(m.t), m.t[:-1], p0


def _speed_rows(m: Motion, d, speed: FloatArray, times: FloatArray, places: FloatArray, rows: list) -> float:
    """``|v| <= v_max``, and ``|v| >= v_min`` when set (a multirotor with velocities from the
    first sample that reaches it to the last: it takes off and lands at rest); returns
    ``max |v| / v_max``."""
    k = int(np.argmax(speed))
    ratio = float(speed[k]) / d.v_max
    if speed[k] > d.v_max + TOLERANCE:
        rows.append(("speed", m.drone, "", float(times[k]), *places[k], float(speed[k]), d.v_max))
    if d.v_min > 0:
        span = np.arange(len(speed))
        if m.v is not None and not d.fixed_speed:
            # a multirotor takes off from rest and lands at rest: the least speed holds
            # from the first sample that reaches it to the last
            fast = np.flatnonzero(speed >= d.v_min - TOLERANCE)
            span = np.arange(fast[0], fast[-1] + 1) if fast.size else span
        k = int(span[np.argmin(speed[span])])
        if speed[k] < d.v_min - TOLERANCE:
            rows.append(("min_speed", m.drone, "", float(times[k]), *places[k], float(speed[k]), d.v_min))
    return ratio


def _fixed_speed_rows(m: Motion, d, speed: FloatArray, times: FloatArray, places: FloatArray, rows: list):
    """A fixed-speed drone flies at its speed from take-off to landing (``||v| - v| <= 1e-4 v``),
    on arcs no tighter than its radius (``kappa R <= 1``, when accelerations are given);
    returns the largest ``kappa R`` (None without accelerations)."""
    dev = np.abs(speed - d.v_max)
    k = int(np.argmax(dev))
    if dev[k] > SPEED_TOLERANCE * d.v_max:
        row = ("constant_speed", m.drone, "", float(times[k]), *places[k], float(speed[k]), d.v_max)
        rows.append(row)
    if m.a is None:
        return None
    kappa = curvature(m.v, m.a)
    k = int(np.argmax(kappa))
    ratio = float(kappa[k]) * d.min_turn_radius
    if ratio > 1 + SPEED_TOLERANCE:
        limit = 1.0 / d.min_turn_radius
        rows.append(("curvature", m.drone, "", float(m.t[k]), *m.p[k], float(kappa[k]), limit))
    return ratio


def _acceleration_rows(m: Motion, d, piecewise_linear: bool, rows: list):
    """``|a| <= a_max`` at the samples when accelerations are given; for a multirotor's
    timetable, the reachability the schedule model imposes instead: arc length ``s`` from the
    start takes at least ``tau(s)`` and the rest ``tau(L - s)`` (:func:`min_time_from_rest`).
    Returns ``max |a| / a_max`` (None without accelerations)."""
    if m.a is not None:
        acc = np.linalg.norm(m.a, axis=1)
        k = int(np.argmax(acc))
        ratio = float(acc[k]) / d.a_max
        if acc[k] > d.a_max + TOLERANCE:
            rows.append(("acceleration", m.drone, "", float(m.t[k]), *m.p[k], float(acc[k]), d.a_max))
        return ratio
    if piecewise_linear and not d.fixed_speed:
        p0, p1 = m.p[:-1], m.p[1:]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(p1 - p0, axis=1))])
        elapsed = m.t - m.t[0]
        remaining = m.t[-1] - m.t
        need_in = min_time_from_rest(s, d.v_max, d.a_max)
        need_out = min_time_from_rest(s[-1] - s, d.v_max, d.a_max)
        short = np.maximum(need_in - elapsed, need_out - remaining)
        k = int(np.argmax(short))
        if short[k] > TOLERANCE:
            rows.append(("acceleration", m.drone, "", float(m.t[k]), *m.p[k], float(short[k]), 0.0))
    return None


def curvature(v: FloatArray, a: FloatArray) -> FloatArray:
    """Curvature ``|v x a| / |v|^3`` [1/m] of each sample (0 where the drone is at rest)."""
    cross = np.linalg.norm(np.cross(v, a), axis=1)
    speed = np.linalg.norm(v, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(speed > 1e-9, cross / np.maximum(speed, 1e-12) ** 3, 0.0)


def sight_check(a: Motion, b: Motion, obstacle, dt: float = 0.05) -> tuple[float, tuple | None]:
    """Line-of-sight check of two drones past ``obstacle`` over their common airborne time.

    The least signed distance ``g(t)`` from the obstacle to the segment joining the two drones
    must stay ``<= 0`` (the segment meets the obstacle). ``g`` is evaluated at every sample time
    of either motion and every ``dt`` between; on an interval ``[u, w]`` between two of these
    both motions are straight, each end of the segment moves by at most ``D`` (the larger of the
    two drones' steps) and ``g`` is 1-Lipschitz in either end, so

        max_[u, w] g <= (g(u) + g(w) + D) / 2

    (the meeting point of the two cones from the ends). An interval where that bound is not
    ``<= 0`` is halved and both halves checked again, until every interval is proven blocked or
    ``g > 0`` is found at a point (a violation), or the interval's steps are shorter than
    ``2`` :data:`SIGHT_RESOLUTION` with ``g <= 0`` at both ends. So the check is exact to
    :data:`SIGHT_RESOLUTION` on the piecewise-linear motions, with work only where the segment
    grazes the obstacle.
    Returns the least depth ``-max g`` over the points evaluated [m] and the worst violating
    row, or None.
    """
    t0, t1 = max(a.t[0], b.t[0]), min(a.t[-1], b.t[-1])
    if t1 - t0 <= 1e-9:
        return math.inf, None
    grid = np.arange(t0, t1, dt)
    ts = np.union1d(np.union1d(a.t[(a.t >= t0) & (a.t <= t1)], b.t[(b.t >= t0) & (b.t <= t1)]), grid)
    ts = np.union1d(ts, [t0, t1])
    ts = ts[(ts > t0 - 1e-12) & (ts <= t1)]
    if ts[-1] < t1 - 1e-9:
        ts = np.append(ts, t1)
    ts[-1] = t1  # the landing instant closes the last interval but is not airborne itself
    pa, pb = a.position(ts), b.position(ts)
    g = obstacle.segment_distance(pa, pb)
    airborne = ts < t1 - 1e-9
    worst_t, worst_g, worst_mid = float(ts[0]), -math.inf, 0.5 * (pa[0] + pb[0])

    def note(t, gv, ma, mb, alive):
        nonlocal worst_t, worst_g, worst_mid
        gv = np.where(alive, gv, -np.inf)
        if len(gv) and gv.max() > worst_g:
            k = int(np.argmax(gv))
            worst_t, worst_g, worst_mid = float(t[k]), float(gv[k]), 0.5 * (ma[k] + mb[k])

    note(ts, g, pa, pb, airborne)
    # the open intervals [u, w] still to prove
    u, w = ts[:-1], ts[1:]
    gu, gw = g[:-1], g[1:]
    au, aw, bu, bw = pa[:-1], pa[1:], pb[:-1], pb[1:]
    for _ in range(60):
        if worst_g > TOLERANCE:
            break
        drift = np.maximum(np.linalg.norm(aw - au, axis=1), np.linalg.norm(bw - bu, axis=1))
        # proven, or blocked at both ends of a step shorter than the resolution (a drone that
        # rides the obstacle's boundary keeps g = 0, which no bound of this kind can prove)
        open_ = (0.5 * (gu + gw + drift) > TOLERANCE) & (drift > 2.0 * SIGHT_RESOLUTION)
        if not open_.any():
            break
        u, w, gu, gw = u[open_], w[open_], gu[open_], gw[open_]
        au, aw, bu, bw = au[open_], aw[open_], bu[open_], bw[open_]
        m = 0.5 * (u + w)
        am, bm = 0.5 * (au + aw), 0.5 * (bu + bw)  # both straight on [u, w]
        gm = obstacle.segment_distance(am, bm)
        note(m, gm, am, bm, m < t1 - 1e-9)
        u, w = np.concatenate([u, m]), np.concatenate([m, w])
        gu, gw = np.concatenate([gu, gm]), np.concatenate([gm, gw])
        au, aw = np.concatenate([au, am]), np.concatenate([am, aw])
        bu, bw = np.concatenate([bu, bm]), np.concatenate([bm, bw])
    else:  # not settled after 60 halvings (a graze within rounding): counted against the plan
        worst_g = max(worst_g, TOLERANCE * 2)
    if worst_g > TOLERANCE:
        return float(-worst_g), ("line_of_sight", a.drone, b.drone, worst_t, *worst_mid, float(worst_g), 0.0)
    return float(-worst_g), None


def pair_min_distance(a: Motion, b: Motion) -> tuple[float, float, FloatArray]:
    """Exact least distance of two piecewise-linear motions over their common airborne time.

    Returns the distance [m], the time [s] and the midpoint of the two drones (3,) [m]; +inf
    when they are never airborne together.
    """
    t0 = max(a.t[0], b.t[0])
    t1 = min(a.t[-1], b.t[-1])
    if t1 - t0 <= 1e-9:
        # Never airborne together: a drone is airborne on (departure, arrival), so one landing
        # at the instant the other takes off is not a meeting.
        return math.inf, math.nan, np.full(3, np.nan)
    ts = np.union1d(a.t[(a.t > t0) & (a.t < t1)], b.t[(b.t > t0) & (b.t < t1)])
    ts = np.concatenate([[t0], ts, [t1]])
    pa = a.position(ts)
    pb = b.position(ts)
    r = pa - pb
    if len(ts) == 1 or t1 == t0:
        d = np.linalg.norm(r, axis=1)
        k = int(np.argmin(d))
        return float(d[k]), float(ts[k]), 0.5 * (pa[k] + pb[k])
    dt = np.diff(ts)
    w = (r[1:] - r[:-1]) / dt[:, None]
    ww = np.einsum("ij,ij->i", w, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where(ww > 0, -np.einsum("ij,ij->i", r[:-1], w) / np.where(ww > 0, ww, 1.0), 0.0)
    tau = np.clip(tau, 0.0, dt)
    closest = r[:-1] + tau[:, None] * w
    d = np.linalg.norm(closest, axis=1)
    k = int(np.argmin(d))
    t = float(ts[k] + tau[k])
    mid = 0.5 * (a.position(np.array([t]))[0] + b.position(np.array([t]))[0])
    return float(d[k]), t, mid
