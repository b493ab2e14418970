"""Boxes of the line of sight: where an obstacle must hide one drone from the other."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ...geometry import Obstacle
from .config import ConflictsConfig
from .model import FloatArray


def sees(p: FloatArray, q: FloatArray, obstacle: Obstacle, cfg: ConflictsConfig) -> bool:
    return bool(obstacle.segment_distance(p[None, :], q[None, :])[0] > -cfg.sight_margin)


def arc_lengths(points: FloatArray) -> FloatArray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])


def _along(points: FloatArray, arcs: FloatArray, s: FloatArray) -> FloatArray:
    return np.stack([np.interp(s, arcs, points[:, c]) for c in range(3)], axis=1)


def sight_boxes(
    wi: FloatArray, wj: FloatArray, obstacle: Obstacle, cfg: ConflictsConfig, extra: float = 0.0
) -> tuple[list[tuple], int]:
    """Staircase cover of the region where drones on polylines ``wi`` and ``wj`` would see each
    other past ``obstacle`` (see the module docstring); ``extra`` [m] widens it (the sagitta of
    chords that stand for arcs).

    Returns
    -------
    boxes
        ``(a1, a2, b1, b2, clear, location, component)``: arc-length intervals [m], the largest
        ``g`` in the box (how far outside the obstacle the sight line passes) [m], the midpoint of
        the two drones there (3,) [m], and the connected component of the box.
    cells
        Cells evaluated.
    """
    from scipy import ndimage

    arc_i, arc_j = arc_lengths(wi), arc_lengths(wj)
    li, lj = float(arc_i[-1]), float(arc_j[-1])
    step = cfg.sight_step or default_sight_step(li, lj)
    ni, nj = max(1, math.ceil(li / step)), max(1, math.ceil(lj / step))
    hi_, hj_ = li / ni, lj / nj
    xi = _along(wi, arc_i, (np.arange(ni) + 0.5) * hi_)
    xj = _along(wj, arc_j, (np.arange(nj) + 0.5) * hj_)
    g = np.empty((ni, nj))
    chunk = max(1, 400_000 // max(nj, 1))
    for k0 in range(0, ni, chunk):
        block = xi[k0 : k0 + chunk]
        p0 = np.repeat(block, nj, axis=0)
        p1 = np.tile(xj, (len(block), 1))
        g[k0 : k0 + chunk] = obstacle.segment_distance(p0, p1).reshape(len(block), nj)
    forbidden = g > -cfg.sight_margin - 0.5 * max(hi_, hj_) - extra
    labels, count = ndimage.label(forbidden, structure=np.ones((3, 3), dtype=int))
    boxes: list[tuple] = []
    strip = cfg.sight_strip
    for comp in range(1, count + 1):
        mine = labels == comp
        cols = np.flatnonzero(mine.any(axis=0))
        open_runs: dict[tuple[int, int], list] = {}
        for c0 in range(int(cols.min()) // strip * strip, int(cols.max()) + 1, strip):
            c1 = min(c0 + strip, nj)
            rows_in = mine[:, c0:c1].any(axis=1)
            runs = _runs(rows_in)
            still = {}
            for r0, r1 in runs:
                key = (r0, r1)
                if key in open_runs:
                    box = open_runs.pop(key)
                    box[3] = c1
                else:
                    box = [r0, r1, c0, c1]
                still[key] = box
            for box in open_runs.values():
                boxes.append(_sight_box(box, g, hi_, hj_, xi, xj, comp - 1))
            open_runs = still
        for box in open_runs.values():
            boxes.append(_sight_box(box, g, hi_, hj_, xi, xj, comp - 1))
    boxes.sort(key=lambda b: (b[6], b[2], b[0]))
    return boxes, ni * nj


def default_sight_step(li: float, lj: float) -> float:
    """The line-of-sight cell edge when ``conflicts.sight_step`` is 0: the shorter of the two path
    lengths / 1000, at least 0.25 m."""
    return max(0.25, min(li, lj) / 1000.0)


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Maximal runs ``[r0, r1)`` of true entries."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return list(zip(starts.tolist(), stops.tolist()))


def _sight_box(box, g, hi_, hj_, xi, xj, comp) -> tuple:
    r0, r1, c0, c1 = box
    sub = g[r0:r1, c0:c1]
    k = np.unravel_index(int(np.argmax(sub)), sub.shape)
    loc = 0.5 * (xi[r0 + k[0]] + xj[c0 + k[1]])
    return (r0 * hi_, r1 * hi_, c0 * hj_, c1 * hj_, float(sub[k]), loc, comp)
