"""The compiled golden-section search on a cylinder against the numpy one (itself tested against
dense sampling in tests/test_geometry.py): the same numbers, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from solver.geometry import Box, Cylinder, Sphere, convex_argmin_on_segments, segment_clearance


@pytest.mark.parametrize("cyl", [Cylinder((0.0, 0.0), 5.0, 0.0, 10.0), Cylinder((1.5, -2.2), 3.3, -4.1, 7.7)])
def test_the_compiled_search_gives_the_numpy_search_s_numbers(cyl):
    rng = np.random.default_rng(5)
    p0 = rng.uniform(-15, 15, size=(5000, 3))
    p1 = rng.uniform(-15, 15, size=(5000, 3))
    p1[:50] = p0[:50]  # points
    p1[50:100, :2] = p0[50:100, :2]  # vertical segments
    want, at = convex_argmin_on_segments(cyl.signed_distance, p0, p1)
    got, where = cyl.segment_argmin(p0, p1)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(where, at)


def _per_obstacle(obstacles, p0, p1, reach, floor):
    """segment_clearance's definition, one obstacle at a time in index order (each obstacle's
    segment_distance is tested against dense sampling in test_shapes.py)."""
    out = np.full(len(p0), np.inf)
    nearest = np.full(len(p0), -1)
    lo, hi = np.minimum(p0, p1), np.maximum(p0, p1)
    for k, obs in enumerate(obstacles):
        blo, bhi = obs.aabb()
        near = np.all((hi >= blo - reach) & (lo <= bhi + reach), axis=1)
        if near.any():
            d = obs.segment_distance(p0[near], p1[near], floor)
            idx = np.flatnonzero(near)
            better = d < out[idx]
            out[idx[better]], nearest[idx[better]] = d[better], k
    return out, nearest


@pytest.mark.parametrize("reach, floor", [(np.inf, -np.inf), (3.0, 3.0), (1.0, -np.inf), (5.0, 0.0)])
def test_segment_clearance_gives_each_obstacle_s_numbers_and_the_lowest_index_of_a_tie(reach, floor):
    # twin cylinders and a box that touch the same segments alike: ties go to the lowest index,
    # whichever of the compiled or the numpy part measures them
    twin = Cylinder((0.0, 0.0), 1.0, 0.0, 5.0)
    obstacles = (
        Box((-1.0, -1.0, 0.0), (1.0, 1.0, 5.0)), twin, Cylinder((4.0, 1.0), 2.0), twin,
        Sphere((0.0, 0.0, 2.0), 1.0), Cylinder((-3.0, 2.0), 1.5, z_min=1.0), twin,
    )
    rng = np.random.default_rng(11)
    p0 = rng.normal(size=(3000, 3)) * 4
    p1 = p0 + rng.normal(size=(3000, 3)) * rng.choice([0.0, 1.0, 8.0], size=(3000, 1))
    p0[:300, 2] = p1[:300, 2] = 2.0
    got, who = segment_clearance(obstacles, p0, p1, reach=reach, floor=floor)
    want, whom = _per_obstacle(obstacles, p0, p1, reach, floor)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(who, whom)
    assert (who == 1).any() and not (who == 3).any() and not (who == 6).any()


def test_a_segment_with_an_end_not_finite_has_no_clearance_and_shapes_must_agree():
    obstacles = (Cylinder((0.0, 0.0), 1.0, 0.0, 2.0), Box((5.0, 5.0, 0.0), (6.0, 6.0, 2.0)))
    p0 = np.array([[3.0, 0.0, 1.0], [3.0, 0.0, np.nan], [3.0, 0.0, 1.0], [8.0, 8.0, 1.0]])
    p1 = np.array([[3.0, 1.0, np.nan], [3.0, 1.0, 1.0], [3.0, 1.0, 1.0], [8.0, 9.0, np.inf]])
    got, who = segment_clearance(obstacles, p0, p1)
    assert np.isnan(got[[0, 1, 3]]).all() and (who[[0, 1, 3]] == -1).all()
    assert got[2] == pytest.approx(2.0) and who[2] == 0
    with pytest.raises(ValueError, match="must both be"):
        segment_clearance(obstacles, p0, p1[:2])
