"""Key points against the rule their docstring states, applied by a plain scan of every key."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from solver.stages.schedule.keys import KEY_TOL, key_points
from tests.conftest import bundled


def _by_scan(paths, conflicts, snap):
    """Each track's keys and each boundary's snapped value, boundary by boundary in order of
    value (ties upper first, then box and slot), each test a scan of all the keys so far."""
    tracks = [(i, r) for i in range(len(paths.drone_ids)) for r in range(len(paths.routes(i)))]
    keys = {t: list(paths.flight(*t).starts) + list(paths.flight(*t).stops) for t in tracks}
    rows = {t: [] for t in tracks}
    for b in range(len(conflicts)):
        (i, j), (ri, rj) = conflicts.pairs[b], conflicts.routes[b]
        rows[(int(i), int(ri))] += [(float(conflicts.a[b, 0]), True, b, 0), (float(conflicts.a[b, 1]), False, b, 1)]
        rows[(int(j), int(rj))] += [(float(conflicts.b[b, 0]), True, b, 2), (float(conflicts.b[b, 1]), False, b, 3)]
    snapped = np.zeros((len(conflicts), 4))
    for t in tracks:
        length = paths.flight(*t).length
        for value, lower, b, slot in sorted(rows[t]):
            value = min(max(value, 0.0), length)
            if lower:
                below = [h for h in keys[t] if value - snap <= h <= value + KEY_TOL]
                value = max(below) if below else value
            else:
                above = [h for h in keys[t] if value - KEY_TOL <= h <= value + snap]
                value = min(above) if above else value
            if not any(abs(h - value) <= KEY_TOL for h in keys[t]):
                keys[t].append(value)
            snapped[b, slot] = value
    return tracks, keys, snapped


@pytest.mark.parametrize("name, snap", [("city", 0.0), ("city", 2.0), ("swap", 0.5)])
def test_key_points_follow_their_rule(name, snap):
    _, paths, conflicts = bundled(name)
    # boundaries a hair apart and on keys, so that the tolerance and the snap both act
    a, b = conflicts.a.copy(), conflicts.b.copy()
    same = np.arange(7, len(a), 7)
    a[same, 0] = a[same - 1, 0]
    b[::5, 1] += 0.3 * KEY_TOL
    conflicts = dataclasses.replace(conflicts, a=a, b=b)
    keys = key_points(paths, conflicts, snap)
    tracks, want, snapped = _by_scan(paths, conflicts, snap)
    assert list(keys.tracks) == tracks
    for k, t in enumerate(tracks):
        length = paths.flight(*t).length
        vals = np.unique(np.clip(want[t], 0.0, length))
        vals = vals[np.r_[True, np.diff(vals) > KEY_TOL]]
        vals[-1] = length
        np.testing.assert_array_equal(keys.s[k], vals)
        np.testing.assert_array_equal(keys.points[k], paths.flight(*t).position(vals))
    for slot, (col, side) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
        s = np.array([keys.s[keys.box_tracks[bx, col]][keys.box_keys[bx, slot]] for bx in range(len(conflicts))])
        # each boundary sits on the key nearest its snapped value, within the tolerance
        assert np.all(np.abs(s - snapped[:, slot]) <= KEY_TOL), side
