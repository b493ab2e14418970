"""Obstacles, signed distances and exact segment distances.

All functions are vectorised over rows: points are ``(n, 3)`` arrays in metres. In a 2D scenario
every point has ``z = 0`` and obstacles extend infinitely in ``z``, so the same 3D formulas hold.

Signed distance ``sd(p)`` is the Euclidean distance from ``p`` to the obstacle's surface,
positive outside and negative inside. For a convex obstacle ``sd`` is convex, so along a segment
``p(t) = p0 + t (p1 - p0)``, ``t in [0, 1]``, the function ``t -> sd(p(t))`` is convex; that is
what makes the segment distances below exact minimisations rather than sampling.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_LINE_SEARCH_ITERATIONS = 72
"""Golden-section steps; the bracket shrinks by 0.618**72 ~ 1e-15 of the segment length."""


# ----------------------------------------------------------------------------------------------
# Primitive distances
# ----------------------------------------------------------------------------------------------


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.einsum("ij,ij->i", a, b)


def point_segment_distance(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance from each point to the segment ``[a, b]`` (row-wise, broadcastable).

    ``d = |p - (a + t* (b - a))|`` with ``t* = clip(((p - a) . (b - a)) / |b - a|^2, 0, 1)``;
    a zero-length segment is the point ``a``.

    Parameters
    ----------
    points, a, b
        ``(n, k)`` arrays (``k`` = 2 or 3) [m]; ``a`` and ``b`` may be ``(k,)`` or ``(n, k)``.

    Returns
    -------
    (n,) [m]
    """
    points = np.atleast_2d(points)
    a = np.broadcast_to(a, points.shape)
    b = np.broadcast_to(b, points.shape)
    d = b - a
    dd = _dot(d, d)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(dd > 0.0, _dot(points - a, d) / np.where(dd > 0.0, dd, 1.0), 0.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a + t[:, None] * d
    return np.linalg.norm(points - closest, axis=1)


def segment_segment_closest(
    p0: FloatArray, p1: FloatArray, q0: FloatArray, q1: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Closest points of segment pairs ``[p0, p1]`` and ``[q0, q1]``, row-wise.

    Minimises ``|p0 + s (p1 - p0) - q0 - t (q1 - q0)|`` over ``s, t in [0, 1]`` in closed form
    (Ericson, *Real-Time Collision Detection*, 5.1.9), including parallel and zero-length
    segments.

    Returns
    -------
    distance : (n,) [m]
    s, t : (n,) [-]
        Parameters of the closest points on the first and the second segment.
    """
    d1 = p1 - p0
    d2 = q1 - q0
    r = p0 - q0
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    n = len(p0)
    s = np.zeros(n)
    t = np.zeros(n)
    tiny = 1e-300
    deg_p = a <= tiny
    deg_q = e <= tiny
    safe_a = np.where(deg_p, 1.0, a)
    safe_e = np.where(deg_q, 1.0, e)
    # General case: both segments have length.
    denom = a * e - b * b
    general = ~deg_p & ~deg_q
    nonparallel = general & (denom > 1e-14 * a * e)
    s = np.where(nonparallel, np.clip((b * f - c * e) / np.where(nonparallel, denom, 1.0), 0, 1), s)
    t_gen = (b * s + f) / safe_e
    s_lo = np.clip(-c / safe_a, 0.0, 1.0)
    s_hi = np.clip((b - c) / safe_a, 0.0, 1.0)
    t = np.where(general, t_gen, t)
    s = np.where(general & (t_gen < 0.0), s_lo, s)
    s = np.where(general & (t_gen > 1.0), s_hi, s)
    t = np.where(general, np.clip(t, 0.0, 1.0), t)
    # Degenerate first segment: a point against the second segment.
    only_q = deg_p & ~deg_q
    t = np.where(only_q, np.clip(f / safe_e, 0.0, 1.0), t)
    s = np.where(only_q, 0.0, s)
    # Degenerate second segment.
    only_p = ~deg_p & deg_q
    s = np.where(only_p, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(only_p, 0.0, t)
    cp = p0 + s[:, None] * d1
    cq = q0 + t[:, None] * d2
    dist = np.linalg.norm(cp - cq, axis=1)
    # The minimum is attained either at an interior pair (found above) or with an endpoint of
    # one segment; checking the four endpoints too keeps nearly parallel segments, where the
    # formula above loses digits, exact to rounding.
    for point, on_p, end in ((p0, False, 0.0), (p1, False, 1.0), (q0, True, 0.0), (q1, True, 1.0)):
        a_, b_ = (p0, p1) if on_p else (q0, q1)
        seg = b_ - a_
        ss = _dot(seg, seg)
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.clip(np.where(ss > 0, _dot(point - a_, seg) / np.where(ss > 0, ss, 1.0), 0.0), 0.0, 1.0)
        de = np.linalg.norm(point - (a_ + u[:, None] * seg), axis=1)
        better = de < dist
        dist = np.where(better, de, dist)
        if on_p:  # an endpoint of Q against segment P
            s = np.where(better, u, s)
            t = np.where(better, end, t)
        else:
            s = np.where(better, end, s)
            t = np.where(better, u, t)
    return dist, s, t


def segment_interval_within(
    p0: FloatArray, p1: FloatArray, q0: FloatArray, q1: FloatArray, d: float
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """The parameters of segment P that lie within distance ``d`` of segment Q, row-wise.

    ``f(s) = min_t |P(s) - Q(t)|^2`` is convex in ``s`` (distance to a convex set along a line),
    so ``{s in [0, 1] : f(s) <= d^2}`` is an interval. ``f`` is piecewise quadratic: with the
    projection ``t*(s) = ((P(s) - q0) . D2) / |D2|^2``, it is ``|P(s) - q0|^2`` where
    ``t* <= 0``, ``|P(s) - q1|^2`` where ``t* >= 1`` and the squared distance to Q's line in
    between. The interval ends are the roots of ``f(s) = d^2`` on those pieces, or 0 and 1.

    Returns
    -------
    lo, hi : (n,) [-]
        Interval ends as parameters of P in ``[0, 1]`` (meaningless where ``nonempty`` is false).
    nonempty : (n,) bool
    """
    n = len(p0)
    d1 = p1 - p0
    d2 = q1 - q0
    e = _dot(d2, d2)
    dist_min, s_min, _ = segment_segment_closest(p0, p1, q0, q1)
    nonempty = dist_min <= d
    d_sq = d * d
    safe_e = np.where(e > 0.0, e, 1.0)
    r0 = p0 - q0
    r1 = p0 - q1
    # t*(s) = alpha + beta s; for a point Q, every s is in the "q0" piece.
    alpha = np.where(e > 0.0, _dot(r0, d2) / safe_e, -1.0)
    beta = np.where(e > 0.0, _dot(d1, d2) / safe_e, 0.0)
    r0p = r0 - (_dot(r0, d2) / safe_e)[:, None] * d2
    d1p = d1 - (_dot(d1, d2) / safe_e)[:, None] * d2
    pieces = (
        # (quadratic A, B, C of A s^2 + 2 B s + C, range of the piece)
        (_dot(d1, d1), _dot(r0, d1), _dot(r0, r0), _halfline(alpha, beta, 0.0, below=True)),
        (_dot(d1, d1), _dot(r1, d1), _dot(r1, r1), _halfline(alpha, beta, 1.0, below=False)),
        (_dot(d1p, d1p), _dot(r0p, d1p), _dot(r0p, r0p), _band(alpha, beta)),
    )
    lo = np.where(nonempty, s_min, np.inf)
    hi = np.where(nonempty, s_min, -np.inf)
    f0 = point_segment_distance(p0, q0, q1)
    f1 = point_segment_distance(p1, q0, q1)
    lo = np.where(nonempty & (f0 <= d), 0.0, lo)
    hi = np.where(nonempty & (f1 <= d), 1.0, hi)
    tol = 1e-12
    for qa, qb, qc, (rlo, rhi) in pieces:
        has = rlo <= rhi
        with np.errstate(invalid="ignore", divide="ignore"):
            disc = qb * qb - qa * (qc - d_sq)
            ok = has & (qa > 0.0) & (disc >= 0.0)
            sq = np.sqrt(np.where(ok, disc, 0.0))
            safe_qa = np.where(qa > 0.0, qa, 1.0)
            roots = ((-qb - sq) / safe_qa, (-qb + sq) / safe_qa)
        for root in roots:
            inside = ok & (root >= rlo - tol) & (root <= rhi + tol) & nonempty
            root = np.clip(root, 0.0, 1.0)
            lo = np.where(inside, np.minimum(lo, root), lo)
            hi = np.where(inside, np.maximum(hi, root), hi)
    lo = np.where(nonempty, lo, 0.0)
    hi = np.where(nonempty, hi, 0.0)
    return lo, hi, nonempty.reshape(n)


def _halfline(
    alpha: FloatArray, beta: FloatArray, value: float, below: bool
) -> tuple[FloatArray, FloatArray]:
    """Range ``{s in [0, 1] : alpha + beta s <= value}`` (or ``>=`` when ``below`` is false)."""
    sign = 1.0 if below else -1.0
    a = sign * (alpha - value)
    b = sign * beta
    # a + b s <= 0
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):  # a cut of +-inf clips to [0, 1]
        cut = -a / np.where(b != 0.0, b, 1.0)
    lo = np.where(b > 0.0, 0.0, np.where(b < 0.0, np.maximum(cut, 0.0), np.where(a <= 0, 0.0, 1.0)))
    hi = np.where(b > 0.0, np.minimum(cut, 1.0), np.where(b < 0.0, 1.0, np.where(a <= 0, 1.0, 0.0)))
    empty = (b == 0.0) & (a > 0.0)
    lo = np.where(empty, 1.0, lo)
    hi = np.where(empty, 0.0, hi)
    return lo, hi


def _band(alpha: FloatArray, beta: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Range ``{s in [0, 1] : 0 <= alpha + beta s <= 1}``."""
    lo1, hi1 = _halfline(alpha, beta, 0.0, below=False)
    lo2, hi2 = _halfline(alpha, beta, 1.0, below=True)
    return np.maximum(lo1, lo2), np.minimum(hi1, hi2)


def convex_min_on_segments(sd, p0: FloatArray, p1: FloatArray) -> FloatArray:
    """Minimum of a convex function of position over each segment ``[p0, p1]``.

    Golden-section search on ``g(t) = sd(p0 + t (p1 - p0))`` (convex, hence unimodal), taken to
    a bracket of 1e-15 of the segment length, then compared with both ends. This is an exact
    minimisation to floating-point tolerance, not a sampling of the segment.
    """
    return convex_argmin_on_segments(sd, p0, p1)[0]


def convex_argmin_on_segments(sd, p0: FloatArray, p1: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Minimum and minimiser ``t in [0, 1]`` of a convex function over each segment (see
    :func:`convex_min_on_segments`)."""
    d = p1 - p0
    a = np.zeros(len(p0))
    b = np.ones(len(p0))
    c1 = b - _GOLDEN * (b - a)
    c2 = a + _GOLDEN * (b - a)
    f1 = sd(p0 + c1[:, None] * d)
    f2 = sd(p0 + c2[:, None] * d)
    for _ in range(_LINE_SEARCH_ITERATIONS):
        left = f1 <= f2
        a, b = np.where(left, a, c1), np.where(left, c2, b)
        c1_new = np.where(left, b - _GOLDEN * (b - a), c2)
        c2_new = np.where(left, c1, a + _GOLDEN * (b - a))
        f_eval = sd(p0 + np.where(left, c1_new, c2_new)[:, None] * d)
        f1, f2 = np.where(left, f_eval, f2), np.where(left, f1, f_eval)
        c1, c2 = c1_new, c2_new
    best = np.where(f1 <= f2, f1, f2)
    t = np.where(f1 <= f2, c1, c2)
    f0, fe = sd(p0), sd(p1)
    t = np.where(f0 < best, 0.0, t)
    best = np.minimum(best, f0)
    t = np.where(fe < best, 1.0, t)
    best = np.minimum(best, fe)
    return best, t


# ----------------------------------------------------------------------------------------------
# Obstacles
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cylinder:
    """A vertical solid cylinder.

    ``sd(p) = |(max(dr, 0), max(dz, 0))| + min(max(dr, dz), 0)`` with ``dr = |p_xy - c| - r``
    and ``dz = |z - z_c| - h_z`` (``dz = -inf`` for an infinite cylinder).
    """

    center: tuple[float, float]
    """Axis position (x, y) [m]."""
    radius: float
    """[m], > 0."""
    z_min: float = -math.inf
    """Bottom [m]; -inf when unbounded."""
    z_max: float = math.inf
    """Top [m]; +inf when unbounded."""

    kind = "cylinder"

    @property
    def infinite(self) -> bool:
        return math.isinf(self.z_min) and math.isinf(self.z_max)

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        """Axis-aligned bounding box ``(lo, hi)``, each (3,) [m]."""
        cx, cy = self.center
        r = self.radius
        return np.array([cx - r, cy - r, self.z_min]), np.array([cx + r, cy + r, self.z_max])

    def signed_distance(self, points: FloatArray) -> FloatArray:
        """Signed distance of each point (n, 3) to the surface [m]."""
        cx, cy = self.center
        dr = np.hypot(points[:, 0] - cx, points[:, 1] - cy) - self.radius
        if self.infinite:
            return dr
        dz = _slab_excess(points[:, 2], self.z_min, self.z_max)
        return np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0)) + np.minimum(np.maximum(dr, dz), 0.0)

    def closest_point(self, points: FloatArray) -> FloatArray:
        """Nearest point of the solid to each point (n, 3) outside it [m]."""
        c = np.array(self.center)
        rel = points[:, :2] - c
        rho = np.linalg.norm(rel, axis=1)
        scale = np.where(rho > self.radius, self.radius / np.where(rho > 0, rho, 1.0), 1.0)
        xy = c + rel * scale[:, None]
        z = np.clip(points[:, 2], self.z_min, self.z_max)
        return np.column_stack([xy, z])

    def segment_distance(self, p0: FloatArray, p1: FloatArray, floor: float = -math.inf) -> FloatArray:
        """Least signed distance over each segment ``[p0, p1]`` (n, 3) [m].

        Infinite cylinder: the 2D point-to-segment distance of the axis minus the radius
        (closed form). Finite cylinder: the same closed form for a segment that stays within
        ``[z_min, z_max]`` and outside the radius (there ``sd = |p_xy - c| - r`` at every point);
        otherwise exact convex line search (:func:`convex_min_on_segments`). With ``floor > 0``
        a segment within the slab that enters the radius keeps the closed form, a value below
        0, without the search: its distance is at most 0 (``sd >= |p_xy - c| - r`` everywhere,
        and ``sd <= 0`` inside), so below ``floor`` is all that is known of it.
        """
        radial = self._radial_segment_distance(p0, p1)
        if self.infinite:
            return radial
        in_slab = (np.minimum(p0[:, 2], p1[:, 2]) >= self.z_min) & (
            np.maximum(p0[:, 2], p1[:, 2]) <= self.z_max
        )
        exact = in_slab & ((radial >= 0.0) | (floor > 0.0))
        if exact.all():
            return radial
        out = radial.copy()
        rest = ~exact
        out[rest] = self.segment_argmin(p0[rest], p1[rest])[0]
        return out

    def segment_argmin(self, p0: FloatArray, p1: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Least signed distance (n,) [m] over each segment (n, 3) and where, ``t`` (n,) in
        [0, 1]: :func:`convex_argmin_on_segments`, compiled for a cylinder finite at both ends
        (:mod:`solver.geometry.segment_kernel`, the same numbers)."""
        if math.isinf(self.z_min) or math.isinf(self.z_max):
            return convex_argmin_on_segments(self.signed_distance, p0, p1)
        from .segment_kernel import cylinder_argmin

        zc, hz = 0.5 * (self.z_min + self.z_max), 0.5 * (self.z_max - self.z_min)
        cx, cy = self.center
        return cylinder_argmin(
            np.ascontiguousarray(p0, dtype=float), np.ascontiguousarray(p1, dtype=float),
            float(cx), float(cy), float(self.radius), zc, hz, _GOLDEN, _LINE_SEARCH_ITERATIONS,
        )

    def _radial_segment_distance(self, p0: FloatArray, p1: FloatArray) -> FloatArray:
        c = np.broadcast_to(np.array(self.center), (len(p0), 2))
        return point_segment_distance(c, p0[:, :2], p1[:, :2]) - self.radius


@dataclass(frozen=True)
class Box:
    """An axis-aligned solid box; ``sd(p) = |max(q, 0)| + min(max_k q_k, 0)``, ``q = |p - c| - h``."""

    lo: tuple[float, float, float]
    """Lower corner [m] (z may be -inf in 2D)."""
    hi: tuple[float, float, float]
    """Upper corner [m] (z may be +inf in 2D)."""

    kind = "box"

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        return np.array(self.lo, dtype=float), np.array(self.hi, dtype=float)

    def signed_distance(self, points: FloatArray) -> FloatArray:
        q = np.stack([_slab_excess(points[:, k], self.lo[k], self.hi[k]) for k in range(3)], axis=1)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)

    def closest_point(self, points: FloatArray) -> FloatArray:
        """Nearest point of the solid to each point (n, 3) outside it [m]."""
        return np.clip(points, np.array(self.lo, dtype=float), np.array(self.hi, dtype=float))

    def segment_distance(self, p0: FloatArray, p1: FloatArray, floor: float = -math.inf) -> FloatArray:
        """Least signed distance over each segment (n, 3) [m].

        Outside: the squared distance ``sum_k (p_k(t) - bound_k)^2`` over the axes on which
        ``p(t)`` is outside the slab is piecewise quadratic in ``t``, with breaks where ``p(t)``
        crosses a face plane; its minimum on each piece is in closed form. A segment that
        touches the box (distance 0) gets its penetration depth by exact convex line search,
        unless ``floor > 0``: then 0, below ``floor``, is all that is asked.
        """
        lo = np.array(self.lo, dtype=float)
        hi = np.array(self.hi, dtype=float)
        d = p1 - p0
        with np.errstate(invalid="ignore", divide="ignore"):
            tb = np.concatenate([(lo - p0) / d, (hi - p0) / d], axis=1)
        tb = np.where(np.isfinite(tb), tb, 0.0)
        ts = np.sort(
            np.concatenate([np.zeros((len(p0), 1)), np.clip(tb, 0, 1), np.ones((len(p0), 1))], axis=1), axis=1
        )
        best = np.full(len(p0), np.inf)
        for k in range(ts.shape[1] - 1):
            a, b = ts[:, k], ts[:, k + 1]
            mid = p0 + (0.5 * (a + b))[:, None] * d
            below = mid < lo
            above = mid > hi
            bound = np.where(below, lo, np.where(above, hi, 0.0))
            active = below | above
            off = np.where(active, p0 - bound, 0.0)
            dk = np.where(active, d, 0.0)
            qa = (dk * dk).sum(axis=1)
            qb = (dk * off).sum(axis=1)
            with np.errstate(invalid="ignore", divide="ignore"):
                tstar = np.where(qa > 0.0, -qb / np.where(qa > 0.0, qa, 1.0), a)
            tstar = np.clip(tstar, a, b)
            val = ((off + tstar[:, None] * dk) ** 2).sum(axis=1)
            best = np.minimum(best, val)
        dist = np.sqrt(best)
        touching = dist <= 0.0
        if touching.any() and floor <= 0.0:
            dist = dist.copy()
            dist[touching] = np.minimum(
                convex_min_on_segments(self.signed_distance, p0[touching], p1[touching]), 0.0
            )
        return dist


@dataclass(frozen=True)
class Sphere:
    """A solid ball; ``sd(p) = |p - c| - r``."""

    center: tuple[float, float, float]
    """[m]"""
    radius: float
    """[m], > 0."""

    kind = "sphere"

    def aabb(self) -> tuple[FloatArray, FloatArray]:
        c = np.array(self.center, dtype=float)
        return c - self.radius, c + self.radius

    def signed_distance(self, points: FloatArray) -> FloatArray:
        return np.linalg.norm(points - np.array(self.center), axis=1) - self.radius

    def closest_point(self, points: FloatArray) -> FloatArray:
        """Nearest point of the solid to each point (n, 3) outside it [m]."""
        c = np.array(self.center, dtype=float)
        rel = points - c
        norm = np.linalg.norm(rel, axis=1)
        return c + rel * (self.radius / np.where(norm > 0, norm, 1.0))[:, None]

    def segment_distance(self, p0: FloatArray, p1: FloatArray, floor: float = -math.inf) -> FloatArray:
        """Point-to-segment distance of the centre minus the radius (closed form) [m]; ``floor``
        changes nothing."""
        c = np.broadcast_to(np.array(self.center, dtype=float), p0.shape)
        return point_segment_distance(c, p0, p1) - self.radius


Obstacle = Cylinder | Box | Sphere


def _slab_excess(x: FloatArray, lo: float, hi: float) -> FloatArray:
    """``|x - c| - h`` for the slab ``[lo, hi]``; ``-inf`` for an unbounded slab."""
    if math.isinf(lo) or math.isinf(hi):
        if math.isinf(lo) and math.isinf(hi):
            return np.full(x.shape, -np.inf)
        return (lo - x) if math.isinf(hi) else (x - hi)
    c = 0.5 * (lo + hi)
    return np.abs(x - c) - 0.5 * (hi - lo)


def segment_argmin(obstacle: Obstacle, p0: FloatArray, p1: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Least signed distance (n,) [m] of ``obstacle`` over each segment (n, 3) and where, ``t``
    (n,) in [0, 1], by exact convex line search (:func:`convex_argmin_on_segments`)."""
    if isinstance(obstacle, Cylinder):
        return obstacle.segment_argmin(p0, p1)
    return convex_argmin_on_segments(obstacle.signed_distance, p0, p1)
