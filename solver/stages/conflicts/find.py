"""Conflict boxes of every pair of drones and routes: the stage's computation."""

from __future__ import annotations

import os

import numpy as np

from ...errors import InfeasibleError
from ...pool import forked_map
from ...scenario import Scenario
from ..paths import PathSet
from .boxes import Chords, pair_cover, segments_of
from .config import ConflictsConfig
from .model import ConflictSet, sampling_room
from .sight import sees, sight_boxes

POOL_PAIRS = 400
"""Route pairs to measure from which ``conflicts.workers`` 0 (auto) measures them on a pool of
one process per core (the 50-drone forest: 2,860, measured in 3.6 s here and 2.7 s on 2 cores;
the 20-drone one: 445, 0.8 s and 0.4-0.5 s)."""


def find_conflicts(scenario: Scenario, paths: PathSet, cfg: ConflictsConfig) -> ConflictSet:
    """Conflict boxes of every pair of drones and routes (see the module docstring).

    Pruning: a pair is skipped when its paths' bounding boxes, grown by ``d``, do not overlap;
    within a pair only segment pairs whose grown bounding boxes overlap are measured.

    Raises
    ------
    InfeasibleError
        When two coupled drones see each other at their start (every order is forbidden).
    """
    d = scenario.separation + cfg.extra_separation
    n = len(paths.drone_ids)
    chords = [[Chords.of(paths, i, r) for r in range(len(paths.routes(i)))] for i in range(n)]
    routes = [[c.points for c in cs] for cs in chords]
    segs = [[segments_of(w) for w in rs] for rs in routes]
    rows: list[tuple] = []  # (i, j, ri, rj, a1, a2, b1, b2, dmin, loc, reason, group)
    pairs_checked = seg_checked = groups = 0
    if d > 0:
        rows, pairs_checked, seg_checked, groups = _separation(scenario, chords, segs, d, cfg)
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
                if together and sees(wi[0], wj[0], obstacle, cfg):
                    ids = scenario.drone_ids
                    raise InfeasibleError(
                        f"couplings: drones {ids[i]} and {ids[j]} see each other at their starts "
                        f"(the segment between them passes outside obstacle {c.obstacle})",
                        status="infeasible",
                    )
                used = set()
                for a1, a2, b1, b2, dmin, loc, comp in in_arc_length(found, ci, cj):
                    rows.append((i, j, ri, rj, a1, a2, b1, b2, dmin, loc, "line_of_sight", groups + comp))
                    used.add(comp)
                groups += len(used)
    return _assemble(
        paths.drone_ids, rows, groups, pairs_checked, seg_checked, d, cfg.merge, cfg.cover, cfg.strip
    )


def _separation(scenario: Scenario, chords, segs, d: float, cfg: ConflictsConfig) -> tuple:
    """The separation boxes of every pair of routes whose bounding boxes, grown by ``d``, the
    chords' sagittas and the sampling room, meet: the rows, the pairs and segment pairs
    measured, and the groups numbered."""
    n = len(chords)
    path_lo = [[c.points.min(axis=0) for c in cs] for cs in chords]
    path_hi = [[c.points.max(axis=0) for c in cs] for cs in chords]
    measured = []  # (i, j, ri, rj, grown) of the route pairs whose grown boxes meet
    for i in range(n):
        for j in range(i + 1, n):
            for ri in range(len(chords[i])):
                for rj in range(len(chords[j])):
                    ci, cj = chords[i][ri], chords[j][rj]
                    grown = d + ci.sagitta + cj.sagitta + sampling_room(scenario, i, j)
                    lo_i, hi_i = path_lo[i][ri], path_hi[i][ri]
                    lo_j, hi_j = path_lo[j][rj], path_hi[j][rj]
                    if np.all(hi_j >= lo_i - grown) and np.all(lo_j <= hi_i + grown):
                        measured.append((i, j, ri, rj, grown))

    def cover(pair: tuple) -> tuple:
        i, j, ri, rj, grown = pair
        boxes, checked = pair_cover(segs[i][ri], segs[j][rj], grown, cfg, d)
        return in_arc_length(boxes, chords[i][ri], chords[j][rj]), checked

    workers = cfg.workers or ((os.cpu_count() or 1) if len(measured) >= POOL_PAIRS else 1)
    chunk = max(1, len(measured) // (8 * max(workers, 1)))
    covers = forked_map(cover, measured, workers, "conflicts.workers", chunk)
    rows: list[tuple] = []
    seg_checked = groups = 0
    for (i, j, ri, rj, _), (boxes, checked) in zip(measured, covers):
        seg_checked += checked
        used = set()
        for a1, a2, b1, b2, dmin, loc, comp in boxes:
            group = -1 if comp < 0 else groups + comp
            used.add(comp)
            rows.append((i, j, ri, rj, a1, a2, b1, b2, dmin, loc, "separation", group))
        groups += len(used - {-1})
    return rows, len(measured), seg_checked, groups


def in_arc_length(boxes: list, ci: Chords, cj: Chords) -> list:
    """Boxes ``(a1, a2, b1, b2, ...)`` in chord length along the two routes' chords, in arc
    length along their flight paths: linear between the chord points, where the two are known
    (``Chords.chord``, ``Chords.arc``)."""
    if not boxes:
        return boxes
    ends = np.array([bx[:4] for bx in boxes], dtype=float)
    a = np.interp(ends[:, :2], ci.chord, ci.arc).tolist()
    b = np.interp(ends[:, 2:], cj.chord, cj.arc).tolist()
    return [(*a[k], *b[k], *bx[4:]) for k, bx in enumerate(boxes)]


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
                ci, cj = Chords.of(paths, i, ri), Chords.of(paths, j, rj)
                grown = d + more + ci.sagitta + cj.sagitta + sampling_room(scenario, i, j)
                si, sj = segments_of(ci.points), segments_of(cj.points)
                boxes, count = pair_cover(si, sj, grown, cfg, d + more)
                checked += count
                used = set()
                for a1, a2, b1, b2, dmin, loc, comp in in_arc_length(boxes, ci, cj):
                    used.add(comp)
                    group = -1 if comp < 0 else groups + comp
                    rows.append((i, j, ri, rj, a1, a2, b1, b2, dmin, loc, "separation", group))
                groups += len(used - {-1})
    return _assemble(
        conflicts.drone_ids, rows, groups, conflicts.pairs_checked, conflicts.segment_pairs_checked + checked,
        conflicts.distance, conflicts.merged, conflicts.cover, conflicts.strip,
    )
