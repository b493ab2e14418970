"""Stage ``conflicts``: where two drones' paths come closer than the separation.

For drones ``i`` and ``j`` with paths ``P_i(s)``, ``P_j(r)`` parametrised by arc length, the
*coordination space* of the pair is the rectangle ``[0, L_i] x [0, L_j]``: a point ``(s, r)``
is "i at s while j at r". The pair is in conflict at ``(s, r)`` when
``|P_i(s) - P_j(r)| < d`` with ``d = safety.separation + margin``.

For one segment ``e`` of ``i`` and one segment ``f`` of ``j`` the conflicting set is convex, and
its bounding box is ``[a1, a2] x [b1, b2]`` with ``[a1, a2] = {s in e : dist(P_i(s), f) <= d}``
and likewise for ``b``; both intervals are solved exactly
(:func:`solver.geometry.segment_interval_within`). Boxes that overlap are merged into their
bounding box, so the pair's joint progress ``(s_i(t), s_j(t))`` stays out of all conflicts
exactly when it stays out of every box.

A box carries a ``reason``: here always ``"separation"``; other couplings (for example
line-of-sight) add boxes of their own with the same representation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from ..geometry import segment_interval_within, segment_segment_closest
from ..scenario import Scenario
from .paths import PathSet

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ConflictsConfig:
    """Settings of the ``conflicts`` stage."""

    margin: float = 0.0
    """Extra distance added to ``safety.separation`` when building boxes [m], >= 0 (a buffer for
    the later smoothing of the paths)."""
    merge: bool = True
    """Merge overlapping boxes of a pair into their bounding box (false keeps one box per
    segment pair, an ablation)."""

    def __post_init__(self) -> None:
        if not (self.margin >= 0 and math.isfinite(self.margin)):
            raise ConfigError(f"conflicts.margin must be >= 0, got {self.margin}")


@dataclass(frozen=True)
class ConflictSet:
    """Conflict boxes of all drone pairs, in coordination (arc length x arc length) space."""

    drone_ids: tuple[str, ...]
    """Drone ids, in scenario order."""
    pairs: NDArray[np.int64]
    """(n_boxes, 2) drone indices ``(i, j)``, ``i < j``."""
    a: FloatArray
    """(n_boxes, 2) [m] arc-length interval ``[a1, a2]`` on drone i's path."""
    b: FloatArray
    """(n_boxes, 2) [m] arc-length interval ``[b1, b2]`` on drone j's path."""
    min_distance: FloatArray
    """(n_boxes,) [m] least distance between the two paths within the box."""
    location: FloatArray
    """(n_boxes, 3) [m] midpoint of the closest points."""
    reason: tuple[str, ...]
    """(n_boxes,) why the box is forbidden: ``"separation"``."""
    pairs_checked: int
    """Drone pairs whose path bounding boxes overlapped (the rest were pruned)."""
    segment_pairs_checked: int
    """Segment pairs whose distance was computed exactly."""

    def __post_init__(self) -> None:
        n = len(self.reason)
        shapes = {
            "pairs": (n, 2),
            "a": (n, 2),
            "b": (n, 2),
            "min_distance": (n,),
            "location": (n, 3),
        }
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"ConflictSet.{name} must have shape {shape}")

    def __len__(self) -> int:
        return len(self.reason)


def find_conflicts(scenario: Scenario, paths: PathSet, cfg: ConflictsConfig) -> ConflictSet:
    """Conflict boxes of every pair of drones (see the module docstring).

    Pruning: a pair is skipped when its paths' bounding boxes, grown by ``d``, do not overlap;
    within a pair only segment pairs whose grown bounding boxes overlap are measured.
    """
    d = scenario.separation + cfg.margin
    n = len(paths.drone_ids)
    segs = [_segments(w) for w in paths.waypoints]
    path_lo = np.array([w.min(axis=0) for w in paths.waypoints])
    path_hi = np.array([w.max(axis=0) for w in paths.waypoints])
    out_pairs, out_a, out_b, out_dmin, out_loc = [], [], [], [], []
    pairs_checked = 0
    seg_checked = 0
    if d > 0:
        for i in range(n):
            near = np.all((path_hi[i + 1 :] >= path_lo[i] - d) & (path_lo[i + 1 :] <= path_hi[i] + d), axis=1)
            for j in (np.flatnonzero(near) + i + 1).tolist():
                pairs_checked += 1
                boxes, checked = _pair_boxes(segs[i], segs[j], d, cfg.merge)
                seg_checked += checked
                for a1, a2, b1, b2, dmin, loc in boxes:
                    out_pairs.append((i, j))
                    out_a.append((a1, a2))
                    out_b.append((b1, b2))
                    out_dmin.append(dmin)
                    out_loc.append(loc)
    m = len(out_pairs)
    return ConflictSet(
        drone_ids=paths.drone_ids,
        pairs=np.array(out_pairs, dtype=np.int64).reshape(m, 2),
        a=np.array(out_a, dtype=float).reshape(m, 2),
        b=np.array(out_b, dtype=float).reshape(m, 2),
        min_distance=np.array(out_dmin, dtype=float).reshape(m),
        location=np.array(out_loc, dtype=float).reshape(m, 3),
        reason=("separation",) * m,
        pairs_checked=pairs_checked,
        segment_pairs_checked=seg_checked,
    )


@dataclass(frozen=True)
class _Segments:
    p0: FloatArray  # (k, 3)
    p1: FloatArray  # (k, 3)
    s0: FloatArray  # (k,) arc length at p0
    length: FloatArray  # (k,)
    lo: FloatArray  # (k, 3)
    hi: FloatArray  # (k, 3)


def _segments(points: FloatArray) -> _Segments:
    p0, p1 = points[:-1], points[1:]
    length = np.linalg.norm(p1 - p0, axis=1)
    s0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    return _Segments(p0, p1, s0, length, np.minimum(p0, p1), np.maximum(p0, p1))


def _pair_boxes(si: _Segments, sj: _Segments, d: float, merge: bool):
    overlap = np.all(
        (si.hi[:, None, :] >= sj.lo[None, :, :] - d) & (si.lo[:, None, :] <= sj.hi[None, :, :] + d),
        axis=2,
    )
    e, f = np.nonzero(overlap)
    if e.size == 0:
        return [], 0
    dist, s, t = segment_segment_closest(si.p0[e], si.p1[e], sj.p0[f], sj.p1[f])
    close = dist < d
    checked = int(e.size)
    if not close.any():
        return [], checked
    e, f, dist, s, t = e[close], f[close], dist[close], s[close], t[close]
    lo_i, hi_i, _ = segment_interval_within(si.p0[e], si.p1[e], sj.p0[f], sj.p1[f], d)
    lo_j, hi_j, _ = segment_interval_within(sj.p0[f], sj.p1[f], si.p0[e], si.p1[e], d)
    cp = si.p0[e] + s[:, None] * (si.p1[e] - si.p0[e])
    cq = sj.p0[f] + t[:, None] * (sj.p1[f] - sj.p0[f])
    boxes = [
        [
            si.s0[e[k]] + lo_i[k] * si.length[e[k]],
            si.s0[e[k]] + hi_i[k] * si.length[e[k]],
            sj.s0[f[k]] + lo_j[k] * sj.length[f[k]],
            sj.s0[f[k]] + hi_j[k] * sj.length[f[k]],
            float(dist[k]),
            0.5 * (cp[k] + cq[k]),
        ]
        for k in range(len(e))
    ]
    if merge:
        boxes = _merge(boxes)
    boxes.sort(key=lambda bx: (bx[0], bx[2]))
    return [
        (float(a1), float(a2), float(b1), float(b2), dm, loc) for a1, a2, b1, b2, dm, loc in boxes
    ], checked


def _merge(boxes: list) -> list:
    """Merge boxes that overlap (closed intervals) into their bounding box until none overlap."""
    boxes = [list(bx) for bx in boxes]
    changed = True
    while changed:
        changed = False
        for p in range(len(boxes)):
            for q in range(p + 1, len(boxes)):
                x, y = boxes[p], boxes[q]
                if x[0] <= y[1] and y[0] <= x[1] and x[2] <= y[3] and y[2] <= x[3]:
                    closer = x if x[4] <= y[4] else y
                    boxes[p] = [
                        min(x[0], y[0]),
                        max(x[1], y[1]),
                        min(x[2], y[2]),
                        max(x[3], y[3]),
                        closer[4],
                        closer[5],
                    ]
                    del boxes[q]
                    changed = True
                    break
            if changed:
                break
    return boxes
