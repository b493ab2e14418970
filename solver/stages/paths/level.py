"""The level path: a candidate the grid path must beat.

A path that climbs (or descends) evenly from the start's height ``z_s`` to the goal's ``z_g``
along its length meets only the obstacles that reach into the heights
``[min(z_s, z_g) - c, max(z_s, z_g) + c]`` (``c`` the clearance). Among their footprints grown
by the clearance plus ``smoothing_margin`` it is the exact shortest path in the plane
(:func:`solver.geometry.tangent.shortest_path_among_disks`), lifted to 3D by ``z(s) = z_s + (z_g - z_s)
s / L`` at arc length ``s`` of ``L``. A* on a grid of cell ``h`` finds a path up to a few per
cent longer than that (its moves are in 26 directions and shortening keeps its homotopy and
most of its corners); where the level path exists, keeps every obstacle's clearance (checked
exactly, segment by segment) and the world's bounds, and, shortened and pushed off like the
grid path (its arcs' many vertices become a few corners), is shorter, it is the drone's path.

Footprints as disks (:func:`footprints`): a cylinder is its disk, a sphere its disk of
largest section, and a box a ring of disks on its outline (:func:`outline_disks`), whose union
holds the box grown by the clearance: the path keeps a little more than the clearance plus the
margin from the sides between two of them.
"""

from __future__ import annotations

import math

import numpy as np

from ...geometry import Cylinder, Sphere, segment_clearance
from ...geometry.tangent import shortest_path_among_disks
from ...scenario import Drone, Scenario
from .model import FloatArray

SIDE_DISKS = 6
"""Most disks along a box's side in :func:`outline_disks` (the tangent graph grows with the
cube of the disks)."""


def footprints(scenario: Scenario, z_lo: float, z_hi: float, grow: float) -> tuple[FloatArray, FloatArray]:
    """Centres (m, 2) and radii (m,) [m] of the disks a level path between the heights
    ``[z_lo, z_hi]`` keeps out of, grown by ``grow`` (at least the clearance): a cylinder's or a
    sphere's disk grown by it, and disks on the outline of any other obstacle's bounding box (a
    box's is itself; see :func:`outline_disks`); obstacles more than the clearance above or
    below those heights are left out."""
    c = scenario.obstacle_clearance
    centers, radii = [], []
    for o in scenario.obstacles:
        lo, hi = o.aabb()
        if hi[2] <= z_lo - c or lo[2] >= z_hi + c:
            continue  # every point at those heights is more than c above or below it
        if isinstance(o, Cylinder | Sphere):
            centers.append(np.asarray(o.center[:2], dtype=float)), radii.append(float(o.radius) + grow)
        else:  # a box is its bounding box
            for x, y, r in outline_disks(lo[:2], hi[:2], c, grow):
                centers.append(np.array([x, y])), radii.append(r)
    return np.array(centers, dtype=float).reshape(-1, 2), np.array(radii, dtype=float)


def outline_disks(lo: FloatArray, hi: FloatArray, c: float, grow: float) -> list[tuple[float, float, float]]:
    """Disks ``(x, y, R)`` centred on the outline of the rectangle ``[lo, hi]`` (2,): its corners
    and points ``s`` apart along its sides (``s`` at least ``grow`` and a sixth of the longer
    side, which bounds the disks per box), of radius ``R = max(grow, sqrt(c^2 + s^2 / 4))``:
    between two centres ``s`` apart their union reaches ``sqrt(R^2 - s^2 / 4) >= c`` out, so a
    path outside every disk keeps the clearance ``c`` from the sides, and the corners' disks make
    the rounded corners (no path enters the rectangle without crossing them)."""
    s = max(grow, float(np.max(hi - lo)) / SIDE_DISKS, 1e-3)
    r = max(grow, math.sqrt(c * c + s * s / 4))
    out = []
    corners = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    for (x0, y0), (x1, y1) in zip(corners, corners[1:] + corners[:1]):
        n = max(1, int(math.ceil(math.hypot(x1 - x0, y1 - y0) / s)))
        for k in range(n):  # the side from this corner up to the next, which starts the next side
            out.append((x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n, r))
    return out


def level_path(scenario: Scenario, drone: Drone, margin: float) -> FloatArray | None:
    """The drone's level path (n, 3) [m] (see the module docstring), or None where there is
    none that keeps the clearance and the bounds."""
    start, goal = np.asarray(drone.start, dtype=float), np.asarray(drone.goal, dtype=float)
    c = scenario.obstacle_clearance
    z_lo, z_hi = min(start[2], goal[2]), max(start[2], goal[2])
    centers, radii = footprints(scenario, z_lo, z_hi, c + margin)
    if len(radii):
        # a station inside a disk shrinks it to pass (the exact check below has the last word)
        near = np.minimum(
            np.linalg.norm(centers - start[:2], axis=1), np.linalg.norm(centers - goal[:2], axis=1)
        )
        radii = np.minimum(radii, near * (1 - 1e-9))
        found = shortest_path_among_disks(start[:2], goal[:2], centers, radii)
        if found is None:
            return None
        flat = np.asarray(found.polyline, dtype=float)
    else:
        flat = np.stack([start[:2], goal[:2]])
    run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(flat, axis=0), axis=1))])
    share = run / run[-1] if run[-1] > 0 else np.linspace(0.0, 1.0, len(run))
    pts = np.column_stack([flat, start[2] + (goal[2] - start[2]) * share])
    pts[0], pts[-1] = start, goal
    if np.any(pts < scenario.bounds_min - 1e-9) or np.any(pts > scenario.bounds_max + 1e-9):
        return None
    clear, _ = segment_clearance(scenario.obstacles, pts[:-1], pts[1:], reach=c, floor=c - 1e-9)
    if not np.all(clear >= c - 1e-9):  # the tangent points lie on the grown circles: to rounding
        return None
    return pts
