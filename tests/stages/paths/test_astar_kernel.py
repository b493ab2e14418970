"""A* against Dijkstra (scipy.sparse.csgraph) on the same graph."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from solver.stages.paths.astar_kernel import _WORKSPACE, DIRECTIONS, astar, release_workspace


def _edges_from_free(free: np.ndarray) -> np.ndarray:
    """Edge mask: a move is allowed between two free in-grid cells (written independently)."""
    nx, ny, nz = free.shape
    edges = np.zeros(free.shape, dtype=np.uint32)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if not free[i, j, k]:
                    continue
                for d, (dx, dy, dz) in enumerate(DIRECTIONS):
                    a, b, c = i + dx, j + dy, k + dz
                    if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz and free[a, b, c]:
                        edges[i, j, k] |= np.uint32(1 << d)
    return edges


def _dijkstra_cost(free, h, w_up, w_down, src, src_cost, dst, dst_cost) -> float:
    """Least cost by Dijkstra on an explicit graph with a super source and a super sink."""
    nx, ny, nz = free.shape
    n = free.size
    rows, cols, vals = [], [], []
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                if not free[i, j, k]:
                    continue
                u = (i * ny + j) * nz + k
                for dx in (-1, 0, 1):
                    for dy in (-1, 0, 1):
                        for dz in (-1, 0, 1):
                            if (dx, dy, dz) == (0, 0, 0):
                                continue
                            a, b, c = i + dx, j + dy, k + dz
                            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz and free[a, b, c]:
                                cost = h * math.sqrt(dx * dx + dy * dy + dz * dz)
                                cost += w_up * h * max(dz, 0) + w_down * h * max(-dz, 0)
                                rows.append(u)
                                cols.append((a * ny + b) * nz + c)
                                vals.append(cost)
    source, sink = n, n + 1
    for s, c in zip(src, src_cost):
        rows.append(source)
        cols.append(int(s))
        vals.append(c + 1e-300)  # csgraph drops explicit zeros
    for t, c in zip(dst, dst_cost):
        rows.append(int(t))
        cols.append(sink)
        vals.append(c + 1e-300)
    graph = sp.csr_matrix((vals, (rows, cols)), shape=(n + 2, n + 2))
    dist = dijkstra(graph, directed=True, indices=source)
    return float(dist[sink])


@pytest.mark.parametrize("seed", range(12))
def test_astar_cost_equals_dijkstra(seed):
    rng = np.random.default_rng(seed)
    nz = 1 if seed % 3 == 0 else int(rng.integers(2, 6))
    shape = (int(rng.integers(4, 12)), int(rng.integers(4, 12)), nz)
    free = rng.random(shape) > rng.uniform(0.1, 0.45)
    h = float(rng.uniform(0.5, 3.0))
    w_up, w_down = (0.0, 0.0) if seed % 2 == 0 else tuple(rng.uniform(0, 3, size=2))
    free_idx = np.flatnonzero(free.reshape(-1))
    assert len(free_idx) >= 4, "the random grid must leave room for sources and targets"
    src = rng.choice(free_idx, size=min(3, len(free_idx)), replace=False)
    dst = rng.choice(free_idx, size=min(4, len(free_idx)), replace=False)
    src_cost = rng.uniform(0, h, size=len(src))
    dst_cost = rng.uniform(0, h, size=len(dst))
    edges = _edges_from_free(free)
    ref = np.unravel_index(int(dst[0]), shape)
    res = astar(edges, shape, h, (src, src_cost), (dst, dst_cost), ref, w_up, w_down)
    expected = _dijkstra_cost(free, h, w_up, w_down, src, src_cost, dst, dst_cost)
    if math.isinf(expected):
        assert math.isinf(res.cost) and len(res.cells) == 0
        return
    assert res.cost == pytest.approx(expected, rel=1e-12, abs=1e-12)
    # The returned cell path is a real path whose cost is the reported one.
    cells = np.array(np.unravel_index(res.cells, shape)).T
    assert res.cells[0] in src and res.cells[-1] in dst
    steps = np.diff(cells, axis=0)
    assert np.all(np.abs(steps) <= 1) and np.all(np.abs(steps).sum(axis=1) > 0)
    assert free.reshape(-1)[res.cells].all()
    walk = h * np.linalg.norm(steps, axis=1).sum()
    walk += w_up * h * np.maximum(steps[:, 2], 0).sum() + w_down * h * np.maximum(-steps[:, 2], 0).sum()
    start_cost = min(c for s, c in zip(src, src_cost) if s == res.cells[0])
    end_cost = min(c for t, c in zip(dst, dst_cost) if t == res.cells[-1])
    assert walk + start_cost + end_cost == pytest.approx(res.cost, rel=1e-9)


def test_weighted_astar_is_bounded_suboptimal():
    rng = np.random.default_rng(7)
    shape = (20, 20, 4)
    free = rng.random(shape) > 0.3
    edges = _edges_from_free(free)
    free_idx = np.flatnonzero(free.reshape(-1))
    src, dst = free_idx[:1], free_idx[-1:]
    ref = np.unravel_index(int(dst[0]), shape)
    opt = astar(edges, shape, 1.0, (src, np.zeros(1)), (dst, np.zeros(1)), ref)
    fast = astar(edges, shape, 1.0, (src, np.zeros(1)), (dst, np.zeros(1)), ref, heuristic_weight=2.0)
    assert opt.cost <= fast.cost <= 2.0 * opt.cost + 1e-9
    assert fast.expansions <= opt.expansions


def test_unreachable_goal_gives_infinite_cost():
    free = np.ones((6, 6, 1), dtype=bool)
    free[3, :, 0] = False  # a wall across the grid
    edges = _edges_from_free(free)
    res = astar(
        edges, free.shape, 1.0, (np.array([0]), np.zeros(1)), (np.array([35]), np.zeros(1)), (5, 5, 0)
    )
    assert math.isinf(res.cost) and res.cells.size == 0 and res.expansions > 0


def test_a_search_leaves_the_kept_workspace_as_it_found_it():
    # the arrays are kept from one search to the next: a search after others (one of them
    # unreachable, which leaves the most nodes touched) gives what it gives on fresh arrays
    rng = np.random.default_rng(3)
    shape = (14, 12, 3)
    free = rng.random(shape) > 0.25
    edges = _edges_from_free(free)
    cells = np.flatnonzero(free.reshape(-1))
    walled = free.copy()
    walled[7] = False
    searches = [(edges, cells[:1], cells[-1:]), (_edges_from_free(walled), cells[:1], cells[-1:])]
    searches += [(edges, cells[k : k + 1], cells[-k - 1 : -k]) for k in (5, 9, 2)]

    def run(e, s, t):
        ref = np.unravel_index(int(t[0]), shape)
        return astar(e, shape, 1.0, (s, np.zeros(1)), (t, np.full(1, 0.5)), ref)

    release_workspace()
    in_turn = [run(*args) for args in searches]
    for args, got in zip(searches, in_turn):
        release_workspace()
        fresh = run(*args)
        assert got.cost == fresh.cost and got.expansions == fresh.expansions
        np.testing.assert_array_equal(got.cells, fresh.cells)
    assert math.isinf(in_turn[1].cost) and np.isfinite(in_turn[0].cost)
    assert np.all(_WORKSPACE.arrays[0] == np.inf)


@pytest.mark.parametrize("seed", range(6))
def test_shut_columns_are_as_if_closed_at_every_height(seed):
    # Dijkstra on the grid with those columns not free, A* on the open grid told to shut them:
    # a wall of shut columns across the middle with one gap, sources left of it, goals right
    rng = np.random.default_rng(100 + seed)
    shape = (int(rng.integers(6, 12)), int(rng.integers(6, 12)), int(rng.integers(1, 5)))
    free = rng.random(shape) > 0.15
    free[:, int(rng.integers(0, shape[1]))] = True  # a free row across, at every height
    shut = rng.random(shape[:2]) > 0.85
    mid = shape[0] // 2
    shut[mid] = True
    shut[mid, int(rng.integers(0, shape[1]))] = False
    closed = free & ~shut[:, :, None]
    left = np.flatnonzero(closed[: mid - 1].reshape(-1))
    right = np.flatnonzero(closed[mid + 1 :].reshape(-1)) + (mid + 1) * shape[1] * shape[2]
    src, dst = rng.choice(left, size=2, replace=False), rng.choice(right, size=3, replace=False)
    src_cost, dst_cost = rng.uniform(0, 1, size=2), rng.uniform(0, 1, size=3)
    ref = np.unravel_index(int(dst[0]), shape)
    edges = _edges_from_free(free)
    res = astar(edges, shape, 1.0, (src, src_cost), (dst, dst_cost), ref, shut=shut)
    expected = _dijkstra_cost(closed, 1.0, 0.0, 0.0, src, src_cost, dst, dst_cost)
    open_grid = astar(edges, shape, 1.0, (src, src_cost), (dst, dst_cost), ref)
    if math.isinf(expected):
        assert math.isinf(res.cost) and math.isfinite(open_grid.cost)
        return
    assert res.cost == pytest.approx(expected, rel=1e-12)
    assert closed.reshape(-1)[res.cells].all()
    assert open_grid.cost <= res.cost
