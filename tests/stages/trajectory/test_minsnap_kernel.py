"""The compiled endpoint-derivative minimum snap against the KKT system (plain NumPy)."""

from __future__ import annotations

import numpy as np
import pytest

from solver.stages import trajectory as T


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("r", [4, 3])
def test_endpoint_form_equals_the_kkt_solution(seed, r):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 15))
    pts = np.cumsum(rng.uniform(-20, 20, size=(n + 1, 3)), axis=0)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 9.0, size=n))])
    fixed = np.ones(n + 1, dtype=bool)
    if n > 2:
        fixed[rng.integers(1, n)] = False  # a free joint
    if n > 3 and seed % 2:
        k = int(rng.integers(1, n - 1))
        pts[k + 1] = pts[k]  # a hover
        fixed[k] = fixed[k + 1] = True
    c_kkt, j_kkt = T.polynomials.solve_layout(T.polynomials.layout(pts, times, r, 7, fixed))
    c_end, j_end = T.polynomials.closed_form_endpoints(pts, times, fixed, r)
    assert j_end == pytest.approx(j_kkt, rel=1e-8)
    assert np.abs(c_end - c_kkt).max() <= 1e-7 * max(1.0, np.abs(c_kkt).max())
