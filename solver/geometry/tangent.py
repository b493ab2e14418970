"""Exact shortest paths in the plane among circular obstacles: the tangent visibility graph.

With every obstacle a disk of radius ``R_k = r_k + c`` (its radius grown by the clearance), a
shortest path from ``S`` to ``G`` consists of straight segments tangent to the disks and arcs
along their boundaries. The graph's nodes are ``S``, ``G`` and the tangent points:

* point to disk: ``P`` at distance ``d > R`` from the centre touches the circle at angles
  ``phi +- acos(R / d)`` (``phi`` the direction from the centre to ``P``);
* disk to disk, centres ``d`` apart, ``phi`` the direction from disk 1 to disk 2: the outer
  bitangents touch both circles at ``phi +- acos((R1 - R2) / d)`` (when ``d > |R1 - R2|``), the
  inner ones touch circle 1 at ``phi +- acos((R1 + R2) / d)`` and circle 2 opposite,
  ``+ pi`` (when ``d > R1 + R2``).

A segment is an edge when it enters no disk (exact point-to-segment distances); consecutive
tangent points on one circle are joined by the arc between them, of length ``R dtheta``, when no
other disk covers it (exactly: the angles of a circle inside another disk form one interval),
and only tangent points of a clear tangent are nodes. Dijkstra (scipy) gives the shortest
path. Arcs are handed on as polylines whose vertices lie on the circle of radius
``R / cos(dtheta / 2)``, so every chord stays outside the disk: the polyline keeps the
clearance and is at most ``arc_step^2 / 8`` relatively longer than the arc.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray
from scipy.sparse.csgraph import dijkstra

from ..linalg import mat_mul, vec_dot, vec_norm

FloatArray = NDArray[np.float64]
TOL = 1e-9


@dataclass(frozen=True)
class DiskPath:
    """A shortest path among disks."""

    length: float
    """Exact length of the segments and arcs [m]."""
    polyline: FloatArray
    """(n, 2) [m]: start, the tangent points, arc vertices (outside the disks), goal."""
    nodes: int
    """Nodes of the tangent graph."""


def _seg_clear(p: FloatArray, q: FloatArray, centers: FloatArray, radii: FloatArray) -> bool:
    """True when the segment ``pq`` enters no disk (touching allowed)."""
    if len(radii) == 0:
        return True
    d = q - p
    dd = vec_dot(d, d)
    w = centers - p
    t = np.clip(mat_mul(w, d) / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(radii))
    closest = p + t[:, None] * d
    dist = np.linalg.norm(centers - closest, axis=1)
    return bool(np.all(dist >= radii * (1 - 1e-9) - 1e-9))


def _segs_clear(p: FloatArray, q: FloatArray, centers: FloatArray, radii: FloatArray) -> NDArray[np.bool_]:
    """:func:`_seg_clear` of each segment ``p[i] q[i]`` (n, 2), elementwise (no BLAS)."""
    d = q - p
    dd = d[:, 0] ** 2 + d[:, 1] ** 2
    wx, wy = centers[None, :, 0] - p[:, None, 0], centers[None, :, 1] - p[:, None, 1]
    t = np.clip((wx * d[:, 0, None] + wy * d[:, 1, None]) / np.where(dd > 0, dd, 1.0)[:, None], 0.0, 1.0)
    t[dd <= 0] = 0.0
    ex, ey = wx - t * d[:, 0, None], wy - t * d[:, 1, None]
    return np.all(np.sqrt(ex**2 + ey**2) >= radii[None, :] * (1 - 1e-9) - 1e-9, axis=1)


def _crosses(p: FloatArray, q: FloatArray, rays) -> bool:
    """True when the segment ``pq`` crosses any ray ``(origin (2,), direction (2,))``."""
    d = q - p
    for o, u in rays:
        den = d[0] * u[1] - d[1] * u[0]
        if abs(den) < 1e-15:
            continue
        w = o - p
        t = (w[0] * u[1] - w[1] * u[0]) / den  # along pq
        lam = (w[0] * d[1] - w[1] * d[0]) / den  # along the ray
        if -1e-12 <= t <= 1 + 1e-12 and lam >= 0:
            return True
    return False


def shortest_path_among_disks(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    arc_step_deg: float = 5.0,
    blocked=(),
) -> DiskPath | None:
    """The shortest path from ``start`` to ``goal`` that enters no disk, or None.

    Parameters
    ----------
    start, goal
        (2,) [m], outside every disk.
    centers, radii
        (m, 2) and (m,) [m]: the disks (obstacle radius plus clearance).
    arc_step_deg
        Largest angle between polyline vertices on an arc.
    blocked
        Rays ``(k, u)``: the half-line from disk ``k``'s centre in the unit direction ``u``
        (2,) may not be crossed; blocking the ray on one side of a disk makes the path pass it
        on the other (see :func:`route_candidates`).
    """
    origins = np.asarray(centers, dtype=float).reshape(-1, 2)
    rays = [(origins[k], np.asarray(u, dtype=float)) for k, u in blocked]
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    centers = np.asarray(centers, dtype=float).reshape(-1, 2)
    radii = np.asarray(radii, dtype=float)
    graph = _TangentGraph(start, goal, centers, radii, rays)
    graph.segment(0, 1)
    graph.point_tangents()
    graph.bitangents()
    arcs = graph.arcs()
    pts, edges = graph.pts, graph.edges
    n = len(pts)
    rows, cols, vals = [], [], []
    for (a, b), w in edges.items():
        rows += [a, b]
        cols += [b, a]
        vals += [max(w, 1e-12)] * 2
    matrix = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    dist, pred = dijkstra(matrix, directed=True, indices=0, return_predecessors=True)
    if not math.isfinite(dist[1]):
        return None
    chain = [1]
    while chain[-1] != 0:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    poly = _polyline(pts, chain, arcs, centers, radii, arc_step_deg)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(poly, axis=0), axis=1) > 1e-9])
    return DiskPath(float(dist[1]), poly[keep], n)


class _TangentGraph:
    """The tangent visibility graph being built: nodes ``pts`` (start 0, goal 1, then tangent
    points, each on disk ``disk_of`` at angle ``angle_of``) and the ``edges`` between them with
    their lengths [m]."""

    def __init__(self, start: FloatArray, goal: FloatArray, centers: FloatArray, radii: FloatArray, rays):
        self.centers, self.radii, self.rays = centers, radii, rays
        self.pts: list[FloatArray] = [start, goal]
        self.disk_of: list[int] = [-1, -1]
        self.angle_of: list[float] = [0.0, 0.0]
        self.edges: dict[tuple[int, int], float] = {}

    def node(self, k: int, theta: float) -> int:
        """A new node on circle ``k`` at angle ``theta``; returns its index."""
        theta = math.remainder(theta, 2 * math.pi)
        self.pts.append(self.centers[k] + self.radii[k] * np.array([math.cos(theta), math.sin(theta)]))
        self.disk_of.append(k)
        self.angle_of.append(theta)
        return len(self.pts) - 1

    def segment(self, a: int, b: int) -> None:
        """The straight edge ``a - b`` when it enters no disk and crosses no blocked ray."""
        pts, rays = self.pts, self.rays
        p, q = pts[a], pts[b]
        if _seg_clear(p, q, self.centers, self.radii) and not (rays and _crosses(p, q, rays)):
            w = vec_norm(pts[b] - pts[a])
            self.edges[(a, b)] = min(w, self.edges.get((a, b), math.inf))

    def tangent(
        self, a: int, k: int, theta: float, j: int = -1, theta_j: float = 0.0, clear: bool = False
    ) -> None:
        """The tangent from node ``a`` (or, with ``j``, from circle ``j`` at ``theta_j``) to
        circle ``k`` at ``theta``, with its nodes, when it enters no disk (known to be ``clear``,
        or checked here) and crosses no blocked ray: a tangent point no such tangent touches
        would only split the arcs through it."""
        centers, radii = self.centers, self.radii
        q = centers[k] + radii[k] * np.array([math.cos(theta), math.sin(theta)])
        p = self.pts[a] if j < 0 else centers[j] + radii[j] * np.array([math.cos(theta_j), math.sin(theta_j)])
        if not (clear or _seg_clear(p, q, centers, radii)) or (self.rays and _crosses(p, q, self.rays)):
            return
        if j >= 0:
            a = self.node(j, theta_j)
        self.edges[(a, self.node(k, theta))] = float(vec_norm(q - p))

    def point_tangents(self) -> None:
        """The tangents from start and goal to every circle, at ``phi +- acos(R / d)``."""
        centers, radii = self.centers, self.radii
        for p in (0, 1):
            for k in range(len(radii)):
                v = self.pts[p] - centers[k]
                d = float(np.hypot(*v))
                if d <= radii[k] * (1 + 1e-12):  # on the circle: the point is its own tangent point
                    q = self.node(k, math.atan2(v[1], v[0]))
                    self.edges[(p, q)] = 0.0
                    continue
                phi, a = math.atan2(v[1], v[0]), math.acos(radii[k] / d)
                for s in (1, -1):
                    self.tangent(p, k, phi + s * a)

    def bitangents(self) -> None:
        """The outer bitangents of every pair of circles, at ``phi +- acos((R1 - R2) / d)``, and
        the inner ones, at ``phi +- acos((R1 + R2) / d)`` on circle 1 and opposite on circle 2;
        those of one circle with all the later ones checked at once (:func:`_segs_clear`)."""
        centers, radii = self.centers, self.radii
        m = len(radii)
        for k in range(m - 1):
            js = np.arange(k + 1, m)
            v = centers[js] - centers[k]
            d = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
            phi = np.arctan2(v[:, 1], v[:, 0])
            outer = d > np.abs(radii[k] - radii[js])
            inner = d > radii[k] + radii[js]
            a_out = np.arccos(np.clip((radii[k] - radii[js]) / np.where(outer, d, 1.0), -1.0, 1.0))
            a_in = np.arccos(np.clip((radii[k] + radii[js]) / np.where(inner, d, 1.0), -1.0, 1.0))
            # the candidates in the order of the pairs: outer +, outer -, inner +, inner -
            cands = []
            for q, j in enumerate(js):
                if outer[q]:
                    for s in (1, -1):
                        cands.append((int(j), phi[q] + s * a_out[q], phi[q] + s * a_out[q]))
                if inner[q]:
                    for s in (1, -1):
                        cands.append((int(j), phi[q] + s * a_in[q] + math.pi, phi[q] + s * a_in[q]))
            if not cands:
                continue
            jj = np.array([c[0] for c in cands])
            tj = np.array([c[1] for c in cands])
            tk = np.array([c[2] for c in cands])
            p = centers[k] + radii[k] * np.column_stack([np.cos(tk), np.sin(tk)])
            q_ = centers[jj] + radii[jj, None] * np.column_stack([np.cos(tj), np.sin(tj)])
            for c, ok in zip(cands, _segs_clear(p, q_, centers, radii)):
                if ok:
                    self.tangent(-1, c[0], float(c[1]), k, float(c[2]), clear=True)

    def arcs(self) -> dict[tuple[int, int], tuple[int, float, float]]:
        """The arc edges between neighbouring tangent points of one circle, of length
        ``R dtheta``, that no other disk covers (:func:`_covered`) and no blocked ray crosses
        (where shorter than a segment between the same nodes); returns each arc's ``(disk,
        theta_0, theta_1)``."""
        centers, radii, rays, angle_of, edges = self.centers, self.radii, self.rays, self.angle_of, self.edges
        m = len(radii)
        arcs: dict[tuple[int, int], tuple[int, float, float]] = {}
        on_disk: list[list[int]] = [[] for _ in range(m)]
        for i in range(2, len(self.pts)):
            on_disk[self.disk_of[i]].append(i)
        for k in range(m):
            idx = on_disk[k]
            if len(idx) < 2:
                continue
            idx.sort(key=lambda i: angle_of[i])
            pairs, t0s, t1s = [], [], []
            for a, b in zip(idx, idx[1:] + idx[:1]):
                t0 = angle_of[a]
                if abs(angle_of[b] - t0) <= TOL:
                    # two tangent points at one place (equal disks in a row share bitangent
                    # angles): the same point, joined at no length
                    edges[(a, b)] = 0.0
                    continue
                t1 = angle_of[b] if angle_of[b] > t0 else angle_of[b] + 2 * math.pi
                if TOL < t1 - t0 < 2 * math.pi - TOL:
                    pairs.append((a, b)), t0s.append(t0), t1s.append(t1)
            if not pairs:
                continue
            hit = _covered(k, np.array(t0s), np.array(t1s), centers, radii)
            for (a, b), t0, t1, covered in zip(pairs, t0s, t1s, hit):
                if covered:
                    continue
                if rays:
                    ts = np.linspace(t0, t1, max(3, int(math.ceil(math.degrees(t1 - t0))) + 1))
                    ring = centers[k] + radii[k] * np.column_stack([np.cos(ts), np.sin(ts)])
                    if any(_crosses(ring[q], ring[q + 1], rays) for q in range(len(ring) - 1)):
                        continue
                w = radii[k] * (t1 - t0)
                if w < edges.get((a, b), math.inf):
                    edges[(a, b)] = w
                    arcs[(a, b)] = (k, t0, t1)
        return arcs


def _covered(
    k: int, t0: FloatArray, t1: FloatArray, centers: FloatArray, radii: FloatArray
) -> NDArray[np.bool_]:
    """Whether another disk enters each arc ``[t0, t1]`` (a,) [rad] of circle ``k``, exactly:
    disk ``j``, its centre ``d`` away in the direction ``phi``, covers the open angles
    ``|theta - phi| < acos((d^2 + R_k^2 - R_j^2) / (2 d R_k))`` of the circle (all of them when
    it holds the circle; none when it lies inside it or apart)."""
    others = np.arange(len(radii)) != k
    v = centers[others] - centers[k]
    rj = radii[others]
    rk = radii[k]
    d = np.sqrt(v[:, 0] ** 2 + v[:, 1] ** 2)
    meet = (d < (rj + rk) * (1 - 1e-9) - 1e-9) & (d > rk - rj)
    if np.any(meet & (d + rk <= rj)):
        return np.ones(len(t0), dtype=bool)  # inside another disk: every arc is covered
    d, rj, v = d[meet], rj[meet], v[meet]
    if not len(d):
        return np.zeros(len(t0), dtype=bool)
    half = np.arccos(np.clip((d**2 + rk * rk - rj**2) / (2 * d * rk), -1.0, 1.0))
    phi = np.arctan2(v[:, 1], v[:, 0])
    span = (t1 - t0)[:, None]
    u = np.mod(phi[None, :] - t0[:, None], 2 * math.pi)  # from the arc's start to each centre
    gap = np.where(u <= span, 0.0, np.minimum(u - span, 2 * math.pi - u))
    return np.any(gap < half[None, :] - 1e-9, axis=1)


def _polyline(
    pts: list, chain: list[int], arcs: dict, centers: FloatArray, radii: FloatArray, arc_step_deg: float
) -> FloatArray:
    """(n, 2) [m] the nodes of ``chain`` with every arc between them as vertices on the circle
    of radius ``R / cos(dtheta / 2)`` (every chord outside the disk), at most ``arc_step_deg``
    apart."""
    out: list[FloatArray] = [pts[0]]
    for a, b in zip(chain, chain[1:]):
        arc = arcs.get((a, b)) if (a, b) in arcs else None
        back = arcs.get((b, a)) if arc is None else None
        if arc is not None or back is not None:
            k, t0, t1 = arc if arc is not None else back
            steps = max(1, int(math.ceil(math.degrees(t1 - t0) / arc_step_deg)))
            dt = (t1 - t0) / steps
            grown = radii[k] / math.cos(dt / 2)
            mids = t0 + dt * (np.arange(steps) + 0.5)
            if arc is None:
                mids = mids[::-1]
            ring = centers[k] + grown * np.column_stack([np.cos(mids), np.sin(mids)])
            out.extend(ring)
        out.append(pts[b])
    return np.array(out)


def box_disks(lo: FloatArray, hi: FloatArray, most: int = 16) -> list[tuple[float, float, float]]:
    """Disks ``(x, y, r)`` inside the rectangle ``[lo, hi]`` (2,): radius half its shorter side,
    centres on its long axis from end to end at most a radius apart (at most ``most`` of them,
    farther apart on a long thin box: a thin wall would ask for thousands),
    and its four corners as disks of radius 0."""
    size = hi - lo
    long = int(np.argmax(size))
    r = 0.5 * float(size[1 - long])
    out = [(float(x), float(y), 0.0) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]
    if r <= 0:
        return out
    span = float(size[long]) - 2 * r
    n = min(int(math.ceil(span / r)) + 1, most) if span > 0 else 1
    for k in range(n):
        c = 0.5 * (lo + hi)
        c[long] = lo[long] + r + (span * k / (n - 1) if n > 1 else 0.0)
        out.append((float(c[0]), float(c[1]), r))
    return out


def path_rays(polyline: FloatArray, centers: FloatArray, normal: FloatArray) -> frozenset[tuple[int, int]]:
    """Which side rays a polyline crosses: ``(k, +1)`` for the ray from disk ``k``'s centre along
    ``normal``, ``(k, -1)`` for the one against it."""
    out = set()
    for k, c in enumerate(np.asarray(centers, dtype=float).reshape(-1, 2)):
        for sign in (1, -1):
            ray = [(c, sign * normal)]
            if any(_crosses(polyline[q], polyline[q + 1], ray) for q in range(len(polyline) - 1)):
                out.add((k, sign))
    return frozenset(out)


def route_candidates(
    start: FloatArray,
    goal: FloatArray,
    centers: FloatArray,
    radii: FloatArray,
    count: int,
    arc_step_deg: float = 5.0,
    max_solves: int = 64,
) -> list[DiskPath]:
    """Up to ``count`` shortest paths that pass the disks on different sides, shortest first.

    Each disk ``k`` has two side rays, from its centre along ``+n`` and ``-n`` with ``n`` the
    normal of the chord ``start -> goal``; a path's *signature* is the set of side rays it
    crosses, so two paths with different signatures go round some disk on different sides
    (different homotopy classes). Best-first search over sets of blocked rays (Lawler's
    scheme): the shortest path under a set of blocked rays is expanded by blocking, one at a
    time, each ray it crosses; a signature is kept the first time it comes out of the queue,
    which is when its shortest path is the shortest left.
    """
    start = np.asarray(start, dtype=float)
    goal = np.asarray(goal, dtype=float)
    normal = chord_normal(start, goal)
    first = shortest_path_among_disks(start, goal, centers, radii, arc_step_deg)
    if first is None:
        return []

    def solve(blocks: frozenset) -> DiskPath | None:
        rays = [(k, sign * normal) for k, sign in sorted(blocks)]
        return shortest_path_among_disks(start, goal, centers, radii, arc_step_deg, blocked=rays)

    return best_first_routes(
        first,
        solve,
        length=lambda p: p.length,
        signature=lambda p: path_rays(p.polyline, centers, normal),
        count=count,
        max_solves=max_solves,
    )


def chord_normal(start: FloatArray, goal: FloatArray) -> FloatArray:
    """(2,) unit normal of the horizontal chord ``start -> goal`` (its left side)."""
    chord = np.asarray(goal, dtype=float)[:2] - np.asarray(start, dtype=float)[:2]
    return np.array([-chord[1], chord[0]]) / max(float(np.hypot(*chord)), 1e-12)


LENGTH_TIE = 1e-6
"""[m] Routes whose lengths round to the same multiple of this tie, and the one found first
comes first: a mirror pair of routes round an obstacle then keeps its order whatever the last
bits of their lengths (unless a length lies within them of a rounding boundary)."""


def _length_key(length: float) -> int:
    return round(length / LENGTH_TIE)


def best_first_routes(first, solve, length, signature, count: int, max_solves: int, order=None) -> list:
    """Lawler's best-first search over sets of blocked side rays (see :func:`route_candidates`).

    ``solve(blocks)`` gives the shortest route with the rays ``blocks`` (a frozenset of ``(k,
    sign)``) blocked, or None; ``signature(route)`` the set of rays it crosses; ``length(route)``
    its length. A route whose signature is new is kept; every route is expanded by blocking, one
    at a time, each ray it crosses (a class seen already is still expanded: others lie beyond
    it), with at most ``max_solves`` calls of ``solve`` in all; ``order`` (a key on rays) says
    which rays of a route to block first (default: their own order). Routes come out shortest
    first, ties (lengths equal in whole multiples of :data:`LENGTH_TIE`) in the order they were
    found.
    """
    import heapq

    heap: list = [(_length_key(length(first)), 0, frozenset(), first)]
    seen_blocks: set[frozenset] = {frozenset()}
    found: list = []
    signatures: set[frozenset] = set()
    solves, tick = 1, 1
    while heap and len(found) < count:
        _, _, blocks, path = heapq.heappop(heap)
        sig = signature(path)
        if sig not in signatures:
            signatures.add(sig)
            found.append(path)
        for ray in sorted(sig, key=order):
            child = blocks | {ray}
            if child in seen_blocks or solves >= max_solves:
                continue
            seen_blocks.add(child)
            solves += 1
            alt = solve(child)
            if alt is not None:
                heapq.heappush(heap, (_length_key(length(alt)), tick, child, alt))
                tick += 1
    return found
