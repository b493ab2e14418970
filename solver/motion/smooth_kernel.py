"""Compiled inner step of the smooth flight (:mod:`solver.motion.smooth`): a piecewise polynomial's
position, velocity and acceleration averaged with a trapezoid weight around each of many
times. The formula is documented in :mod:`solver.motion.smooth`; the tests check this kernel against
dense quadrature of the same integrals.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Gauss-Legendre nodes and weights on [0, 1], five points: exact for degree 9 (a piece of
# degree 7 times the weight's linear part is degree 8)
_X = np.array([0.04691007703066802, 0.23076534494715845, 0.5, 0.7692346550528415, 0.9530899229693319])
_W = np.array([0.11846344252809454, 0.23931433524968324, 0.28444444444444444, 0.23931433524968324,
               0.11846344252809454])


@njit(cache=True)
def _piece_of(breaks, u):
    """Index of the piece holding ``u``: -1 before the first break, ``m`` after the last."""
    m = len(breaks) - 1
    if u < breaks[0]:
        return -1
    if u >= breaks[m]:
        return m
    lo, hi = 0, m
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if breaks[mid] <= u:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True)
def _derivs(breaks, coeffs, start, goal, k, u, out):
    """Position, velocity and acceleration (3, 3) at ``u`` on piece ``k`` (at rest at ``start``
    before the first piece and at ``goal`` after the last)."""
    m = len(breaks) - 1
    for r in range(3):
        for c in range(3):
            out[r, c] = 0.0
    if k < 0:
        for c in range(3):
            out[0, c] = start[c]
        return
    if k >= m:
        for c in range(3):
            out[0, c] = goal[c]
        return
    T = breaks[k + 1] - breaks[k]
    tau = (u - breaks[k]) / T
    n = coeffs.shape[1]
    for c in range(3):
        p = 0.0
        v = 0.0
        a = 0.0
        for j in range(n - 1, -1, -1):  # Horner for the value and its first two derivatives
            a = a * tau + 2.0 * v
            v = v * tau + p
            p = p * tau + coeffs[k, j, c]
        out[0, c] = p
        out[1, c] = v / T
        out[2, c] = a / (T * T)


@njit(cache=True)
def _weight(s, corners, height):
    """The trapezoid weight at offset ``s``: 0 outside ``[c0, c3]``, rising to ``height`` on
    ``[c0, c1]``, flat to ``c2``, falling to 0 at ``c3``."""
    if s <= corners[0] or s >= corners[3]:
        return 0.0
    if s < corners[1]:
        return height * (s - corners[0]) / (corners[1] - corners[0])
    if s <= corners[2]:
        return height
    return height * (corners[3] - s) / (corners[3] - corners[2])


@njit(cache=True)
def averaged(breaks, coeffs, start, goal, corners, height, times):
    """``(len(times), 3, 3)``: ``int w(s) x^(r)(t + s) ds`` for ``r = 0, 1, 2`` at each time,
    ``w`` the trapezoid of :func:`_weight`, ``x`` the piecewise polynomial (``breaks`` (m + 1,),
    ``coeffs`` (m, n, 3) in scaled time) at rest before and after it. Each window is cut at
    the trapezoid's corners and at the breaks inside it, and each part integrated by five-point
    Gauss-Legendre (exact: the integrand is a polynomial of degree at most 9 there)."""
    out = np.zeros((len(times), 3, 3))
    d = np.zeros((3, 3))
    cuts = np.empty(len(breaks) + 4)
    for q in range(len(times)):
        t = times[q]
        lo = t + corners[0]
        hi = t + corners[3]
        n = 0
        for c in range(4):
            cuts[n] = t + corners[c]
            n += 1
        k0 = _piece_of(breaks, lo)
        k1 = _piece_of(breaks, hi)
        for b in range(max(k0 + 1, 0), min(k1, len(breaks) - 1) + 1):
            if lo < breaks[b] < hi:
                cuts[n] = breaks[b]
                n += 1
        edges = np.sort(cuts[:n])
        for e in range(n - 1):
            a, b = edges[e], edges[e + 1]
            if b - a <= 0.0:
                continue
            k = _piece_of(breaks, 0.5 * (a + b))
            for g in range(5):
                u = a + (b - a) * _X[g]
                w = _W[g] * (b - a) * _weight(u - t, corners, height)
                _derivs(breaks, coeffs, start, goal, k, u, d)
                for r in range(3):
                    for c in range(3):
                        out[q, r, c] += w * d[r, c]
    return out


@njit(cache=True)
def velocities(breaks, coeffs, start, goal, times):
    """``(len(times), 3)``: the velocity of the piecewise polynomial at each time (zero at
    rest before and after it)."""
    out = np.zeros((len(times), 3))
    d = np.zeros((3, 3))
    for q in range(len(times)):
        k = _piece_of(breaks, times[q])
        _derivs(breaks, coeffs, start, goal, k, times[q], d)
        for c in range(3):
            out[q, c] = d[1, c]
    return out
