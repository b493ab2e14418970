"""Line-and-arc (Dubins-style) curves flown at constant speed, for fixed-speed drones.

A fixed-speed drone cannot stop or turn on the spot, so its path is a chain of straight lines
and circular arcs of radius at least ``R = min_turn_radius``, flown at its ``speed`` ``v``:

* **Fillets.** Each interior corner of the planned polyline, where the heading turns by
  ``theta``, is replaced by an arc of radius ``R`` tangent to both legs: it starts
  ``T = R tan(theta / 2)`` before the corner and ends ``T`` after it, with its centre at ``R``
  from both legs on the inside of the turn. The legs must be long enough for the tangent lengths
  of both their ends.
* **Holds.** A wait ``w`` at the start becomes extra path of length ``E = v w`` flown there:
  ``n = floor(E / (2 pi R))`` full loiter circles of radius ``E / (2 pi n) in [R, 2 R)`` tangent
  to the first leg (the drone comes back to the start with its heading), or, for a wait shorter
  than one circle, an S-shaped bump on the first leg: arcs of radius ``R`` turning by
  ``+phi, -2 phi, +phi``, which add ``4 R (phi - sin phi)`` over a base of ``4 R sin phi``
  (``phi`` solved by bisection).
* **Pieces.** Every line and arc is carried by degree-7 polynomial pieces in scaled time that
  match position, velocity, acceleration and jerk of the exact curve at both ends of each
  piece (arcs are cut into pieces of at most ``MAX_PIECE_ANGLE``); their deviation from the
  circle is below ``1e-9`` of the radius, so the speed stays ``v`` and the curvature
  ``1 / R`` to that precision.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..linalg import mat_mul, vec_dot, vec_norm

FloatArray = NDArray[np.float64]
MAX_PIECE_ANGLE = 0.25
"""Largest turn of one polynomial piece on an arc [rad]."""
RADIUS_FACTOR = 1.0 + 1e-4
"""Arcs are flown this much wider than the least radius, so round-off never tightens them."""


_ZERO = np.zeros(3)


@dataclass(frozen=True)
class Segment:
    """One line or arc of a curve."""

    start: FloatArray
    """(3,) [m] first point."""
    length: float
    """[m] > 0."""
    direction: FloatArray
    """(3,) unit heading at the start."""
    center: FloatArray | None = None
    """(3,) [m] centre of the arc; None for a line."""
    normal: FloatArray | None = None
    """(3,) unit vector from the start point towards the centre (arcs)."""

    @functools.cached_property
    def radius(self) -> float:
        """[m] the arc's radius (inf for a line)."""
        return math.inf if self.center is None else vec_norm(self.start - self.center)

    def derivatives(self, sigma: float, speed: float) -> FloatArray:
        """Position and its first three time derivatives (4, 3) at arc length ``sigma``."""
        if self.center is None:
            p = self.start + sigma * self.direction
            return np.array([p, speed * self.direction, _ZERO, _ZERO])
        rho = self.radius
        phi = sigma / rho
        w = speed / rho
        e1 = -self.normal  # centre -> start
        e2 = self.direction
        c, s = math.cos(phi), math.sin(phi)
        p = self.center + rho * (c * e1 + s * e2)
        v = speed * (-s * e1 + c * e2)
        a = -speed * w * (c * e1 + s * e2)
        j = -w * w * v
        return np.array([p, v, a, j])

    def points(self, sigma: FloatArray) -> FloatArray:
        """Positions (k, 3) [m] at arc lengths ``sigma`` (k,): :meth:`derivatives`' first row,
        by the same operations (``start`` itself at 0)."""
        if self.center is None:
            p = self.start + sigma[:, None] * self.direction
        else:
            rho = self.radius
            phi = sigma / rho
            c = np.array([math.cos(x) for x in phi.tolist()]).reshape(-1, 1)
            s = np.array([math.sin(x) for x in phi.tolist()]).reshape(-1, 1)
            p = self.center + rho * (c * -self.normal + s * self.direction)
        p[sigma == 0.0] = self.start
        return p

    def end(self, speed: float = 1.0) -> tuple[FloatArray, FloatArray]:
        d = self.derivatives(self.length, speed)
        return d[0], d[1] / speed


def line(p: FloatArray, q: FloatArray) -> Segment:
    d = q - p
    length = vec_norm(d)
    return Segment(np.asarray(p, dtype=float), length, d / length)


def arc(start: FloatArray, heading: FloatArray, normal: FloatArray, radius: float, angle: float) -> Segment:
    """Arc from ``start`` with unit ``heading``, turning towards unit ``normal`` (perpendicular
    to the heading) on a circle of ``radius``, through ``angle`` [rad] > 0."""
    start = np.asarray(start, dtype=float)
    return Segment(
        start, radius * angle, np.asarray(heading, float), start + radius * normal, np.asarray(normal, float)
    )


class CurveError(ValueError):
    """A polyline cannot be flown with the turning radius (the message says where)."""


def _turn_normal(u1: FloatArray, u2: FloatArray) -> FloatArray:
    n = u2 - vec_dot(u2, u1) * u1
    return n / vec_norm(n)


def corners(points: FloatArray) -> FloatArray:
    """The polyline without repeated points and without the points on a straight leg (the
    schedule's key points), which are not corners."""
    pts = np.asarray(points, dtype=float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    if len(pts) > 2:
        d = np.diff(pts, axis=0)
        u = d / np.linalg.norm(d, axis=1)[:, None]
        bend = np.einsum("ij,ij->i", u[:-1], u[1:]) < 1 - 1e-12
        pts = pts[np.concatenate([[True], bend, [True]])]
    return pts


def fillet(points: FloatArray, radius: float, circles: tuple = ()) -> list[Segment]:
    """Lines and arcs of ``radius`` through a polyline (n, 3), start and goal kept exactly.

    A run of vertices that traces a circle about one of ``circles`` ((2,) centres [m]) the way
    :mod:`solver.geometry.tangent` writes an arc -- ``m`` vertices at ``rho / cos(delta / 2)`` from the
    centre on equal angles ``delta``, whose chords and the two legs into and out of the run
    touch the circle of radius ``rho`` -- is flown as that circle's arc from where the leg in
    touches it to where the leg out leaves it (when ``rho`` is at least ``radius``), not as the
    polyline with its corners rounded: the exact route (the polyline is longer than the arc by
    a factor of about ``1 + delta^2 / 12``).

    Raises
    ------
    CurveError
        When two turns need more straight leg between them than there is.
    """
    pts = corners(points)
    out: list[Segment] = []
    chunk = [pts[0]]
    k = 1
    while k < len(pts) - 1:
        run = None
        for c2 in circles:
            run = circle_run(pts, k, np.array([c2[0], c2[1], pts[k, 2]], dtype=float), radius)
            if run is not None:
                break
        if run is None:
            chunk.append(pts[k])
            k += 1
            continue
        last, enter, seg = run
        chunk.append(enter)
        if len(chunk) > 1:
            out += _fillet_polyline(np.array(chunk), radius)
        out.append(seg)
        chunk = [seg.end()[0]]
        k = last + 1
    chunk.append(pts[-1])
    if len(chunk) > 1:
        out += _fillet_polyline(np.array(chunk), radius)
    return out


def _touch(c: FloatArray, p: FloatArray, q: FloatArray) -> tuple[FloatArray, float, float]:
    """The foot of the perpendicular from ``c`` on the line ``pq``, its parameter along ``pq``
    (0 at p, 1 at q) and its distance from ``c``."""
    d = q - p
    t = vec_dot(c - p, d) / vec_dot(d, d)
    foot = p + t * d
    return foot, t, vec_norm(foot - c)


def circle_run(
    pts: FloatArray, k: int, c: FloatArray, radius: float
) -> tuple[int, FloatArray, Segment] | None:
    """``(last vertex of the run, where the leg in touches the circle, the arc)`` for a run of
    tangent-graph arc vertices starting at ``pts[k]`` about ``c`` (see :func:`fillet`), or None."""
    n = len(pts)
    dist = np.linalg.norm(pts - c, axis=1)
    rg = dist[k]
    last = k
    while last + 1 < n - 1 and abs(dist[last + 1] - rg) <= 1e-7 * rg and abs(pts[last + 1, 2] - c[2]) <= 1e-9:
        last += 1
    enter, t_in, rho = _touch(c, pts[k - 1], pts[k])
    leave, t_out, rho_out = _touch(c, pts[last], pts[last + 1])
    if not (rho >= radius and 0.0 <= t_in < 1.0 and 0.0 < t_out <= 1.0 and abs(rho_out - rho) <= 1e-7 * rho):
        return None
    ang = np.unwrap(np.arctan2([enter[1] - c[1], *(pts[k : last + 1, 1] - c[1]), leave[1] - c[1]],
                               [enter[0] - c[0], *(pts[k : last + 1, 0] - c[0]), leave[0] - c[0]]))
    steps = last - k + 1
    sweep = float(ang[-1] - ang[0])
    delta = sweep / steps
    want = ang[0] + delta * (np.arange(steps) + 0.5)
    if (
        abs(delta) < 1e-9
        or abs(delta) >= math.pi / 2
        or np.abs(ang[1:-1] - want).max() > 1e-7
        or abs(rg * math.cos(delta / 2) - rho) > 1e-7 * rho
    ):
        return None
    e1 = (enter - c) / rho
    up = np.array([0.0, 0.0, 1.0 if sweep > 0 else -1.0])
    heading = np.cross(up, e1)  # the leg in's direction (it touches the circle here)
    return last, enter, arc(enter, heading, -e1, rho, abs(sweep))


def _fillet_polyline(points: FloatArray, radius: float) -> list[Segment]:
    """:func:`fillet` of a polyline without arcs (corners rounded at ``radius``)."""
    rho = radius * RADIUS_FACTOR
    pts = corners(points)
    legs = np.diff(pts, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    units = legs / lengths[:, None]
    n = len(pts)
    tangent = np.zeros(n)
    turn = np.zeros(n)
    for k in range(1, n - 1):
        cos = float(np.clip(vec_dot(units[k - 1], units[k]), -1.0, 1.0))
        turn[k] = math.acos(cos)
        if turn[k] > 1e-9:
            if turn[k] > math.pi - 1e-6:
                raise CurveError(f"waypoint {k} turns back on itself; a fixed-speed drone cannot")
            tangent[k] = rho * math.tan(turn[k] / 2)
    for k in range(n - 1):
        need = tangent[k] + tangent[k + 1]
        if need > lengths[k] + 1e-9:
            raise CurveError(
                f"leg {k} ({lengths[k]:.1f} m) is shorter than the {need:.1f} m its two turns need "
                f"at a turning radius of {radius:g} m"
            )
    out: list[Segment] = []
    cursor = pts[0]
    for k in range(1, n):
        stop = pts[k] - tangent[k] * units[k - 1] if k < n - 1 else pts[k]
        if vec_norm(stop - cursor) > 1e-9:
            out.append(line(cursor, stop))
        if k < n - 1 and turn[k] > 1e-9:
            seg = arc(stop, units[k - 1], _turn_normal(units[k - 1], units[k]), rho, turn[k])
            out.append(seg)
            cursor = pts[k] + tangent[k] * units[k]
        else:
            cursor = stop
    return out


def _side_normals(heading: FloatArray) -> list[FloatArray]:
    """Left then right unit normals of a heading, in the horizontal plane when it is not
    vertical."""
    up = np.array([0.0, 0.0, 1.0])
    n = np.cross(up, heading)
    if vec_norm(n) < 1e-9:
        n = np.cross(np.array([1.0, 0.0, 0.0]), heading)
    n = n / vec_norm(n)
    return [n, -n]


def loiter(start: FloatArray, heading: FloatArray, extra: float, radius: float, side: int) -> list[Segment]:
    """Full circles that add ``extra`` >= 2 pi radius of path at ``start`` (see the module
    docstring); ``side`` 0 turns left, 1 right."""
    loops = max(1, int(math.floor(extra / (2 * math.pi * radius * RADIUS_FACTOR))))
    rho = extra / (2 * math.pi * loops)
    return [arc(start, heading, _side_normals(heading)[side], rho, 2 * math.pi * loops)]


def bump(
    start: FloatArray, heading: FloatArray, extra: float, radius: float, side: int
) -> tuple[list[Segment], float]:
    """S-shaped detour adding ``extra`` < 4 pi radius of path to a straight leg from ``start``;
    returns its arcs and the length of leg it replaces, ``4 R sin phi``."""
    rho = radius * RADIUS_FACTOR
    lo, hi = 0.0, math.pi
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if 4 * rho * (mid - math.sin(mid)) < extra:
            lo = mid
        else:
            hi = mid
    phi = 0.5 * (lo + hi)
    n = _side_normals(heading)[side]
    first = arc(start, heading, n, rho, phi)
    p, h = first.end()
    # each next arc turns the other way: its centre lies opposite the last one's, across the
    # point where they meet
    second = arc(p, h, (p - first.center) / rho, rho, 2 * phi)
    p, h = second.end()
    third = arc(p, h, (p - second.center) / rho, rho, phi)
    return [first, second, third], 4 * rho * math.sin(phi)


def hold_options(extra: float, radius: float) -> list[tuple[str, int]]:
    """The ways to add ``extra`` metres at the start, in the order they are tried."""
    if extra <= 1e-9:
        return [("none", 0)]
    if extra >= 2 * math.pi * radius * RADIUS_FACTOR:
        return [("loiter", 0), ("loiter", 1)]
    return [("bump", 0), ("bump", 1)]


def with_hold(segments: list[Segment], extra: float, radius: float, option: tuple[str, int]) -> list[Segment]:
    """``segments`` with ``extra`` metres of holding pattern at the start (see
    :func:`hold_options`).

    Raises
    ------
    CurveError
        When a bump is needed and the first straight leg is too short for it.
    """
    kind, side = option
    if kind == "none":
        return list(segments)
    first = segments[0]
    if kind == "loiter":
        return loiter(first.start, first.direction, extra, radius, side) + list(segments)
    if first.center is not None:
        raise CurveError("the path turns right at its start; no straight leg to lengthen for a short hold")
    arcs, base = bump(first.start, first.direction, extra, radius, side)
    if base > first.length + 1e-9:
        raise CurveError(
            f"a hold of {extra:.1f} m needs {base:.1f} m of straight first leg, "
            f"which has {first.length:.1f} m"
        )
    rest = []
    if first.length - base > 1e-9:
        rest = [line(first.start + base * first.direction, first.start + first.length * first.direction)]
    return arcs + rest + list(segments[1:])


_EXPONENTS = np.arange(4)[:, None]


def to_pieces(
    segments: list[Segment], speed: float, t0: float, hermite: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Breaks (m + 1,) [s] and degree-7 coefficients (m, 8, 3) of the curve flown at ``speed``
    from ``t0``; ``hermite`` (8, 8) maps scaled endpoint derivatives to coefficients."""
    breaks = [t0]
    coeffs = []
    t = t0
    for seg in segments:
        parts = 1 if seg.center is None else max(1, math.ceil(seg.length / seg.radius / MAX_PIECE_ANGLE))
        step = seg.length / parts
        db = seg.derivatives(0.0, speed)
        for q in range(parts):
            a, b = q * step, (q + 1) * step if q < parts - 1 else seg.length
            dur = (b - a) / speed
            da, db = db, seg.derivatives(b, speed)  # a piece starts where the one before ends
            scale = dur ** _EXPONENTS
            ends = np.concatenate([da * scale, db * scale])  # (8, 3) in scaled time
            coeffs.append(mat_mul(hermite, ends))
            t += dur
            breaks.append(t)
    return np.array(breaks), np.array(coeffs)


def curve_length(segments: list[Segment]) -> float:
    return float(sum(seg.length for seg in segments))


__all__ = ["CurveError", "Segment", "fillet", "hold_options", "to_pieces", "with_hold"]
