"""Bent routes of a fixed-speed drone: its tangent-graph route ridden further along a circle.

A shortest route among disks (:mod:`solver.geometry.tangent`) touches a circle where the leg from the
start meets it and leaves it where the leg to the goal does. A fixed-speed drone that must stay
hidden may do better on a longer route that rides the circle further: in the 2023 Shenzhen Cup C
the later drone lands 6 s earlier when both drones stay on the circle longer
(``docs/contest-2023c.md``). This module writes those routes as polylines in the tangent
graph's format, which :func:`solver.motion.dubins.fillet` flies as lines and arcs:

* the *entry* of the route's first arc run (when the leg from the start touches it) moves
  ``e_in`` radians back against the direction of travel, the *exit* of its last arc run (when the
  leg to the goal leaves it) ``e_out`` radians on;
* the run's vertices are rewritten at ``rho / cos(delta / 2)`` from the centre on equal angles
  ``delta <= ARC_STEP`` (the tangent graph's arcs);
* from the moved exit ``p`` (heading ``h``) the drone turns at the fillet radius ``r`` to the
  goal ``G``: with ``s = sign(h x (G - p))`` the turn's side and ``C = p + r s h_perp`` its
  centre, the turn ends where the line to ``G`` touches the circle about ``C``,
  ``u = rot(unit(G - C), -s acos(r / |G - C|))`` (unit vector from ``C``), after turning by
  ``phi``; the polyline corner is ``W = p + r tan(phi / 2) h``, whose fillet at ``r`` is that turn.
  The entry is the same construction flown backwards from the start.

The bent polyline is only a candidate: the verifier judges every flight made from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from ...linalg import vec_dot, vec_norm
from ...motion import dubins

FloatArray = NDArray[np.float64]
ARC_STEP = math.radians(5.0)
"""Largest angle between vertices of a rewritten arc run [rad] (the tangent graph's)."""


@dataclass(frozen=True)
class ArcRun:
    """One arc run of a route: where it starts and ends among the route's corners."""

    center: FloatArray
    """(3,) [m] the circle's centre at the route's height."""
    rho: float
    """[m] the circle's radius (the obstacle's, grown by the clearance and its margin)."""
    a_in: float
    """[rad] polar angle where the leg in touches the circle."""
    a_out: float
    """[rad] polar angle where the leg out leaves it (unwrapped: ``a_out - a_in`` is the sweep)."""
    first: int
    """Index of the run's first vertex among the route's corners."""
    last: int
    """Index of its last vertex."""

    @property
    def turn(self) -> float:
        """+1 counter-clockwise, -1 clockwise."""
        return 1.0 if self.a_out > self.a_in else -1.0


@dataclass(frozen=True)
class Ends:
    """The arc runs of a route whose ends can move: ``entry`` when the leg from the start touches
    the first run, ``exit`` when the leg to the goal leaves the last one (None otherwise)."""

    corners: FloatArray
    """(n, 3) [m] the route's corners (:func:`solver.motion.dubins.fillet`'s input without the points
    on straight legs)."""
    entry: ArcRun | None
    exit: ArcRun | None
    entry_limit: float
    """[rad] largest ``e_in``: the arc of the circle that the start sees."""
    exit_limit: float
    """[rad] largest ``e_out``: the arc that the goal sees."""


def arc_runs(points: FloatArray, radius: float, circles: tuple) -> list[ArcRun]:
    """The arc runs of a route (n, 3) about ``circles`` ((2,) centres [m]) that
    :func:`solver.motion.dubins.fillet` flies as arcs at turning radius ``radius``."""
    pts = dubins.corners(points)
    runs: list[ArcRun] = []
    k = 1
    while k < len(pts) - 1:
        for c2 in circles:
            c = np.array([c2[0], c2[1], pts[k, 2]], dtype=float)
            run = dubins.circle_run(pts, k, c, radius)
            if run is not None:
                last, enter, seg = run
                a_in = math.atan2(enter[1] - c[1], enter[0] - c[0])
                sweep = seg.length / seg.radius
                turn = 1.0 if np.cross(seg.direction, seg.normal)[2] > 0 else -1.0
                runs.append(ArcRun(c, seg.radius, a_in, a_in + turn * sweep, k, last))
                k = last + 1
                break
        else:
            k += 1
    return runs


def ends(points: FloatArray, radius: float, circles: tuple) -> Ends:
    """Which ends of a route's arc runs can move, and how far (see :class:`Ends`)."""
    pts = dubins.corners(points)
    planar = bool(np.all(np.abs(pts[:, 2] - pts[0, 2]) <= 1e-9))
    runs = arc_runs(pts, radius, circles) if planar else []
    entry = runs[0] if runs and runs[0].first == 1 else None
    exit_ = runs[-1] if runs and runs[-1].last == len(pts) - 2 else None

    def seen(run: ArcRun | None, p: FloatArray) -> float:
        if run is None:
            return 0.0
        d = vec_norm((p - run.center)[:2])
        return 2.0 * math.acos(min(1.0, run.rho / d)) if d > run.rho else 0.0

    return Ends(pts, entry, exit_, seen(entry, pts[0]), seen(exit_, pts[-1]))


def bent(route: Ends, radius: float, e_in: float = 0.0, e_out: float = 0.0) -> FloatArray:
    """The route's corners with its entry ridden ``e_in`` and its exit ``e_out`` radians further
    (see the module docstring); (m, 3) [m].

    Raises
    ------
    dubins.CurveError
        When an end cannot move (no such run), moves past what its station sees, or the turn
        off the circle cannot be made at ``radius``.
    """
    pts = route.corners
    if e_in == 0.0 and e_out == 0.0:
        return pts.copy()
    for e, run, limit, name in ((e_in, route.entry, route.entry_limit, "entry"),
                                (e_out, route.exit, route.exit_limit, "exit")):
        if e != 0.0 and (run is None or not 0.0 <= e <= limit):
            raise dubins.CurveError(f"the route's {name} cannot move by {e:.4f} rad")
    r = radius * dubins.RADIUS_FACTOR
    same = route.entry is not None and route.exit is not None and route.entry.first == route.exit.first
    runs: list[tuple[ArcRun, float, float]] = []
    if same:
        runs.append((route.entry, e_in, e_out))
    else:
        if route.entry is not None and e_in > 0.0:
            runs.append((route.entry, e_in, 0.0))
        if route.exit is not None and e_out > 0.0:
            runs.append((route.exit, 0.0, e_out))
    pieces: list[tuple[int, int, FloatArray]] = []
    for run, ein, eout in runs:
        a0 = run.a_in - run.turn * ein
        a1 = run.a_out + run.turn * eout
        ring = _ring(run, a0, a1)
        before = run.first - 1
        after = run.last + 1
        if ein > 0.0:
            p, h = _on(run, a0)
            ring = np.vstack([_corner(p, -h, pts[before], r), ring])
        if eout > 0.0:
            p, h = _on(run, a1)
            ring = np.vstack([ring, _corner(p, h, pts[after], r)])
        pieces.append((run.first, run.last, ring))
    out: list[FloatArray] = []
    k = 0
    for first, last, ring in sorted(pieces, key=lambda x: x[0]):
        out.extend(pts[k:first])
        out.extend(ring)
        k = last + 1
    out.extend(pts[k:])
    return np.array(out)


def _ring(run: ArcRun, a0: float, a1: float) -> FloatArray:
    """The arc run's vertices from ``a0`` to ``a1`` in the tangent graph's format."""
    steps = max(1, int(math.ceil(abs(a1 - a0) / ARC_STEP - 1e-9)))
    delta = (a1 - a0) / steps
    mids = a0 + delta * (np.arange(steps) + 0.5)
    grown = run.rho / math.cos(delta / 2)
    z = np.full(steps, run.center[2])
    return np.column_stack([run.center[0] + grown * np.cos(mids), run.center[1] + grown * np.sin(mids), z])


def _on(run: ArcRun, a: float) -> tuple[FloatArray, FloatArray]:
    """The point at polar angle ``a`` on the run's circle and the heading of travel there."""
    e = np.array([math.cos(a), math.sin(a), 0.0])
    p = run.center + run.rho * e
    h = run.turn * np.array([-e[1], e[0], 0.0])
    return p, h


def _corner(p: FloatArray, h: FloatArray, goal: FloatArray, r: float) -> FloatArray:
    """(1, 3) the corner ``W`` on the heading line from ``p`` whose fillet at ``r`` turns the
    drone from heading ``h`` at ``p`` onto the line to ``goal`` (module docstring)."""
    g = (goal - p)[:2]
    cross = h[0] * g[1] - h[1] * g[0]
    if abs(cross) <= 1e-12 * max(1.0, vec_norm(g)) and vec_dot(g, h[:2]) > 0:
        return p[None, :].copy()
    s = 1.0 if cross > 0 else -1.0
    perp = np.array([-h[1], h[0]])
    c = p[:2] + r * s * perp
    gc = goal[:2] - c
    d = vec_norm(gc)
    if d <= r * (1 + 1e-9):
        raise dubins.CurveError(f"the station is within the turning radius {r:g} m of the circle")
    beta = math.acos(r / d)
    ang = math.atan2(gc[1], gc[0]) - s * beta
    u = np.array([math.cos(ang), math.sin(ang)])
    u0 = -s * perp
    phi = (s * math.atan2(u0[0] * u[1] - u0[1] * u[0], vec_dot(u0, u))) % (2 * math.pi)
    if phi >= math.pi - 1e-6:
        raise dubins.CurveError("the turn off the circle turns back on itself")
    w = p + r * math.tan(phi / 2) * h
    return w[None, :]


def search(limits: list[float], evaluate, budget: int, step: float = 0.1) -> tuple[FloatArray, float]:
    """The extensions ``e`` (one per movable end, ``0 <= e_j <= limits[j]``) that minimise
    ``evaluate(e)`` (the verified plan's objective value, ``inf`` where no plan verifies), from
    ``e = 0``: Nelder-Mead (scipy) in ``x = e / limit`` on the unit box, first simplex
    ``step`` along each axis, stopping when the simplex is within 1e-4 in ``x`` and 1e-3 in the
    value; then again from the best point with a simplex half as large, while that improves
    (the optimum lies where a drone just stays hidden, an edge that stalls a simplex); at most
    ``budget`` evaluations in all. Deterministic. Returns ``(e, value)``, the best evaluated
    (``e = 0`` when nothing beats it)."""
    lim = np.asarray(limits, dtype=float)
    n = len(lim)
    best = [np.zeros(n), float(evaluate(np.zeros(n)))]
    left = [budget - 1]

    def f(x: FloatArray) -> float:
        if left[0] <= 0:
            return 1e300
        left[0] -= 1
        e = np.clip(x, 0.0, 1.0) * lim
        value = float(evaluate(e))
        if value < best[1]:
            best[:] = [e, value]
        return value if math.isfinite(value) else 1e300

    size = step
    while left[0] > n:
        x0 = best[0] / np.where(lim > 0, lim, 1.0)
        before = best[1]
        simplex = np.vstack([x0, x0 + np.diag(np.where(x0 + size <= 1.0, size, -size))])
        minimize(f, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * n,
                 options={"initial_simplex": simplex, "maxfev": left[0], "xatol": 1e-4, "fatol": 1e-3})
        if not best[1] < before - 1e-3:
            break
        size /= 2
    return best[0], best[1]
