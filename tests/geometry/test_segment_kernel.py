"""The compiled golden-section search on a cylinder against the numpy one (itself tested against
dense sampling in tests/test_geometry.py): the same numbers, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from solver.geometry import Cylinder, convex_argmin_on_segments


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
