"""The ``paths`` stage's settings (:class:`PathsConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ...errors import ConfigError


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
    per route. 1 keeps one route (and its flight level's, ``flight_levels``); 0 (auto) gives 2
    to every multirotor and to the drones of a coupling, where the side decides the answer, and
    1 to the other fixed-speed drones. On the
    grid a blocked side ray is a wall of closed cells (:func:`.search._grid_alternatives`). The schedule
    offers a drone its other routes only where it loses time on route 0."""
    grid_searches: int = 4
    """A* searches per route that a grid drone's further routes may take, in all (each is an A*
    on the whole grid, with a wall closed): the best-first search over blocked rays stops there,
    so a grid drone's second route is the shortest found within them."""
    overflight_searches: int = 2
    """Searches, per multirotor, for a route round the obstacles its route flies over: each closes
    the tallest one it still flies over to every height and searches again; the route flown
    alone fastest is kept. A grid search prefers straight diagonal moves over a building to the
    turns round its corner, whose lengths the grid overstates; 0 keeps the grid's
    choice."""
    alternative_weight: float = 0.0
    """Heuristic weight of those searches (>= 1; 1: A* exact on the walled grid; 0: auto, 1
    below ``AUTO_WORK`` grid drones times grid cells and 1.5 from there on). Each route found is
    shortened and, if chosen, pulled tight within its class, so the search decides little more
    than the class: weighted 1.5 it expands far fewer cells (the 50-drone forest's paths 23.0 ->
    9.9 s) and on 13 benchmark scenarios it left 9 makespans the same and moved 4 by -0.17 to
    +0.29 % (docs/stages/paths.md)."""
    flight_levels: bool = True
    """Offer each multirotor of a 3D world one more route: its first route flown at the flight
    level of its heading (:mod:`.flight_levels`: the world's height cut into levels the
    separation apart, one per sector of headings), where it keeps the clearance. Drones that
    meet head on or cross steeply can then pass one over the other. A placement takes such a
    route only where the drone lands earlier on it; the MILP, which weighs the objective, may
    take it where the objective is the same. Only the first route gets one: a level for every
    route gave the 50-drone forest 58,775 boxes against 33,123 and a schedule of 43 s against
    8.5 s, for the same plan (docs/stages/paths.md)."""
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
        if not 0 <= self.overflight_searches <= 8:
            raise ConfigError(f"paths.overflight_searches must be in 0..8, got {self.overflight_searches}")
        if not 1 <= self.grid_searches <= 16:
            raise ConfigError(f"paths.grid_searches must be in 1..16, got {self.grid_searches}")
        if not 0 <= self.candidates <= 8:
            raise ConfigError(f"paths.candidates must be in 0..8 (0: auto), got {self.candidates}")
        if not (0 <= self.arc_margin <= 10):
            raise ConfigError(f"paths.arc_margin must be in [0, 10] m, got {self.arc_margin}")
        if not 1 <= self.join_radius_cells <= 10:
            raise ConfigError(f"paths.join_radius_cells must be in 1..10, got {self.join_radius_cells}")
