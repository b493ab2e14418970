"""Key points: where the schedule decides times (every box boundary and the joints of each
drone's flight path)."""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..conflicts import ConflictSet
from ..paths import PathSet

FloatArray = NDArray[np.float64]
KEY_TOL = 1e-9


@dataclass(frozen=True)
class Keys:
    tracks: tuple[tuple[int, int], ...]
    """(drone, route) of every track: one per route of every drone."""
    s: tuple[FloatArray, ...]
    """Per track, key arc lengths [m]."""
    points: tuple[FloatArray, ...]
    """Per track, key positions (n, 3) [m]."""
    box_tracks: NDArray[np.int64]
    """(n_boxes, 2) track of drone i and of drone j of each box."""
    box_keys: NDArray[np.int64]
    """(n_boxes, 4) key indices of a1, a2 (on track i) and b1, b2 (on track j)."""

    def of(self, drone: int) -> list[int]:
        """Tracks of a drone, route 0 first."""
        return [k for k, (i, _) in enumerate(self.tracks) if i == drone]

    def track(self, drone: int, route: int) -> int:
        return self.tracks.index((drone, route))

    def entries(self, k: int) -> FloatArray:
        """Arc lengths of the lower boundaries of track ``k``'s boxes (where it may give way)."""
        rows = []
        for slot, col in ((0, 0), (1, 2)):
            mine = self.box_tracks[:, slot] == k
            rows.append(self.s[k][self.box_keys[mine, col]])
        return np.concatenate(rows) if rows else np.zeros(0)


def _nearest(keys: FloatArray, values: FloatArray) -> NDArray[np.int64]:
    """For each of ``values`` the index of the nearest of the sorted, distinct ``keys``, the
    lower on a tie (``argmin |keys - value|``, by bisection)."""
    if len(keys) < 2:
        return np.zeros(len(values), dtype=np.int64)
    right = np.clip(np.searchsorted(keys, values), 1, len(keys) - 1)
    left = right - 1
    take_right = np.abs(keys[right] - values) < np.abs(keys[left] - values)
    return np.where(take_right, right, left).astype(np.int64)


def _around(have: list[float], lo: float, hi: float) -> list[float]:
    """The sorted keys ``have`` from ``lo`` to ``hi`` and a little more (twice ``KEY_TOL`` and
    one part in 1e12 on either side), a superset of those the tests of :func:`key_points` pick,
    which then apply their own bounds as written."""
    pad = 2.0 * KEY_TOL + 1e-12 * max(abs(lo), abs(hi), 1.0)
    return have[bisect.bisect_left(have, lo - pad):bisect.bisect_right(have, hi + pad)]


def key_points(paths: PathSet, conflicts: ConflictSet, snap: float = 0.0) -> Keys:
    """Key points of every track (a drone on one of its routes), and the key index of each box
    boundary.

    A box's lower boundary (``a1``, ``b1``) within ``snap`` metres above an existing key point
    moves down onto it, an upper boundary (``a2``, ``b2``) within ``snap`` below one moves up onto
    it: the box only grows, so the schedule stays conservative, and no piece of the later
    trajectory is a sliver of a few millimetres. Boundaries are taken in order of arc length,
    ties upper ones first, then by box and slot; one within ``KEY_TOL`` of a key is that key, so
    the last bits of the boundaries' arithmetic do not make keys of their own.
    """
    n = len(paths.drone_ids)
    tracks = tuple((i, r) for i in range(n) for r in range(len(paths.routes(i))))
    index = {t: k for k, t in enumerate(tracks)}
    flights = [paths.flight(i, r) for i, r in tracks]
    keys: list[list[float]] = [list(f.starts) + list(f.stops) for f in flights]
    # boundaries per track: (value, is_lower, box, slot)
    bounds: list[list[tuple[float, bool, int, int]]] = [[] for _ in tracks]
    box_tracks = np.zeros((len(conflicts), 2), dtype=np.int64)
    boxes = zip(conflicts.pairs, conflicts.routes, conflicts.a, conflicts.b)
    for b, ((i, j), (ri, rj), a, bb) in enumerate(boxes):
        ti, tj = index[(int(i), int(ri))], index[(int(j), int(rj))]
        box_tracks[b] = ti, tj
        bounds[ti] += [(float(a[0]), True, b, 0), (float(a[1]), False, b, 1)]
        bounds[tj] += [(float(bb[0]), True, b, 2), (float(bb[1]), False, b, 3)]
    snapped = np.zeros((len(conflicts), 4))
    for k in range(len(tracks)):
        length = flights[k].length
        have = sorted(keys[k])  # the keys so far, in order: each test below looks at a few
        for value, lower, b, slot in sorted(bounds[k]):
            value = min(max(value, 0.0), length)
            if lower:
                near = _around(have, value - snap, value)
                below = [h for h in near if value - snap <= h <= value + KEY_TOL]
                value = float(max(below)) if below else value
            else:
                near = _around(have, value, value + snap)
                above = [h for h in near if value - KEY_TOL <= h <= value + snap]
                value = float(min(above)) if above else value
            if not any(abs(h - value) <= KEY_TOL for h in _around(have, value, value)):
                keys[k].append(value)
                bisect.insort(have, value)
            snapped[b, slot] = value
    s_all, p_all = [], []
    for k in range(len(tracks)):
        length = flights[k].length
        vals = np.unique(np.clip(np.array(keys[k]), 0.0, length))
        vals = vals[np.r_[True, np.diff(vals) > KEY_TOL]]
        vals[-1] = length
        s_all.append(vals)
        p_all.append(flights[k].position(vals))
    box_keys = np.zeros((len(conflicts), 4), dtype=np.int64)
    owner = np.repeat(box_tracks, 2, axis=1)  # (boxes, 4): the track of each boundary
    for k in np.unique(owner):
        mine = owner == k
        box_keys[mine] = _nearest(s_all[k], snapped[mine])
    return Keys(tracks, tuple(s_all), tuple(p_all), box_tracks, box_keys)
