"""The compiled loop of :func:`.boxes._merge`: boxes that overlap merged into their bounding box
until none overlap, in the order that function's docstring gives (the same merges, the same
arithmetic: numba without fastmath keeps IEEE operations as numpy does)."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def _first(arr, x: int, alive, lo: int, hi: int, waste: float) -> int:
    """The first of ``alive[lo:hi]`` that may merge with row ``x`` (its position), or -1."""
    a0, a1, a2, a3 = arr[x, 0], arr[x, 1], arr[x, 2], arr[x, 3]
    for k in range(lo, hi):
        y = alive[k]
        y0, y1, y2, y3 = arr[y, 0], arr[y, 1], arr[y, 2], arr[y, 3]
        if not ((a0 <= y1) and (y0 <= a1) and (a2 <= y3) and (y2 <= a3)):
            continue
        if waste >= 0.0:
            hull = (max(a1, y1) - min(a0, y0)) * (max(a3, y3) - min(a2, y2))
            areas = (a1 - a0) * (a3 - a2) + (y1 - y0) * (y3 - y2)
            if hull > (1.0 + waste) * areas:
                continue
        return k
    return -1


@numba.njit(cache=True)
def _join(arr, dmin, src, alive, count: int, p: int, at_q: int) -> int:
    """Row ``alive[at_q]`` into row ``p`` (the hull, and the nearer box's point); the rows left."""
    q = alive[at_q]
    if not dmin[p] <= dmin[q]:
        src[p] = src[q]
        dmin[p] = dmin[q]
    arr[p, 0] = min(arr[p, 0], arr[q, 0])
    arr[p, 1] = max(arr[p, 1], arr[q, 1])
    arr[p, 2] = min(arr[p, 2], arr[q, 2])
    arr[p, 3] = max(arr[p, 3], arr[q, 3])
    for k in range(at_q, count - 1):
        alive[k] = alive[k + 1]
    return count - 1


@numba.njit(cache=True)
def merge_boxes(arr, dmin, waste: float):
    """``arr`` (n, 4) box bounds and ``dmin`` (n,) merged in place (see the module docstring;
    ``waste`` < 0: no limit). Returns the rows left, in order, and per row the box whose
    distance and point it keeps."""
    n = arr.shape[0]
    alive = np.arange(n)
    src = np.arange(n)
    count = n
    at = 0
    while at < count:
        p = alive[at]
        k = _first(arr, p, alive, at + 1, count, waste)
        if k < 0:
            at += 1
            continue
        count = _join(arr, dmin, src, alive, count, p, k)
        while True:  # the rows before p can meet only the grown p
            k = _first(arr, alive[at], alive, 0, at, waste)
            if k < 0:
                break
            count = _join(arr, dmin, src, alive, count, alive[k], at)
            at = k
    return alive[:count].copy(), src
