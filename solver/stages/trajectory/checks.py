"""The verifier on polynomial trajectories: sampled for the distances, exact on the polynomials
for the world bounds and the speed and acceleration limits."""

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
    v_ratio, a_ratio = check.max_speed_ratio, check.max_accel_ratio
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
    rows.sort(key=lambda r: (r[0], r[3], r[1], r[2]))
    return replace(check, violations=tuple(rows), max_speed_ratio=v_ratio, max_accel_ratio=a_ratio)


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
def _bernstein(n: int) -> FloatArray:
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
    hull = np.einsum("ij,kjc->kic", _bernstein(tr.coeffs.shape[1] - 1), tr.coeffs)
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
    acceleration if it passes ``a_max + tol``.

    On a piece of duration ``T``, ``v = x'(tau) / T`` and ``a = x''(tau) / T^2`` per axis, so
    ``|v|^2`` and ``|a|^2`` are polynomials in ``tau`` (degrees ``2(D - 1)`` and ``2(D - 2)``).
    The largest Bernstein coefficient of each bounds it from above on its piece and its values
    on a net of 17 points from below; only the pieces whose upper bound reaches the largest
    lower bound (or the limit) can hold the maximum, and for those it is found exactly among
    :func:`_critical_taus`.
    """
    c = tr.coeffs
    N = c.shape[1]
    dur = np.diff(tr.breaks)[:, None, None]
    vel = c[:, 1:, :] * np.arange(1, N)[None, :, None] / dur
    acc = vel[:, 1:, :] * np.arange(1, N - 1)[None, :, None] / dur
    rows, ratios = [], []
    for kind, parts, limit in (("speed", vel, v_max), ("acceleration", acc, a_max)):
        sq = _squared_norm(parts)
        upper = mat_mul(sq, _bernstein(sq.shape[1] - 1).T).max(axis=1)
        lower = mat_mul(sq, np.vander(_NET, sq.shape[1], increasing=True).T).max(axis=1)
        floor = min(float(lower.max()), (limit + tol) ** 2)
        value, t = math.sqrt(max(float(lower.max()), 0.0)), 0.0
        for k in np.nonzero(upper >= floor)[0]:
            taus = _critical_taus(sq[k])
            values = np.sqrt(np.maximum(P.polyval(taus, sq[k]), 0.0))
            m = int(np.argmax(values))
            if values[m] >= value:
                value, t = float(values[m]), float(tr.breaks[k] + taus[m] * (tr.breaks[k + 1] - tr.breaks[k]))
        if value > limit + tol:
            p = tr.evaluate(np.array([t]), 0)[0]
            rows.append((kind, tr.drone, "", t, *p, value, limit))
        ratios.append(value / limit)
    return rows, ratios[0], ratios[1]
