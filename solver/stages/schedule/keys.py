"""Key points: where the schedule decides times (every box boundary and the joints of each
drone's flight path)."""

from __future__ import annotations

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
        have = np.array(keys[k])
        added: list[float] = []
        for value, lower, b, slot in sorted(bounds[k]):
            value = min(max(value, 0.0), length)
            if added:
                have = np.concatenate([have, added])
                added = []
            if lower:
                below = have[(have <= value + KEY_TOL) & (have >= value - snap)]
                value = float(below.max()) if below.size else value
            else:
                above = have[(have >= value - KEY_TOL) & (have <= value + snap)]
                value = float(above.min()) if above.size else value
            if not np.any(np.abs(have - value) <= KEY_TOL):
                keys[k].append(value)
                added.append(value)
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
    for b in range(len(conflicts)):
        owners = (box_tracks[b, 0],) * 2 + (box_tracks[b, 1],) * 2
        box_keys[b] = [int(np.argmin(np.abs(s_all[owners[q]] - snapped[b, q]))) for q in range(4)]
    return Keys(tracks, tuple(s_all), tuple(p_all), box_tracks, box_keys)
