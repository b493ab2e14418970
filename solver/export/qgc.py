"""QGroundControl missions (``.plan``, JSON): waypoints at the key points, the planned speeds.

A mission flies from waypoint to waypoint in straight lines at a set speed; it cannot carry the
plan's timing exactly, so the plan's separation holds only if every drone is flown as timed
(:data:`NOTE`, written into each file and printed).

Each drone's key points (the timetable its verified flight passes) are thinned first: a key
point is left out when flying straight at constant speed from the last waypoint kept to the next
one passes every left-out point at its planned time within ``tolerance`` [m] (space and time
together, so a hover or a change of speed stays a waypoint). The mission is then

* a take-off (``MAV_CMD_NAV_TAKEOFF``, 22) to the start, at least :data:`GROUND` above the ground;
* a waypoint (``MAV_CMD_NAV_WAYPOINT``, 16) at the start (as high), held until the drone's
  departure in plan time (every mission is started at once, at plan time 0; the take-off's own
  time comes on top), and one at each kept key point, held for the hovers there; before each leg a
  speed change
  (``MAV_CMD_DO_CHANGE_SPEED``, 178, ground speed) to the leg's length over its planned time,
  where it differs from the last;
* at a goal below :data:`GROUND`, a waypoint that high over it (held for a hover there), then a
  landing (``MAV_CMD_NAV_LAND``, 21).

Positions are turned into latitude and longitude about the origin given (:mod:`.geodetic`; the
scenario's x east, y north, z up, the origin at the scenario's (0, 0, 0), its altitude that of
the ground the drones start from), altitudes relative to the home position (frame 3,
``MAV_FRAME_GLOBAL_RELATIVE_ALT``), the planned home below the start at the origin's altitude.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .geodetic import enu_to_geodetic
from .source import KeyPoints

FloatArray = NDArray[np.float64]
NOTE = (
    "A mission cannot carry the plan's timing: the plan's separation holds only if every drone "
    "is flown as timed (each at its departure, at the planned speeds)."
)
GROUND = 1.0
"""[m] The least height of the take-off and of the waypoints at the start and over a goal on the
ground (below it, the goal is a landing)."""
HOVER = 1e-3
"""[m] A leg shorter than this is a hover: its time is held at the waypoint."""
TAKEOFF, WAYPOINT, LAND, CHANGE_SPEED = 22, 16, 21, 178
RELATIVE_ALT, MISSION = 3, 2
"""MAV_FRAME_GLOBAL_RELATIVE_ALT (positions), MAV_FRAME_MISSION (commands)."""
PX4, QUADROTOR = 12, 2
"""MAV_AUTOPILOT_PX4, MAV_TYPE_QUADROTOR."""


def thin(keys: KeyPoints, tolerance: float) -> list[int]:
    """Indices of the key points kept (the first and the last always): from each kept point the
    farthest next one such that constant-velocity motion between the two passes every point in
    between within ``tolerance`` [m] of it at its time."""
    t, p = keys.t, keys.p
    kept, i, m = [0], 0, len(t)
    while i < m - 1:
        j = i + 1
        while j + 1 < m and t[j + 1] - t[i] > 1e-9:
            k = np.arange(i + 1, j + 1)
            frac = (t[k] - t[i]) / (t[j + 1] - t[i])
            line = p[i] + frac[:, None] * (p[j + 1] - p[i])
            if np.sqrt(((line - p[k]) ** 2).sum(axis=1)).max() > tolerance:
                break
            j += 1
        kept.append(j)
        i = j
    return kept


def _item(seq: int, command: int, params: list[Any], altitude: float | None = None) -> dict[str, Any]:
    frame = RELATIVE_ALT if altitude is not None else MISSION
    item: dict[str, Any] = {
        "autoContinue": True, "command": command, "doJumpId": seq, "frame": frame, "params": params,
        "type": "SimpleItem",
    }
    if altitude is not None:
        item.update({"AMSLAltAboveTerrain": None, "Altitude": altitude, "AltitudeMode": 1})
    return item


def mission(
    keys: KeyPoints, origin: tuple[float, float, float], tolerance: float, drone: str
) -> dict[str, Any]:
    """The ``.plan`` document of one drone's key points about ``origin`` (lat deg, lon deg, alt m)."""
    kept = thin(keys, tolerance)
    t, p = keys.t[kept], keys.p[kept]
    geo = enu_to_geodetic(p, *origin)
    lat, lon, rel = geo[:, 0], geo[:, 1], geo[:, 2] - origin[2]
    holds = np.zeros(len(kept))
    holds[0] = t[0]  # the mission's clock is the plan's: wait at the start until the departure
    stops = [0]  # the waypoints: kept points that are not the end of a hover
    speeds = [np.nan]
    for j in range(1, len(kept)):
        length = float(np.linalg.norm(p[j] - p[j - 1]))
        if length < HOVER:
            holds[stops[-1]] += t[j] - t[j - 1]
            continue
        stops.append(j)
        speeds.append(length / (t[j] - t[j - 1]))
    items: list[dict[str, Any]] = []

    def add(command: int, params: list[Any], altitude: float | None = None) -> None:
        items.append(_item(len(items) + 1, command, params, altitude))

    # the take-off and the start at least GROUND above the ground (a start on it: 1 m up)
    add(TAKEOFF, [0, 0, 0, None, lat[0], lon[0], max(rel[0], GROUND)], max(rel[0], GROUND))
    current = np.nan
    last = stops[-1]
    for n, j in enumerate(stops):
        if n > 0 and not abs(speeds[n] - current) <= 1e-9 * current:
            current = speeds[n]
            add(CHANGE_SPEED, [1, current, -1, 0, 0, 0, 0])
        landing = j == last and n > 0 and p[j, 2] < GROUND
        height = max(rel[j], GROUND) if n == 0 or landing else rel[j]
        add(WAYPOINT, [float(holds[j]), 0, 0, None, lat[j], lon[j], height], height)
        if landing:  # over the goal (held for a hover there), then down
            add(LAND, [0, 0, 0, None, lat[j], lon[j], rel[j]], rel[j])
    fastest = max((s for s in speeds if np.isfinite(s)), default=1.0)
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "solver",
        "mission": {
            "version": 2,
            "firmwareType": PX4,
            "vehicleType": QUADROTOR,
            "cruiseSpeed": fastest,
            "hoverSpeed": fastest,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [float(lat[0]), float(lon[0]), float(origin[2])],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
        "solver_note": {
            "drone": drone, "note": NOTE, "departure_s": float(t[0]), "arrival_s": float(t[-1]),
            "tolerance_m": tolerance, "key_points": len(keys.t), "waypoints": len(stops),
        },
    }
