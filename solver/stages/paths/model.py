"""The paths stage's settings and results: the occupancy grid and the path set."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ...errors import ConfigError
from ...motion.flightpath import FlightPath, polyline_path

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
    tighten: bool = True
    """After shortening, tighten the path to the locally shortest one on its side of every
    obstacle (:mod:`.tighten`: convex steps, each checked exactly), before the push-off."""
    join_radius_cells: int = 3
    """How far (in cells) to look for free cells to join the exact start and goal to."""
    smoothing_margin: float = 2.0
    """After shortening, each interior waypoint closer than ``obstacle_clearance`` plus this
    margin [m] to an obstacle is pushed straight away from it to that distance, where both its
    segments still keep the clearance: room for the smooth trajectory to round the corner at
    speed instead of grazing the clearance zone. 0 keeps the tightest paths."""
    planner: Literal["astar", "tangent", "auto"] = "auto"
    """``astar``: the grid search and shortening above. ``tangent``: the exact shortest path
    among disks (:mod:`solver.geometry.tangent`), for 2D scenarios whose obstacles are all circles, with
    the disks grown by the clearance plus ``smoothing_margin``; a drone whose exact path would
    leave the world's bounds falls back to A*. ``auto``: ``tangent`` where it applies for the
    fixed-speed drones (their lines and arcs follow its arcs) and the drones of a coupling (it
    gives the routes round either side), A* for the other drones (fewer, pushed-off waypoints
    suit the minimum-snap stage better than the arcs' many short chords)."""
    candidates: int = 0
    """Routes per drone that pass the obstacles on different sides (distinct homotopy classes,
    :func:`solver.geometry.tangent.route_candidates`); the schedule picks one per drone with one binary
    per route. 1 keeps one route; 0 (auto) gives 2 to every multirotor and to the drones of a
    coupling, where the side decides the answer, and 1 to the other fixed-speed drones. On the
    grid a blocked side ray is a wall of closed cells (:func:`.search._grid_alternatives`). The schedule
    offers a drone its other routes only where it loses time on route 0."""
    grid_searches: int = 4
    """A* searches per route that a grid drone's further routes may take, in all (each is an A*
    on the whole grid, with a wall closed): the best-first search over blocked rays stops there,
    so a grid drone's second route is the shortest found within them."""
    alternative_weight: float = 0.0
    """Heuristic weight of those searches (>= 1; 1: A* exact on the walled grid; 0: auto, 1
    below ``AUTO_WORK`` grid drones times grid cells and 1.5 from there on). Each route found is
    shortened and, if chosen, pulled tight within its class, so the search decides little more
    than the class: weighted 1.5 it expands far fewer cells (the 50-drone forest's paths 23.0 ->
    9.9 s) and on 13 benchmark scenarios it left 9 makespans the same and moved 4 by -0.17 to
    +0.29 % (docs/stages/paths.md)."""
    level_path: bool = False
    """Offer each multirotor on the grid its level path (:mod:`.level`: the exact shortest path
    in the plane among the obstacles its even climb meets, grown by the clearance plus
    ``smoothing_margin``), kept where it is shorter than the shortened grid path and keeps the
    clearance. Off by default: it shortens the swap's paths by up to 0.7 % (flown over the
    bound 1.051 -> 1.040), but on the 50-drone forest it gains 0.07 % and its paths cost the
    schedule a repair round (16 s -> 62 s, the trajectory stage 1 s -> 59 s)."""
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
        w = self.alternative_weight
        if not (w == 0 or (w >= 1 and math.isfinite(w))):
            raise ConfigError(f"paths.alternative_weight must be >= 1 (0: auto), got {w}")
        if not 1 <= self.grid_searches <= 16:
            raise ConfigError(f"paths.grid_searches must be in 1..16, got {self.grid_searches}")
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
