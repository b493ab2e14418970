"""Benchmarks of the foundation stages (a script that prints figures, not a timed test).

    .venv/bin/python benchmarks/bench_paths.py

1. A* node expansions per second on a 200 x 200 x 40 grid with random pillars and a wall with
   one window, corner to corner, so that the search floods most of the grid (compiled kernel,
   after one warm-up call so JIT compilation is not counted; the per-search setup, one pass
   over the grid, is counted).
2. Wall time of the paths and conflicts stages for a 50-drone, 45-tree forest in a
   1.5 km x 1.5 km x 120 m world at 5 m resolution (`solver generate --kind forest --drones 50
   --obstacles 45 --seed 1`).
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solver.scenario import parse_scenario  # noqa: E402
from solver.scenario.generate import generate  # noqa: E402
from solver.stages.conflicts import ConflictsConfig, find_conflicts  # noqa: E402
from solver.stages.paths import PathsConfig, build_grid, plan_paths  # noqa: E402
from solver.stages.paths.astar_kernel import DIRECTIONS, astar  # noqa: E402
from solver.stages.paths.grid import shifted  # noqa: E402


def pillar_grid(shape=(200, 200, 40), n_pillars=400, seed=0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    nx, ny, nz = shape
    free = np.ones(shape, dtype=bool)
    xs, ys = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    for _ in range(n_pillars):
        cx, cy = rng.uniform(10, nx - 10), rng.uniform(10, ny - 10)
        r = rng.uniform(1.5, 5.0)
        top = int(rng.integers(nz // 2, nz + 1))
        free[((xs - cx) ** 2 + (ys - cy) ** 2 <= r * r)[:, :, None] & (np.arange(nz) < top)] = False
    # a full-height wall across the middle with one window near its far end, so that the search
    # from one corner to the other must flood most of the grid (the hard case for A*)
    free[nx // 2, : ny - 8, :] = False
    free[nx // 2, ny - 8 :, : nz // 4] = False
    return free


def free_edges(free: np.ndarray) -> np.ndarray:
    edges = np.zeros(free.shape, dtype=np.uint32)
    for d, step in enumerate(DIRECTIONS):
        src, dst = shifted(free.shape, tuple(step))
        edges[src] |= (free[src] & free[dst]).astype(np.uint32) << np.uint32(d)
    return edges


def bench_astar(repeats: int = 3) -> dict:
    shape = (200, 200, 40)
    free = pillar_grid(shape)
    edges = free_edges(free)
    flat = free.reshape(-1)
    start = int(np.ravel_multi_index((2, 2, 2), shape))
    goal = int(np.ravel_multi_index((197, 197, 30), shape))
    assert flat[start] and flat[goal]
    args = (
        edges,
        shape,
        5.0,
        (np.array([start]), np.zeros(1)),
        (np.array([goal]), np.zeros(1)),
        (197, 197, 30),
    )
    astar(*args)  # warm-up: JIT compile or load from cache
    rates, times, exps = [], [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = astar(*args, climb_weight=1.0)
        dt = time.perf_counter() - t0
        rates.append(res.expansions / dt)
        times.append(dt)
        exps = res.expansions
    return {
        "grid": "200x200x40",
        "expansions": exps,
        "median_s": statistics.median(times),
        "expansions_per_s": statistics.median(rates),
    }


def bench_forest() -> dict:
    scenario = parse_scenario(generate("forest", 50, 45, 1))
    plan_paths(parse_scenario(generate("forest", 2, 45, 1)), PathsConfig())  # warm-up JIT
    t0 = time.perf_counter()
    grid = build_grid(scenario)
    t_grid = time.perf_counter() - t0
    t0 = time.perf_counter()
    paths = plan_paths(scenario, PathsConfig())
    t_paths = time.perf_counter() - t0
    t0 = time.perf_counter()
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    t_conf = time.perf_counter() - t0
    return {
        "cells": int(np.prod(grid.shape)),
        "grid_s": t_grid,
        "paths_s": t_paths,
        "conflicts_s": t_conf,
        "total_s": t_paths + t_conf,
        "expansions": int(paths.expansions.sum()),
        "boxes": len(conflicts),
    }


def main() -> None:
    print(
        f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}"
    )
    a = bench_astar()
    print(
        f"A* on a {a['grid']} grid: {a['expansions']:,} expansions in {a['median_s']:.3f} s "
        f"(median of 3) = {a['expansions_per_s'] / 1e6:.2f} M expansions/s  (goal >= 1 M/s)"
    )
    f = bench_forest()
    print(
        f"forest, 50 drones, 45 trees, {f['cells']:,} cells: paths {f['paths_s']:.1f} s "
        f"(grid build {f['grid_s']:.1f} s, {f['expansions']:,} expansions), conflicts "
        f"{f['conflicts_s']:.2f} s ({f['boxes']} boxes); paths + conflicts {f['total_s']:.1f} s "
        f"(goal < 30 s)"
    )


if __name__ == "__main__":
    main()
