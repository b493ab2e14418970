"""Flight levels by heading: a further route of each multirotor (its first route at another
height, :func:`level_routes`), at a height picked by the direction it flies, so that drones
that meet head on or cross steeply can pass one over the other instead of one waiting for the
other.

**The levels.** A route must keep ``m = obstacle_clearance + smoothing_margin`` from the
world's floor and ceiling, so its heights lie in ``[z_lo + m, z_hi - m]``. ``K = floor((z_hi -
z_lo - 2 m) / d) + 1`` levels fit there at least the separation ``d`` apart; they are spread
evenly over that band, ``z_k = z_lo + m + k (z_hi - z_lo - 2 m) / (K - 1)``. With fewer than two
levels nothing is offered.

**The rule** (the semicircular rule of aviation, cut into ``K`` sectors): a drone whose heading
``theta = atan2(y_g - y_s, x_g - x_s)`` lies in ``[(k - 1/2) 2 pi / K, (k + 1/2) 2 pi / K)`` (mod
``2 pi``) is offered level ``k``. Two drones whose headings differ by more than a sector (a
head-on pair, any crossing steeper than ``360 / K`` degrees) are offered levels at least ``d``
apart, where their routes, level, cannot come within the separation of each other.

**The route at a level** (:func:`level_route`): the drone's route with the same plan view,
climbing (or descending) evenly from its start to the level over the first quarter of its
horizontal length ``L``, level over the middle half, and back to its goal's height over the last
quarter; ``r = L / 4``. It is offered only where each ramp is at most 45 degrees steep
(``|z_k - z| <= r``), the level is not within a metre of both stations' heights (the route
itself), and every segment keeps the clearance from the obstacles, as the route it
comes from does (buildings taller than the level, say, close it). Each ramp of rise ``h``
lengthens the route by ``sqrt(r^2 + h^2) - r`` (a 50 m climb over 200 m: 6.2 m), which the
schedule weighs: a placement (:mod:`solver.stages.schedule.place`) takes the route where the
drone lands earlier on it, and the MILP where the objective is no worse (a drone off the
critical path may then land later on it, at the same makespan).
"""

from __future__ import annotations

import math

import numpy as np

from ...geometry import segment_clearance
from ...scenario import Drone, Scenario
from .model import FloatArray

RAMP_SHARE = 0.25
"""Share of a route's horizontal length over which it climbs to its level (and as much over
which it comes down again)."""
SAME_HEIGHT = 1.0
"""[m] A level this close to both stations' heights is the route itself: none is offered."""


def level_heights(scenario: Scenario, margin: float) -> FloatArray:
    """(K,) [m] the flight levels (see the module docstring; empty where fewer than two fit)
    keeping ``obstacle_clearance + margin`` from the floor and the ceiling."""
    m = scenario.obstacle_clearance + margin
    lo, hi = float(scenario.bounds_min[2]) + m, float(scenario.bounds_max[2]) - m
    d = scenario.separation
    if not (d > 0 and hi > lo):
        return np.zeros(0)
    count = int(math.floor((hi - lo) / d + 1e-9)) + 1  # (a band of exactly k d holds k + 1)
    return np.linspace(lo, hi, count) if count >= 2 else np.zeros(0)


def heading_level(drone: Drone, count: int) -> int:
    """The level (index of ``count``) of the drone's heading's sector; 0 for a drone that does
    not move in the plane."""
    dx, dy = (np.asarray(drone.goal[:2], dtype=float) - np.asarray(drone.start[:2], dtype=float))
    if dx == 0.0 and dy == 0.0:
        return 0
    sector = 2.0 * math.pi / count
    theta = math.atan2(dy, dx) % (2.0 * math.pi)
    return int(math.floor(theta / sector + 0.5)) % count


def level_route(scenario: Scenario, route: FloatArray, z: float) -> FloatArray | None:
    """``route`` (n, 3) flown at height ``z`` [m] over its middle half (see the module docstring),
    or None where it is not offered (too steep, the same heights, or not clear of the obstacles
    by ``obstacle_clearance``)."""
    pts = np.asarray(route, dtype=float)
    z_s, z_g = float(pts[0, 2]), float(pts[-1, 2])
    if abs(z - z_s) < SAME_HEIGHT and abs(z - z_g) < SAME_HEIGHT:
        return None
    steps = np.linalg.norm(np.diff(pts[:, :2], axis=0), axis=1)
    h = np.concatenate([[0.0], np.cumsum(steps)])
    length = float(h[-1])
    r = RAMP_SHARE * length
    if length <= 0.0 or abs(z - z_s) > r or abs(z - z_g) > r:
        return None
    cuts = np.array([r, length - r])
    at = np.unique(np.concatenate([h, cuts]))
    xy = np.column_stack([np.interp(at, h, pts[:, 0]), np.interp(at, h, pts[:, 1])])
    up = z_s + (z - z_s) * np.minimum(at / r, 1.0)
    down = z_g + (z - z_g) * np.minimum((length - at) / r, 1.0)
    heights = np.where(at <= 0.5 * length, up, down)
    out = np.column_stack([xy, heights])
    out[0], out[-1] = pts[0], pts[-1]
    c = scenario.obstacle_clearance
    clear, _ = segment_clearance(scenario.obstacles, out[:-1], out[1:], reach=c, floor=c)
    if not np.all(clear >= c):
        return None
    return out


def level_routes(
    scenario: Scenario, drone: Drone, route: FloatArray, margin: float
) -> tuple[FloatArray, ...]:
    """``route`` flown at the level of the drone's heading, as a tuple of routes to add: one
    where it is offered (see :func:`level_route`), none else (or where fewer than two levels
    fit)."""
    heights = level_heights(scenario, margin)
    if not len(heights):
        return ()
    found = level_route(scenario, route, float(heights[heading_level(drone, len(heights))]))
    return () if found is None else (found,)


__all__ = ["RAMP_SHARE", "heading_level", "level_heights", "level_route", "level_routes"]
