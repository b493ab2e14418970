"""A lower bound on the makespan that holds for every plan, whatever its paths.

Per drone ``i``, ``B_i = e_i + T_i(L_i)``:

* ``L_i`` is a certified lower bound on the length of any obstacle-free path from the start to
  the goal (:func:`length_bound`): the obstacles standing on the floor are disks grown by the
  clearance, each with its top: cylinders, and boxes as a row of disks inside them along their
  longer side (of half their shorter side) and their four corners (points, which the clearance
  grows into the grown box's rounded corners); in 2D every cylinder, sphere and box, with no
  top. A path whose highest point is at ``H`` keeps out of the disks taller than ``H`` and
  climbs and descends at least ``2 H - z_s - z_g``; its plane length is at least ``L_xy``, the
  shortest path in the plane among those disks (the tangent graph,
  :func:`solver.tangent.shortest_path_among_disks`), and ``int sqrt(|dxy|^2 + dz^2) >=
  sqrt((int |dxy|)^2 + (int |dz|)^2)``. Any other obstacle is left out, and so are the world's
  walls: fewer constraints only shorten the shortest path, so the bound stays a bound (the
  straight line where nothing tighter is proven). A disk that a station lies in (the paths
  keep the clearance there only from the station on) is shrunk to the station's distance.
* ``T_i(L)`` is the least time to fly ``L`` from rest to rest at ``v_max`` and ``a_max``:
  ``L / v + v / a`` when ``L >= v^2 / a``, else ``2 sqrt(L / a)`` (the tangential
  acceleration ``s''`` of any flight is at most ``|a|``, and its speed ``s'`` is ``|v|``);
  ``L / v_max`` for a fixed-speed drone. ``T`` grows with ``L``, so ``T(L_i)`` is below the
  time of every path.
* ``e_i`` is the earliest departure.

The makespan of any plan the verifier accepts is at least ``max_i B_i``: the verifier lets a
flight pass the speed and acceleration limits and come inside the clearance by its
``TOLERANCE`` (1e-6, absolute), so the disks are grown by the clearance less it and the times
are those at the limits plus it.

Only a subset of the disks is given to the tangent graph: those within ``REACH`` (0.2) times the
straight distance of the segment from start to goal. Any subset gives a bound (a path among
more disks is no shorter), and the far ones rarely touch the shortest path.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...geometry import Box, Cylinder, Sphere, point_segment_distance
from ...linalg import vec_norm
from ...scenario import Scenario
from ...tangent import shortest_path_among_disks
from ...verify import TOLERANCE, rest_to_rest_time

FloatArray = NDArray[np.float64]
MAX_BOX_DISKS = 16
"""Most disks in a box's row (a thin wall would ask for thousands; any of them gives a bound)."""
BANDS = 4
"""Bands of heights in :func:`length_bound` (each one tangent-graph solve)."""
REACH = 0.2
"""Disks whose centre lies within this share of the straight distance (plus their radius) of
the straight segment go into the tangent graph."""


def blocking_disks(scenario: Scenario) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Centres (m, 2), radii plus clearance (m,) [m] and tops (m,) [m] of the disks of the
    obstacles standing on the world's floor (see the module docstring); in 2D every disk's top
    is +inf (nothing can be flown over)."""
    z_lo = float(scenario.bounds_min[2])
    centers, radii, tops = [], [], []
    c = scenario.obstacle_clearance - TOLERANCE
    for o in scenario.obstacles:
        if scenario.dimension == 2:
            if isinstance(o, Cylinder) and o.z_min <= 0.0 <= o.z_max:
                centers.append(o.center[:2]), radii.append(o.radius + c), tops.append(math.inf)
            elif isinstance(o, Sphere) and abs(o.center[2]) < o.radius:
                r = math.sqrt(o.radius**2 - o.center[2] ** 2)
                centers.append(o.center[:2]), radii.append(r + c), tops.append(math.inf)
            elif isinstance(o, Box):
                for d in _box_disks(np.asarray(o.lo[:2], dtype=float), np.asarray(o.hi[:2], dtype=float)):
                    centers.append(d[:2]), radii.append(d[2] + c), tops.append(math.inf)
        elif isinstance(o, Cylinder) and o.z_min <= z_lo:
            centers.append(o.center[:2]), radii.append(o.radius + c), tops.append(float(o.z_max))
        elif isinstance(o, Box) and o.lo[2] <= z_lo:
            for d in _box_disks(np.asarray(o.lo[:2], dtype=float), np.asarray(o.hi[:2], dtype=float)):
                centers.append(d[:2]), radii.append(d[2] + c), tops.append(float(o.hi[2]))
    return (np.array(centers, dtype=float).reshape(-1, 2), np.array(radii, dtype=float),
            np.array(tops, dtype=float))


def _box_disks(lo: FloatArray, hi: FloatArray) -> list[FloatArray]:
    """Disks ``(x, y, r)`` inside the rectangle ``[lo, hi]``: radius half its shorter side,
    centres on its long axis from end to end, at most a radius apart (at most
    ``MAX_BOX_DISKS`` of them, farther apart on a long thin box), and the four corners as disks
    of radius 0 (the clearance grows them)."""
    size = hi - lo
    long = int(np.argmax(size))
    r = 0.5 * float(size[1 - long])
    if r <= 0:
        return []
    span = float(size[long]) - 2 * r
    n = min(int(math.ceil(span / r)) + 1, MAX_BOX_DISKS) if span > 0 else 1
    out = []
    for k in range(n):
        c = 0.5 * (lo + hi)
        c[long] = lo[long] + r + (span * k / (n - 1) if n > 1 else 0.0)
        out.append(np.array([c[0], c[1], r]))
    # and each corner, a point: grown by the clearance it is the grown box's rounded corner,
    # which the row leaves uncovered
    for x in (lo[0], hi[0]):
        for y in (lo[1], hi[1]):
            out.append(np.array([x, y, 0.0]))
    return out


_LENGTHS: dict[bytes, tuple[float, str]] = {}
"""Memo of :func:`plane_length` (the schedule's problem is built again in repair rounds)."""


def length_bound(
    start: FloatArray, goal: FloatArray, centers: FloatArray, radii: FloatArray,
    tops: FloatArray | None = None, ceiling: float = math.inf,
) -> tuple[float, str]:
    """A lower bound [m] on the length of any path from ``start`` to ``goal`` (3,) that keeps
    out of the disks up to their ``tops`` (every height when None) and below ``ceiling``, and
    how it was found: ``tangent`` or ``straight``.

    A path whose highest point is at ``H`` keeps out of every disk whose top is above ``H`` at
    every one of its points, and climbs and descends at least ``V(H) = 2 H - z_s - z_g``; so its
    length is at least ``sqrt(L_xy(H)^2 + V(H)^2)``, ``L_xy(H)`` the shortest path in the plane
    among those disks. The heights from ``max(z_s, z_g)`` to the ceiling are cut into at most
    ``BANDS`` bands at tops; every height of a band keeps out of the disks at least as tall as
    the band's end and climbs at least ``V`` at its start, so the least over the bands of
    ``sqrt(L_xy^2 + V^2)`` so measured is a bound for every path."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    straight = float(vec_norm(goal - start))
    flat_line = float(vec_norm(goal[:2] - start[:2]))
    z_s, z_g = (float(start[2]), float(goal[2])) if len(start) > 2 else (0.0, 0.0)
    tops = np.full(len(radii), math.inf) if tops is None else np.asarray(tops, dtype=float)
    low = max(z_s, z_g)
    levels = sorted({float(t) for t in tops if low < t <= ceiling})
    if len(levels) > BANDS - 1:  # a few bands of heights, each one solve (see the docstring)
        levels = [levels[int(k)] for k in np.linspace(0, len(levels) - 1, BANDS - 1).round()]
    starts = [low, *levels]
    best, how = math.inf, "straight"
    for k, h in enumerate(starts):
        climb = 2.0 * h - z_s - z_g
        if math.hypot(flat_line, climb) >= best:
            break  # no band higher up can do better: V only grows
        # every height of the band [h, next start) keeps out of the disks taller than the band
        mask = tops >= starts[k + 1] if k + 1 < len(starts) else tops > ceiling
        flat, kind = plane_length(start[:2], goal[:2], centers[mask], radii[mask])
        length = max(math.hypot(flat, climb), straight)
        if length < best:
            best, how = length, kind if length > straight else "straight"
    return best, how


def plane_length(a: FloatArray, b: FloatArray, centers: FloatArray, radii: FloatArray) -> tuple[float, str]:
    """The shortest path [m] from ``a`` to ``b`` (2,) in the plane among the disks (a subset
    near the straight segment, stations outside: see the module docstring), and ``tangent`` or
    ``straight``; memoised."""
    key = b"".join(np.ascontiguousarray(x, dtype=float).tobytes() for x in (a, b, centers, radii))
    if key not in _LENGTHS:
        if len(_LENGTHS) > 100_000:
            _LENGTHS.clear()
        _LENGTHS[key] = _plane_length(np.asarray(a, dtype=float), np.asarray(b, dtype=float), centers, radii)
    return _LENGTHS[key]


def _plane_length(a: FloatArray, b: FloatArray, centers: FloatArray, radii: FloatArray) -> tuple[float, str]:
    straight = float(vec_norm(b - a))
    if len(radii) == 0 or straight == 0.0:
        return straight, "straight"
    reach = point_segment_distance(np.column_stack([centers, np.zeros(len(centers))]),
                                   np.array([a[0], a[1], 0.0]), np.array([b[0], b[1], 0.0]))
    if np.all(reach >= radii):  # the line itself is clear: it is the shortest path
        return straight, "straight"
    near = reach <= radii + REACH * straight
    c, r = centers[near], radii[near].copy()
    # a station inside a grown disk: the disk shrinks to it (the paths leave a station there)
    for p in (a, b):
        r = np.minimum(r, np.linalg.norm(c - p, axis=1) * (1 - 1e-9))
    keep = r > 0
    found = shortest_path_among_disks(a, b, c[keep], r[keep])
    if found is None:  # no way round in the plane: nothing tighter proven than the line
        return straight, "straight"
    return max(found.length, straight), "tangent"


def certified_bounds(scenario: Scenario) -> tuple[FloatArray, FloatArray]:
    """Per drone, the certified least path length [m] and least flight time [s] (without the
    earliest departure); see the module docstring."""
    centers, radii, tops = blocking_disks(scenario)
    ceiling = float(scenario.bounds_max[2]) if scenario.dimension == 3 else math.inf
    lengths, times = [], []
    for d in scenario.drones:
        length, _ = length_bound(np.asarray(d.start), np.asarray(d.goal), centers, radii, tops, ceiling)
        v, a = d.v_max + TOLERANCE, d.a_max + TOLERANCE
        lengths.append(length)
        times.append(length / v if d.fixed_speed else rest_to_rest_time(length, v, a))
    return np.array(lengths), np.array(times)


__all__ = ["blocking_disks", "certified_bounds", "length_bound", "plane_length", "rest_to_rest_time"]
