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


def toppra_time(segments, v_max: float, a_max: float, inner: bool = True, sides: int = 128, grid: int = 3000) -> float:
    """Time-optimal duration from toppra (Pham and Pham, 2018) along lines and arcs
    (:class:`solver.motion.dubins.Segment`) with ``|v| <= v_max`` and ``|a| <= a_max``, the circle of
    accelerations in the plane of a planar path replaced by a polygon of ``sides`` sides: drawn
    inside it (``inner``: a slower answer than the true one) or around it (faster). Rest to
    rest; the time is that of toppra's grid profile (constant ``sddot`` between grid points)."""
    import toppra
    import toppra.algorithm
    from toppra.constraint import DiscretizationType, LinearConstraint

    starts = np.concatenate([[0.0], np.cumsum([s.length for s in segments])])

    class Path(toppra.interpolator.AbstractGeometricPath):
        def __call__(self, ss, order=0):
            ss = np.atleast_1d(ss)
            out = np.zeros((len(ss), 3))
            for q, s in enumerate(ss):
                k = min(max(int(np.searchsorted(starts, s, side="right") - 1), 0), len(segments) - 1)
                out[q] = segments[k].derivatives(s - starts[k], 1.0)[order]
            return out

        @property
        def dof(self):
            return 3

        @property
        def path_interval(self):
            return np.array([0.0, starts[-1]])

    class Disc(LinearConstraint):
        def __init__(self):
            super().__init__()
            th = 2 * np.pi * np.arange(sides) / sides
            self.rows = np.stack([np.cos(th), np.sin(th), 0 * th], axis=1)
            self.g = a_max * (np.cos(np.pi / sides) if inner else 1.0)
            self.set_discretization_type(DiscretizationType.Interpolation)

        def compute_constraint_params(self, path, gridpoints, *args, **kwargs):
            n = len(gridpoints)
            f = np.repeat(self.rows[None], n, axis=0)
            g = np.full((n, sides), self.g)
            xbound = np.zeros((n, 2))
            xbound[:, 1] = v_max**2  # |p'(s)| = 1: speed^2 is sdot^2
            return path(gridpoints, 1), path(gridpoints, 2), np.zeros((n, 3)), f, g, None, xbound

    points = np.linspace(0.0, starts[-1], grid)
    algo = toppra.algorithm.TOPPRA([Disc()], Path(), gridpoints=points, solver_wrapper="seidel")
    sd = algo.compute_parameterization(0.0, 0.0)[1]
    return float(np.sum(2 * np.diff(points) / (sd[:-1] + sd[1:])))
