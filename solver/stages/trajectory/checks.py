"""The verifier on polynomial trajectories: sampled for the distances, exact on the polynomials
for the world bounds and the speed and acceleration limits, and for a smooth flight its jerk
limit and its continuity (acceleration and jerk without a step at any break)."""

from __future__ import annotations

import functools
import math
from dataclasses import replace

import numpy as np
from numpy.polynomial import polynomial as P
from numpy.typing import NDArray

from ...linalg import mat_mul
from ...scenario import Scenario
from ...verify import Motion, Verification, verify
from .model import DroneTrajectory, sample_trajectory

FloatArray = NDArray[np.float64]


def verify_all(
    scenario: Scenario, trajs: list[DroneTrajectory], dt: float, near: float = 0.0, memo: dict | None = None
) -> Verification:
    """The verifier on every trajectory sampled every ``dt``, with the bounds and the limits
    checked exactly on the polynomials; ``memo`` keeps the samples of trajectories met before
    (keyed by the object) and their own checks, for a caller that re-verifies with one drone
    changed."""
    motions = []
    for tr in trajs:
        motion = memo.get(id(tr)) if memo is not None else None
        if motion is None or motion[0] is not tr:
            t, p, v, a = sample_trajectory(tr, dt)
            motion = (tr, Motion(tr.drone, t, p, v, a))
            if memo is not None:
                memo[id(tr)] = motion
        motions.append(motion[1])
    own = memo.setdefault("motions", {}) if memo is not None else None
    check = verify(scenario, motions, piecewise_linear=False, near=near, memo=own)
    # Between the samples, a polynomial may pass a bound or a limit that the samples keep: the
    # world bounds (every drone) and the speed and acceleration limits (multirotors) are checked
    # exactly on the polynomials instead, and their sampled rows dropped.
    exact = {tr.drone for tr, d in zip(trajs, scenario.drones) if not d.fixed_speed}
    rows = [
        r for r in check.violations
        if r[0] != "bounds" and not (r[0] in ("speed", "acceleration") and r[1] in exact)
    ]
    v_ratio, a_ratio, j_ratio = check.max_speed_ratio, check.max_accel_ratio, math.nan
    for tr, d in zip(trajs, scenario.drones):
        row = bounds_excursion(scenario, tr)
        if row is not None:
            rows.append(row)
        if d.fixed_speed:
            continue
        found, vr, ar = limit_excursions(tr, d.v_max, d.a_max)
        rows += found
        v_ratio = max(v_ratio, vr)
        a_ratio = ar if math.isnan(a_ratio) else max(a_ratio, ar)
        if tr.method == "smooth":  # continuous in acceleration and jerk, the jerk within j_max
            found, jr = jerk_excursion(tr, d.j_max)
            rows += found
            j_ratio = jr if math.isnan(j_ratio) else max(j_ratio, jr)
            row = continuity_excursion(tr, d.a_max, d.j_max)
            if row is not None:
                rows.append(row)
    rows.sort(key=lambda r: (r[0], r[3], r[1], r[2]))
    return replace(check, violations=tuple(rows), max_speed_ratio=v_ratio, max_accel_ratio=a_ratio,
                   max_jerk_ratio=j_ratio)


_NET = np.linspace(0.0, 1.0, 17)


def _critical_taus(c: FloatArray) -> FloatArray:
    """Where the polynomial ``sum_j c_j tau^j`` (ascending ``c``) can take its extremes on
    ``[0, 1]``: the ends, the real roots of its derivative inside, and a net of 17 points (in
    case round-off loses a root). Top coefficients of the derivative below ``1e-13`` of its
    largest are dropped first: they change it by less than that on ``[0, 1]`` but would put
    companion-matrix roots at infinity."""
    taus = [_NET]
    d = P.polyder(c)
    top = np.abs(d).max(initial=0.0)
    if top > 0:
        d = d[: np.nonzero(np.abs(d) > 1e-13 * top)[0][-1] + 1]
        if len(d) > 1:
            r = P.polyroots(d)
            taus.append(r.real[(np.abs(r.imag) <= 1e-9) & (r.real > 0.0) & (r.real < 1.0)])
    return np.concatenate(taus)


@functools.cache
def bernstein(n: int) -> FloatArray:
    """(n + 1, n + 1) ``M`` with ``b = M a``: the Bernstein coefficients on ``[0, 1]`` of the
    polynomial with monomial coefficients ``a`` (ascending), ``b_i = sum_{j <= i} C(i, j) /
    C(n, j) a_j``. The polynomial lies between ``min b`` and ``max b`` on ``[0, 1]``."""
    m = np.zeros((n + 1, n + 1))
    for i in range(n + 1):
        for j in range(i + 1):
            m[i, j] = math.comb(i, j) / math.comb(n, j)
    return m


def _squared_norm(c: FloatArray) -> FloatArray:
    """(k, 2L - 1) ascending coefficients of ``|p(tau)|^2`` for pieces ``c`` (k, L, 3)."""
    k, L, _ = c.shape
    outer = np.einsum("kia,kja->kij", c, c).reshape(k, L * L)
    return mat_mul(outer, _spread(L))


@functools.cache
def _spread(L: int) -> FloatArray:
    """(L^2, 2L - 1) 0/1: entry ``(i L + j, i + j)`` is 1 (the product ``tau^i tau^j``)."""
    spread = np.zeros((L * L, 2 * L - 1))
    spread[np.arange(L * L), (np.arange(L)[:, None] + np.arange(L)[None, :]).ravel()] = 1.0
    return spread


def bounds_excursion(scenario: Scenario, tr: DroneTrajectory, tol: float = 1e-6) -> tuple | None:
    """The violation row of the point of ``tr`` farthest outside ``world.bounds``, exact in
    continuous time, or None when it stays inside (to ``tol`` [m]).

    On each piece a coordinate is ``x(tau) = sum_j c_j tau^j``, ``tau`` in ``[0, 1]``; it lies
    within its Bernstein coefficients, so only the pieces whose coefficients leave the bounds
    are looked at closely: their extremes are among :func:`_critical_taus`.
    """
    lo, hi = scenario.bounds_min, scenario.bounds_max
    hull = np.einsum("ij,kjc->kic", bernstein(tr.coeffs.shape[1] - 1), tr.coeffs)
    suspect = (hull.min(axis=1) < lo - tol) | (hull.max(axis=1) > hi + tol)  # (pieces, 3)
    worst, where = tol, None
    for k, axis in zip(*np.nonzero(suspect)):
        c = tr.coeffs[k, :, axis]
        taus = _critical_taus(c)
        x = P.polyval(taus, c)
        excess = np.maximum(lo[axis] - x, x - hi[axis])
        m = int(np.argmax(excess))
        if excess[m] > worst:
            worst = float(excess[m])
            where = float(tr.breaks[k] + taus[m] * (tr.breaks[k + 1] - tr.breaks[k]))
    if where is None:
        return None
    p = tr.evaluate(np.array([where]), 0)[0]
    return ("bounds", tr.drone, "", where, *p, worst, 0.0)


def limit_excursions(tr: DroneTrajectory, v_max: float, a_max: float, tol: float = 1e-6):
    """``(rows, max |v| / v_max, max |a| / a_max)`` of ``tr``, exact in continuous time: a row
    for the fastest point if it passes ``v_max + tol`` and for the point of largest
    acceleration if it passes ``a_max + tol`` (see :func:`largest_norm`)."""
    rows, ratios = [], []
    for kind, r, limit in (("speed", 1, v_max), ("acceleration", 2, a_max)):
        value, t = largest_norm(tr, r, (limit + tol) ** 2)
        if value > limit + tol:
            p = tr.evaluate(np.array([t]), 0)[0]
            rows.append((kind, tr.drone, "", t, *p, value, limit))
        ratios.append(value / limit)
    return rows, ratios[0], ratios[1]


def jerk_excursion(tr: DroneTrajectory, j_max: float, rel: float = 1e-6):
    """``(rows, max |j| / j_max)`` of ``tr``, exact in continuous time on every piece: a row
    for the point of largest jerk if it passes ``j_max (1 + rel)``."""
    value, t = largest_norm(tr, 3, (j_max * (1 + rel)) ** 2)
    rows = []
    if value > j_max * (1 + rel):
        p = tr.evaluate(np.array([t]), 0)[0]
        rows.append(("jerk", tr.drone, "", t, *p, value, j_max))
    return rows, value / j_max


def continuity_excursion(tr: DroneTrajectory, a_scale: float, j_scale: float, rel: float = 1e-6):
    """A row for the largest step of the acceleration or the jerk at a break of ``tr``
    (take-off and landing included: at rest outside the flight), if it passes ``rel`` of
    ``a_scale`` or ``j_scale``; None where ``tr`` is C3 to that tolerance. The row's value is
    the step over its scale."""
    c = tr.coeffs
    N = c.shape[1]
    dur = np.diff(tr.breaks)
    worst, where = rel, None
    for r, scale in ((2, a_scale), (3, j_scale)):
        fall = np.array([math.perm(j, r) for j in range(N)], dtype=float)
        start = c[:, r, :] * math.factorial(r) / dur[:, None] ** r  # at tau = 0
        end = np.einsum("j,kjc->kc", fall, c) / dur[:, None] ** r  # at tau = 1
        zero = np.zeros((1, 3))
        steps = np.linalg.norm(np.concatenate([start, zero]) - np.concatenate([zero, end]), axis=1) / scale
        k = int(np.argmax(steps))
        if steps[k] > worst:
            worst, where = float(steps[k]), float(tr.breaks[k])
    if where is None:
        return None
    p = tr.evaluate(np.array([where]), 0)[0]
    return ("continuity", tr.drone, "", where, *p, worst, rel)


def largest_norm(tr: DroneTrajectory, r: int, floor_sq: float = math.inf) -> tuple[float, float]:
    """The largest ``|d^r p / dt^r|`` of ``tr`` and a time it is reached, exact in continuous
    time.

    On a piece of duration ``T`` the ``r``-th derivative is ``x^(r)(tau) / T^r`` per axis, so its
    squared norm is a polynomial in ``tau``. The largest Bernstein coefficient of each bounds it
    from above on its piece and its values on a net of 17 points from below; only the pieces
    whose upper bound reaches the largest lower bound (or ``floor_sq``, the square of a limit
    to compare with) can hold the maximum, and for those it is found exactly among
    :func:`_critical_taus`.
    """
    c = tr.coeffs
    N = c.shape[1]
    if r >= N:
        return 0.0, float(tr.breaks[0])
    dur = np.diff(tr.breaks)[:, None, None]
    parts = c
    for q in range(r):
        parts = parts[:, 1:, :] * np.arange(1, N - q)[None, :, None] / dur
    sq = _squared_norm(parts)
    upper = mat_mul(sq, bernstein(sq.shape[1] - 1).T).max(axis=1)
    lower = mat_mul(sq, np.vander(_NET, sq.shape[1], increasing=True).T).max(axis=1)
    floor = min(float(lower.max()), floor_sq)
    value, t = math.sqrt(max(float(lower.max()), 0.0)), float(tr.breaks[0])
    for k in np.nonzero(upper >= floor)[0]:
        taus = _critical_taus(sq[k])
        values = np.sqrt(np.maximum(P.polyval(taus, sq[k]), 0.0))
        m = int(np.argmax(values))
        if values[m] >= value:
            value, t = float(values[m]), float(tr.breaks[k] + taus[m] * (tr.breaks[k + 1] - tr.breaks[k]))
    return value, t
