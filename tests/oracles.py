"""Independent oracles for the tests: formulas written a second way, and dense sampling."""

from __future__ import annotations

import numpy as np

from solver.geometry import Box, Sphere


def independent_sd(obs, pts: np.ndarray) -> np.ndarray:
    """Signed distance of points (n, 3) to an obstacle, by clamping rather than the code's
    ``|max(q, 0)| + min(max q, 0)`` form."""
    if isinstance(obs, Sphere):
        return np.linalg.norm(pts - np.array(obs.center), axis=1) - obs.radius
    if isinstance(obs, Box):
        lo, hi = np.array(obs.lo), np.array(obs.hi)
        clamped = np.clip(pts, lo, hi)
        outside = np.linalg.norm(pts - clamped, axis=1)
        with np.errstate(invalid="ignore"):
            depth = np.minimum(pts - lo, hi - pts).min(axis=1)
        return np.where(outside > 0, outside, -depth)
    cx, cy = obs.center
    rho = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)
    z = pts[:, 2]
    zc = np.clip(z, obs.z_min, obs.z_max)
    rc = np.minimum(rho, obs.radius)
    outside = np.hypot(rho - rc, z - zc)
    depth = np.minimum(obs.radius - rho, np.minimum(z - obs.z_min, obs.z_max - z))
    return np.where(outside > 0, outside, -depth)


def densify(points: np.ndarray, step: float) -> np.ndarray:
    """Points along a polyline (n, 3) at most ``step`` apart, vertices included."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def min_clearance(obstacles, points: np.ndarray) -> float:
    """Least signed distance of sampled points to any obstacle (independent formula)."""
    if not obstacles:
        return np.inf
    return float(min(independent_sd(o, points).min() for o in obstacles))


def make_pathset(*polylines):
    """A PathSet of given polylines (the grid path is the polyline itself)."""
    from solver.stages.paths import PathSet

    n = len(polylines)
    ways = tuple(np.asarray(p, dtype=float) for p in polylines)
    return PathSet(
        drone_ids=tuple(f"D{k}" for k in range(n)),
        waypoints=ways,
        grid_paths=ways,
        expansions=np.zeros(n, dtype=np.int64),
        astar_cost=np.zeros(n),
        time_s=np.zeros(n),
    )
