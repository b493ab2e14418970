"""A lower bound on the makespan that holds for every plan, whatever its paths.

Per drone ``i``, ``B_i = e_i + T_i(L_i)``:

* ``L_i`` is a certified lower bound on the length of any obstacle-free path from the start to
  the goal (:func:`length_bound`): the obstacles standing on the floor are disks grown by the
  clearance, each with its top: cylinders, and boxes as a row of disks inside them along their
  longer side (of half their shorter side) and their four corners (points, which the clearance
  grows into the grown box's rounded corners); in 2D every cylinder, sphere and box, with no
  top. A path whose highest point is at ``H`` keeps out of the disks taller than ``H`` grown by
  the clearance, and of those less than the clearance under it grown by what the clearance over
  their top's edge asks, and climbs and descends at least ``2 H - z_s - z_g``; its plane length
  is at least ``L_xy``, the shortest path in the plane among those disks (the tangent graph,
  :func:`solver.geometry.tangent.shortest_path_among_disks`), and ``int sqrt(|dxy|^2 + dz^2) >=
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
from ...geometry.tangent import box_disks, shortest_path_among_disks
from ...linalg import vec_norm
from ...pool import forked_map
from ...scenario import Scenario
from ...verify import TOLERANCE, rest_to_rest_time

FloatArray = NDArray[np.float64]
FRACTIONS = (0.0, 0.5, 0.8, 0.95, 1.0)
"""Heights ``t + c f`` over each top ``t`` where :func:`length_bound` cuts the bands (``c`` the
clearance)."""
REACH = 0.2
"""Disks whose centre lies within this share of the straight distance (plus their radius) of
the straight segment go into the tangent graph."""


def blocking_disks(scenario: Scenario) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Centres (m, 2), radii (m,) [m] (the clearance not added) and tops (m,) [m] of the disks of the
    obstacles standing on the world's floor (see the module docstring); in 2D every disk's top
    is +inf (nothing can be flown over)."""
    z_lo = float(scenario.bounds_min[2])
    centers, radii, tops = [], [], []
    for o in scenario.obstacles:
        if scenario.dimension == 2:
            if isinstance(o, Cylinder) and o.z_min <= 0.0 <= o.z_max:
                centers.append(o.center[:2]), radii.append(o.radius), tops.append(math.inf)
            elif isinstance(o, Sphere) and abs(o.center[2]) < o.radius:
                r = math.sqrt(o.radius**2 - o.center[2] ** 2)
                centers.append(o.center[:2]), radii.append(r), tops.append(math.inf)
            elif isinstance(o, Box):
                for x, y, r in box_disks(np.asarray(o.lo[:2], float), np.asarray(o.hi[:2], float)):
                    centers.append((x, y)), radii.append(r), tops.append(math.inf)
        elif isinstance(o, Cylinder) and o.z_min <= z_lo:
            centers.append(o.center[:2]), radii.append(o.radius), tops.append(float(o.z_max))
        elif isinstance(o, Box) and o.lo[2] <= z_lo:
            for x, y, r in box_disks(np.asarray(o.lo[:2], dtype=float), np.asarray(o.hi[:2], dtype=float)):
                centers.append((x, y)), radii.append(r), tops.append(float(o.hi[2]))
    return (np.array(centers, dtype=float).reshape(-1, 2), np.array(radii, dtype=float),
            np.array(tops, dtype=float))


_LENGTHS: dict[bytes, tuple[float, str]] = {}
"""Memo of :func:`plane_length` (the schedule's problem is built again in repair rounds; the
lengths found in a forked pool fill the workers' memos, not this process's)."""


def length_bound(
    start: FloatArray, goal: FloatArray, centers: FloatArray, radii: FloatArray,
    tops: FloatArray | None = None, ceiling: float = math.inf, clearance: float = 0.0,
) -> tuple[float, str]:
    """A lower bound [m] on the length of any path from ``start`` to ``goal`` (3,) that keeps
    ``clearance`` from the disks (radii without it) up to their ``tops`` (every height when
    None) and stays below ``ceiling``, and how it was found: ``tangent`` or ``straight``.

    A path whose highest point is at ``H`` climbs and descends at least ``V(H) = 2 H - z_s -
    z_g``, and at every one of its points (all at most ``H`` high) it keeps out of the disk of
    radius ``r + rho(H)`` of each obstacle: ``rho = c`` where the top ``t >= H``, ``sqrt(c^2 -
    (H - t)^2)`` where ``t < H < t + c`` (the clearance over the top's edge), none above. So
    its length is at least ``sqrt(L_xy(H)^2 + V(H)^2)``, ``L_xy(H)`` the shortest path in the
    plane among those disks. The heights from ``max(z_s, z_g)`` to the ceiling are cut into
    bands at every ``t + c f`` (``f`` in :data:`FRACTIONS`); every height of a band keeps out
    of the disks of its upper end and climbs at least ``V`` of its lower end, so the least over
    the bands of ``sqrt(L_xy^2 + V^2)`` so measured is a bound for every path.

    The bands are searched by branch and bound: ``L_xy`` only shrinks from band to band up
    (fewer and smaller disks) and ``V`` only grows, so no band of ``i..j`` does better than
    ``sqrt(L_xy(j)^2 + V(i)^2)``. Where the tangent graph finds no way round (the line is
    then all that is proven for that band) every band is measured instead."""
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    straight = float(vec_norm(goal - start))
    z_s, z_g = (float(start[2]), float(goal[2])) if len(start) > 2 else (0.0, 0.0)
    radii = np.asarray(radii, dtype=float)
    tops = np.full(len(radii), math.inf) if tops is None else np.asarray(tops, dtype=float)
    c = float(clearance)
    low = max(z_s, z_g)
    edges = sorted({low} | {float(t + c * f) for t in tops for f in FRACTIONS if low < t + c * f <= ceiling})
    memo: dict[int, tuple[float, str]] = {}
    unproven = False

    def flat(k: int) -> tuple[float, str]:
        """The plane length of band ``k`` (heights ``edges[k]`` up to the next edge)."""
        nonlocal unproven
        if k not in memo:
            last = k + 1 == len(edges)
            r, keep = _radii_below(ceiling if last else edges[k + 1], radii, tops, c, inclusive=last)
            memo[k] = plane_length(start[:2], goal[:2], centers[keep], r[keep])
            unproven |= memo[k][1] == "enclosed"
        return memo[k]

    def value(k: int) -> float:
        return max(math.hypot(flat(k)[0], 2.0 * edges[k] - z_s - z_g), straight)

    best = min(value(0), value(len(edges) - 1))
    stack = [(0, len(edges) - 1)]
    while stack:  # the bands between two measured ones
        i, j = stack.pop()
        if j - i < 2 or math.hypot(flat(j)[0], 2.0 * edges[i] - z_s - z_g) >= best:
            continue
        m = (i + j) // 2
        best = min(best, value(m))
        stack += [(i, m), (m, j)]
    if unproven:  # some band found no way round: measure each one (see the docstring)
        best = min(value(k) for k in range(len(edges)))
    kinds = [flat(k)[1] for k in memo if value(k) == best]
    return best, ("tangent" if best > straight and "tangent" in kinds else "straight")


def _radii_below(h: float, radii: FloatArray, tops: FloatArray, c: float, inclusive: bool):
    """The disks every point at most ``h`` high keeps out of (``inclusive``; else every point
    below ``h``): radii [m] and which disks (see :func:`length_bound`)."""
    lower = tops < h
    over = np.zeros(len(tops))
    over[lower] = h - tops[lower]  # how far h is above each top below it
    full = (tops > h) | ((tops >= h) & (not inclusive))
    rim = ~full & ((over < c) | ((over <= c) & (not inclusive))) & (c > 0)
    r = radii + np.where(full, c, np.sqrt(np.maximum(c * c - over**2, 0.0)))
    return r, (full | rim) & (r > 0)


def plane_length(a: FloatArray, b: FloatArray, centers: FloatArray, radii: FloatArray) -> tuple[float, str]:
    """The shortest path [m] from ``a`` to ``b`` (2,) in the plane among the disks (a subset
    near the straight segment, stations outside: see the module docstring), and ``tangent``,
    ``straight`` (the line is clear) or ``enclosed`` (no way round: the line's length);
    memoised."""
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
        return straight, "enclosed"
    return max(found.length, straight), "tangent"


def certified_bounds(scenario: Scenario, workers: int = 1) -> tuple[FloatArray, FloatArray]:
    """Per drone, the certified least path length [m] and least flight time [s] (without the
    earliest departure); see the module docstring. With ``workers`` above 1 the drones' lengths
    are found in a forked pool (``schedule.workers``; the same numbers: each drone's is its own
    computation)."""
    centers, radii, tops = blocking_disks(scenario)
    clearance = scenario.obstacle_clearance - TOLERANCE
    ceiling = float(scenario.bounds_max[2]) if scenario.dimension == 3 else math.inf

    def drone_length(i: int) -> float:
        start, goal = np.asarray(scenario.drones[i].start), np.asarray(scenario.drones[i].goal)
        return length_bound(start, goal, centers, radii, tops, ceiling, clearance)[0]

    n = len(scenario.drones)
    chunk = max(1, n // (4 * max(workers, 1)))
    lengths = list(forked_map(drone_length, range(n), workers, "schedule.workers", chunk))
    times = []
    for d, length in zip(scenario.drones, lengths):
        v, a = d.v_max + TOLERANCE, d.a_max + TOLERANCE
        times.append(length / v if d.fixed_speed else rest_to_rest_time(length, v, a))
    return np.array(lengths), np.array(times)


__all__ = ["blocking_disks", "certified_bounds", "length_bound", "plane_length", "rest_to_rest_time"]
