r"""Stage ``paths``: shortest clearance-keeping path of every drone.

1. **Occupancy grid.** Cells of edge ``h = world.resolution`` tile the bounds (centred, so the
   margins are equal). A cell is free when its centre keeps the clearance,
   ``sd(centre) >= c`` with ``c = safety.obstacle_clearance``.
2. **Edges.** A move between two free neighbours (26 in 3D, 8 in 2D) is allowed when the segment
   between their centres keeps the clearance too. Because ``sd`` is 1-Lipschitz, a move whose
   ends both have ``sd >= c + |d| h / 2`` is safe; only moves in that thin band around obstacles
   are checked exactly (segment-to-obstacle distance), so the grid path is continuous-safe.
3. **A\*** (:mod:`solver.stages.paths.astar_kernel`) from the cells that the exact start can be joined to
   by a clear straight segment, to the cells joined likewise to the exact goal. Edge cost:
   length plus ``climb_weight`` per metre climbed and ``descent_weight`` per metre descended.
4. **Any-angle shortening** (string pulling): from each kept point, jump to the farthest later
   point of the grid path whose straight segment keeps the clearance (exact distance), then pull
   each interior waypoint toward the segment joining its neighbours as far as the clearance
   allows, and pull the string once more.
5. **Flight path.** Every route of a multirotor gets its corners rounded by the widest circular
   arcs that its legs and the clearance allow (:func:`solver.motion.flightpath.round_corners`): the
   path the later stages time and fly. A fixed-speed drone's flight path is its polyline (its
   own arcs, of its turning radius, come in the trajectory stage).
"""

from __future__ import annotations

from .config import PathsConfig
from .grid import build_grid
from .model import ARC_MARGIN, FloatArray, OccupancyGrid, PathSet, path_length
from .search import flight_paths, plan_paths
from .shorten import shorten

__all__ = [
    "ARC_MARGIN",
    "FloatArray",
    "OccupancyGrid",
    "PathSet",
    "PathsConfig",
    "build_grid",
    "flight_paths",
    "path_length",
    "plan_paths",
    "shorten",
]
