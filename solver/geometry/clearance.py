"""Distances from points and segments to a set of obstacles: the least over the obstacles of
each one's own (:mod:`.shapes`), screened by their bounding boxes, the cylinders measured in one
compiled pass (:mod:`.segment_kernel`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .shapes import _GOLDEN, _LINE_SEARCH_ITERATIONS, Cylinder, FloatArray, Obstacle


def signed_distance(obstacles: tuple[Obstacle, ...], points: FloatArray) -> FloatArray:
    """Least signed distance of each point (n, 3) to any obstacle [m] (+inf with none)."""
    out = np.full(len(points), np.inf)
    for obs in obstacles:
        out = np.minimum(out, obs.signed_distance(points))
    return out


def segment_clearance(
    obstacles: tuple[Obstacle, ...],
    p0: FloatArray,
    p1: FloatArray,
    reach: float = math.inf,
    floor: float = -math.inf,
) -> tuple[FloatArray, NDArray[np.int64]]:
    """Least signed distance over each segment ``[p0, p1]`` to any obstacle, and which obstacle.

    Obstacles whose bounding box, grown by ``reach``, misses a segment's bounding box are
    skipped for that segment: their true distance is at least ``reach``, so the result is exact
    wherever it is below ``reach`` and a lower bound of nothing more is needed above it. With a
    positive ``floor`` (a check of ``clearance >= floor``), a segment that passes through an
    obstacle gets a value below ``floor`` without the search for its depth: the result is then
    exact wherever it is at least ``floor``, and below ``floor`` where the truth is.

    Returns
    -------
    clearance : (n,) [m]
        ``+inf`` where no obstacle is within ``reach``; NaN where an end of the segment is not
        finite (no clearance is known there: every check of ``clearance >= c`` fails).
    nearest : (n,) int
        Index of the obstacle attaining it, -1 where none.
    """
    p0 = np.atleast_2d(np.asarray(p0, dtype=float))
    p1 = np.atleast_2d(np.asarray(p1, dtype=float))
    if p0.shape != p1.shape or p0.ndim != 2 or p0.shape[1] != 3:
        raise ValueError(f"segment_clearance: p0 {p0.shape} and p1 {p1.shape} must both be (n, 3)")
    out, nearest = _clearance(obstacles, p0, p1, reach, floor)
    unknown = ~(np.isfinite(p0).all(axis=1) & np.isfinite(p1).all(axis=1))
    out[unknown], nearest[unknown] = np.nan, -1
    return out, nearest


def _clearance(obstacles, p0: FloatArray, p1: FloatArray, reach: float, floor: float):
    """:func:`segment_clearance` of finite segments."""
    n = len(p0)
    out = np.full(n, np.inf)
    nearest = np.full(n, -1, dtype=np.int64)
    if not len(obstacles) or n == 0:
        return out, nearest
    obstacles = tuple(obstacles)
    packed = _packed(obstacles)
    grown_lo, grown_hi = packed.lo - reach, packed.hi + reach
    if len(packed.cylinders):
        from .segment_kernel import cylinders_clearance  # numba: not for checking a file

        at = packed.cylinder_index
        cylinders_clearance(
            np.ascontiguousarray(p0), np.ascontiguousarray(p1), packed.cylinders, grown_lo[at], grown_hi[at],
            at, float(floor), _GOLDEN, _LINE_SEARCH_ITERATIONS, out, nearest,
        )
    others = packed.other_index
    if not len(others):
        return out, nearest
    rows = max(1, _NEAR_CELLS // len(others))
    for first in range(0, n, rows):  # blocks of segments, to bound the (n, m) mask
        block = slice(first, min(first + rows, n))
        q0, q1 = p0[block], p1[block]
        seg_lo = np.minimum(q0, q1)
        seg_hi = np.maximum(q0, q1)
        # (rows, m): which obstacles' boxes grown by reach meet which segments' boxes
        near = np.all(
            (seg_hi[:, None, :] >= grown_lo[others]) & (seg_lo[:, None, :] <= grown_hi[others]), axis=2
        )
        for j in np.flatnonzero(near.any(axis=0)):
            k = int(others[j])
            idx = np.flatnonzero(near[:, j])
            dist = obstacles[k].segment_distance(q0[idx], q1[idx], floor)
            was, who = out[block][idx], nearest[block][idx]
            better = (dist < was) | ((dist == was) & (k < who))
            out[first + idx[better]] = dist[better]
            nearest[first + idx[better]] = k
    return out, nearest


@dataclass(frozen=True)
class _Packed:
    """A tuple of obstacles as arrays: every bounding box, and the cylinders the compiled
    :func:`solver.geometry.segment_kernel.cylinders_clearance` measures."""

    obstacles: tuple
    """The tuple itself, kept so that its id is not reused while this is cached."""
    lo: FloatArray
    """(m, 3) [m] lower corners of the bounding boxes."""
    hi: FloatArray
    """(m, 3) [m] upper corners."""
    cylinders: FloatArray
    """(c, 5) ``cx, cy, r, z_min, z_max`` [m] of the cylinders infinite at both ends or at neither."""
    cylinder_index: NDArray[np.int64]
    """(c,) their indices among the obstacles."""
    other_index: NDArray[np.int64]
    """The indices of the rest."""


_PACKED: dict[int, _Packed] = {}


def _packed(obstacles: tuple[Obstacle, ...]) -> _Packed:
    entry = _PACKED.get(id(obstacles))
    if entry is None or entry.obstacles is not obstacles:
        if len(_PACKED) > 64:
            _PACKED.clear()
        boxes = [o.aabb() for o in obstacles]
        lo = np.array([b[0] for b in boxes], dtype=float).reshape(-1, 3)
        hi = np.array([b[1] for b in boxes], dtype=float).reshape(-1, 3)
        compiled = [
            isinstance(o, Cylinder) and math.isinf(o.z_min) == math.isinf(o.z_max) for o in obstacles
        ]
        cyl = [(*o.center, o.radius, o.z_min, o.z_max) for o, c in zip(obstacles, compiled) if c]
        entry = _PACKED[id(obstacles)] = _Packed(
            obstacles, lo, hi, np.array(cyl, dtype=float).reshape(-1, 5),
            np.flatnonzero(compiled).astype(np.int64), np.flatnonzero(~np.array(compiled, dtype=bool)),
        )
    return entry


_NEAR_CELLS = 1 << 20
"""Segments times obstacles screened at once by :func:`segment_clearance` in numpy."""
