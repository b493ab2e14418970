"""The occupancy grid: free cells and the moves between them that keep the clearance (steps 1
and 2 of the stage)."""

from __future__ import annotations

import math

import numpy as np

from ...geometry import Obstacle
from ...scenario import Scenario, grid_shape
from .astar_kernel import DIRECTIONS, OPPOSITE
from .model import FloatArray, OccupancyGrid


def build_grid(scenario: Scenario) -> OccupancyGrid:
    """Occupancy grid and edge mask of the scenario (see the module docstring)."""
    h = scenario.resolution
    dim = scenario.dimension
    shape = grid_shape(scenario.bounds_min, scenario.bounds_max, h, dim)
    extent = scenario.bounds_max - scenario.bounds_min
    origin = scenario.bounds_min + 0.5 * (extent - (np.array(shape) - 1) * h)
    if dim == 2:
        origin = np.array([origin[0], origin[1], 0.0])
    c = scenario.obstacle_clearance
    free = np.ones(shape, dtype=bool)
    slabs = []
    for obs in scenario.obstacles:
        sl = _slab(obs, origin, h, shape, c)
        if sl is None:
            slabs.append(None)
            continue
        centres = _slab_centres(sl, origin, h)
        sd = obs.signed_distance(centres.reshape(-1, 3)).reshape(centres.shape[:3])
        free[sl] &= sd >= c
        slabs.append(sl)

    edges = np.zeros(shape, dtype=np.uint32)
    for d, (dx, dy, dz) in enumerate(DIRECTIONS):
        src, dst = shifted(shape, (dx, dy, dz))
        if src is None:
            continue
        ok = free[src] & free[dst]
        edges[src] |= ok.astype(np.uint32) << np.uint32(d)

    # Exact checks in the band where a move between two free centres could cut an obstacle.
    half = 0.5 * h * (math.sqrt(3.0) if dim == 3 else math.sqrt(2.0))
    steps = DIRECTIONS * h
    flat_edges = edges.reshape(-1)
    for obs in scenario.obstacles:
        sl = _slab(obs, origin, h, shape, c + half)
        if sl is None:
            continue
        centres = _slab_centres(sl, origin, h)
        sd = obs.signed_distance(centres.reshape(-1, 3)).reshape(centres.shape[:3])
        band = (sd < c + half) & free[sl]
        if not band.any():
            continue
        ijk = np.argwhere(band) + np.array([s.start for s in sl])
        flat = np.ravel_multi_index(ijk.T, shape)
        masks = flat_edges[flat]
        has = ((masks[:, None] >> np.arange(26, dtype=np.uint32)) & 1).astype(bool)
        rows, dirs = np.nonzero(has)
        if rows.size == 0:
            continue
        p0 = origin + ijk[rows] * h
        p1 = p0 + steps[dirs]
        bad = obs.segment_distance(p0, p1) < c
        if not bad.any():
            continue
        rows, dirs = rows[bad], dirs[bad]
        cells = flat[rows]
        strides = np.array([shape[1] * shape[2], shape[2], 1])
        neighbours = cells + DIRECTIONS[dirs] @ strides
        np.bitwise_and.at(flat_edges, cells, ~(np.uint32(1) << dirs.astype(np.uint32)))
        np.bitwise_and.at(flat_edges, neighbours, ~(np.uint32(1) << OPPOSITE[dirs].astype(np.uint32)))
    return OccupancyGrid(origin=origin, cell=h, shape=shape, free=free, edges=edges)


def _slab(obs: Obstacle, origin: FloatArray, h: float, shape, grow: float):
    """Index slices of the cells whose centres lie in the obstacle's box grown by ``grow``."""
    lo, hi = obs.aabb()
    n = np.array(shape)
    with np.errstate(invalid="ignore", over="ignore"):
        a = np.ceil((lo - grow - origin) / h - 1e-9)
        b = np.floor((hi + grow - origin) / h + 1e-9)
    a = np.clip(np.nan_to_num(a, nan=0.0, neginf=0.0, posinf=n - 1), 0, n - 1).astype(np.int64)
    b = np.clip(np.nan_to_num(b, nan=0.0, neginf=-1.0, posinf=n - 1), -1, n - 1).astype(np.int64)
    if np.any(b < a):
        return None
    return tuple(slice(int(a[k]), int(b[k]) + 1) for k in range(3))


def _slab_centres(sl, origin: FloatArray, h: float) -> FloatArray:
    axes = [origin[k] + h * np.arange(sl[k].start, sl[k].stop) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def shifted(shape, d):
    """Slices ``src`` and ``dst`` with ``dst = src + d`` inside the grid (None when empty)."""
    src, dst = [], []
    for n, k in zip(shape, d):
        if n - abs(k) <= 0:
            return None, None
        src.append(slice(max(0, -k), n - max(0, k)))
        dst.append(slice(max(0, k), n - max(0, -k)))
    return tuple(src), tuple(dst)
