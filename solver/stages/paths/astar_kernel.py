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
import threading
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
def _before(f, mg, node, heap, j) -> bool:
    """(f, mg, node) comes before heap row j: smaller f, then larger g (deeper), then smaller node."""
    if f != heap[j, 0]:
        return f < heap[j, 0]
    if mg != heap[j, 1]:
        return mg < heap[j, 1]
    return node < heap[j, 2]


@numba.njit(cache=True, inline="always")
def _place(heap, pos, i, f, mg, node) -> None:
    heap[i, 0] = f
    heap[i, 1] = mg
    heap[i, 2] = node
    pos[node] = i


@numba.njit(cache=True)
def _push_or_decrease(heap, pos, size, in_heap, f, g, node) -> int:
    """Insert ``node`` with key (f, -g), or lower its key if it is queued; returns the size. The
    rows it passes move down one level each into the hole, and it is written once where it
    stops (half the writes of swapping, and one ``pos`` entry per row moved)."""
    if in_heap:
        i = pos[node]
    else:
        i = size
        size += 1
    mg = -g
    fn = float(node)
    while i > 0:
        par = (i - 1) >> 2
        if _before(f, mg, fn, heap, par):
            _place(heap, pos, i, heap[par, 0], heap[par, 1], int(heap[par, 2]))
            i = par
        else:
            break
    _place(heap, pos, i, f, mg, node)
    return size


@numba.njit(cache=True)
def _pop(heap, pos, size):
    """Remove the root of the indexed 4-ary heap; returns (node, new size). The last row goes
    down from the root as a hole that the smaller child fills, and is written where it stops."""
    node = int(heap[0, 2])
    size -= 1
    if size > 0:
        f, mg, last = heap[size, 0], heap[size, 1], heap[size, 2]
        i = 0
        while True:
            first = 4 * i + 1
            if first >= size:
                break
            best = first
            end = min(first + 4, size)
            for c in range(first + 1, end):
                if _before(heap[c, 0], heap[c, 1], heap[c, 2], heap, best):
                    best = c
            if not _before(f, mg, last, heap, best):
                _place(heap, pos, i, heap[best, 0], heap[best, 1], int(heap[best, 2]))
                i = best
            else:
                break
        _place(heap, pos, i, f, mg, int(last))
    return node, size


@numba.njit(cache=True)
def _astar(
    edges, nx, ny, nz, h, w_up, w_down, weight, src_idx, src_cost, dst_idx, dst_cost, q, dirs, shut,
    g, parent, heap, pos, touched,
):
    """The search, with no move into a column ``(i, j)`` where ``shut[i * ny + j]`` (an empty
    ``shut``: none), in the workspace ``g`` (n_cells + 1,), all +inf on entry and again on exit,
    ``parent``, ``pos``, ``touched`` (n_cells + 1,) int and ``heap`` (n_cells + 1, 3), whose
    contents on entry do not matter.

    ``g`` is the best known cost; a closed (expanded) node gets -inf, so that no cheaper route
    can "improve" it (equal-length routes that sum their steps in another order differ in the
    last bits and would otherwise reopen nodes). ``parent`` is read only along the final path,
    where it has been written. Every node whose ``g`` leaves +inf is listed in ``touched`` and
    set back at the end. The heap is indexed, with decrease-key: a node is queued at most once,
    at row ``pos[node]`` (valid while ``g[node]`` is finite)."""
    walls = shut.shape[0] > 0
    goal = nx * ny * nz
    n_touched = 0
    box_lo, box_hi = _goal_box(dst_idx, ny, nz)  # a cheap test, then a scan of the goal cells

    nd = dirs.shape[0]
    off, step = _moves(dirs, ny, nz, h, w_up, w_down)
    qi, qj, qk = q[0], q[1], q[2]
    shift = _shift(dst_idx, dst_cost, ny, nz, h, w_up, w_down, qi, qj, qk)
    hq = (qi, qj, qk, h, w_up, w_down, shift)

    # Sources are unique (the wrapper keeps each cell's cheapest cost).
    size = 0
    for k in range(src_idx.shape[0]):
        s = src_idx[k]
        parent[s] = -1
        g[s] = src_cost[k]
        touched[n_touched] = s
        n_touched += 1
        hh = _heuristic(s // (ny * nz), (s // nz) % ny, s % nz, hq)
        size = _push_or_decrease(heap, pos, size, False, g[s] + weight * hh, g[s], s)

    expansions = 0
    best_cost = np.inf
    while size > 0:
        node, size = _pop(heap, pos, size)
        gn = g[node]
        if node == goal:
            best_cost = gn
            break
        g[node] = -np.inf
        expansions += 1
        ni = node // (ny * nz)
        nj = (node // nz) % ny
        nk = node % nz
        if box_lo[0] <= ni <= box_hi[0] and box_lo[1] <= nj <= box_hi[1] and box_lo[2] <= nk <= box_hi[2]:
            size, n_touched = _to_goal(node, gn, dst_idx, dst_cost, g, parent, heap, pos, touched, size,
                                       n_touched)
        mask = edges[node]
        for d in range(nd):
            if (mask >> np.uint32(d)) & np.uint32(1) == 0:
                continue
            m = node + off[d]
            ng = gn + step[d]
            if ng >= g[m]:
                continue
            if walls and shut[(ni + dirs[d, 0]) * ny + nj + dirs[d, 1]]:
                continue
            # the bookkeeping of _to_goal's, written out again here: as a shared helper it made
            # this loop 1.4-2x slower (the 74 sampled searches of forest_50, side by side)
            queued = g[m] < np.inf
            if not queued:
                touched[n_touched] = m
                n_touched += 1
            g[m] = ng
            parent[m] = node
            hh = _heuristic(ni + dirs[d, 0], nj + dirs[d, 1], nk + dirs[d, 2], hq)
            size = _push_or_decrease(heap, pos, size, queued, ng + weight * hh, ng, m)

    cells = np.empty(0, dtype=np.int64) if best_cost == np.inf else _trace(parent, goal)
    for k in range(n_touched):
        g[touched[k]] = np.inf
    return best_cost, cells, expansions


@numba.njit(cache=True, inline="always")
def _heuristic(i, j, k, hq) -> float:
    """``H`` of cell ``(i, j, k)`` (the module docstring), before the weight; ``hq`` is ``(qi,
    qj, qk, h, w_up, w_down, K)``."""
    qi, qj, qk, h, w_up, w_down, shift = hq
    dz = (qk - k) * h
    phi = w_up * dz if dz > 0 else -w_down * dz
    return max(h * _octile(i - qi, j - qj, k - qk) + phi - shift, 0.0)


@numba.njit(cache=True)
def _goal_box(dst_idx, ny, nz):
    """The bounding box of the goal cells' coordinates, (lo, hi) each (i, j, k)."""
    dst_i = dst_idx // (ny * nz)
    dst_j = (dst_idx // nz) % ny
    dst_k = dst_idx % nz
    return (dst_i.min(), dst_j.min(), dst_k.min()), (dst_i.max(), dst_j.max(), dst_k.max())


@numba.njit(cache=True)
def _to_goal(node, gn, dst_idx, dst_cost, g, parent, heap, pos, touched, size, n_touched):
    """The virtual goal reached from the expanded ``node`` (cost ``gn``) where it is a goal
    cell, with its terminal cost; returns the heap's size and the touched count."""
    goal = g.shape[0] - 1
    for k in range(dst_idx.shape[0]):
        if dst_idx[k] == node:
            ng = gn + dst_cost[k]
            if ng < g[goal]:
                queued = g[goal] < np.inf
                if not queued:
                    touched[n_touched] = goal
                    n_touched += 1
                g[goal] = ng
                parent[goal] = node
                size = _push_or_decrease(heap, pos, size, queued, ng, ng, goal)
    return size, n_touched


@numba.njit(cache=True)
def _moves(dirs, ny, nz, h, w_up, w_down):
    """Flat offsets (26,) of the moves and their costs ``h |d| + w_up h max(dz, 0) + w_down h
    max(-dz, 0)`` [m]."""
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
    return off, step


@numba.njit(cache=True)
def _shift(dst_idx, dst_cost, ny, nz, h, w_up, w_down, qi, qj, qk):
    """The shift ``K = max_c (h oct(c - q) + phi(z_c) - T_c)`` over the goal cells, which makes
    the heuristic admissible at every one of them."""
    shift = -np.inf
    for k in range(dst_idx.shape[0]):
        c = dst_idx[k]
        dz = (qk - c % nz) * h
        phi = w_up * dz if dz > 0 else -w_down * dz
        val = h * _octile(c // (ny * nz) - qi, (c // nz) % ny - qj, c % nz - qk) + phi - dst_cost[k]
        if val > shift:
            shift = val
    return shift


@numba.njit(cache=True)
def _trace(parent, goal):
    """The cells (k,) of the path into ``goal``, source cell first, from the ``parent`` links
    (-1 at a source)."""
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
    return path


_NO_WALLS = np.zeros(0, dtype=np.bool_)

_WORKSPACE = threading.local()


def _workspace(size: int) -> tuple[NDArray, ...]:
    """This thread's search arrays for ``size`` nodes (``g`` all +inf between searches), kept
    from one search to the next: allocating and filling them took 11 ms a search on a grid of
    2.2 M cells, a quarter of an average search of the 50-drone forest."""
    ws = getattr(_WORKSPACE, "arrays", None)
    if ws is None or len(ws[0]) != size:
        ws = (
            np.full(size, np.inf),
            np.empty(size, dtype=np.int64),
            np.empty((size, 3)),
            np.empty(size, dtype=np.int64),
            np.empty(size, dtype=np.int64),
        )
        _WORKSPACE.arrays = ws
    return ws


def release_workspace() -> None:
    """Free this thread's search arrays (the next search allocates them again)."""
    _WORKSPACE.arrays = None


def _cheapest(cells, costs) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Each distinct cell once, with its least cost."""
    cells = np.asarray(cells, dtype=np.int64)
    costs = np.asarray(costs, dtype=np.float64)
    order = np.lexsort((costs, cells))
    cells, costs = cells[order], costs[order]
    first = np.r_[True, cells[1:] != cells[:-1]] if len(cells) else np.zeros(0, dtype=bool)
    return cells[first], costs[first]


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
    shut: NDArray[np.bool_] | None = None,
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
    shut
        (nx, ny) columns closed at every height: no move enters them (sources and goal cells
        are the caller's to keep out of them); None: none.
    """
    nx, ny, nz = shape
    if shut is not None and np.shape(shut) != (nx, ny):
        raise ValueError(f"astar: shut must be (nx, ny) = {(nx, ny)}, got {np.shape(shut)}")
    src_idx, src_cost = _cheapest(*sources)
    dst_idx, dst_cost = _cheapest(*targets)
    if len(src_idx) == 0 or len(dst_idx) == 0:
        return SearchResult(cost=math.inf, cells=np.empty(0, dtype=np.int64), expansions=0)
    try:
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
            _NO_WALLS if shut is None else np.ascontiguousarray(shut, dtype=np.bool_).reshape(-1),
            *_workspace(nx * ny * nz + 1),
        )
    except BaseException:
        release_workspace()  # g may not be all +inf any more
        raise
    return SearchResult(cost=float(cost), cells=cells, expansions=int(expansions))
