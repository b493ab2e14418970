"""The search: A* on the grid, the exact tangent paths of fixed-speed drones among circles,
alternative routes and flight paths (steps 3 and 5 of the stage)."""

from __future__ import annotations

import dataclasses
import math
import os
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...errors import ConfigError, NoPathError
from ...geometry import Cylinder, Sphere, segment_clearance
from ...linalg import mat_mul, vec_norm
from ...motion.flightpath import FlightPath, polyline_path, round_corners
from ...motion.topp import profile
from ...pool import forking, process_pool
from ...scenario import Drone, Scenario, format_point
from .astar_kernel import astar, release_workspace
from .config import PathsConfig
from .flight_levels import level_routes
from .grid import build_grid
from .level import level_path
from .model import ARC_MARGIN, FloatArray, OccupancyGrid, PathSet, path_length
from .shorten import push_off, shorten
from .tighten import tighten

AUTO_WORK = 100e6
"""Grid drones times grid cells from which ``paths.alternative_weight`` 0 (auto) weighs the
searches of the further routes (the 50-drone forest: 108 M; the 30-drone one 65 M)."""


def plan_paths(scenario: Scenario, cfg: PathsConfig, progress=None) -> PathSet:
    """Shortest clearance-keeping path of every drone.

    Parameters
    ----------
    scenario
        The validated problem.
    cfg
        Stage settings.
    progress
        Optional callable ``progress(done, total)`` called after each drone.

    Raises
    ------
    NoPathError
        When a start or goal cannot be joined to the grid, or a goal cannot be reached; names
        the drone.
    """
    disks = _disks(scenario, cfg)
    if cfg.planner == "tangent" and disks is None:
        raise ConfigError(
            "paths.planner=tangent needs a 2D scenario whose obstacles are all circles "
            "(cylinders or spheres); use astar or auto"
        )
    coupled = {i for c in scenario.couplings for i in c.drones}
    on_grid = [
        not (disks is not None and (cfg.planner == "tangent" or d.fixed_speed or k in coupled))
        for k, d in enumerate(scenario.drones)
    ]
    grid = build_grid(scenario) if any(on_grid) else None
    if cfg.alternative_weight == 0:  # auto: exact where the searches are cheap
        searching = [  # grid drones with further routes to find
            on and (cfg.candidates or (2 if k in coupled or not d.fixed_speed else 1)) > 1
            for k, (on, d) in enumerate(zip(on_grid, scenario.drones))
        ]
        work = sum(searching) * (int(np.prod(grid.shape)) if grid is not None else 0)
        cfg = dataclasses.replace(cfg, alternative_weight=1.5 if work >= AUTO_WORK else 1.0)
    job = _PathJob(scenario, cfg, grid, disks, frozenset(coupled))
    n = len(scenario.drones)
    workers = cfg.workers or ((os.cpu_count() or 1) if sum(on_grid) >= 8 else 1)
    if workers > 1 and n > 1 and forking():
        # forked workers inherit the grid (copy on write) instead of receiving it
        global _JOB
        _JOB = job
        try:
            with process_pool(workers, "paths.workers", "fork") as pool:
                results = []
                for k, res in enumerate(pool.map(plan_shared, range(n))):
                    results.append(res)
                    if progress is not None:
                        progress(k + 1, n)
        finally:
            _JOB = None
    else:
        results = []
        try:
            for k in range(n):
                results.append(job.plan(k))
                if progress is not None:
                    progress(k + 1, n)
        finally:
            release_workspace()
    waypoints, grid_paths, expansions, costs, times, alternatives, flights = (list(x) for x in zip(*results))
    return PathSet(
        drone_ids=scenario.drone_ids,
        waypoints=tuple(waypoints),
        grid_paths=tuple(grid_paths),
        expansions=np.array(expansions, dtype=np.int64),
        astar_cost=np.array(costs),
        time_s=np.array(times),
        alternatives=tuple(alternatives) if any(alternatives) else (),
        flights=tuple(flights),
    )


def flight_paths(scenario: Scenario, drone: Drone, routes, cfg: PathsConfig) -> tuple[FlightPath, ...]:
    """The flight path of each route (see the module docstring)."""
    if drone.fixed_speed:
        return tuple(polyline_path(w) for w in routes)
    if not cfg.round_corners:
        return tuple(polyline_path(w, stop_at_corners=True) for w in routes)
    return tuple(
        round_corners(w, scenario.obstacles, scenario.obstacle_clearance, cfg.arc_margin) for w in routes
    )


@dataclass
class _PathJob:
    """What every drone's search shares: the scenario, settings, grid and disks. The grid is
    built here on first need (a tangent-planned drone whose exact path leaves the bounds falls
    back to A*) and then kept."""

    scenario: Scenario
    cfg: PathsConfig
    grid: object
    disks: tuple | None
    coupled: frozenset

    def plan(self, k: int) -> tuple:
        """Drone ``k``'s waypoints, grid path, expansions, A* cost, time [s], alternatives and
        the flight path of every route."""
        scenario, cfg, disks = self.scenario, self.cfg, self.disks
        drone = scenario.drones[k]
        t0 = time.perf_counter()
        count = cfg.candidates or (2 if k in self.coupled or not drone.fixed_speed else 1)
        use = disks is not None and (cfg.planner == "tangent" or drone.fixed_speed or k in self.coupled)
        exact = _tangent_path(scenario, drone, disks, count) if use else None
        if exact is not None:
            flights = flight_paths(scenario, drone, (exact[0], *exact[3]), cfg)
            return exact[0], exact[0], exact[2], exact[1], time.perf_counter() - t0, exact[3], flights
        if self.grid is None:
            self.grid = build_grid(scenario)
        grid = self.grid
        raw, cost, n_exp = _search(scenario, grid, drone, cfg)
        short = _finish(scenario, raw, cfg)
        flown = _Flown(scenario, drone, cfg)
        if cfg.level_path and cfg.shorten and not drone.fixed_speed and len(short) > 2:
            level = level_path(scenario, drone, cfg.smoothing_margin)
            if level is not None:  # its arcs as few corners, like the grid path's (see .level)
                short = flown.fastest([short, _finish(scenario, level, cfg)])
        if cfg.overflight_searches and cfg.shorten and not drone.fixed_speed and scenario.dimension == 3:
            offers = _round_instead(scenario, grid, drone, cfg, short)
            short = flown.fastest([short, *(o[0] for o in offers)])
            n_exp += sum(o[3] for o in offers)  # the work of every search
            for pts, grid_path, grid_cost, _ in offers:  # the grid path the route came from
                if pts is short:
                    raw, cost = grid_path, grid_cost
        alts = _grid_alternatives(scenario, grid, drone, cfg, short, count) if count > 1 else ()
        if cfg.tighten and cfg.shorten and not drone.fixed_speed:
            short, *rest = (flown.fastest([p, _tightened(scenario, p, cfg)]) for p in (short, *alts))
            alts = tuple(rest)
        if cfg.flight_levels and cfg.shorten and not drone.fixed_speed and scenario.dimension == 3:
            alts = alts + level_routes(scenario, drone, short, cfg.smoothing_margin)
        flights = tuple(flown.path(p) for p in (short, *alts))
        return short, raw, n_exp, cost, time.perf_counter() - t0, alts, flights


_JOB: _PathJob | None = None
"""The shared job of a forked pool (set just before the fork)."""


def plan_shared(k: int) -> tuple:
    assert _JOB is not None
    return _JOB.plan(k)


def _disks(scenario: Scenario, cfg: PathsConfig) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """Centres, radii plus clearance, and those plus ``smoothing_margin``, of the obstacles
    when the tangent planner applies; else None."""
    if cfg.planner == "astar" or scenario.dimension != 2:
        return None
    centers, radii = [], []
    for o in scenario.obstacles:
        if isinstance(o, Cylinder | Sphere):
            centers.append(o.center[:2])
            radii.append(o.radius + scenario.obstacle_clearance)
        else:
            return None
    base = np.array(radii, dtype=float)
    return np.array(centers, dtype=float).reshape(-1, 2), base, base + cfg.smoothing_margin


def _tangent_path(
    scenario: Scenario, drone: Drone, disks, count: int = 1
) -> tuple[FloatArray, float, int, tuple[FloatArray, ...]] | None:
    """The exact path as (n, 3) waypoints, its length, the graph's size and up to ``count - 1``
    alternative routes; None when there is none or it leaves the bounds (A* then takes the
    drone). Alternatives that leave the bounds are dropped."""
    from ...geometry.tangent import route_candidates

    centers, base, grown = disks
    # a station inside a grown disk (it keeps the clearance, not the margin) shrinks that disk
    # to pass through it, never below the clearance
    start, goal = drone.start[:2], drone.goal[:2]
    near = np.minimum(np.linalg.norm(centers - start, axis=1), np.linalg.norm(centers - goal, axis=1))
    # a fixed-speed drone flies the arcs themselves (solver.motion.dubins.fillet), so its disks are
    # ARC_MARGIN wider than the clearance, which keeps the chords between the verifier's samples
    # outside it; it cannot turn tighter than its radius: its disks are at least that wide
    if drone.fixed_speed:
        radii = np.clip(near, base, np.maximum(base + ARC_MARGIN, drone.min_turn_radius * 1.001))
    else:
        radii = np.clip(near, base, grown)
    routes = route_candidates(start, goal, centers, radii, max(count, 1))
    lo, hi = scenario.bounds_min[:2], scenario.bounds_max[:2]
    inside = [r for r in routes if not (np.any(r.polyline < lo - 1e-9) or np.any(r.polyline > hi + 1e-9))]
    if not routes or not inside or inside[0] is not routes[0]:
        return None  # none, or the shortest leaves the bounds: the grid takes the drone
    found = routes[0]
    pts = np.column_stack([found.polyline, np.zeros(len(found.polyline))])
    alts = tuple(np.column_stack([r.polyline, np.zeros(len(r.polyline))]) for r in inside[1:count])
    return pts, found.length, found.nodes, alts


def _finish(scenario: Scenario, raw: FloatArray, cfg: PathsConfig) -> FloatArray:
    """The grid path shortened and pushed off the obstacles (as the settings say)."""
    if not cfg.shorten:
        return raw.copy()
    short = shorten(raw, scenario.obstacles, scenario.obstacle_clearance, cfg.refine_sweeps)
    if cfg.smoothing_margin > 0:
        bounds = (scenario.bounds_min, scenario.bounds_max)
        c = scenario.obstacle_clearance
        short = push_off(short, scenario.obstacles, c, cfg.smoothing_margin, bounds)
    return short


def _tightened(scenario: Scenario, pts: FloatArray, cfg: PathsConfig) -> FloatArray:
    """A finished path tightened (:mod:`.tighten`) and pushed off again."""
    if len(pts) <= 2:
        return pts
    bounds = (scenario.bounds_min, scenario.bounds_max)
    c = scenario.obstacle_clearance
    tight = tighten(pts, scenario.obstacles, c, bounds)
    if cfg.smoothing_margin > 0 and tight is not pts:
        tight = push_off(tight, scenario.obstacles, c, cfg.smoothing_margin, bounds)
    return tight


@dataclass
class _Flown:
    """The flight paths of one drone's candidate routes and its time alone along each, each
    built once (a candidate is known by its array object, kept here)."""

    scenario: Scenario
    drone: Drone
    cfg: PathsConfig
    seen: dict = field(default_factory=dict)
    """``id(points)`` -> ``[points, flight path, time alone or None]``."""

    def _entry(self, pts: FloatArray) -> list:
        if id(pts) not in self.seen:
            self.seen[id(pts)] = [pts, flight_paths(self.scenario, self.drone, (pts,), self.cfg)[0], None]
        return self.seen[id(pts)]

    def path(self, pts: FloatArray) -> FlightPath:
        return self._entry(pts)[1]

    def time(self, pts: FloatArray) -> float:
        """[s] the time-optimal flight alone at the drone's limits."""
        entry = self._entry(pts)
        if entry[2] is None:
            path, d = entry[1], self.drone
            entry[2] = profile(path.track(d.v_max, d.a_max), [(s, 0.0) for s in path.stops]).duration
        return entry[2]

    def fastest(self, offers: list[FloatArray]) -> FloatArray:
        """The offer (the first: the grid path) the drone flies alone fastest: the shortest
        polyline is not always the fastest, its corners cost speed. Ties keep the earlier."""
        if all(p is offers[0] for p in offers):
            return offers[0]
        best = offers[0]
        for pts in offers[1:]:
            if self.time(pts) < self.time(best) - 1e-6:
                best = pts
        return best


def _obstacle_centres(scenario: Scenario) -> FloatArray:
    """(m, 2) [m] horizontal centre of every obstacle (where its side rays start)."""
    out = []
    for o in scenario.obstacles:
        if isinstance(o, Cylinder):
            out.append(o.center)
        else:
            lo, hi = o.aabb()
            out.append(0.5 * (lo[:2] + hi[:2]))
    return np.array(out, dtype=float).reshape(-1, 2)


def _grid_alternatives(
    scenario: Scenario, grid: OccupancyGrid, drone: Drone, cfg: PathsConfig, first: FloatArray, count: int
) -> tuple[FloatArray, ...]:
    """Up to ``count - 1`` further routes of a grid-planned drone in other homotopy classes.

    The same best-first search over side rays as :func:`solver.geometry.tangent.route_candidates`, with
    a blocked ray made a wall on the grid: every cell whose centre lies within one cell of the
    ray (horizontally, at every height) is closed, so no move crosses it. The shortened path of
    each search gives the signature; a search that finds nothing (a wall across a station) is
    skipped.
    """
    from ...geometry.tangent import best_first_routes, chord_normal, path_rays

    centres = _obstacle_centres(scenario)
    if not len(centres):
        return ()
    weight = max(cfg.heuristic_weight, cfg.alternative_weight or 1.0)
    weighted = dataclasses.replace(cfg, heuristic_weight=weight)
    normal = chord_normal(drone.start, drone.goal)
    cells = _column_centres(grid)

    def wall(k: int, sign: int) -> NDArray[np.bool_]:
        rel = cells - centres[k]
        along = mat_mul(rel, sign * normal)
        across = np.abs(mat_mul(rel, np.array([normal[1], -normal[0]])))
        return (along >= 0) & (across <= grid.cell)

    def solve(blocks: frozenset) -> FloatArray | None:
        shut = np.zeros(grid.shape[:2], dtype=bool)
        for k, sign in blocks:
            shut |= wall(k, sign)
        try:
            raw, _, _ = _search(scenario, grid, drone, weighted, direct=False, shut=shut)
        except NoPathError:
            return None
        return _finish(scenario, raw, cfg)

    # the side rays nearest the middle of the route first: a conflict is likelier there than
    # near the stations, and few searches are tried on the grid
    middle = first[len(first) // 2, :2] if len(first) > 2 else 0.5 * (first[0, :2] + first[-1, :2])
    near_middle = np.linalg.norm(centres - middle, axis=1)

    found = best_first_routes(
        first,
        solve,
        length=path_length,
        signature=lambda p: path_rays(p[:, :2], centres, normal),
        count=count,
        max_solves=cfg.grid_searches * count,
        order=lambda ray: (float(near_middle[ray[0]]), ray),
    )
    return tuple(found[1:])


def _column_centres(grid: OccupancyGrid) -> FloatArray:
    """(nx, ny, 2) [m] the horizontal centre of every grid column."""
    return grid.origin[:2] + np.stack(
        np.meshgrid(np.arange(grid.shape[0]), np.arange(grid.shape[1]), indexing="ij"), axis=-1
    ) * grid.cell


def _over(xy: FloatArray, lo: FloatArray, hi: FloatArray, grow: float) -> NDArray[np.bool_]:
    """Which horizontal points ``xy`` (..., 2) [m] lie over the box ``lo``-``hi``'s footprint
    grown by ``grow`` [m]."""
    return np.all((xy >= lo[:2] - grow) & (xy <= hi[:2] + grow), axis=-1)


def overflown(scenario: Scenario, pts: FloatArray, skip: tuple[int, ...] = ()) -> int | None:
    """The obstacle the polyline ``pts`` (n, 3) [m] flies over highest: the tallest (not in
    ``skip``, and low enough to be flown over: its top and the clearance below the world's)
    above whose footprint, its bounding box's grown by the clearance, a point of the polyline
    lies (sampled every half cell); None where it flies over none."""
    c = scenario.obstacle_clearance
    seg = np.diff(pts, axis=0)
    steps = np.maximum(np.ceil(np.sqrt((seg * seg).sum(axis=1)) / (0.5 * scenario.resolution)).astype(int), 1)
    samples = np.concatenate(
        [pts[i] + np.linspace(0.0, 1.0, n + 1)[:, None] * seg[i] for i, n in enumerate(steps)]
    )
    best, best_top = None, -math.inf
    for k, o in enumerate(scenario.obstacles):
        lo, hi = o.aabb()
        if k in skip or hi[2] + c >= scenario.bounds_max[2] or hi[2] <= best_top:
            continue
        if np.any(_over(samples[:, :2], lo, hi, c) & (samples[:, 2] >= hi[2])):
            best, best_top = k, float(hi[2])
    return best


def _round_instead(
    scenario: Scenario, grid: OccupancyGrid, drone: Drone, cfg: PathsConfig, first: FloatArray
) -> list[tuple[FloatArray, FloatArray, float, int]]:
    """Routes round the obstacles the finished path ``first`` flies over, tallest first (see
    ``paths.overflight_searches``): each search closes one more of them to every height (the
    grid columns within half a cell of its footprint grown by the clearance) and finishes its
    grid path as the first one was. An obstacle over whose footprint a station lies is never
    closed (the station could not be joined to the grid); a search that finds nothing ends the
    list. Per route: the finished path, its grid path, the grid path's A* cost and the search's
    expansions."""
    cells = _column_centres(grid)
    grow = scenario.obstacle_clearance + 0.5 * grid.cell
    boxes = [o.aabb() for o in scenario.obstacles]
    stations = tuple(
        k for k, (lo, hi) in enumerate(boxes)
        if _over(np.stack([drone.start[:2], drone.goal[:2]]), lo, hi, grow).any()
    )
    shut = np.zeros(grid.shape[:2], dtype=bool)
    offers, closed, pts = [], (), first
    for _ in range(cfg.overflight_searches):
        k = overflown(scenario, pts, closed + stations)
        if k is None:
            break
        closed = (*closed, k)
        lo, hi = boxes[k]
        shut |= _over(cells, lo, hi, grow)
        try:
            raw, cost, n_exp = _search(scenario, grid, drone, cfg, direct=False, shut=shut)
        except NoPathError:
            break
        pts = _finish(scenario, raw, cfg)
        offers.append((pts, raw, cost, n_exp))
    return offers


def _climb_cost(dz: FloatArray, cfg: PathsConfig) -> FloatArray:
    return cfg.climb_weight * np.maximum(dz, 0.0) + cfg.descent_weight * np.maximum(-dz, 0.0)


def _search(
    scenario: Scenario,
    grid: OccupancyGrid,
    drone: Drone,
    cfg: PathsConfig,
    direct: bool = True,
    shut: NDArray[np.bool_] | None = None,
) -> tuple[FloatArray, float, int]:
    """The grid path of ``drone`` (or the straight segment where it is clear and ``direct``),
    its cost and the expansions, with the columns ``shut`` (nx, ny) closed at every height."""
    c = scenario.obstacle_clearance
    obstacles = scenario.obstacles
    clear, _ = segment_clearance(obstacles, drone.start[None], drone.goal[None], reach=c, floor=c)
    if direct and clear[0] >= c:
        pts = np.stack([drone.start, drone.goal])
        length = vec_norm(drone.goal - drone.start)
        cost = length + float(_climb_cost(np.array([drone.goal[2] - drone.start[2]]), cfg)[0])
        return pts, cost, 0
    src = _join(scenario, grid, drone, cfg, leaving=True, shut=shut)
    dst = _join(scenario, grid, drone, cfg, leaving=False, shut=shut)
    result = astar(
        grid.edges,
        grid.shape,
        grid.cell,
        src,
        dst,
        tuple(int(v) for v in grid.nearest_cell(drone.goal)),
        cfg.climb_weight,
        cfg.descent_weight,
        cfg.heuristic_weight,
        shut,
    )
    if not math.isfinite(result.cost):
        raise NoPathError(
            f"drone {drone.id}: goal {format_point(drone.goal, scenario.dimension)} cannot be reached "
            f"from start {format_point(drone.start, scenario.dimension)} keeping "
            f"{scenario.distance_words('clearance')} clearance (safety.obstacle_clearance): it is "
            f"walled off ({result.expansions} cells searched)"
        )
    pts = np.concatenate([drone.start[None], grid.centres(result.cells), drone.goal[None]])
    return pts, result.cost, result.expansions


def _join(
    scenario: Scenario,
    grid: OccupancyGrid,
    drone: Drone,
    cfg: PathsConfig,
    leaving: bool,
    shut: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.int64], FloatArray]:
    """Free cells near the start (``leaving``) or goal, outside the columns ``shut``, joined to
    it by a clear segment, and the cost of that segment.

    Raises
    ------
    NoPathError
        When no free cell within ``cfg.join_radius_cells`` can be joined.
    """
    point = drone.start if leaving else drone.goal
    c = scenario.obstacle_clearance
    centre = grid.nearest_cell(point)
    n = np.array(grid.shape)
    for r in range(1, cfg.join_radius_cells + 1):
        lo = np.maximum(centre - r, 0)
        hi = np.minimum(centre + r, n - 1)
        axes = [np.arange(lo[k], hi[k] + 1) for k in range(3)]
        ijk = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        open_ = grid.free[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
        if shut is not None:
            open_ &= ~shut[ijk[:, 0], ijk[:, 1]]
        ijk = ijk[open_]
        if len(ijk) == 0:
            continue
        centres = grid.origin + ijk * grid.cell
        seg_start = np.broadcast_to(point, centres.shape)
        clear, _ = segment_clearance(scenario.obstacles, seg_start, centres, reach=c, floor=c)
        ok = clear >= c
        if not ok.any():
            continue
        ijk, centres = ijk[ok], centres[ok]
        dz = centres[:, 2] - point[2] if leaving else point[2] - centres[:, 2]
        cost = np.linalg.norm(centres - point, axis=1) + _climb_cost(dz, cfg)
        return np.ravel_multi_index(ijk.T, grid.shape).astype(np.int64), cost
    raise NoPathError(
        f"drone {drone.id}: {'start' if leaving else 'goal'} {format_point(point, scenario.dimension)} "
        f"cannot be joined to the free grid: no free cell within {cfg.join_radius_cells} cells is "
        f"reachable by a straight segment that keeps {scenario.distance_words('clearance')} "
        "clearance; try a finer world.resolution"
    )
