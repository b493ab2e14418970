"""Compiled A* on a voxel grid (numba).

The grid is a flat array of cells in C order of shape ``(nx, ny, nz)``. Connectivity is given by
an edge mask: bit ``d`` of ``edges[n]`` is set when the move from cell ``n`` along
``DIRECTIONS[d]`` is allowed (neighbour inside the grid, free, and the segment between the two
centres keeps the clearance). 2D grids have ``nz = 1`` and simply never set the bits of moves
with ``dz != 0``, which leaves the 8 planar moves.

Edge cost, in metres: ``c(u, v) = h |d| + w_up h max(dz, 0) + w_down h max(-dz, 0)`` for a move
``d`` on a grid of cell edge ``h``.

The search starts from several source cells at once (each with an initial cost: the exact start
joined to the grid) and ends at a virtual goal node reached from several goal cells (each with a
terminal cost: the join to the exact goal). With the octile distance
``oct(d) = d1 + (sqrt 2 - 1) d2 + (sqrt 3 - sqrt 2) d3`` (``d1 >= d2 >= d3`` the sorted
absolute cell offsets), the climb potential ``phi(z) = w_up max(z_q - z, 0) + w_down max(z - z_q,
0)`` and a reference cell ``q`` near the goal, the heuristic

    H(n) = max(0, h oct(n - q) + phi(z_n) - K),   K = max_c (h oct(c - q) + phi(z_c) - T_c)

over the goal cells ``c`` with terminal costs ``T_c`` is consistent (a difference of potentials
bounded by each edge's cost, shifted by a constant, and clipped at zero) and admissible (the
shift ``K`` makes ``H(c) <= T_c``). Weighted A* multiplies ``H`` by ``w >= 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

DIRECTIONS = np.array(
    [
        (dx, dy, dz)
        for dx in (-1, 0, 1)
        for dy in (-1, 0, 1)
        for dz in (-1, 0, 1)
        if (dx, dy, dz) != (0, 0, 0)
    ],
    dtype=np.int64,
)
"""(26, 3) cell offsets; bit ``d`` of an edge mask is the move ``DIRECTIONS[d]``."""
OPPOSITE = np.array([int(np.flatnonzero((DIRECTIONS == -d).all(axis=1))[0]) for d in DIRECTIONS])
"""Index of the reverse move of each direction."""

_SQ2M1 = math.sqrt(2.0) - 1.0
_SQ3MSQ2 = math.sqrt(3.0) - math.sqrt(2.0)


@dataclass(frozen=True)
class SearchResult:
    """Outcome of one A* search."""

    cost: float
    """Cost of the best path from the start to the goal [m]; +inf when none exists."""
    cells: NDArray[np.int64]
    """(k,) flat indices of the grid cells on the path, source cell first; empty if none."""
    expansions: int
    """Number of nodes expanded."""


@numba.njit(cache=True, inline="always")
def _octile(a: int, b: int, c: int) -> float:
    a = abs(a)
    b = abs(b)
    c = abs(c)
    if a < b:
        a, b = b, a
    if b < c:
        b, c = c, b
    if a < b:
        a, b = b, a
    return a + _SQ2M1 * b + _SQ3MSQ2 * c


@numba.njit(cache=True, inline="always")
def _less(hf, hg, hn, i, j) -> bool:
    if hf[i] != hf[j]:
        return hf[i] < hf[j]
    if hg[i] != hg[j]:
        return hg[i] > hg[j]
    return hn[i] < hn[j]


@numba.njit(cache=True)
def _astar(edges, nx, ny, nz, h, w_up, w_down, weight, src_idx, src_cost, dst_idx, dst_cost, q, dirs):
    n_cells = nx * ny * nz
    goal = n_cells
    g = np.full(n_cells + 1, np.inf)
    parent = np.full(n_cells + 1, -1, dtype=np.int64)
    closed = np.zeros(n_cells + 1, dtype=np.uint8)
    term = np.full(n_cells, np.inf)
    for k in range(dst_idx.shape[0]):
        if dst_cost[k] < term[dst_idx[k]]:
            term[dst_idx[k]] = dst_cost[k]

    # Flat offsets, step lengths and step costs of the 26 moves.
    nd = dirs.shape[0]
    off = np.empty(nd, dtype=np.int64)
    step = np.empty(nd)
    for d in range(nd):
        off[d] = (dirs[d, 0] * ny + dirs[d, 1]) * nz + dirs[d, 2]
        length = math.sqrt(float(dirs[d, 0] ** 2 + dirs[d, 1] ** 2 + dirs[d, 2] ** 2)) * h
        climb = 0.0
        if dirs[d, 2] > 0:
            climb = w_up * h
        elif dirs[d, 2] < 0:
            climb = w_down * h
        step[d] = length + climb

    qi, qj, qk = q[0], q[1], q[2]
    # Shift K that makes the heuristic admissible at every goal cell.
    shift = -np.inf
    for k in range(dst_idx.shape[0]):
        c = dst_idx[k]
        ci = c // (ny * nz)
        cj = (c // nz) % ny
        ck = c % nz
        dz = (qk - ck) * h
        phi = w_up * dz if dz > 0 else -w_down * dz
        val = h * _octile(ci - qi, cj - qj, ck - qk) + phi - dst_cost[k]
        if val > shift:
            shift = val

    cap = 1 << 14
    hf = np.empty(cap)
    hg = np.empty(cap)
    hn = np.empty(cap, dtype=np.int64)
    size = 0

    for k in range(src_idx.shape[0]):
        s = src_idx[k]
        if src_cost[k] < g[s]:
            g[s] = src_cost[k]
    for k in range(src_idx.shape[0]):
        s = src_idx[k]
        if g[s] != src_cost[k]:
            continue
        si = s // (ny * nz)
        sj = (s // nz) % ny
        sk = s % nz
        dz = (qk - sk) * h
        phi = w_up * dz if dz > 0 else -w_down * dz
        hh = h * _octile(si - qi, sj - qj, sk - qk) + phi - shift
        if hh < 0.0:
            hh = 0.0
        if size == cap:
            cap *= 2
            hf2 = np.empty(cap)
            hg2 = np.empty(cap)
            hn2 = np.empty(cap, dtype=np.int64)
            hf2[:size] = hf[:size]
            hg2[:size] = hg[:size]
            hn2[:size] = hn[:size]
            hf, hg, hn = hf2, hg2, hn2
        # push
        pos = size
        hf[pos] = g[s] + weight * hh
        hg[pos] = g[s]
        hn[pos] = s
        size += 1
        while pos > 0:
            par = (pos - 1) >> 1
            if _less(hf, hg, hn, pos, par):
                hf[pos], hf[par] = hf[par], hf[pos]
                hg[pos], hg[par] = hg[par], hg[pos]
                hn[pos], hn[par] = hn[par], hn[pos]
                pos = par
            else:
                break

    expansions = 0
    while size > 0:
        # pop the root
        node = hn[0]
        gn = hg[0]
        size -= 1
        if size > 0:
            hf[0] = hf[size]
            hg[0] = hg[size]
            hn[0] = hn[size]
            pos = 0
            while True:
                left = 2 * pos + 1
                if left >= size:
                    break
                best = left
                right = left + 1
                if right < size and _less(hf, hg, hn, right, left):
                    best = right
                if _less(hf, hg, hn, best, pos):
                    hf[pos], hf[best] = hf[best], hf[pos]
                    hg[pos], hg[best] = hg[best], hg[pos]
                    hn[pos], hn[best] = hn[best], hn[pos]
                    pos = best
                else:
                    break
        if closed[node] or gn > g[node]:
            continue
        closed[node] = 1
        if node == goal:
            break
        expansions += 1
        # candidate pushes: the virtual goal and the neighbours
        ni = node // (ny * nz)
        nj = (node // nz) % ny
        nk = node % nz
        mask = edges[node]
        for d in range(nd + 1):
            if d == nd:
                if term[node] == np.inf:
                    continue
                m = goal
                ng = gn + term[node]
                hh = 0.0
            else:
                if (mask >> d) & 1 == 0:
                    continue
                m = node + off[d]
                if closed[m]:
                    continue
                ng = gn + step[d]
                if ng >= g[m]:
                    continue
                mi = ni + dirs[d, 0]
                mj = nj + dirs[d, 1]
                mk = nk + dirs[d, 2]
                dz = (qk - mk) * h
                phi = w_up * dz if dz > 0 else -w_down * dz
                hh = h * _octile(mi - qi, mj - qj, mk - qk) + phi - shift
                if hh < 0.0:
                    hh = 0.0
            if ng >= g[m]:
                continue
            g[m] = ng
            parent[m] = node
            if size == cap:
                cap *= 2
                hf2 = np.empty(cap)
                hg2 = np.empty(cap)
                hn2 = np.empty(cap, dtype=np.int64)
                hf2[:size] = hf[:size]
                hg2[:size] = hg[:size]
                hn2[:size] = hn[:size]
                hf, hg, hn = hf2, hg2, hn2
            pos = size
            hf[pos] = ng + weight * hh
            hg[pos] = ng
            hn[pos] = m
            size += 1
            while pos > 0:
                par = (pos - 1) >> 1
                if _less(hf, hg, hn, pos, par):
                    hf[pos], hf[par] = hf[par], hf[pos]
                    hg[pos], hg[par] = hg[par], hg[pos]
                    hn[pos], hn[par] = hn[par], hn[pos]
                    pos = par
                else:
                    break

    if g[goal] == np.inf:
        return np.inf, np.empty(0, dtype=np.int64), expansions
    count = 0
    cur = parent[goal]
    while cur != -1:
        count += 1
        cur = parent[cur]
    path = np.empty(count, dtype=np.int64)
    cur = parent[goal]
    for k in range(count - 1, -1, -1):
        path[k] = cur
        cur = parent[cur]
    return g[goal], path, expansions


def astar(
    edges: NDArray[np.uint32],
    shape: tuple[int, int, int],
    cell: float,
    sources: tuple[NDArray[np.int64], NDArray[np.float64]],
    targets: tuple[NDArray[np.int64], NDArray[np.float64]],
    reference: tuple[int, int, int],
    climb_weight: float = 0.0,
    descent_weight: float = 0.0,
    heuristic_weight: float = 1.0,
) -> SearchResult:
    """Least-cost path on the grid from any source cell to the virtual goal.

    Parameters
    ----------
    edges
        (nx * ny * nz,) uint32 edge mask, flat in C order (see the module docstring).
    shape
        ``(nx, ny, nz)``.
    cell
        Cell edge ``h`` [m].
    sources
        Source cells (k,) and their initial costs (k,) [m].
    targets
        Goal cells (k,) and their terminal costs (k,) [m].
    reference
        Cell ``q`` (i, j, k) of the heuristic; the cell of the exact goal is the natural choice.
    climb_weight, descent_weight
        ``w_up``, ``w_down`` [-] (>= 0).
    heuristic_weight
        ``w`` [-] (>= 1); 1 keeps A* optimal.
    """
    nx, ny, nz = shape
    src_idx, src_cost = sources
    dst_idx, dst_cost = targets
    if len(src_idx) == 0 or len(dst_idx) == 0:
        return SearchResult(cost=math.inf, cells=np.empty(0, dtype=np.int64), expansions=0)
    cost, cells, expansions = _astar(
        np.ascontiguousarray(edges.reshape(-1), dtype=np.uint32),
        nx,
        ny,
        nz,
        float(cell),
        float(climb_weight),
        float(descent_weight),
        float(heuristic_weight),
        np.ascontiguousarray(src_idx, dtype=np.int64),
        np.ascontiguousarray(src_cost, dtype=np.float64),
        np.ascontiguousarray(dst_idx, dtype=np.int64),
        np.ascontiguousarray(dst_cost, dtype=np.float64),
        np.array(reference, dtype=np.int64),
        DIRECTIONS,
    )
    return SearchResult(cost=float(cost), cells=cells, expansions=int(expansions))
