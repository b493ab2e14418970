"""The path a multirotor flies: its polyline with every corner rounded by a circular arc.

A polyline has a corner wherever its heading turns; a drone flying through a corner would have
to stop there. Each interior corner ``C`` with incoming heading ``u1``, outgoing ``u2`` and turn
``theta`` becomes the arc of radius ``R = l / tan(theta / 2)`` tangent to both legs, from
``A = C - l u1`` to ``B = C + l u2``: the curve is G1 (continuous heading), and on the arc the
drone may fly at ``sqrt(a_max R)`` (:mod:`solver.motion.topp`). The tangent length ``l`` is the largest
the room allows:

* the legs: the first and last legs give up to 95 % of their length to their corner; an
  interior leg is shared by its two corners, half each, and a corner that the clearance holds
  back leaves the rest of the leg to its neighbour (a second pass);
* the clearance: the arc lies inside the triangle ``A C B``, on the inside of the turn, so it
  is checked against every obstacle: ``l`` shrinks by 0.8 until the arc keeps
  ``obstacle_clearance + arc_margin``, measured exactly on a chord polyline of the arc whose
  sagitta (``R (1 - cos(phi / 2))`` for chords of angle ``phi``) is added to the requirement.

A corner where no arc fits keeps its sharp turn and becomes a *stop* (the drone is at rest
there). The straight parts lie on the polyline's own legs, which keep the clearance.
``arc_margin`` covers the sagitta of the chords between samples (``a_max dt^2 / 8``, since the
speed on an arc is at most ``sqrt(a_max R)``), by which a check of straight chords between
samples sees an arc closer to the obstacles than it is.

:meth:`FlightPath.chords` gives the polyline of chords (vertices on the path) that the conflict
stage measures: a point of the path at arc length ``sigma`` is within the sagitta of the chord
point at the same fraction of its chord.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..geometry import segment_clearance
from ..linalg import vec_dot, vec_norm
from .dubins import Segment, arc, line
from .topp import Track

FloatArray = NDArray[np.float64]
END_SHARE = 0.95
"""Share of the first and last legs that their corner may use."""
SHRINK = 0.8
"""Factor by which a corner's tangent length shrinks while its arc breaks the clearance."""
MIN_TANGENT = 1e-3
"""Least tangent length tried [m]; below it the corner is a stop."""
CHECK_SAGITTA = 0.005
"""Sagitta of the chords on which an arc's clearance is measured [m]."""
STRAIGHT = 1e-9
"""Turns below this angle [rad] are not corners."""


@dataclass(frozen=True)
class FlightPath:
    """Lines and arcs from the start to the goal, with the points where the drone stops."""

    segments: tuple[Segment, ...]
    """Lines and arcs, in order; each starts where the last ended."""
    stops: tuple[float, ...] = ()
    """Arc lengths [m] of sharp corners (no arc fitted): the drone is at rest there."""
    goal: FloatArray | None = None
    """(3,) [m] the last point, exactly (None: the end of the last segment)."""

    def __post_init__(self) -> None:
        if not self.segments:
            raise ValueError("FlightPath: at least one segment")
        if self.goal is None:
            last = self.segments[-1]
            object.__setattr__(self, "goal", last.derivatives(last.length, 1.0)[0])

    @property
    def starts(self) -> FloatArray:
        """(n + 1,) [m] arc length at each segment boundary (computed once, read-only)."""
        cached = self.__dict__.get("_starts")
        if cached is None:
            cached = np.concatenate([[0.0], np.cumsum([seg.length for seg in self.segments])])
            cached.setflags(write=False)
            object.__setattr__(self, "_starts", cached)
        return cached

    @property
    def length(self) -> float:
        return float(sum(seg.length for seg in self.segments))

    @property
    def corners(self) -> FloatArray:
        """(n + 1, 3) [m] each segment's start, then the goal (of a polyline: its points)."""
        return np.vstack([[seg.start for seg in self.segments], self.goal])

    @property
    def curvature(self) -> FloatArray:
        """(n,) [1/m] 0 on lines, 1 / R on arcs."""
        return np.array([0.0 if seg.center is None else 1.0 / seg.radius for seg in self.segments])

    def track(self, v_max: float, a_max: float) -> Track:
        """The timing view (:class:`solver.motion.topp.Track`). An arc so wide that its centripetal
        acceleration at ``v_max`` is below 1e-6 of ``a_max`` is timed as a line: the total
        acceleration then exceeds the tangential one by less than 1e-12 of itself, and the arc's
        formulas would lose digits to its huge radius."""
        kappa = self.curvature
        kappa = np.where(kappa * v_max * v_max < 1e-6 * a_max, 0.0, kappa)
        return Track(np.array([seg.length for seg in self.segments]), kappa, v_max, a_max)

    def _locate(self, s: float) -> tuple[int, float]:
        starts = self.starts
        k = int(np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(self.segments) - 1))
        return k, float(min(max(s - starts[k], 0.0), self.segments[k].length))

    def position(self, s: FloatArray) -> FloatArray:
        """Positions (k, 3) [m] at arc lengths (k,)."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        out = np.empty((len(s), 3))
        total = self.length
        starts = self.starts
        ks = np.clip(np.searchsorted(starts, s, side="right") - 1, 0, len(self.segments) - 1)
        lengths = np.array([seg.length for seg in self.segments])
        sigmas = np.minimum(np.maximum(s - starts[ks], 0.0), lengths[ks])
        end = s >= total - 1e-12  # as _locate, each value
        out[end] = self.goal
        for k in np.unique(ks[~end]).tolist():
            q = np.flatnonzero((ks == k) & ~end)
            out[q] = self.segments[k].points(sigmas[q])
        return out

    def kinematics(
        self, s: float, sd: float, sdd: float, sddd: float, segment: int | None = None
    ) -> FloatArray:
        """Position, velocity, acceleration and jerk (4, 3) at arc length ``s`` for a time law
        with ``(sdot, sddot, sdddot)``: ``v = p' sdot``, ``a = p'' sdot^2 + p' sddot``,
        ``j = p''' sdot^3 + 3 p'' sdot sddot + p' sdddot``. ``segment`` picks the segment at a
        boundary."""
        if segment is None:
            k, sigma = self._locate(s)
        else:
            k = segment
            sigma = float(min(max(s - self.starts[k], 0.0), self.segments[k].length))
        d = self.segments[k].derivatives(sigma, 1.0)  # p, p', p'', p''' in arc length
        return np.stack(
            [d[0], d[1] * sd, d[2] * sd * sd + d[1] * sdd, d[3] * sd**3 + 3.0 * d[2] * sd * sdd + d[1] * sddd]
        )

    def chords(self, sagitta: float) -> tuple[FloatArray, FloatArray, float]:
        """A polyline through points of the path: every line whole, every arc cut into equal
        chords of sagitta at most ``sagitta``.

        Returns
        -------
        points : (m, 3) [m]
        sigma : (m,) [m] arc length of each point along the path
        worst : [m] the largest sagitta of the chords (0 without arcs)
        """
        pts, sig = [self.segments[0].start], [0.0]
        worst = 0.0
        s0 = 0.0
        last = len(self.segments) - 1
        for k, seg in enumerate(self.segments):
            if seg.center is None:
                parts = 1
            else:
                rho = seg.radius
                angle = seg.length / rho
                step = 2.0 * math.acos(max(-1.0, 1.0 - sagitta / rho)) if sagitta < rho else math.pi
                parts = max(1, math.ceil(angle / max(step, 1e-6)))
                worst = max(worst, rho * (1.0 - math.cos(angle / parts / 2.0)))
            for q in range(1, parts):
                sigma = seg.length * q / parts
                pts.append(seg.derivatives(sigma, 1.0)[0])
                sig.append(s0 + sigma)
            # each segment ends exactly where the next starts (or at the goal)
            pts.append(self.segments[k + 1].start if k < last else self.goal)
            s0 += seg.length
            sig.append(s0)
        return np.array(pts), np.array(sig), float(worst)


def polyline_path(points: FloatArray, stop_at_corners: bool = False) -> FlightPath:
    """The polyline itself as a flight path (lines only, one per leg); with ``stop_at_corners``
    the drone stops at every corner (else it is meant for drones that do not use the profile,
    and points on a straight leg are kept)."""
    pts = _clean(points) if stop_at_corners else _clean(points, straight=False)
    segs = tuple(line(p, q) for p, q in zip(pts[:-1], pts[1:]))
    stops = ()
    if stop_at_corners and len(segs) > 1:
        stops = tuple(float(x) for x in np.cumsum([seg.length for seg in segs])[:-1])
    return FlightPath(segs, stops, pts[-1].copy())


def _clean(points: FloatArray, straight: bool = True) -> FloatArray:
    """Repeated points removed, and (``straight``) points on a straight leg (no turn)."""
    pts = np.asarray(points, dtype=float)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    if straight and len(pts) > 2:
        d = np.diff(pts, axis=0)
        turn = turn_angles(d / np.linalg.norm(d, axis=1)[:, None])
        pts = pts[np.concatenate([[True], turn > STRAIGHT, [True]])]
    return pts


def turn_angles(units: FloatArray) -> FloatArray:
    """The angle [rad] (n - 1,) between consecutive unit directions (n, 3):
    ``atan2(|u_k x u_k+1|, u_k . u_k+1)``, exact to a few ulps at any angle (``acos`` of the dot
    product cannot tell turns under about 1e-8 rad from none, and the polylines have them)."""
    u = np.asarray(units, dtype=float)
    cross = np.cross(u[:-1], u[1:])
    return np.arctan2(np.sqrt(np.einsum("ij,ij->i", cross, cross)), np.einsum("ij,ij->i", u[:-1], u[1:]))


def _turn_normal(u1: FloatArray, u2: FloatArray) -> FloatArray:
    n = u2 - vec_dot(u2, u1) * u1
    return n / vec_norm(n)


def _corner_arc(c: FloatArray, u1: FloatArray, u2: FloatArray, turn: float, l: float) -> Segment:
    radius = l / math.tan(turn / 2.0)
    return arc(c - l * u1, u1, _turn_normal(u1, u2), radius, turn)


def _arc_clear(seg: Segment, obstacles, need: float) -> bool:
    """Whether the arc keeps ``need`` from every obstacle (exact on chords, less the sagitta)."""
    if not obstacles:
        return True
    rho = seg.radius
    angle = seg.length / rho
    step = 2.0 * math.acos(max(-1.0, 1.0 - CHECK_SAGITTA / rho)) if CHECK_SAGITTA < rho else math.pi
    parts = max(1, math.ceil(angle / max(step, 1e-6)))
    sag = rho * (1.0 - math.cos(angle / parts / 2.0))
    sig = seg.length * np.arange(parts + 1) / parts
    pts = np.array([seg.derivatives(x, 1.0)[0] for x in sig])
    clear, _ = segment_clearance(obstacles, pts[:-1], pts[1:], reach=need + 1.0, floor=need + sag)
    return bool(clear.min() >= need + sag)


def round_corners(points: FloatArray, obstacles, clearance: float, arc_margin: float) -> FlightPath:
    """The polyline (n, 3) with each corner rounded by the widest arc the legs and the
    clearance allow (see the module docstring); start and goal kept exactly."""
    pts = _clean(points)
    n = len(pts)
    if n == 2:
        return FlightPath((line(pts[0], pts[1]),), (), pts[-1].copy())
    legs = np.diff(pts, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    units = legs / lengths[:, None]
    turn = np.r_[0.0, turn_angles(units), 0.0]
    sharp = turn > math.pi - 1e-3  # a reversal: no arc can round it
    need = clearance + arc_margin
    chosen = np.zeros(n)

    def fit(k: int, cap: float) -> float:
        l = cap
        while l >= MIN_TANGENT:
            if _arc_clear(_corner_arc(pts[k], units[k - 1], units[k], turn[k], l), obstacles, need):
                return l
            l *= SHRINK
        return 0.0

    caps = np.zeros(n)
    for k in range(1, n - 1):
        if not sharp[k]:
            caps[k] = min(_share(lengths, k, 0, None), _share(lengths, k, 1, None))
            chosen[k] = fit(k, caps[k])
    # second pass: a corner that used all of its half may take what its neighbours left
    for k in range(1, n - 1):
        if sharp[k] or chosen[k] < caps[k] * (1 - 1e-12):
            continue
        wider = min(_share(lengths, k, 0, chosen), _share(lengths, k, 1, chosen))
        if wider > caps[k] * (1 + 1e-9):
            chosen[k] = max(chosen[k], fit(k, wider))
    return _rounded_path(pts, units, turn, chosen)


def _share(lengths: FloatArray, k: int, side: int, others: FloatArray | None) -> float:
    """Room for corner ``k`` on its leg before (side 0) or after (side 1): ``END_SHARE`` of a
    first or last leg, else half the leg (``others`` None) or what the tangent length
    ``others`` of the neighbouring corner leaves of it."""
    n = len(lengths) + 1
    j = k - 1 if side == 0 else k
    end_leg = j == 0 or j == n - 2
    if end_leg:
        return END_SHARE * lengths[j]
    if others is None:
        return 0.5 * lengths[j]
    neighbour = k - 1 if side == 0 else k + 1
    return max(lengths[j] - others[neighbour], 0.0)


def _rounded_path(pts: FloatArray, units: FloatArray, turn: FloatArray, chosen: FloatArray) -> FlightPath:
    """The flight path of the polyline ``pts`` with corner ``k`` rounded by the arc of tangent
    length ``chosen[k]``: lines between the arcs, and a stop at a corner with none."""
    n = len(pts)
    segs: list[Segment] = []
    stops: list[float] = []
    cursor = pts[0]
    s = 0.0
    for k in range(1, n):
        corner = k < n - 1
        l = chosen[k] if corner else 0.0
        end = pts[k] - l * units[k - 1]
        if vec_norm(end - cursor) > 1e-9:
            segs.append(line(cursor, end))
            s += segs[-1].length
        if not corner:
            break
        if l > 0:
            segs.append(_corner_arc(pts[k], units[k - 1], units[k], turn[k], l))
            s += segs[-1].length
            cursor = pts[k] + l * units[k]
        else:
            stops.append(s)
            cursor = end
    return FlightPath(tuple(segs), tuple(stops), pts[-1].copy())


__all__ = ["FlightPath", "polyline_path", "round_corners"]
