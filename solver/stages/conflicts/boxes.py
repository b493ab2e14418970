"""Boxes of the separation: the pieces of a pair's coordination space where two routes come closer
than the separation, and their staircase cover."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...geometry import segment_interval_within, segment_segment_closest
from ..paths import PathSet
from .config import ConflictsConfig
from .merge_kernel import merge_boxes
from .model import CHORD_SAGITTA, FOLLOW, STRIP_MERGE, FloatArray
from .sight import arc_lengths


@dataclass(frozen=True)
class Chords:
    """A route's flight path as chords: their points, chord length and arc length at each."""

    points: FloatArray
    chord: FloatArray
    arc: FloatArray
    sagitta: float

    @classmethod
    def of(cls, paths: PathSet, i: int, r: int) -> Chords:
        pts, arc, sag = paths.flight(i, r).chords(CHORD_SAGITTA)
        return cls(pts, arc_lengths(pts), arc, sag)


@dataclass(frozen=True)
class _Segments:
    p0: FloatArray  # (k, 3)
    p1: FloatArray  # (k, 3)
    s0: FloatArray  # (k,) arc length at p0
    length: FloatArray  # (k,)
    lo: FloatArray  # (k, 3)
    hi: FloatArray  # (k, 3)


def segments_of(points: FloatArray) -> _Segments:
    p0, p1 = points[:-1], points[1:]
    length = np.linalg.norm(p1 - p0, axis=1)
    s0 = np.concatenate([[0.0], np.cumsum(length)[:-1]])
    return _Segments(p0, p1, s0, length, np.minimum(p0, p1), np.maximum(p0, p1))


def _near(si: _Segments, sj: _Segments, d: float):
    """Segment pairs ``(e, f)`` whose bounding boxes, grown by ``d``, overlap."""
    overlap = np.all(
        (si.hi[:, None, :] >= sj.lo[None, :, :] - d) & (si.lo[:, None, :] <= sj.hi[None, :, :] + d),
        axis=2,
    )
    return np.nonzero(overlap)


def _pair_boxes(si: _Segments, sj: _Segments, d: float, merge: bool):
    e, f = _near(si, sj, d)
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


def pair_cover(si: _Segments, sj: _Segments, d: float, cfg: ConflictsConfig, nominal: float):
    """The boxes of one pair of polylines at distance ``d``, as ``(a1, a2, b1, b2, dmin, loc,
    comp)`` in chord length: with ``cover: box`` the (merged) bounding boxes, each its own
    passing order (``comp = -1``); with ``staircase`` (see the module docstring) strips where the
    two segments head the same way (``u_e . u_f >= FOLLOW``: there the set lies along the
    diagonal of the coordination space and a follower gains by them) and one bounding box where
    they cross or meet head on (there a strip gains nothing); ``comp`` is the connected set each
    box belongs to, numbered from 0. ``nominal`` [m] sets the automatic strip width
    (``nominal / 4``). Also returns the segment pairs measured."""
    if cfg.cover == "box":
        boxes, checked = _pair_boxes(si, sj, d, cfg.merge)
        return [(*bx, -1) for bx in boxes], checked
    e, f = _near(si, sj, d)
    if e.size == 0:
        return [], 0
    checked = int(e.size)
    dist, _, _ = segment_segment_closest(si.p0[e], si.p1[e], sj.p0[f], sj.p1[f])
    close = dist < d
    if not close.any():
        return [], checked
    e, f = e[close], f[close]
    lo_i, hi_i, _ = segment_interval_within(si.p0[e], si.p1[e], sj.p0[f], sj.p1[f], d)
    ue = (si.p1[e] - si.p0[e]) / np.maximum(si.length[e], 1e-300)[:, None]
    uf = (sj.p1[f] - sj.p0[f]) / np.maximum(sj.length[f], 1e-300)[:, None]
    follow = np.einsum("ij,ij->i", ue, uf) >= FOLLOW
    width = cfg.strip or nominal / 4.0
    # pieces as parameters of segment e: one per crossing pair, strips for a following one
    owner, t0, t1 = [], [], []
    for k in range(len(e)):
        span = (hi_i[k] - lo_i[k]) * si.length[e[k]]
        parts = max(1, math.ceil(span / width - 1e-9)) if follow[k] else 1
        cuts = lo_i[k] + (hi_i[k] - lo_i[k]) * np.arange(parts + 1) / parts
        owner += [k] * parts
        t0 += list(cuts[:-1])
        t1 += list(cuts[1:])
    owner = np.array(owner)
    t0, t1 = np.array(t0), np.array(t1)
    ee, ff = e[owner], f[owner]
    d1 = si.p1[ee] - si.p0[ee]
    q0 = si.p0[ee] + t0[:, None] * d1
    q1 = si.p0[ee] + t1[:, None] * d1
    lo_j, hi_j, some = segment_interval_within(sj.p0[ff], sj.p1[ff], q0, q1, d)
    dmin, u, w = segment_segment_closest(q0, q1, sj.p0[ff], sj.p1[ff])
    strips, boxes = [], []
    for k in np.flatnonzero(some):
        a1 = si.s0[ee[k]] + t0[k] * si.length[ee[k]]
        a2 = si.s0[ee[k]] + t1[k] * si.length[ee[k]]
        b1 = sj.s0[ff[k]] + lo_j[k] * sj.length[ff[k]]
        b2 = sj.s0[ff[k]] + hi_j[k] * sj.length[ff[k]]
        cp = q0[k] + u[k] * (q1[k] - q0[k])
        cq = sj.p0[ff[k]] + w[k] * (sj.p1[ff[k]] - sj.p0[ff[k]])
        (strips if follow[owner[k]] else boxes).append([a1, a2, b1, b2, float(dmin[k]), 0.5 * (cp + cq)])
    return _staircase(_merge(boxes) + _merge(strips, STRIP_MERGE)), checked


def _staircase(pieces: list) -> list:
    """Pieces grouped into connected sets (boxes that overlap or touch):
    ``(a1, a2, b1, b2, dmin, loc, comp)``, sorted, ``comp`` numbered in order of first
    appearance."""
    n = len(pieces)
    if n == 0:
        return []
    parent = list(range(n))

    def root(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    arr = np.array([bx[:4] for bx in pieces], dtype=float).reshape(n, 4)
    tol = 1e-9
    for p in range(n):
        touch = (
            (arr[p, 0] <= arr[p + 1 :, 1] + tol)
            & (arr[p + 1 :, 0] <= arr[p, 1] + tol)
            & (arr[p, 2] <= arr[p + 1 :, 3] + tol)
            & (arr[p + 1 :, 2] <= arr[p, 3] + tol)
        )
        for q in np.flatnonzero(touch) + p + 1:
            a, b = root(p), root(int(q))
            if a != b:
                parent[max(a, b)] = min(a, b)
    order = sorted(range(n), key=lambda k: (arr[k, 0], arr[k, 2], arr[k, 1], arr[k, 3]))
    number: dict[int, int] = {}
    out = []
    for k in order:
        bx = pieces[k]
        comp = number.setdefault(root(k), len(number))
        out.append((float(bx[0]), float(bx[1]), float(bx[2]), float(bx[3]), bx[4], bx[5], comp))
    return out


def _merge(boxes: list, waste: float | None = None) -> list:
    """Merge boxes that overlap (closed intervals) into their bounding box until none overlap;
    with ``waste``, only where the bounding box exceeds the two boxes' areas by at most that
    fraction (strips that tile a box, not the steps of a staircase).

    The pairs are taken in order: the first pair ``p < q`` (by ``p``, then ``q``) that may merge
    goes into ``p`` (with the smaller ``dmin``'s point, ``p``'s on a tie), ``q`` goes, and the
    search starts again. Since only ``p`` changed, the rows before it can only meet it: the
    first of them that may merge with it goes next (into that row); else row ``p`` is searched
    again from ``p + 1``, and the rows after it as before. The same merges as restarting from
    the first pair each time, in one compiled pass per row and per merge (:mod:`.merge_kernel`)."""
    if len(boxes) < 2:
        return [list(bx) for bx in boxes]
    arr = np.array([bx[:4] for bx in boxes], dtype=float)
    dmin = np.array([bx[4] for bx in boxes], dtype=float)
    alive, src = merge_boxes(arr, dmin, -1.0 if waste is None else float(waste))
    return [[*(float(v) for v in arr[k]), boxes[src[k]][4], boxes[src[k]][5]] for k in alive]
