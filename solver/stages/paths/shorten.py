"""Any-angle shortening: string pulling and pulling each waypoint tight (step 4 of the stage)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ...geometry import Obstacle, segment_clearance
from ...linalg import vec_dot, vec_norm
from .model import FloatArray


def shorten(
    points: FloatArray, obstacles: tuple[Obstacle, ...], clearance: float, sweeps: int = 4
) -> FloatArray:
    """Any-angle shortening of a polyline: every segment the result gains keeps ``clearance``.

    Each new segment is checked by exact segment-to-obstacle distance,
    ``min_t sd(p(t)) >= clearance``; segments of the input that no shortcut replaces stay as
    they are, so the result keeps whatever clearance the input kept.
    """
    short = _string_pull(points, obstacles, clearance)
    if sweeps > 0 and len(short) > 2:
        short = _string_pull(_pull_tight(short, obstacles, clearance, sweeps), obstacles, clearance)
    return short


def push_off(
    points: FloatArray, obstacles, clearance: float, margin: float, bounds: tuple[FloatArray, FloatArray]
) -> FloatArray:
    """Move interior waypoints that graze an obstacle's clearance zone out by up to ``margin``,
    staying inside the world ``bounds`` (lo, hi)."""
    pts = points.copy()
    for k in range(1, len(pts) - 1):
        w = pts[k]
        best, nearest = np.inf, None
        for obs in obstacles:
            d = float(obs.signed_distance(w[None])[0])
            if d < best:
                best, nearest = d, obs
        if nearest is None or best >= clearance + margin or best <= 0:
            continue
        q = nearest.closest_point(w[None])[0]
        normal = (w - q) / vec_norm(w - q)
        for frac in (1.0, 0.5, 0.25):
            cand = w + frac * (clearance + margin - best) * normal
            if np.any(cand < bounds[0]) or np.any(cand > bounds[1]):
                continue
            ok = _clear(obstacles, np.stack([pts[k - 1], cand]), np.stack([cand, pts[k + 1]]), clearance)
            if ok.all():
                pts[k] = cand
                break
    return pts


def _clear(obstacles, p0: FloatArray, p1: FloatArray, clearance: float) -> NDArray[np.bool_]:
    dist, _ = segment_clearance(obstacles, p0, p1, reach=clearance, floor=clearance)
    return dist >= clearance


def _string_pull(points: FloatArray, obstacles, clearance: float) -> FloatArray:
    n = len(points)
    keep = [0]
    a = 0
    while a < n - 1:
        js = np.arange(a + 1, n)
        ok = _clear(obstacles, np.broadcast_to(points[a], (len(js), 3)), points[js], clearance)
        # Segment a -> a+1 of the input is clear by construction; fall back to it regardless.
        a = int(js[ok].max()) if ok.any() else a + 1
        keep.append(a)
    return points[keep].copy()


_PULL_STEPS = np.linspace(1.0, 0.0, 9)[:-1]


def _pull_tight(points: FloatArray, obstacles, clearance: float, sweeps: int) -> FloatArray:
    """Move each interior waypoint toward the chord of its neighbours while both segments stay clear."""
    pts = points.copy()
    for _ in range(sweeps):
        moved = False
        for k in range(1, len(pts) - 1):
            a, w, b = pts[k - 1], pts[k], pts[k + 1]
            ab = b - a
            denom = vec_dot(ab, ab)
            t = 0.0 if denom == 0.0 else float(np.clip(vec_dot(w - a, ab) / denom, 0.0, 1.0))
            target = a + t * ab
            if vec_norm(target - w) < 1e-6:
                continue
            cand = w + _PULL_STEPS[:, None] * (target - w)
            m = len(cand)
            ok = _clear(obstacles, np.broadcast_to(a, (m, 3)), cand, clearance) & _clear(
                obstacles, cand, np.broadcast_to(b, (m, 3)), clearance
            )
            if ok.any():
                pts[k] = cand[int(np.argmax(ok))]
                moved = True
        if not moved:
            break
    return pts
