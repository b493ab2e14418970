"""Tightening a clear polyline towards the locally shortest path in its homotopy class.

Sequential convex programming over the interior waypoints. For a segment ``S`` of the current
polyline and an obstacle ``K`` near it (both convex), let ``p*`` in ``S`` and ``q`` in ``K`` be a
closest pair and ``n = (p* - q) / |p* - q|``. The plane through ``q`` normal to ``n`` supports
``K`` (``n . (y - q) <= 0`` for every ``y`` in ``K``), so every point ``x`` of the half-space
``n . (x - q) >= c`` is at least ``c`` from ``K``; and ``S`` itself lies in it (the closest
pair of two convex sets spans a separating slab). Requiring both ends of the new segment in
that half-space keeps the whole segment there (it is convex): the constraint is sound and
convex, and the current polyline satisfies it. Each step solves

    minimise  sum_k |p_{k+1} - p_k|
    s.t.      n_kj . p_k >= c + n_kj . q_kj,  n_kj . p_{k+1} >= c + n_kj . q_kj   (segment k, obstacle j)
              lo <= p_k <= hi,  |p_k - p_k^0|_inf <= rho,

a second-order cone program (Clarabel), with the planes of every obstacle that the trust region
``rho`` lets a segment reach: a point of the new segment is within ``rho sqrt(3)`` of the old
one, so an obstacle farther than ``c + rho sqrt(3)`` cannot come within ``c``. The length never
grows, every iterate keeps the clearance, and the result is checked exactly
(:func:`~solver.geometry.segment_clearance`) before it replaces the input.

The long segments are first cut into pieces of at most ``step`` metres so that the path can
bend where it needs to (round a cylinder, over a box's edge); collinear points are dropped at
the end by string pulling.
"""

from __future__ import annotations

import math

import clarabel
import numpy as np
import scipy.sparse as sp

from ...geometry import Obstacle, segment_argmin
from .model import FloatArray, path_length
from .shorten import _clear, _string_pull

STEP = 25.0
"""[m] Longest piece the polyline is cut into before tightening."""
TRUST = 10.0
"""[m] Largest move of a waypoint per coordinate and step (``rho``)."""
STEPS = 30
"""Most convex steps per path."""
SLACK = 1e-6
"""[m] Added to the clearance in the constraints: the interior-point solution meets them to
about 1e-8 m."""


def tighten(
    points: FloatArray,
    obstacles: tuple[Obstacle, ...],
    clearance: float,
    bounds: tuple[FloatArray, FloatArray],
    step: float = STEP,
    trust: float = TRUST,
    steps: int = STEPS,
) -> FloatArray:
    """The polyline ``points`` (n, 3) [m], clear of every obstacle by ``clearance`` and inside
    ``bounds`` (lo, hi), tightened (see the module docstring): same ends, never longer, clear
    and inside. Returns ``points`` itself when no step helps or a solve fails."""
    pts = np.asarray(points, dtype=float)
    if len(pts) < 2:
        return pts
    lo, hi = (np.asarray(b, dtype=float) for b in bounds)
    free = np.flatnonzero(hi - lo > 1e-9)  # a 2D world keeps z
    if not _keeps(pts, obstacles, clearance, lo, hi):
        return pts
    cur = _cut(pts, step)
    length = path_length(cur)
    for _ in range(steps):
        nxt = _step(cur, obstacles, clearance, lo, hi, free, trust)
        if nxt is None or not _keeps(nxt, obstacles, clearance, lo, hi):
            break
        new = path_length(nxt)
        if new >= length:
            break
        cur, length, gain = nxt, new, length - new
        if gain < 1e-6 * length:
            break
    if length >= path_length(pts) - 1e-9:
        return pts
    return _string_pull(cur, obstacles, clearance)  # collinear points dropped


def _cut(pts: FloatArray, step: float) -> FloatArray:
    out = [pts[:1]]
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        m = max(1, math.ceil(float(np.linalg.norm(b - a)) / step))
        piece = a + (b - a) * (np.arange(1, m + 1) / m)[:, None]
        piece[-1] = b  # exactly: the stations stay bit for bit
        out.append(piece)
    return np.concatenate(out)


def _keeps(p: FloatArray, obstacles, clearance: float, lo: FloatArray, hi: FloatArray) -> bool:
    if np.any(p < lo - 1e-9) or np.any(p > hi + 1e-9):
        return False
    return bool(_clear(obstacles, p[:-1], p[1:], clearance).all())


def _planes(
    p: FloatArray, obstacles, reach: float
) -> tuple[np.ndarray, FloatArray, FloatArray]:
    """Segment index (m,), unit normal (m, 3) and ``n . q`` (m,) of the supporting plane of every
    obstacle within ``reach`` of a segment."""
    p0, p1 = p[:-1], p[1:]
    seg_lo, seg_hi = np.minimum(p0, p1), np.maximum(p0, p1)
    ks, ns, offs = [], [], []
    for obs in obstacles:
        olo, ohi = obs.aabb()
        idx = np.flatnonzero(np.all((seg_hi >= olo - reach) & (seg_lo <= ohi + reach), axis=1))
        if not len(idx):
            continue
        dist, t = segment_argmin(obs, p0[idx], p1[idx])
        near = p0[idx] + t[:, None] * (p1[idx] - p0[idx])
        q = obs.closest_point(near)
        normal = near - q
        size = np.linalg.norm(normal, axis=1)
        keep = (dist <= reach) & (size > 0)
        normal = normal[keep] / size[keep, None]
        ks.append(idx[keep])
        ns.append(normal)
        offs.append(np.einsum("ij,ij->i", normal, q[keep]))
    if not ks:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros(0)
    return np.concatenate(ks), np.concatenate(ns), np.concatenate(offs)


def _step(
    p: FloatArray, obstacles, clearance: float, lo: FloatArray, hi: FloatArray, free: np.ndarray, trust: float
) -> FloatArray | None:
    """One convex step (the module docstring's program); None when the solver fails."""
    m = len(p)
    inner = m - 2
    if inner <= 0:
        return None
    nd = len(free)
    col = {int(d): j for j, d in enumerate(free)}
    nvar = nd * inner + (m - 1)  # interior coordinates, then one length per segment

    def var(i: int, d: int) -> int:
        return nd * (i - 1) + col[d]

    seg, normal, off = _planes(p, obstacles, clearance + SLACK + trust * math.sqrt(3.0))
    rows, cols, vals, rhs = [], [], [], []
    r = 0
    # the planes: -n . p_i <= -(c + n . q), fixed coordinates moved to the right-hand side
    for k, n, o in zip(seg, normal, off, strict=True):
        for i in (int(k), int(k) + 1):
            if not 0 < i < m - 1:
                continue
            b = -(clearance + SLACK + o)
            for d in range(3):
                if d in col:
                    rows.append(r)
                    cols.append(var(i, d))
                    vals.append(-n[d])
                else:
                    b += n[d] * p[i, d]
            rhs.append(b)
            r += 1
    # the bounds and the trust region
    for i in range(1, m - 1):
        for d in free:
            up, down = min(hi[d], p[i, d] + trust), max(lo[d], p[i, d] - trust)
            rows += [r, r + 1]
            cols += [var(i, int(d))] * 2
            vals += [1.0, -1.0]
            rhs += [up, -down]
            r += 2
    linear = r
    # one cone per segment: (t_k, p_{k+1} - p_k)
    for k in range(m - 1):
        rows.append(r)
        cols.append(nd * inner + k)
        vals.append(-1.0)
        rhs.append(0.0)
        r += 1
        for d in range(3):
            b = 0.0
            for i, sign in ((k + 1, -1.0), (k, 1.0)):
                if 0 < i < m - 1 and d in col:
                    rows.append(r)
                    cols.append(var(i, d))
                    vals.append(sign)
                else:
                    b -= sign * p[i, d]
            rhs.append(b)
            r += 1
    a = sp.csc_matrix((vals, (rows, cols)), shape=(r, nvar))
    cost = np.zeros(nvar)
    cost[nd * inner:] = 1.0
    cones = [clarabel.NonnegativeConeT(linear)] + [clarabel.SecondOrderConeT(4)] * (m - 1)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    sol = clarabel.DefaultSolver(sp.csc_matrix((nvar, nvar)), cost, a, np.array(rhs), cones, settings).solve()
    if str(sol.status) not in ("Solved", "AlmostSolved"):
        return None
    x = np.asarray(sol.x, dtype=float)
    out = p.copy()
    out[1:-1][:, free] = x[: nd * inner].reshape(inner, nd)
    return out


__all__ = ["tighten"]
