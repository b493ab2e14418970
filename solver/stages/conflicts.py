"""Stage ``conflicts``: where two drones' paths come closer than the separation.

For drones ``i`` and ``j`` with paths ``P_i(s)``, ``P_j(r)`` parametrised by arc length, the
*coordination space* of the pair is the rectangle ``[0, L_i] x [0, L_j]``: a point ``(s, r)``
is "i at s while j at r". The pair is in conflict at ``(s, r)`` when
``|P_i(s) - P_j(r)| < d`` with ``d = safety.separation + margin``.

For one segment ``e`` of ``i`` and one segment ``f`` of ``j`` the conflicting set is convex, and
its bounding box is ``[a1, a2] x [b1, b2]`` with ``[a1, a2] = {s in e : dist(P_i(s), f) <= d}``
and likewise for ``b``; both intervals are solved exactly
(:func:`solver.geometry.segment_interval_within`).

**Cover** (``conflicts.cover``). ``box``: boxes that overlap are merged into their bounding
box, so the pair's joint progress ``(s_i(t), s_j(t))`` stays out of all conflicts exactly when
it stays out of every box; one box, one passing order. But one box forbids *following*: two
drones flying the same way along a shared stretch form a long diagonal band, and its bounding
box makes the second wait until the first has left the whole stretch. ``staircase`` (the
default) covers the set more tightly where the two segments head the same way (within 60
degrees, where the set lies along the diagonal): ``[a1, a2]`` is cut into strips of at most
``conflicts.strip`` (auto: ``d / 4``) and each strip ``[s_k, s_k+1]`` gets the exact interval of
``f`` within ``d`` of the sub-segment ``P_i([s_k, s_k+1])``, so the strip boxes cover the set;
segments that cross or meet head on keep one box each, merged with the boxes they overlap (a
strip gains nothing there). Boxes of a pair that overlap or touch form one connected set, which
a monotone joint progress passes wholly on one side: they share one passing order (their
``group``), so a follower may trail the leader at about ``d`` plus a strip.

A box carries a ``reason``: ``"separation"`` or ``"line_of_sight"``.

**Line of sight.** A coupling ``line_of_sight_blocked`` of drones ``i``, ``j`` and obstacle ``O``
forbids the set ``V = {(s, r) : g(s, r) > -m}`` with ``g(s, r) = min_{x in [P_i(s), P_j(r)]}
sd_O(x)`` the least signed distance to ``O`` over the segment joining the drones (negative when
the segment passes through ``O``) and ``m = conflicts.sight_margin``. ``V`` is not convex, so it
is covered by boxes (a staircase). The rectangle is cut into cells of ``h_i x h_j`` (at most
``conflicts.sight_step``); moving either end of the segment by ``delta`` changes ``g`` by at
most ``delta`` (``sd_O`` is 1-Lipschitz), and within a cell each end moves at most half a cell,
so a cell is forbidden when ``g(centre) > -m - max(h_i, h_j) / 2``: the cover is conservative.
Forbidden cells are grouped into connected components (8-neighbours). Each component is cut into
strips of ``conflicts.sight_strip`` cells along ``r``; each maximal run of forbidden cells of a
strip becomes a box, and boxes of consecutive strips with the same run merge. A monotone path
through the coordination space passes a connected set wholly on one side, so all the boxes of
one component share one passing order (their ``group``): one binary per component.

**Routes.** With alternative routes per drone (:attr:`PathSet.alternatives`) every pair of
routes gets its own boxes; ``routes`` says which (the schedule picks one route per drone).

**Flight paths.** The boxes are measured on what the drones fly: each route's flight path
(:meth:`PathSet.flight`, lines and arcs), as the polyline of its chords
(:meth:`solver.flightpath.FlightPath.chords`, sagitta ``e`` at most ``CHORD_SAGITTA``). A point
of the path at arc length ``sigma`` lies within ``e`` of the chord point at the same fraction of
its chord, so the boxes of a pair are built at ``d + e_i + e_j`` on the chords (and the
line-of-sight cells forbidden ``e_i + e_j`` earlier), and their ends are mapped from chord length
to arc length along the path, linearly between the chords' ends: the boxes cover every point
where the paths themselves come closer than ``d``. They are built a little wider still, by
``(a_i + a_j) dt^2 / 8`` (:func:`_sampling`): the verifier joins samples ``dt`` apart by straight
lines, which stray that far from accelerating drones.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, InfeasibleError
from ..geometry import Obstacle, segment_interval_within, segment_segment_closest
from ..scenario import Scenario
from .paths import PathSet

FloatArray = NDArray[np.float64]
CHORD_SAGITTA = 0.01
"""Largest sagitta of the chords on which the boxes of an arc are measured [m]."""
SAMPLE_DT = 0.05
"""The verifier's sample spacing the boxes leave room for [s] (``trajectory.sample_dt``)."""


def _sampling(scenario: Scenario, i: int, j: int) -> float:
    """Room for the verifier's samples [m]: it joins them by straight lines at constant speed,
    which stray from an accelerating drone by up to ``a_max dt^2 / 8``; a pair whose plan
    touches the separation would be found closer than it is by up to the sum of theirs."""
    a = scenario.drones[i].a_max + scenario.drones[j].a_max
    return a * SAMPLE_DT**2 / 8.0 + 1e-4
STRIP_MERGE = 0.02
"""Overlapping strips of a staircase merge where their bounding box is at most this much larger
than their own areas (strips of neighbouring chords that tile one box)."""
FOLLOW = 0.5
"""Segments whose headings' cosine reaches this get a staircase (the drones head the same
way, within 60 degrees); the others one box."""


@dataclass(frozen=True)
class ConflictsConfig:
    """Settings of the ``conflicts`` stage."""

    margin: float = 0.0
    """Extra distance added to ``safety.separation`` when building boxes [m], >= 0 (a buffer for
    the later smoothing of the paths)."""
    cover: Literal["staircase", "box"] = "staircase"
    """How the forbidden set of a pair is covered (see the module docstring): strips that share
    one passing order, or one bounding box per connected set (an ablation, the earlier
    default)."""
    strip: float = 0.0
    """Largest strip of the staircase cover along the first drone's path [m]; 0: ``d / 4``."""
    merge: bool = True
    """With ``cover: box``, merge overlapping boxes of a pair into their bounding box (false keeps
    one box per segment pair, an ablation)."""
    sight_margin: float = 0.5
    """Line of sight counts as blocked only where the joining segment passes at least this deep
    inside the obstacle [m], >= 0: room for the turns and holds of the flown trajectory."""
    sight_step: float = 0.0
    """Largest cell edge of the line-of-sight grid in arc length [m]; 0: the shorter path's
    length / 1000 (at least 0.25 m)."""
    sight_strip: int = 2
    """Cells per staircase step along the second drone's path (>= 1): the cover exceeds the
    exact region by at most this many cells plus one."""

    def __post_init__(self) -> None:
        if not (self.margin >= 0 and math.isfinite(self.margin)):
            raise ConfigError(f"conflicts.margin must be >= 0, got {self.margin}")
        if not (self.sight_margin >= 0 and math.isfinite(self.sight_margin)):
            raise ConfigError(f"conflicts.sight_margin must be >= 0, got {self.sight_margin}")
        if not (self.sight_step >= 0 and math.isfinite(self.sight_step)):
            raise ConfigError(f"conflicts.sight_step must be >= 0 (0: auto), got {self.sight_step}")
        if not (self.strip >= 0 and math.isfinite(self.strip)):
            raise ConfigError(f"conflicts.strip must be >= 0 m (0: auto), got {self.strip}")
        if not 1 <= self.sight_strip <= 100:
            raise ConfigError(f"conflicts.sight_strip must be in 1..100, got {self.sight_strip}")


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
    """(n_boxes,) why the box is forbidden: ``"separation"`` or ``"line_of_sight"``."""
    pairs_checked: int
    """Drone pairs whose path bounding boxes overlapped (the rest were pruned)."""
    segment_pairs_checked: int
    """Segment pairs whose distance was computed exactly."""
    routes: NDArray[np.int64] | None = None
    """(n_boxes, 2) route of drone i and of drone j the box belongs to (None: all route 0)."""
    group: NDArray[np.int64] | None = None
    """(n_boxes,) boxes with one group share one passing order (None: each box its own)."""
    distance: float | None = None
    """``d``: the separation plus ``conflicts.margin`` the separation boxes were built at [m]
    (None: the scenario's separation)."""
    merged: bool = True
    """Whether overlapping boxes of a pair were merged (``conflicts.merge``)."""
    cover: str = "box"
    """How the separation boxes cover each pair's forbidden set (``conflicts.cover``)."""
    strip: float = 0.0
    """The staircase's largest strip as set (0: ``d / 4``) [m]."""

    def __post_init__(self) -> None:
        n = len(self.reason)
        if self.routes is None:
            object.__setattr__(self, "routes", np.zeros((n, 2), dtype=np.int64))
        if self.group is None:
            object.__setattr__(self, "group", np.arange(n, dtype=np.int64))
        shapes = {
            "routes": (n, 2),
            "group": (n,),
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

    def on_routes(self, routes) -> NDArray[np.bool_]:
        """(n_boxes,) true for the boxes of the given routes (one index per drone)."""
        r = np.asarray(routes, dtype=np.int64)
        if len(self) == 0:
            return np.zeros(0, dtype=bool)
        return (self.routes[:, 0] == r[self.pairs[:, 0]]) & (self.routes[:, 1] == r[self.pairs[:, 1]])

    def select(self, keep: NDArray[np.bool_]) -> ConflictSet:
        """The boxes where ``keep`` is true (the counts stay those of the whole search)."""
        return dataclasses.replace(
            self,
            pairs=self.pairs[keep],
            a=self.a[keep],
            b=self.b[keep],
            min_distance=self.min_distance[keep],
            location=self.location[keep],
            reason=tuple(r for r, k in zip(self.reason, keep) if k),
            routes=self.routes[keep],
            group=self.group[keep],
        )


def find_conflicts(scenario: Scenario, paths: PathSet, cfg: ConflictsConfig) -> ConflictSet:
    """Conflict boxes of every pair of drones and routes (see the module docstring).

    Pruning: a pair is skipped when its paths' bounding boxes, grown by ``d``, do not overlap;
    within a pair only segment pairs whose grown bounding boxes overlap are measured.

    Raises
    ------
    InfeasibleError
        When two coupled drones see each other at their start (every order is forbidden).
    """
    d = scenario.separation + cfg.margin
    n = len(paths.drone_ids)
    chords = [[_Chords.of(paths, i, r) for r in range(len(paths.routes(i)))] for i in range(n)]
    routes = [[c.points for c in cs] for cs in chords]
    segs = [[_segments(w) for w in rs] for rs in routes]
    path_lo = [[w.min(axis=0) for w in rs] for rs in routes]
    path_hi = [[w.max(axis=0) for w in rs] for rs in routes]
    rows: list[tuple] = []  # (i, j, ri, rj, a1, a2, b1, b2, dmin, loc, reason, group)
    pairs_checked = 0
    seg_checked = 0
    groups = 0
    if d > 0:
        for i in range(n):
            for j in range(i + 1, n):
                for ri in range(len(routes[i])):
                    for rj in range(len(routes[j])):
                        ci, cj = chords[i][ri], chords[j][rj]
                        grown = d + ci.sagitta + cj.sagitta + _sampling(scenario, i, j)
                        lo_i, hi_i = path_lo[i][ri], path_hi[i][ri]
                        lo_j, hi_j = path_lo[j][rj], path_hi[j][rj]
                        if not (np.all(hi_j >= lo_i - grown) and np.all(lo_j <= hi_i + grown)):
                            continue
                        pairs_checked += 1
                        boxes, checked = _pair_cover(segs[i][ri], segs[j][rj], grown, cfg, d)
                        seg_checked += checked
                        used = set()
                        for a1, a2, b1, b2, dmin, loc, comp in boxes:
                            a1, a2, b1, b2 = ci.sigma(a1), ci.sigma(a2), cj.sigma(b1), cj.sigma(b2)
                            group = -1 if comp < 0 else groups + comp
                            used.add(comp)
                            rows.append((i, j, ri, rj, a1, a2, b1, b2, dmin, loc, "separation", group))
                        groups += len(used - {-1})
    for c in scenario.couplings:
        i, j = c.drones
        obstacle = scenario.obstacles[c.obstacle]
        for ri, wi in enumerate(routes[i]):
            for rj, wj in enumerate(routes[j]):
                pairs_checked += 1
                ci, cj = chords[i][ri], chords[j][rj]
                found, cells = sight_boxes(wi, wj, obstacle, cfg, ci.sagitta + cj.sagitta)
                seg_checked += cells
                di, dj = scenario.drones[i], scenario.drones[j]
                together = di.latest_departure == di.earliest_departure == dj.earliest_departure == (
                    dj.latest_departure
                )  # both must take off at one instant: nothing can order them
                if together and _sees(wi[0], wj[0], obstacle, cfg):
                    ids = scenario.drone_ids
                    raise InfeasibleError(
                        f"couplings: drones {ids[i]} and {ids[j]} see each other at their starts "
                        f"(the segment between them passes outside obstacle {c.obstacle})",
                        status="infeasible",
                    )
                used = set()
                for a1, a2, b1, b2, dmin, loc, comp in found:
                    a1, a2, b1, b2 = ci.sigma(a1), ci.sigma(a2), cj.sigma(b1), cj.sigma(b2)
                    rows.append((i, j, ri, rj, a1, a2, b1, b2, dmin, loc, "line_of_sight", groups + comp))
                    used.add(comp)
                groups += len(used)
    return _assemble(
        paths.drone_ids, rows, groups, pairs_checked, seg_checked, d, cfg.merge, cfg.cover, cfg.strip
    )


def _assemble(
    drone_ids: tuple[str, ...],
    rows: list[tuple],
    groups: int,
    pairs_checked: int,
    seg_checked: int,
    distance: float | None,
    merged: bool,
    cover: str = "box",
    strip: float = 0.0,
) -> ConflictSet:
    """The :class:`ConflictSet` of box rows ``(i, j, ri, rj, a1, a2, b1, b2, dmin, loc, reason,
    group)``, a group of -1 meaning a box of its own; ``groups`` shared groups are numbered
    below it. Rows are sorted and groups renumbered in order of first appearance, so that equal
    inputs give equal files."""
    rows = sorted(rows, key=lambda r: (r[0], r[1], r[2], r[3], r[10] != "separation", r[4], r[6]))
    m = len(rows)
    group = np.array([r[11] for r in rows], dtype=np.int64).reshape(m)
    own = group < 0
    group[own] = groups + np.arange(int(own.sum()))
    _, first, inverse = np.unique(group, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    group = order[inverse].astype(np.int64).reshape(m)
    return ConflictSet(
        drone_ids=drone_ids,
        pairs=np.array([(r[0], r[1]) for r in rows], dtype=np.int64).reshape(m, 2),
        a=np.array([(r[4], r[5]) for r in rows], dtype=float).reshape(m, 2),
        b=np.array([(r[6], r[7]) for r in rows], dtype=float).reshape(m, 2),
        min_distance=np.array([r[8] for r in rows], dtype=float).reshape(m),
        location=np.array([r[9] for r in rows], dtype=float).reshape(m, 3),
        reason=tuple(r[10] for r in rows),
        pairs_checked=pairs_checked,
        segment_pairs_checked=seg_checked,
        routes=np.array([(r[2], r[3]) for r in rows], dtype=np.int64).reshape(m, 2),
        group=group,
        distance=distance,
        merged=merged,
        cover=cover,
        strip=strip,
    )


def widen_pairs(
    scenario: Scenario, paths: PathSet, conflicts: ConflictSet, extra: dict[tuple[int, int], float]
) -> ConflictSet:
    """``conflicts`` with the separation boxes of each drone pair ``(i, j)`` in ``extra`` rebuilt
    at the distance ``d + extra[(i, j)]`` (all their route pairs); every other box is kept.

    The trajectory stage's repair: a smooth curve leaves its polyline (by up to the corridor's
    tube), so two drones whose polylines keep ``d`` can still come closer; widening that pair's
    boxes, or giving it boxes where it had none, makes the schedule keep them further apart.
    """
    d = scenario.separation if conflicts.distance is None else conflicts.distance
    keep = [
        k for k in range(len(conflicts))
        if conflicts.reason[k] != "separation"
        or (int(conflicts.pairs[k, 0]), int(conflicts.pairs[k, 1])) not in extra
    ]
    rows = [  # the boxes kept keep their groups (a staircase, a line-of-sight region)
        (
            int(conflicts.pairs[k, 0]), int(conflicts.pairs[k, 1]),
            int(conflicts.routes[k, 0]), int(conflicts.routes[k, 1]),
            float(conflicts.a[k, 0]), float(conflicts.a[k, 1]),
            float(conflicts.b[k, 0]), float(conflicts.b[k, 1]),
            float(conflicts.min_distance[k]), conflicts.location[k],
            conflicts.reason[k], int(conflicts.group[k]),
        )
        for k in keep
    ]
    groups = int(conflicts.group.max()) + 1 if len(conflicts) else 0
    checked = 0
    cfg = ConflictsConfig(cover=conflicts.cover, strip=conflicts.strip, merge=conflicts.merged)
    for (i, j), more in sorted(extra.items()):
        for ri in range(len(paths.routes(i))):
            for rj in range(len(paths.routes(j))):
                ci, cj = _Chords.of(paths, i, ri), _Chords.of(paths, j, rj)
                grown = d + more + ci.sagitta + cj.sagitta + _sampling(scenario, i, j)
                si, sj = _segments(ci.points), _segments(cj.points)
                boxes, count = _pair_cover(si, sj, grown, cfg, d + more)
                checked += count
                used = set()
                for a1, a2, b1, b2, dmin, loc, comp in boxes:
                    a1, a2, b1, b2 = ci.sigma(a1), ci.sigma(a2), cj.sigma(b1), cj.sigma(b2)
                    used.add(comp)
                    group = -1 if comp < 0 else groups + comp
                    rows.append((i, j, ri, rj, a1, a2, b1, b2, dmin, loc, "separation", group))
                groups += len(used - {-1})
    return _assemble(
        conflicts.drone_ids, rows, groups, conflicts.pairs_checked, conflicts.segment_pairs_checked + checked,
        conflicts.distance, conflicts.merged, conflicts.cover, conflicts.strip,
    )


def _sees(p: FloatArray, q: FloatArray, obstacle: Obstacle, cfg: ConflictsConfig) -> bool:
    return bool(obstacle.segment_distance(p[None, :], q[None, :])[0] > -cfg.sight_margin)


def _arcs(points: FloatArray) -> FloatArray:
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

    arc_i, arc_j = _arcs(wi), _arcs(wj)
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


@dataclass(frozen=True)
class _Chords:
    """A route's flight path as chords: their points, chord length and arc length at each."""

    points: FloatArray
    chord: FloatArray
    arc: FloatArray
    sagitta: float

    @classmethod
    def of(cls, paths: PathSet, i: int, r: int) -> _Chords:
        pts, arc, sag = paths.flight(i, r).chords(CHORD_SAGITTA)
        return cls(pts, _arcs(pts), arc, sag)

    def sigma(self, c: float) -> float:
        """Arc length along the path at chord length ``c``."""
        return float(np.interp(c, self.chord, self.arc))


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


def _pair_cover(si: _Segments, sj: _Segments, d: float, cfg: ConflictsConfig, nominal: float):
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
    fraction (strips that tile a box, not the steps of a staircase)."""
    boxes = [list(bx) for bx in boxes]

    def area(b) -> float:
        return (b[1] - b[0]) * (b[3] - b[2])

    changed = True
    while changed:
        changed = False
        for p in range(len(boxes)):
            for q in range(p + 1, len(boxes)):
                x, y = boxes[p], boxes[q]
                if x[0] <= y[1] and y[0] <= x[1] and x[2] <= y[3] and y[2] <= x[3]:
                    if waste is not None:
                        hull = (max(x[1], y[1]) - min(x[0], y[0])) * (max(x[3], y[3]) - min(x[2], y[2]))
                        if hull > (1 + waste) * (area(x) + area(y)):
                            continue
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
