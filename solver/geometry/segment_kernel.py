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


@numba.njit(cache=True, inline="always")
def _argmin_one(x0, y0, z0, x1, y1, z1, cx, cy, r, zc, hz, golden, iterations):
    """(least signed distance, where) over one segment: the golden-section steps."""
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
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
    fe = _sd(x1, y1, z1, cx, cy, r, zc, hz)
    if f0 < m:
        t = 0.0
    m = min(m, f0)
    if fe < m:
        t = 1.0
    m = min(m, fe)
    return m, t


@numba.njit(cache=True)
def cylinder_argmin(p0, p1, cx, cy, r, zc, hz, golden, iterations):
    """Least signed distance (n,) [m] over each segment (n, 3) of the cylinder of axis (cx, cy),
    radius ``r`` and height slab ``|z - zc| <= hz``, and the parameter (n,) in [0, 1] where it
    is reached."""
    n = p0.shape[0]
    best = np.empty(n)
    where = np.empty(n)
    for k in range(n):
        best[k], where[k] = _argmin_one(
            p0[k, 0], p0[k, 1], p0[k, 2], p1[k, 0], p1[k, 1], p1[k, 2], cx, cy, r, zc, hz, golden, iterations
        )
    return best, where


@numba.njit(cache=True, inline="always")
def _radial(cx, cy, r, ax, ay, bx, by) -> float:
    """Distance of the axis (cx, cy) to the segment's shadow ``[a, b]`` minus ``r``:
    :func:`solver.geometry.point_segment_distance`'s steps."""
    dx, dy = bx - ax, by - ay
    dd = dx * dx + dy * dy
    t = ((cx - ax) * dx + (cy - ay) * dy) / dd if dd > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    ex, ey = cx - (ax + t * dx), cy - (ay + t * dy)
    return math.sqrt(ex * ex + ey * ey) - r


@numba.njit(cache=True)
def cylinders_clearance(
    p0, p1, cylinders, grown_lo, grown_hi, index, floor, golden, iterations, out, nearest
):
    """:meth:`solver.geometry.Cylinder.segment_distance` of every cylinder (a row ``cx, cy, r,
    z_min, z_max`` of ``cylinders`` (m, 5), infinite at both ends or at neither) whose box
    ``grown_lo``-``grown_hi`` (m, 3) meets a segment's box, the least kept in ``out`` (n,) and
    the obstacle ``index`` (m,) attaining it in ``nearest`` (n,): a lower distance, or an equal
    one of a lower index, replaces what is there."""
    n = p0.shape[0]
    m = cylinders.shape[0]
    for i in range(n):
        x0, y0, z0 = p0[i, 0], p0[i, 1], p0[i, 2]
        x1, y1, z1 = p1[i, 0], p1[i, 1], p1[i, 2]
        lx, ly, lz = min(x0, x1), min(y0, y1), min(z0, z1)
        hx, hy, hz_ = max(x0, x1), max(y0, y1), max(z0, z1)
        for j in range(m):
            if not (hx >= grown_lo[j, 0] and hy >= grown_lo[j, 1] and hz_ >= grown_lo[j, 2]
                    and lx <= grown_hi[j, 0] and ly <= grown_hi[j, 1] and lz <= grown_hi[j, 2]):
                continue
            cx, cy, r = cylinders[j, 0], cylinders[j, 1], cylinders[j, 2]
            zmin, zmax = cylinders[j, 3], cylinders[j, 4]
            d = _radial(cx, cy, r, x0, y0, x1, y1)
            if not (math.isinf(zmin) and math.isinf(zmax)):
                in_slab = lz >= zmin and hz_ <= zmax
                if not (in_slab and (d >= 0.0 or floor > 0.0)):
                    zc, hz = 0.5 * (zmin + zmax), 0.5 * (zmax - zmin)
                    d = _argmin_one(x0, y0, z0, x1, y1, z1, cx, cy, r, zc, hz, golden, iterations)[0]
            if d < out[i] or (d == out[i] and index[j] < nearest[i]):
                out[i] = d
                nearest[i] = index[j]
