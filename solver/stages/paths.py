"""Stage ``paths``: shortest clearance-keeping path of every drone.

1. **Occupancy grid.** Cells of edge ``h = world.resolution`` tile the bounds (centred, so the
   margins are equal). A cell is free when its centre keeps the clearance,
   ``sd(centre) >= c`` with ``c = safety.obstacle_clearance``.
2. **Edges.** A move between two free neighbours (26 in 3D, 8 in 2D) is allowed when the segment
   between their centres keeps the clearance too. Because ``sd`` is 1-Lipschitz, a move whose
   ends both have ``sd >= c + |d| h / 2`` is safe; only moves in that thin band around obstacles
   are checked exactly (segment-to-obstacle distance), so the grid path is continuous-safe.
3. **A\\*** (:mod:`solver.kernels.astar`) from the cells that the exact start can be joined to
   by a clear straight segment, to the cells joined likewise to the exact goal. Edge cost:
   length plus ``climb_weight`` per metre climbed and ``descent_weight`` per metre descended.
4. **Any-angle shortening** (string pulling): from each kept point, jump to the farthest later
   point of the grid path whose straight segment keeps the clearance (exact distance), then pull
   each interior waypoint toward the segment joining its neighbours as far as the clearance
   allows, and pull the string once more.
5. **Flight path.** Every route of a multirotor gets its corners rounded by the widest circular
   arcs that its legs and the clearance allow (:func:`solver.flightpath.round_corners`): the
   path the later stages time and fly. A fixed-speed drone's flight path is its polyline (its
   own arcs, of its turning radius, come in the trajectory stage).
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import os
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, NoPathError
from ..flightpath import FlightPath, polyline_path, round_corners
from ..geometry import Cylinder, Obstacle, Sphere, segment_clearance
from ..kernels.astar import DIRECTIONS, OPPOSITE, astar
from ..pool import process_pool
from ..scenario import Drone, Scenario, format_point, grid_shape

FloatArray = NDArray[np.float64]


ARC_MARGIN = 0.01
"""[m] A fixed-speed drone's tangent-graph disks are this much wider than the clearance: it flies
their arcs exactly, and a chord of ``u`` metres between two samples of the verifier dips
``u^2 / (8 rho)`` inside its arc (under 1 cm up to ``u`` = 6.3 m, 125 m/s at 0.05 s, on a 500 m
disk; 31 m/s on a 30 m one)."""

@dataclass(frozen=True)
class PathsConfig:
    """Settings of the ``paths`` stage."""

    climb_weight: float = 0.0
    """Extra cost per metre climbed, added to the edge length [-], >= 0."""
    descent_weight: float = 0.0
    """Extra cost per metre descended [-], >= 0."""
    heuristic_weight: float = 1.0
    """1 keeps A* optimal; above 1 trades optimality for speed (weighted A*)."""
    shorten: bool = True
    """Any-angle shortening of the grid path; false keeps the raw grid path (an ablation)."""
    refine_sweeps: int = 4
    """Sweeps that pull interior waypoints toward their neighbours' chord (0 to skip)."""
    join_radius_cells: int = 3
    """How far (in cells) to look for free cells to join the exact start and goal to."""
    smoothing_margin: float = 2.0
    """After shortening, each interior waypoint closer than ``obstacle_clearance`` plus this
    margin [m] to an obstacle is pushed straight away from it to that distance, where both its
    segments still keep the clearance: room for the smooth trajectory to round the corner at
    speed instead of grazing the clearance zone. 0 keeps the tightest paths."""
    planner: Literal["astar", "tangent", "auto"] = "auto"
    """``astar``: the grid search and shortening above. ``tangent``: the exact shortest path
    among disks (:mod:`solver.tangent`), for 2D scenarios whose obstacles are all circles, with
    the disks grown by the clearance plus ``smoothing_margin``; a drone whose exact path would
    leave the world's bounds falls back to A*. ``auto``: ``tangent`` where it applies for the
    fixed-speed drones (their lines and arcs follow its arcs) and the drones of a coupling (it
    gives the routes round either side), A* for the other drones (fewer, pushed-off waypoints
    suit the minimum-snap stage better than the arcs' many short chords)."""
    candidates: int = 0
    """Routes per drone that pass the obstacles on different sides (distinct homotopy classes,
    :func:`solver.tangent.route_candidates`); the schedule picks one per drone with one binary
    per route. 1 keeps one route; 0 (auto) gives 2 to every multirotor and to the drones of a
    coupling, where the side decides the answer, and 1 to the other fixed-speed drones. On the
    grid a blocked side ray is a wall of closed cells (:func:`_grid_alternatives`). The schedule
    offers a drone its other routes only where it loses time on route 0."""
    round_corners: bool = True
    """Round every corner of a multirotor's route by a circular arc (the flight path); false
    keeps the polyline, and the drone stops at each corner (an ablation)."""
    arc_margin: float = 0.02
    """The arcs keep this much more than ``obstacle_clearance`` [m]: room for the chords between
    the verifier's samples, which pass inside an arc by up to ``a_max dt^2 / 8``."""
    workers: int = 0
    """Processes for the per-drone searches (0: one per core from 8 drones on; 1: here). The
    paths do not depend on it."""

    unhashed = ("workers",)
    """Settings that change how, not what, the stage computes: left out of the input hash."""

    def __post_init__(self) -> None:
        if not 0 <= self.workers <= 256:
            raise ConfigError(f"paths.workers must be in 0..256 (0: the cores), got {self.workers}")
        if not (self.climb_weight >= 0 and math.isfinite(self.climb_weight)):
            raise ConfigError(f"paths.climb_weight must be >= 0, got {self.climb_weight}")
        if not (self.descent_weight >= 0 and math.isfinite(self.descent_weight)):
            raise ConfigError(f"paths.descent_weight must be >= 0, got {self.descent_weight}")
        if not (self.heuristic_weight >= 1 and math.isfinite(self.heuristic_weight)):
            raise ConfigError(f"paths.heuristic_weight must be >= 1, got {self.heuristic_weight}")
        if not 0 <= self.refine_sweeps <= 100:
            raise ConfigError(f"paths.refine_sweeps must be in 0..100, got {self.refine_sweeps}")
        if not (0 <= self.smoothing_margin <= 1e3):
            raise ConfigError(f"paths.smoothing_margin must be in [0, 1000], got {self.smoothing_margin}")
        if not 0 <= self.candidates <= 8:
            raise ConfigError(f"paths.candidates must be in 0..8 (0: auto), got {self.candidates}")
        if not (0 <= self.arc_margin <= 10):
            raise ConfigError(f"paths.arc_margin must be in [0, 10] m, got {self.arc_margin}")
        if not 1 <= self.join_radius_cells <= 10:
            raise ConfigError(f"paths.join_radius_cells must be in 1..10, got {self.join_radius_cells}")


@dataclass(frozen=True)
class OccupancyGrid:
    """The voxel grid A* searches."""

    origin: FloatArray
    """(3,) [m] centre of cell (0, 0, 0)."""
    cell: float
    """Cell edge [m]."""
    shape: tuple[int, int, int]
    """Cells per axis ``(nx, ny, nz)``; ``nz = 1`` in 2D."""
    free: NDArray[np.bool_]
    """(nx, ny, nz) true where the cell centre keeps the clearance."""
    edges: NDArray[np.uint32]
    """(nx, ny, nz) bit ``d`` set where the move ``DIRECTIONS[d]`` is allowed."""

    def __post_init__(self) -> None:
        if self.free.shape != self.shape or self.edges.shape != self.shape:
            raise ValueError("OccupancyGrid: free and edges must have the grid's shape")

    def centres(self, flat: NDArray[np.int64]) -> FloatArray:
        """Cell centres (k, 3) [m] of flat cell indices (k,)."""
        ijk = np.stack(np.unravel_index(flat, self.shape), axis=1)
        return self.origin + ijk * self.cell

    def nearest_cell(self, point: FloatArray) -> NDArray[np.int64]:
        """(3,) index of the cell whose centre is nearest to ``point``, clipped to the grid."""
        ijk = np.rint((np.asarray(point) - self.origin) / self.cell).astype(np.int64)
        return np.clip(ijk, 0, np.array(self.shape) - 1)


@dataclass(frozen=True)
class PathSet:
    """One path per drone, in scenario order."""

    drone_ids: tuple[str, ...]
    """Drone ids, in scenario order."""
    waypoints: tuple[FloatArray, ...]
    """Per drone, (n_k, 3) [m]: the shortened path, start first, goal last."""
    grid_paths: tuple[FloatArray, ...]
    """Per drone, (m_k, 3) [m]: exact start, the grid cell centres A* chose, exact goal."""
    expansions: NDArray[np.int64]
    """(n_drones,) A* node expansions."""
    astar_cost: FloatArray
    """(n_drones,) [m] A* path cost including climb and descent weights."""
    time_s: FloatArray
    """(n_drones,) [s] wall time per drone (not part of the deterministic results)."""
    alternatives: tuple[tuple[FloatArray, ...], ...] = ()
    """Per drone, further routes (m, 3) [m] in other homotopy classes, shortest first (empty
    tuples, or () for none at all); route 0 of a drone is ``waypoints``."""
    flights: tuple[tuple[FlightPath, ...], ...] = ()
    """Per drone, the flight path of each route, route 0 first (() for none: every route's
    polyline, stopping at its corners)."""

    def __post_init__(self) -> None:
        n = len(self.drone_ids)
        if self.flights and (
            len(self.flights) != n or any(len(f) != len(self.routes(i)) for i, f in enumerate(self.flights))
        ):
            raise ValueError("PathSet.flights: one flight path per route of every drone")
        if self.alternatives and len(self.alternatives) != n:
            raise ValueError("PathSet.alternatives: one tuple per drone")
        for alts in self.alternatives:
            for w in alts:
                if w.ndim != 2 or w.shape[1] != 3 or len(w) < 2:
                    raise ValueError("PathSet: every path is an (n >= 2, 3) array")
        if not (len(self.waypoints) == len(self.grid_paths) == n):
            raise ValueError("PathSet: one waypoint list and one grid path per drone")
        for name in ("expansions", "astar_cost", "time_s"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValueError(f"PathSet.{name} must have shape ({n},)")
        for w in self.waypoints + self.grid_paths:
            if w.ndim != 2 or w.shape[1] != 3 or len(w) < 2:
                raise ValueError("PathSet: every path is an (n >= 2, 3) array")

    @property
    def lengths(self) -> FloatArray:
        """(n_drones,) [m] length of each shortened path."""
        return np.array([path_length(w) for w in self.waypoints])

    def routes(self, i: int) -> tuple[FloatArray, ...]:
        """Every route of drone ``i``: ``waypoints[i]`` first, then its alternatives."""
        return (self.waypoints[i],) + (self.alternatives[i] if self.alternatives else ())

    def flight(self, i: int, route: int = 0) -> FlightPath:
        """The flight path of drone ``i`` on ``route``."""
        if self.flights:
            return self.flights[i][route]
        return polyline_path(self.routes(i)[route], stop_at_corners=True)

    def chosen(self, routes) -> PathSet:
        """The same drones on the given routes (one index per drone): ``waypoints`` and the
        drawn grid paths become those routes, the others the alternatives."""
        routes = [int(r) for r in routes]
        if not self.alternatives or not any(routes):
            return self
        way, grid, alts, flights = [], [], [], []
        for i, r in enumerate(routes):
            all_routes = self.routes(i)
            way.append(all_routes[r])
            grid.append(self.grid_paths[i] if r == 0 else all_routes[r])
            alts.append(tuple(w for q, w in enumerate(all_routes) if q != r))
            if self.flights:
                mine = self.flights[i]
                flights.append((mine[r],) + tuple(f for q, f in enumerate(mine) if q != r))
        return dataclasses.replace(
            self,
            waypoints=tuple(way),
            grid_paths=tuple(grid),
            alternatives=tuple(alts),
            flights=tuple(flights),
        )

    @property
    def raw_lengths(self) -> FloatArray:
        """(n_drones,) [m] length of each grid path."""
        return np.array([path_length(w) for w in self.grid_paths])


def path_length(points: FloatArray) -> float:
    """Length of a polyline (n, 3) [m]: ``sum_k |p_{k+1} - p_k|``."""
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


# ----------------------------------------------------------------------------------------------
# Grid
# ----------------------------------------------------------------------------------------------


def build_grid(scenario: Scenario) -> OccupancyGrid:
    """Occupancy grid and edge mask of the scenario (see the module docstring)."""
    h = scenario.resolution
    dim = scenario.dimension
    shape = grid_shape(scenario.bounds_min, scenario.bounds_max, h, dim)
    extent = scenario.bounds_max - scenario.bounds_min
    origin = scenario.bounds_min + 0.5 * (extent - (np.array(shape) - 1) * h)
    if dim == 2:
        origin = np.array([origin[0], origin[1], 0.0])
    c = scenario.obstacle_clearance
    free = np.ones(shape, dtype=bool)
    slabs = []
    for obs in scenario.obstacles:
        sl = _slab(obs, origin, h, shape, c)
        if sl is None:
            slabs.append(None)
            continue
        centres = _slab_centres(sl, origin, h)
        sd = obs.signed_distance(centres.reshape(-1, 3)).reshape(centres.shape[:3])
        free[sl] &= sd >= c
        slabs.append(sl)

    edges = np.zeros(shape, dtype=np.uint32)
    for d, (dx, dy, dz) in enumerate(DIRECTIONS):
        src, dst = _shifted(shape, (dx, dy, dz))
        if src is None:
            continue
        ok = free[src] & free[dst]
        edges[src] |= ok.astype(np.uint32) << np.uint32(d)

    # Exact checks in the band where a move between two free centres could cut an obstacle.
    half = 0.5 * h * (math.sqrt(3.0) if dim == 3 else math.sqrt(2.0))
    steps = DIRECTIONS * h
    flat_edges = edges.reshape(-1)
    for obs in scenario.obstacles:
        sl = _slab(obs, origin, h, shape, c + half)
        if sl is None:
            continue
        centres = _slab_centres(sl, origin, h)
        sd = obs.signed_distance(centres.reshape(-1, 3)).reshape(centres.shape[:3])
        band = (sd < c + half) & free[sl]
        if not band.any():
            continue
        ijk = np.argwhere(band) + np.array([s.start for s in sl])
        flat = np.ravel_multi_index(ijk.T, shape)
        masks = flat_edges[flat]
        has = ((masks[:, None] >> np.arange(26, dtype=np.uint32)) & 1).astype(bool)
        rows, dirs = np.nonzero(has)
        if rows.size == 0:
            continue
        p0 = origin + ijk[rows] * h
        p1 = p0 + steps[dirs]
        bad = obs.segment_distance(p0, p1) < c
        if not bad.any():
            continue
        rows, dirs = rows[bad], dirs[bad]
        cells = flat[rows]
        strides = np.array([shape[1] * shape[2], shape[2], 1])
        neighbours = cells + DIRECTIONS[dirs] @ strides
        np.bitwise_and.at(flat_edges, cells, ~(np.uint32(1) << dirs.astype(np.uint32)))
        np.bitwise_and.at(flat_edges, neighbours, ~(np.uint32(1) << OPPOSITE[dirs].astype(np.uint32)))
    return OccupancyGrid(origin=origin, cell=h, shape=shape, free=free, edges=edges)


def _slab(obs: Obstacle, origin: FloatArray, h: float, shape, grow: float):
    """Index slices of the cells whose centres lie in the obstacle's box grown by ``grow``."""
    lo, hi = obs.aabb()
    n = np.array(shape)
    with np.errstate(invalid="ignore", over="ignore"):
        a = np.ceil((lo - grow - origin) / h - 1e-9)
        b = np.floor((hi + grow - origin) / h + 1e-9)
    a = np.clip(np.nan_to_num(a, nan=0.0, neginf=0.0, posinf=n - 1), 0, n - 1).astype(np.int64)
    b = np.clip(np.nan_to_num(b, nan=0.0, neginf=-1.0, posinf=n - 1), -1, n - 1).astype(np.int64)
    if np.any(b < a):
        return None
    return tuple(slice(int(a[k]), int(b[k]) + 1) for k in range(3))


def _slab_centres(sl, origin: FloatArray, h: float) -> FloatArray:
    axes = [origin[k] + h * np.arange(sl[k].start, sl[k].stop) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _shifted(shape, d):
    """Slices ``src`` and ``dst`` with ``dst = src + d`` inside the grid (None when empty)."""
    src, dst = [], []
    for n, k in zip(shape, d):
        if n - abs(k) <= 0:
            return None, None
        src.append(slice(max(0, -k), n - max(0, k)))
        dst.append(slice(max(0, k), n - max(0, -k)))
    return tuple(src), tuple(dst)


# ----------------------------------------------------------------------------------------------
# Search
# ----------------------------------------------------------------------------------------------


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
    job = _PathJob(scenario, cfg, grid, disks, frozenset(coupled))
    n = len(scenario.drones)
    workers = cfg.workers or ((os.cpu_count() or 1) if sum(on_grid) >= 8 else 1)
    if workers > 1 and n > 1 and "fork" in mp.get_all_start_methods():
        # forked workers inherit the grid (copy on write) instead of receiving it
        global _JOB
        _JOB = job
        try:
            with process_pool(workers, "paths.workers", "fork") as pool:
                results = []
                for k, res in enumerate(pool.map(_plan_shared, range(n))):
                    results.append(res)
                    if progress is not None:
                        progress(k + 1, n)
        finally:
            _JOB = None
    else:
        results = []
        for k in range(n):
            results.append(job.plan(k))
            if progress is not None:
                progress(k + 1, n)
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
        alts = _grid_alternatives(scenario, grid, drone, cfg, short, count) if count > 1 else ()
        flights = flight_paths(scenario, drone, (short, *alts), cfg)
        return short, raw, n_exp, cost, time.perf_counter() - t0, alts, flights


_JOB: _PathJob | None = None
"""The shared job of a forked pool (set just before the fork)."""


def _plan_shared(k: int) -> tuple:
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
    from ..tangent import route_candidates

    centers, base, grown = disks
    # a station inside a grown disk (it keeps the clearance, not the margin) shrinks that disk
    # to pass through it, never below the clearance
    start, goal = drone.start[:2], drone.goal[:2]
    near = np.minimum(np.linalg.norm(centers - start, axis=1), np.linalg.norm(centers - goal, axis=1))
    # a fixed-speed drone flies the arcs themselves (solver.dubins.fillet), so its disks are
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
        short = _push_off(short, scenario.obstacles, c, cfg.smoothing_margin, bounds)
    return short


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


GRID_SOLVES = 4
"""Searches per route that the grid's alternative routes may take (each is an A* on the whole
grid): the best-first search is cut short, so a grid drone's alternative is the shortest found
within them, not always the second-shortest class."""


def _grid_alternatives(
    scenario: Scenario, grid: OccupancyGrid, drone: Drone, cfg: PathsConfig, first: FloatArray, count: int
) -> tuple[FloatArray, ...]:
    """Up to ``count - 1`` further routes of a grid-planned drone in other homotopy classes.

    The same best-first search over side rays as :func:`solver.tangent.route_candidates`, with
    a blocked ray made a wall on the grid: every cell whose centre lies within one cell of the
    ray (horizontally, at every height) is closed, so no move crosses it. The shortened path of
    each search gives the signature; a search that finds nothing (a wall across a station) is
    skipped.
    """
    from ..tangent import best_first_routes, chord_normal, path_rays

    centres = _obstacle_centres(scenario)
    if not len(centres):
        return ()
    normal = chord_normal(drone.start, drone.goal)
    cells = grid.origin[:2] + np.stack(
        np.meshgrid(np.arange(grid.shape[0]), np.arange(grid.shape[1]), indexing="ij"), axis=-1
    ) * grid.cell

    def wall(k: int, sign: int) -> NDArray[np.bool_]:
        rel = cells - centres[k]
        along = rel @ (sign * normal)
        across = np.abs(rel @ np.array([normal[1], -normal[0]]))
        return (along >= 0) & (across <= grid.cell)

    def solve(blocks: frozenset) -> FloatArray | None:
        shut = np.zeros(grid.shape[:2], dtype=bool)
        for k, sign in blocks:
            shut |= wall(k, sign)
        ix, iy = np.nonzero(shut)
        free = grid.free.copy()
        free[ix, iy, :] = False
        edges = grid.edges.copy()
        edges[ix, iy, :] = 0
        nx, ny, nz = grid.shape
        zs = np.arange(nz)
        for d, (dx, dy, dz) in enumerate(DIRECTIONS):
            # the move d from cell c - (dx, dy, dz) enters the closed cell c: drop it
            sx, sy, sz = ix - dx, iy - dy, zs - dz
            ok = (sx >= 0) & (sx < nx) & (sy >= 0) & (sy < ny)
            zok = (sz >= 0) & (sz < nz)
            if ok.any() and zok.any():
                edges[sx[ok][:, None], sy[ok][:, None], sz[zok][None, :]] &= ~(np.uint32(1) << np.uint32(d))
        walled = dataclasses.replace(grid, free=free, edges=edges)
        try:
            raw, _, _ = _search(scenario, walled, drone, cfg, direct=False)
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
        max_solves=GRID_SOLVES * count,
        order=lambda ray: (float(near_middle[ray[0]]), ray),
    )
    return tuple(found[1:])


def _climb_cost(dz: FloatArray, cfg: PathsConfig) -> FloatArray:
    return cfg.climb_weight * np.maximum(dz, 0.0) + cfg.descent_weight * np.maximum(-dz, 0.0)


def _search(
    scenario: Scenario, grid: OccupancyGrid, drone: Drone, cfg: PathsConfig, direct: bool = True
) -> tuple[FloatArray, float, int]:
    c = scenario.obstacle_clearance
    obstacles = scenario.obstacles
    clear, _ = segment_clearance(obstacles, drone.start[None], drone.goal[None], reach=c)
    if direct and clear[0] >= c:
        pts = np.stack([drone.start, drone.goal])
        length = float(np.linalg.norm(drone.goal - drone.start))
        cost = length + float(_climb_cost(np.array([drone.goal[2] - drone.start[2]]), cfg)[0])
        return pts, cost, 0
    src = _join(scenario, grid, drone, cfg, leaving=True)
    dst = _join(scenario, grid, drone, cfg, leaving=False)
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
    scenario: Scenario, grid: OccupancyGrid, drone: Drone, cfg: PathsConfig, leaving: bool
) -> tuple[NDArray[np.int64], FloatArray]:
    """Free cells near the start (``leaving``) or goal joined to it by a clear segment, and the
    cost of that segment.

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
        ijk = ijk[grid.free[ijk[:, 0], ijk[:, 1], ijk[:, 2]]]
        if len(ijk) == 0:
            continue
        centres = grid.origin + ijk * grid.cell
        seg_start = np.broadcast_to(point, centres.shape)
        clear, _ = segment_clearance(scenario.obstacles, seg_start, centres, reach=c)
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


# ----------------------------------------------------------------------------------------------
# Shortening
# ----------------------------------------------------------------------------------------------


def shorten(
    points: FloatArray, obstacles: tuple[Obstacle, ...], clearance: float, sweeps: int = 4
) -> FloatArray:
    """Any-angle shortening of a polyline: every segment the result gains keeps ``clearance``.

    Each new segment is checked by exact segment-to-obstacle distance,
    ``min_t sd(p(t)) >= clearance``; segments of the input that no shortcut replaces stay as
    they are, so the result keeps whatever clearance the input kept.
    """
    short = _string_pull(points, obstacles, clearance)
    if sweeps > 0 and len(short) > 2:
        short = _string_pull(_pull_tight(short, obstacles, clearance, sweeps), obstacles, clearance)
    return short


def _push_off(
    points: FloatArray, obstacles, clearance: float, margin: float, bounds: tuple[FloatArray, FloatArray]
) -> FloatArray:
    """Move interior waypoints that graze an obstacle's clearance zone out by up to ``margin``,
    staying inside the world ``bounds`` (lo, hi)."""
    pts = points.copy()
    for k in range(1, len(pts) - 1):
        w = pts[k]
        best, nearest = np.inf, None
        for obs in obstacles:
            d = float(obs.signed_distance(w[None])[0])
            if d < best:
                best, nearest = d, obs
        if nearest is None or best >= clearance + margin or best <= 0:
            continue
        q = nearest.closest_point(w[None])[0]
        normal = (w - q) / np.linalg.norm(w - q)
        for frac in (1.0, 0.5, 0.25):
            cand = w + frac * (clearance + margin - best) * normal
            if np.any(cand < bounds[0]) or np.any(cand > bounds[1]):
                continue
            ok = _clear(obstacles, np.stack([pts[k - 1], cand]), np.stack([cand, pts[k + 1]]), clearance)
            if ok.all():
                pts[k] = cand
                break
    return pts


def _clear(obstacles, p0: FloatArray, p1: FloatArray, clearance: float) -> NDArray[np.bool_]:
    dist, _ = segment_clearance(obstacles, p0, p1, reach=clearance)
    return dist >= clearance


def _string_pull(points: FloatArray, obstacles, clearance: float) -> FloatArray:
    n = len(points)
    keep = [0]
    a = 0
    while a < n - 1:
        js = np.arange(a + 1, n)
        ok = _clear(obstacles, np.broadcast_to(points[a], (len(js), 3)), points[js], clearance)
        # Segment a -> a+1 of the input is clear by construction; fall back to it regardless.
        a = int(js[ok].max()) if ok.any() else a + 1
        keep.append(a)
    return points[keep].copy()


_PULL_STEPS = np.linspace(1.0, 0.0, 9)[:-1]


def _pull_tight(points: FloatArray, obstacles, clearance: float, sweeps: int) -> FloatArray:
    """Move each interior waypoint toward the chord of its neighbours while both segments stay clear."""
    pts = points.copy()
    for _ in range(sweeps):
        moved = False
        for k in range(1, len(pts) - 1):
            a, w, b = pts[k - 1], pts[k], pts[k + 1]
            ab = b - a
            denom = float(ab @ ab)
            t = 0.0 if denom == 0.0 else float(np.clip((w - a) @ ab / denom, 0.0, 1.0))
            target = a + t * ab
            if np.linalg.norm(target - w) < 1e-6:
                continue
            cand = w + _PULL_STEPS[:, None] * (target - w)
            m = len(cand)
            ok = _clear(obstacles, np.broadcast_to(a, (m, 3)), cand, clearance) & _clear(
                obstacles, cand, np.broadcast_to(b, (m, 3)), clearance
            )
            if ok.any():
                pts[k] = cand[int(np.argmax(ok))]
                moved = True
        if not moved:
            break
    return pts
