"""Stage conflicts: boxes against dense sampling of each pair's coordination space."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.scenario import parse_scenario
from solver.stages.conflicts import SAMPLE_DT, ConflictsConfig, find_conflicts
from tests.conftest import bundled
from tests.oracles import make_pathset as _pathset

ROOM = 2 * 1.0 * SAMPLE_DT**2 / 8 + 1e-4
"""The boxes' room for the verifier's samples at a_max = 1 (the drones of ``_scenario``)."""
BOX = ConflictsConfig(cover="box")


def _scenario(separation: float, n: int):
    return parse_scenario(
        {
            "name": "t",
            "world": {"bounds": {"min": [-100, -100, -100], "max": [100, 100, 100]}, "resolution": 10.0},
            "safety": {"obstacle_clearance": 0.0, "separation": separation},
            "drone_defaults": {"v_max": 1.0, "a_max": 1.0},
            "drones": [{"id": f"D{k}", "start": [k, 0, 0], "goal": [k, 1, 0]} for k in range(n)],
        }
    )


def _sample_flight(paths, i: int, step: float):
    """Arc lengths and points every ``step`` along drone i's flight path (lines and arcs)."""
    f = paths.flight(i)
    s = np.append(np.arange(0.0, f.length, step), f.length)
    return s, f.position(s)


def _assert_boxes_cover(conflicts, paths, d, step=0.25):
    """Every sampled (s, r) of the flight paths closer than d lies inside a box of its pair."""
    n = len(paths.waypoints)
    for i in range(n):
        si, pi = _sample_flight(paths, i, step)
        for j in range(i + 1, n):
            sj, pj = _sample_flight(paths, j, step)
            dist = np.linalg.norm(pi[:, None, :] - pj[None, :, :], axis=2)
            ii, jj = np.nonzero(dist < d)
            sel = (conflicts.pairs[:, 0] == i) & (conflicts.pairs[:, 1] == j)
            a, b = conflicts.a[sel], conflicts.b[sel]
            if len(ii) == 0:
                continue
            assert sel.any(), (i, j)
            inside = (
                (si[ii, None] >= a[None, :, 0] - 1e-9)
                & (si[ii, None] <= a[None, :, 1] + 1e-9)
                & (sj[jj, None] >= b[None, :, 0] - 1e-9)
                & (sj[jj, None] <= b[None, :, 1] + 1e-9)
            ).any(axis=1)
            assert inside.all(), (i, j, si[ii][~inside][:3], sj[jj][~inside][:3])


def test_perpendicular_crossing_gives_the_exact_box():
    # i along x through the origin, j along y through the origin: |P_i(s) - Q| <= d iff
    # |s - 50| <= d for the crossing at s = 50, so the box is [50 - d, 50 + d]^2.
    d = 10.0
    paths = _pathset([[-50, 0, 0], [50, 0, 0]], [[0, -50, 0], [0, 50, 0]])
    c = find_conflicts(_scenario(d, 2), paths, ConflictsConfig())
    assert len(c) == 1
    g = d + ROOM
    assert c.a[0] == pytest.approx([50 - g, 50 + g], abs=1e-9)
    assert c.b[0] == pytest.approx([50 - g, 50 + g], abs=1e-9)
    assert c.min_distance[0] == pytest.approx(0.0, abs=1e-12)
    assert c.location[0] == pytest.approx([0, 0, 0], abs=1e-9)
    assert c.reason == ("separation",)


def test_parallel_tracks_closer_than_separation_conflict_along_the_overlap():
    paths = _pathset([[0, 0, 0], [100, 0, 0]], [[30, 5, 0], [60, 5, 0]])
    c = find_conflicts(_scenario(10.0, 2), paths, BOX)
    # points of i within 10 of j's segment: x in [30 - sqrt(75), 60 + sqrt(75)]
    half = np.sqrt((10 + ROOM) ** 2 - 25)
    assert c.a[0] == pytest.approx([30 - half, 60 + half], abs=1e-9)
    assert c.b[0] == pytest.approx([0.0, 30.0], abs=1e-9)
    assert c.min_distance[0] == pytest.approx(5.0)


def test_far_apart_paths_and_zero_separation_give_no_boxes():
    paths = _pathset([[0, 0, 0], [100, 0, 0]], [[0, 50, 0], [100, 50, 0]])
    assert len(find_conflicts(_scenario(10.0, 2), paths, ConflictsConfig())) == 0
    crossing = _pathset([[-50, 0, 0], [50, 0, 0]], [[0, -50, 0], [0, 50, 0]])
    assert len(find_conflicts(_scenario(0.0, 2), crossing, ConflictsConfig())) == 0


def test_margin_grows_the_boxes():
    paths = _pathset([[-50, 0, 0], [50, 0, 0]], [[0, -50, 0], [0, 50, 0]])
    c = find_conflicts(_scenario(10.0, 2), paths, ConflictsConfig(extra_separation=5.0))
    assert c.a[0] == pytest.approx([35.0 - ROOM, 65.0 + ROOM], abs=1e-9)


def test_the_staircase_follows_a_band_that_one_box_would_fill():
    # two parallel tracks 5 m apart, the same way: the set is a band along the diagonal of the
    # coordination space; its strips cover it (dense sampling, below) in far less area than
    # its bounding box, and they share one passing order
    paths = _pathset([[0, 0, 0], [100, 0, 0]], [[0, 5, 0], [100, 5, 0]])
    sc = _scenario(10.0, 2)
    stairs = find_conflicts(sc, paths, ConflictsConfig(strip=2.0))
    one = find_conflicts(sc, paths, BOX)
    assert len(one) == 1 and len(stairs) > 40 and len(set(stairs.group.tolist())) == 1
    area = lambda c: float(np.sum((c.a[:, 1] - c.a[:, 0]) * (c.b[:, 1] - c.b[:, 0])))  # noqa: E731
    band = 100 * 2 * np.sqrt(100 - 25)  # |s - r| < sqrt(75), roughly, over 100 m
    assert area(stairs) < 1.3 * band < area(one)
    _assert_boxes_cover(stairs, paths, 10.0)


coord = st.floats(-40, 40, allow_nan=False, allow_infinity=False)
polyline = st.lists(st.tuples(coord, coord, st.floats(-5, 5)), min_size=2, max_size=5)


@settings(max_examples=40, deadline=None)
@given(polyline, polyline, polyline, st.floats(2.0, 15.0), st.booleans())
def test_boxes_cover_every_close_pair(p, q, r, d, merge):
    paths_in = [np.array(x) for x in (p, q, r)]
    # drop zero-length segments the path stage would never produce
    paths_in = [w[np.r_[True, np.linalg.norm(np.diff(w, axis=0), axis=1) > 1e-3]] for w in paths_in]
    if any(len(w) < 2 for w in paths_in):
        return
    paths = _pathset(*paths_in)
    c = find_conflicts(_scenario(d, 3), paths, ConflictsConfig(cover="box", merge=merge))
    _assert_boxes_cover(c, paths, d)
    _assert_boxes_cover(find_conflicts(_scenario(d, 3), paths, ConflictsConfig(strip=d / 3)), paths, d)
    if merge:
        # merged boxes of one pair never overlap
        for i, j in {(int(a), int(b)) for a, b in c.pairs}:
            sel = np.flatnonzero((c.pairs[:, 0] == i) & (c.pairs[:, 1] == j))
            for x in sel:
                for y in sel:
                    if x < y:
                        overlap = (
                            c.a[x, 0] <= c.a[y, 1]
                            and c.a[y, 0] <= c.a[x, 1]
                            and c.b[x, 0] <= c.b[y, 1]
                            and c.b[y, 0] <= c.b[x, 1]
                        )
                        assert not overlap


@pytest.mark.parametrize("name", ["sanity", "city", "swap", "plane"])
def test_bundled_datasets_conflicts_cover(name):
    scenario, paths, c = bundled(name)
    _assert_boxes_cover(c, paths, scenario.separation, step=1.0)
    if name == "swap":
        assert len({(int(i), int(j)) for i, j in c.pairs}) == 15  # every pair crosses


def _merge_by_restarting(boxes: list, waste: float | None = None) -> list:
    """The oracle: merge the first pair that may merge, then start again from the first pair."""
    boxes = [list(bx) for bx in boxes]
    changed = True
    while changed:
        changed = False
        for p in range(len(boxes)):
            for q in range(p + 1, len(boxes)):
                x, y = boxes[p], boxes[q]
                if x[0] <= y[1] and y[0] <= x[1] and x[2] <= y[3] and y[2] <= x[3]:
                    hull = (max(x[1], y[1]) - min(x[0], y[0])) * (max(x[3], y[3]) - min(x[2], y[2]))
                    area = (x[1] - x[0]) * (x[3] - x[2]) + (y[1] - y[0]) * (y[3] - y[2])
                    if waste is not None and hull > (1 + waste) * area:
                        continue
                    closer = x if x[4] <= y[4] else y
                    boxes[p] = [min(x[0], y[0]), max(x[1], y[1]), min(x[2], y[2]), max(x[3], y[3]), *closer[4:]]
                    del boxes[q]
                    changed = True
                    break
            if changed:
                break
    return boxes


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("waste", [None, 0.02, 0.5])
def test_boxes_merge_as_by_restarting_from_the_first_pair_after_each_merge(seed, waste):
    from solver.stages.conflicts.boxes import _merge

    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    lo = rng.uniform(0, 100, size=(n, 2)).round(int(rng.integers(0, 3)))  # rounded: shared edges
    size = rng.uniform(0.5, 25, size=(n, 2)).round(1)
    dmin = rng.integers(0, 4, size=n).astype(float)  # ties, which keep the earlier box's point
    boxes = [[lo[k, 0], lo[k, 0] + size[k, 0], lo[k, 1], lo[k, 1] + size[k, 1], dmin[k], k] for k in range(n)]
    want = _merge_by_restarting(boxes, waste)
    got = _merge(boxes, waste)
    assert [[float(v) for v in bx[:5]] + [bx[5]] for bx in got] == [[float(v) for v in bx[:5]] + [bx[5]] for bx in want]


def test_the_boxes_do_not_depend_on_the_workers():
    # a pool measures the route pairs; the boxes, their order and their groups are the same
    scenario, paths, _ = bundled("swap")
    here = find_conflicts(scenario, paths, ConflictsConfig(workers=1))
    pooled = find_conflicts(scenario, paths, ConflictsConfig(workers=2))
    assert len(here) > 20 and here.pairs_checked == pooled.pairs_checked
    for field in ("pairs", "routes", "a", "b", "min_distance", "location", "group"):
        np.testing.assert_array_equal(getattr(here, field), getattr(pooled, field))
    assert here.reason == pooled.reason


def _merged_by_restarting(boxes, waste=None):
    """The merges of ``boxes._merge`` done the slow way: the first pair ``p < q`` that may merge
    goes into ``p`` (its bounding box, the nearer box's distance and point), then from the start
    again, until no pair may merge."""
    rows = [list(b) for b in boxes]

    def may(a, b):
        if not (a[0] <= b[1] and b[0] <= a[1] and a[2] <= b[3] and b[2] <= a[3]):
            return False
        if waste is None:
            return True
        hull = (max(a[1], b[1]) - min(a[0], b[0])) * (max(a[3], b[3]) - min(a[2], b[2]))
        return not hull > (1 + waste) * ((a[1] - a[0]) * (a[3] - a[2]) + (b[1] - b[0]) * (b[3] - b[2]))

    while True:
        pair = next(((p, q) for p in range(len(rows)) for q in range(p + 1, len(rows)) if may(rows[p], rows[q])), None)
        if pair is None:
            return rows
        p, q = pair
        x, y = rows[p], rows.pop(q)
        near = x if x[4] <= y[4] else y
        rows[p] = [min(x[0], y[0]), max(x[1], y[1]), min(x[2], y[2]), max(x[3], y[3]), near[4], near[5]]


@pytest.mark.parametrize("waste", [None, 0.25])
def test_the_compiled_merge_makes_the_merges_of_restarting_from_the_first_pair(waste):
    from solver.stages.conflicts.boxes import _merge

    rng = np.random.default_rng(7)
    for trial in range(60):
        n = int(rng.integers(2, 40))
        lo = rng.uniform(0, 100, size=(n, 2))
        size = rng.uniform(0.5, 25, size=(n, 2))
        boxes = [
            [lo[k, 0], lo[k, 0] + size[k, 0], lo[k, 1], lo[k, 1] + size[k, 1], float(rng.uniform(0, 5)), (trial, k)]
            for k in range(n)
        ]
        assert _merge(boxes, waste) == _merged_by_restarting(boxes, waste)
