"""Compiled golden-section search of a finite cylinder's signed distance along segments (numba).

The same steps, in the same order, as :func:`solver.geometry.convex_argmin_on_segments` with
:meth:`solver.geometry.Cylinder.signed_distance`, one segment at a time instead of one numpy
array operation per step over all of them: the numbers are the same to the last bit (no
fused multiply-adds: numba leaves ``fastmath`` off), without numpy's cost per call on the
few segments a check hands over.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, inline="always")
def _sd(x, y, z, cx, cy, r, zc, hz) -> float:
    dr = math.hypot(x - cx, y - cy) - r
    dz = abs(z - zc) - hz
    return math.hypot(max(dr, 0.0), max(dz, 0.0)) + min(max(dr, dz), 0.0)


@numba.njit(cache=True)
def cylinder_argmin(p0, p1, cx, cy, r, zc, hz, golden, iterations):
    """Least signed distance (n,) [m] over each segment (n, 3) of the cylinder of axis (cx, cy),
    radius ``r`` and height slab ``|z - zc| <= hz``, and the parameter (n,) in [0, 1] where it
    is reached."""
    n = p0.shape[0]
    best = np.empty(n)
    where = np.empty(n)
    for k in range(n):
        x0, y0, z0 = p0[k, 0], p0[k, 1], p0[k, 2]
        dx, dy, dz = p1[k, 0] - x0, p1[k, 1] - y0, p1[k, 2] - z0
        a, b = 0.0, 1.0
        c1 = b - golden * (b - a)
        c2 = a + golden * (b - a)
        f1 = _sd(x0 + c1 * dx, y0 + c1 * dy, z0 + c1 * dz, cx, cy, r, zc, hz)
        f2 = _sd(x0 + c2 * dx, y0 + c2 * dy, z0 + c2 * dz, cx, cy, r, zc, hz)
        for _ in range(iterations):
            if f1 <= f2:
                b = c2
                c2 = c1
                c1 = b - golden * (b - a)
                f2 = f1
                f1 = _sd(x0 + c1 * dx, y0 + c1 * dy, z0 + c1 * dz, cx, cy, r, zc, hz)
            else:
                a = c1
                c1 = c2
                c2 = a + golden * (b - a)
                f1 = f2
                f2 = _sd(x0 + c2 * dx, y0 + c2 * dy, z0 + c2 * dz, cx, cy, r, zc, hz)
        if f1 <= f2:
            m, t = f1, c1
        else:
            m, t = f2, c2
        f0 = _sd(x0, y0, z0, cx, cy, r, zc, hz)
        fe = _sd(p1[k, 0], p1[k, 1], p1[k, 2], cx, cy, r, zc, hz)
        if f0 < m:
            t = 0.0
        m = min(m, f0)
        if fe < m:
            t = 1.0
        m = min(m, fe)
        best[k] = m
        where[k] = t
    return best, where
