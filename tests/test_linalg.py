"""The BLAS-free linear algebra of the planning chain (solver.linalg): the same values as numpy's
BLAS calls to rounding, summed in a fixed order, and exact rational inverses."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from solver.linalg import exact_inverse, mat_mul, vec_dot, vec_norm


def test_products_match_numpy_and_sum_in_index_order():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(5, 7)), rng.normal(size=(7, 3))
    x = rng.normal(size=7)
    assert np.allclose(mat_mul(a, b), a @ b, rtol=1e-14, atol=1e-14)
    assert np.allclose(mat_mul(a, x), a @ x, rtol=1e-14, atol=1e-14)
    assert mat_mul(rng.normal(size=(4, 6, 7)), x).shape == (4, 6)  # rows of any shape
    assert vec_dot(x, x) == pytest.approx(float(x @ x), rel=1e-15)
    assert vec_norm(np.array([3.0, 4.0, 12.0])) == 13.0
    # a fixed order (a plain loop for fewer than eight terms): (1e16 + 1) - 1e16 loses the 1
    u, v = np.array([1e16, 1.0, -1e16]), np.ones(3)
    assert vec_dot(u, v) == (1e16 + 1.0) - 1e16


def test_the_exact_inverse_is_the_rational_inverse_rounded_once():
    a = np.array([[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]])
    det = Fraction(2 * (3 * 4 - 1) - 1 * (1 * 4 - 0))  # 18
    adj = [[11, -4, 1], [-4, 8, -2], [1, -2, 5]]  # the adjugate, by hand
    expected = np.array([[float(Fraction(c) / det) for c in row] for row in adj])
    assert np.array_equal(exact_inverse(a), expected)
    assert np.allclose(exact_inverse(a) @ a, np.eye(3), atol=1e-15)
    with pytest.raises(ValueError, match="integer entries"):
        exact_inverse(np.array([[0.5]]))
    with pytest.raises(ValueError, match="singular"):
        exact_inverse(np.array([[1.0, 2.0], [2.0, 4.0]]))
