"""Key points: where the schedule decides times (every box boundary and the joints of each
drone's flight path)."""

from __future__ import annotations

from dataclasses import dataclass

import numba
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


@numba.njit(cache=True)
def _snap_track(initial, values, lower, length, snap, tol):
    """One track's boundaries snapped, in the order given (``values`` (m,), ``lower`` (m,)
    bool), against the sorted keys ``initial`` (k,) and those added before them: a lower
    boundary moves to the largest key from ``value - snap`` to ``value + tol``, an upper one to
    the least from ``value - tol`` to ``value + snap``; a boundary then within ``tol`` of no key
    is a key of its own. Returns the snapped values (m,) and every key, sorted. (The keys are
    sorted, so the largest or least in a range is found by bisection, and the key nearest a
    value is one of the two either side of it.)"""
    have = np.empty(initial.shape[0] + values.shape[0])
    n = initial.shape[0]
    have[:n] = initial
    out = np.empty(values.shape[0])
    for q in range(values.shape[0]):
        value = min(max(values[q], 0.0), length)
        if lower[q]:
            j = np.searchsorted(have[:n], value + tol, side="right") - 1
            if j >= 0 and have[j] >= value - snap:
                value = have[j]
        else:
            j = np.searchsorted(have[:n], value - tol, side="left")
            if j < n and have[j] <= value + snap:
                value = have[j]
        at = np.searchsorted(have[:n], value, side="left")
        known = (at < n and abs(have[at] - value) <= tol) or (at > 0 and abs(have[at - 1] - value) <= tol)
        if not known:
            at = np.searchsorted(have[:n], value, side="right")
            have[at + 1 : n + 1] = have[at:n].copy()
            have[at] = value
            n += 1
        out[q] = value
    return out, have[:n].copy()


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
    flights = [paths.flight(i, r) for i, r in tracks]
    first = np.cumsum([0] + [len(paths.routes(i)) for i in range(n)])[:-1]  # each drone's first track
    m = len(conflicts)
    pairs = np.asarray(conflicts.pairs, dtype=np.int64).reshape(m, 2)
    routes = np.asarray(conflicts.routes, dtype=np.int64).reshape(m, 2)
    box_tracks = (first[pairs] + routes).astype(np.int64).reshape(m, 2)
    # every boundary (value, lower, box, slot) and its track, slot by slot: a1, a2, b1, b2
    ends = np.column_stack([np.asarray(conflicts.a, dtype=float), np.asarray(conflicts.b, dtype=float)])
    value = ends.T.reshape(-1)
    track = np.repeat(box_tracks, 2, axis=1).T.reshape(-1)
    slot = np.repeat(np.arange(4), m)
    box = np.tile(np.arange(m), 4)
    lower = slot % 2 == 0
    # by track, then in order of value, ties upper boundaries first, then by box and slot
    order = np.lexsort((slot, box, lower, value, track))
    cuts = np.searchsorted(track[order], np.arange(len(tracks) + 1))
    box_keys = np.zeros((m, 4), dtype=np.int64)
    s_all, p_all = [], []
    for k, f in enumerate(flights):
        mine = order[cuts[k]:cuts[k + 1]]
        initial = np.sort(np.array(list(f.starts) + list(f.stops), dtype=float))
        snapped, have = _snap_track(initial, value[mine], lower[mine], f.length, float(snap), KEY_TOL)
        vals = np.unique(np.clip(have, 0.0, f.length))
        vals = vals[np.r_[True, np.diff(vals) > KEY_TOL]]
        vals[-1] = f.length
        s_all.append(vals)
        p_all.append(f.position(vals))
        box_keys[box[mine], slot[mine]] = _nearest(vals, snapped)
    return Keys(tracks, tuple(s_all), tuple(p_all), box_tracks, box_keys)
