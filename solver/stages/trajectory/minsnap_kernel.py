"""Compiled closed-form minimum snap in endpoint derivatives (numba).

The plain NumPy reference is the KKT solution in :mod:`solver.stages.trajectory`; the tests
check one against the other.

Unknowns per knot: position, velocity, acceleration and jerk, shared by the two pieces that meet
there (which is C^3 continuity). Piece ``k`` of duration ``T_k`` costs
``T_k^(1-2r) (S_k d_k)^T R (S_k d_k)``, with ``d_k`` the 8 values of its two knots,
``S_k = diag(1, T, T^2, T^3, 1, T, T^2, T^3)`` (real-time to scaled-time derivatives) and
``R = M^T G_r M`` for the map ``M`` from scaled endpoint derivatives to the degree-7
coefficients. Known values: positions at fixed knots, zero derivatives at both ends and on hover
pieces. The free values solve ``H_ff u_f = -H_fp u_p`` (diagonally equilibrated), then
``c_k = M S_k d_k`` (Richter, Bry and Roy's unconstrained formulation).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def endpoint_closed_form(points, times, fixed, m_map, r_tau, r):
    """Coefficients (n, 8, 3) in scaled time of the minimum-``r`` spline (its cost is summed from
    them: ``u^T H u`` would add terms of T^-7 p^2, 1e20 for a 0.02 s piece at 1 km, whose
    rounding outweighs the cost itself)."""
    n = points.shape[0] - 1
    hess, scale = _hessian(times, r_tau, r, n)
    value, known = _known_values(points, fixed, n)
    _solve_free(hess, value, known)
    return _coefficients(scale, m_map, value, n)


@numba.njit(cache=True)
def _hessian(times, r_tau, r, n):
    """``H`` (4(n+1), 4(n+1)): piece ``k`` adds ``T_k^(1-2r) S_k R S_k`` on the rows and columns
    of its two knots; also ``S`` (n, 8), the diagonals ``T_k^(a mod 4)`` of the ``S_k``."""
    size = 4 * (n + 1)
    hess = np.zeros((size, size))
    scale = np.empty((n, 8))
    for k in range(n):
        dur = times[k + 1] - times[k]
        w = dur ** (1 - 2 * r)
        for a in range(8):
            scale[k, a] = dur ** (a % 4)
        for a in range(8):
            for b in range(8):
                hess[4 * k + a, 4 * k + b] += w * scale[k, a] * r_tau[a, b] * scale[k, b]
    return hess, scale


@numba.njit(cache=True)
def _known_values(points, fixed, n):
    """Values (4(n+1), 3) with the known ones set, and which are known: the positions of fixed
    knots, the derivatives (zero) at both ends and at both knots of a hover (a piece between two
    fixed knots at the same place)."""
    size = 4 * (n + 1)
    value = np.zeros((size, 3))
    known = np.zeros(size, dtype=np.bool_)
    for k in range(n + 1):
        if fixed[k]:
            known[4 * k] = True
            for c in range(3):
                value[4 * k, c] = points[k, c]
    for q in range(1, 4):
        known[q] = True
        known[4 * n + q] = True
    for k in range(n):
        if fixed[k] and fixed[k + 1]:
            gap = 0.0
            for c in range(3):
                gap += (points[k + 1, c] - points[k, c]) ** 2
            if gap < 1e-18:
                for q in range(1, 4):
                    known[4 * k + q] = True
                    known[4 * k + 4 + q] = True
    return value, known


@numba.njit(cache=True)
def _solve_free(hess, value, known):
    """The free values into ``value``: ``H_ff u_f = -H_fp u_p``, equilibrated as
    ``(D^-1 H_ff D^-1) (D u_f) = -D^-1 H_fp u_p`` with ``D = diag(sqrt |H_ff,aa|)`` (1 where 0)."""
    free = np.flatnonzero(~known)
    fixed_idx = np.flatnonzero(known)
    nf = free.shape[0]
    if nf > 0:
        h_ff = np.empty((nf, nf))
        rhs = np.zeros((nf, 3))
        for a in range(nf):
            for b in range(nf):
                h_ff[a, b] = hess[free[a], free[b]]
            for b in range(fixed_idx.shape[0]):
                h = hess[free[a], fixed_idx[b]]
                if h != 0.0:
                    for c in range(3):
                        rhs[a, c] -= h * value[fixed_idx[b], c]
        dia = np.empty(nf)
        for a in range(nf):
            dia[a] = np.sqrt(abs(h_ff[a, a])) if h_ff[a, a] != 0.0 else 1.0
        for a in range(nf):
            for c in range(3):
                rhs[a, c] /= dia[a]
            for b in range(nf):
                h_ff[a, b] /= dia[a] * dia[b]
        sol = np.linalg.solve(h_ff, rhs)
        for a in range(nf):
            for c in range(3):
                value[free[a], c] = sol[a, c] / dia[a]


@numba.njit(cache=True)
def _coefficients(scale, m_map, value, n):
    """``c_k = M S_k d_k`` (n, 8, 3), ``d_k`` the values of piece ``k``'s two knots."""
    coeffs = np.zeros((n, 8, 3))
    for k in range(n):
        for i in range(8):
            for j in range(8):
                m = m_map[i, j] * scale[k, j]
                if m != 0.0:
                    for c in range(3):
                        coeffs[k, i, c] += m * value[4 * k + j, c]
    return coeffs
