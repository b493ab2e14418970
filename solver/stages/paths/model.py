"""The paths stage's results: the occupancy grid and the path set (its settings are in :mod:`.config`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...motion.flightpath import FlightPath, polyline_path

FloatArray = NDArray[np.float64]


ARC_MARGIN = 0.01
"""[m] A fixed-speed drone's tangent-graph disks are this much wider than the clearance: it flies
their arcs exactly, and a chord of ``u`` metres between two samples of the verifier dips
``u^2 / (8 rho)`` inside its arc (under 1 cm up to ``u`` = 6.3 m, 125 m/s at 0.05 s, on a 500 m
disk; 31 m/s on a 30 m one)."""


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
    """Per drone, further routes (m, 3) [m]: those in other homotopy classes, shortest first,
    then route 0 at its flight level where it has one (:mod:`.flight_levels`; the same plan
    view); empty tuples, or () for none at all. Route 0 of a drone is ``waypoints``."""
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
