"""Readers of single fields, each naming the field and the value it refuses."""

from __future__ import annotations

import difflib
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ScenarioError
from ..geometry import Box, Cylinder, Obstacle, Sphere
from ..linalg import vec_norm
from .model import (
    COUPLING_KEYS,
    COUPLING_TYPES,
    DRONE_FIELD_DEFAULTS,
    DRONE_FIELDS,
    DRONE_KEYS,
    FIXED_SPEED_FIELDS,
    MOTIONS,
    NAME_PATTERN,
    OBSTACLE_KEYS,
    OBSTACLE_REQUIRED,
    Coupling,
    Drone,
)

# ----------------------------------------------------------------------------------------------
# Field readers
# ----------------------------------------------------------------------------------------------


def type_name(value: Any) -> str:
    if value is None:
        return "nothing (null)"
    if isinstance(value, bool):
        return f"a boolean ({value})"
    if isinstance(value, str):
        return f"text {value!r}" if len(value) < 40 else "text"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (int, float)):
        return f"the number {_short(value)}"
    return type(value).__name__


def _short(value: Any, width: int = 40) -> str:
    """``value`` as text, cut to ``width`` characters (a hostile file's values can be huge)."""
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def check_keys(mapping: dict, allowed, required, where: str) -> None:
    prefix = f"{where}." if where else ""
    for key in mapping:
        if not isinstance(key, str):
            raise ScenarioError(f"{where or 'top level'}: key {key!r} is not text")
        if key not in allowed:
            close = difflib.get_close_matches(key, list(allowed), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(f"unknown key {prefix}{key}{hint}; known keys: {', '.join(allowed)}")
    for key in required:
        if key not in mapping:
            raise ScenarioError(f"missing key {prefix}{key}")


def as_mapping(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} must be a mapping, got {type_name(value)}")
    return value


def as_number(value: Any, where: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number, got {type_name(value)}")
    if isinstance(value, int) and abs(value) > 10**9:  # float() of a 400-digit integer overflows
        raise ScenarioError(f"{where} = {_short(value)} is out of range (|value| <= 1e9)")
    x = float(value)
    if not math.isfinite(x):
        raise ScenarioError(f"{where} must be a finite number, got {value}")
    if abs(x) > 1e9:
        raise ScenarioError(f"{where} = {value} is out of range (|value| <= 1e9)")
    if positive and not x > 0.0:
        raise ScenarioError(f"{where} must be positive, got {value}")
    if nonneg and x < 0.0:
        raise ScenarioError(f"{where} must be zero or positive, got {value}")
    return x


def as_point(value: Any, dimension: int, where: str) -> NDArray[np.float64]:
    if not isinstance(value, list):
        raise ScenarioError(f"{where} must be a list of {dimension} numbers, got {type_name(value)}")
    if len(value) != dimension:
        world = f"{dimension}D world (world.dimension: {dimension})"
        raise ScenarioError(f"{where} has {len(value)} coordinates, a point in this {world} has {dimension}")
    coords = [as_number(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if dimension == 2:
        coords.append(0.0)
    return np.array(coords, dtype=float)


def drone_number(key: str, value: Any, where: str) -> float:
    if key in ("earliest_departure", "latest_departure", "latest_arrival", "v_min"):
        return as_number(value, f"{where}.{key}", nonneg=True)
    return as_number(value, f"{where}.{key}", positive=True)


def obstacle_entry(item: Any, k: int, dimension: int) -> Obstacle:
    where = f"obstacles[{k}]"
    item = as_mapping(item, where)
    kind = item.get("type")
    if kind is None:
        raise ScenarioError(f"missing key {where}.type (one of: {', '.join(OBSTACLE_KEYS)})")
    if not isinstance(kind, str) or kind not in OBSTACLE_KEYS:  # a list is not hashable: test str first
        close = difflib.get_close_matches(str(kind), list(OBSTACLE_KEYS), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(
            f"{where}.type {kind!r} is not a known obstacle type{hint}; "
            f"known types: {', '.join(OBSTACLE_KEYS)}"
        )
    where = f"{where} ({kind})"
    check_keys(item, OBSTACLE_KEYS[kind], OBSTACLE_REQUIRED[kind], where)
    if kind == "cylinder":
        center = as_point(item["center"], 2, f"{where}.center")
        radius = as_number(item["radius"], f"{where}.radius", positive=True)
        if dimension == 2 and ("z_min" in item or "z_max" in item):
            raise ScenarioError(f"{where}: z_min and z_max have no meaning in a 2D world")
        z_min = as_number(item["z_min"], f"{where}.z_min") if "z_min" in item else -math.inf
        z_max = as_number(item["z_max"], f"{where}.z_max") if "z_max" in item else math.inf
        if not z_min < z_max:
            raise ScenarioError(f"{where}: z_min = {z_min:g} is not below z_max = {z_max:g}")
        return Cylinder((float(center[0]), float(center[1])), radius, z_min, z_max)
    if kind == "box":
        lo = as_point(item["min"], dimension, f"{where}.min")
        hi = as_point(item["max"], dimension, f"{where}.max")
        for a in range(dimension):
            if not lo[a] < hi[a]:
                axis = "xyz"[a]
                raise ScenarioError(f"{where}: min.{axis} = {lo[a]:g} is not below max.{axis} = {hi[a]:g}")
        if dimension == 2:
            lo[2], hi[2] = -math.inf, math.inf
        return Box(tuple(float(v) for v in lo), tuple(float(v) for v in hi))
    center = as_point(item["center"], dimension, f"{where}.center")
    radius = as_number(item["radius"], f"{where}.radius", positive=True)
    if dimension == 2:
        # A circle in the plane: the same as an infinite vertical cylinder.
        return Cylinder((float(center[0]), float(center[1])), radius)
    return Sphere((float(center[0]), float(center[1]), float(center[2])), radius)


def drone_entry(item: Any, k: int, dimension: int, defaults: dict) -> Drone:
    where = f"drones[{k}]"
    item = as_mapping(item, where)
    ident = _drone_id(item, where)
    where = f"{where} (id {ident})"
    check_keys(item, DRONE_KEYS, ("start", "goal"), where)
    start = as_point(item["start"], dimension, f"{where}.start")
    goal = as_point(item["goal"], dimension, f"{where}.goal")
    if vec_norm(np.asarray(start, dtype=float) - np.asarray(goal, dtype=float)) < 1e-3:
        # (closer than a millimetre: nothing to fly)
        raise ScenarioError(f"{where}: start and goal are the same point {format_point(start, dimension)}")
    if "motion" in item:
        motion = motion_kind(item["motion"], f"{where}.motion")
    else:
        motion = motion_kind(defaults.get("motion", "multirotor"), "drone_defaults.motion")
    values = _drone_values(item, where, motion, defaults)
    _check_drone_window(values, where)
    return Drone(id=ident, start=start, goal=goal, **values)


def _drone_id(item: dict, where: str) -> str:
    """A drone's ``id``: given, text or an integer, and a plain name."""
    ident = item.get("id")
    if ident is None:
        raise ScenarioError(f"missing key {where}.id")
    if isinstance(ident, bool) or not isinstance(ident, (str, int)):
        raise ScenarioError(f"{where}.id must be text, got {type_name(ident)}")
    ident = str(ident)
    if not NAME_PATTERN.match(ident):
        raise ScenarioError(f"{where}.id {ident!r} is not a plain name: use 1-64 letters, digits, '_' or '-'")
    return ident


def _drone_values(item: dict, where: str, motion: str, defaults: dict) -> dict:
    """The numbers of a drone of kind ``motion``: its own, else ``drone_defaults``', else the
    built-in defaults. A fixed-speed drone's ``speed`` and ``min_turn_radius`` ``R`` become
    ``v_max = speed`` and ``a_max = speed^2 / R``."""
    # a fixed-speed drone has a speed and a turning radius in place of v_max and a_max; the
    # other kind's keys are refused on the drone itself and ignored in drone_defaults
    own, other = (FIXED_SPEED_FIELDS, ("v_max", "a_max", "v_min", "j_max"))
    if motion == "multirotor":
        own, other = ("v_max", "a_max"), FIXED_SPEED_FIELDS
    for key in other:
        if key in item:
            raise ScenarioError(
                f"{where}.{key} has no meaning for a {motion} drone"
                + (" (it flies at its speed; give speed and min_turn_radius)" if motion == "fixed_speed" else
                   " (give v_max and a_max, or motion: fixed_speed)")
            )
    values: dict[str, float] = {}
    for field in tuple(f for f in DRONE_FIELDS if f not in other) + (own if motion == "fixed_speed" else ()):
        if field in item:
            values[field] = drone_number(field, item[field], where)
        elif field in defaults:
            values[field] = drone_number(field, defaults[field], "drone_defaults")
        elif field in DRONE_FIELD_DEFAULTS:
            values[field] = DRONE_FIELD_DEFAULTS[field]
        else:
            raise ScenarioError(f"missing key {where}.{field} (set it here or in drone_defaults)")
    if motion == "fixed_speed":
        speed = values.pop("speed")
        radius = values.pop("min_turn_radius")
        values.update(v_max=speed, a_max=speed * speed / radius, min_turn_radius=radius)
    else:
        values.setdefault("v_min", 0.0)
    values["motion"] = motion
    return values


def _check_drone_window(values: dict, where: str) -> None:
    """``earliest_departure <= latest_departure < latest_arrival`` (strictly after the
    earliest departure) and ``v_min < v_max``."""
    if values["latest_departure"] < values["earliest_departure"]:
        raise ScenarioError(
            f"{where}: latest_departure {values['latest_departure']:g} s is before "
            f"earliest_departure {values['earliest_departure']:g} s"
        )
    if values["latest_arrival"] <= values["earliest_departure"]:
        raise ScenarioError(
            f"{where}: latest_arrival {values['latest_arrival']:g} s is not after "
            f"earliest_departure {values['earliest_departure']:g} s"
        )
    if values.get("v_min", 0.0) >= values["v_max"]:
        raise ScenarioError(
            f"{where}: v_min {values['v_min']:g} m/s is not below v_max {values['v_max']:g} m/s"
        )


def motion_kind(value: Any, where: str) -> str:
    if value not in MOTIONS:
        close = difflib.get_close_matches(str(value), list(MOTIONS), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(f"{where} {value!r} is not a known motion{hint}; known: {', '.join(MOTIONS)}")
    return str(value)


def read_couplings(raw: Any, drones: list[Drone], obstacles: tuple[Obstacle, ...]) -> tuple[Coupling, ...]:
    """The ``couplings`` list: each names its type, two distinct drones and an obstacle index."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise ScenarioError(f"couplings must be a list, got {type_name(raw)}")
    index = {d.id: k for k, d in enumerate(drones)}
    out: list[Coupling] = []
    for k, item in enumerate(raw):
        where = f"couplings[{k}]"
        item = as_mapping(item, where)
        check_keys(item, COUPLING_KEYS, COUPLING_KEYS, where)
        kind = item["type"]
        if kind not in COUPLING_TYPES:
            close = difflib.get_close_matches(str(kind), list(COUPLING_TYPES), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                f"{where}.type {kind!r} is not a known coupling{hint}; known: {', '.join(COUPLING_TYPES)}"
            )
        pair = item["drones"]
        if not isinstance(pair, list) or len(pair) != 2:
            raise ScenarioError(f"{where}.drones must be a list of two drone ids, got {pair!r}")
        ids = []
        for name in pair:
            if str(name) not in index:
                close = difflib.get_close_matches(str(name), list(index), n=1, cutoff=0.6)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ScenarioError(f"{where}.drones: {name!r} is not a drone id{hint}")
            ids.append(index[str(name)])
        if ids[0] == ids[1]:
            raise ScenarioError(f"{where}.drones names drone {pair[0]!r} twice; a coupling joins two drones")
        obstacle = item["obstacle"]
        if isinstance(obstacle, bool) or not isinstance(obstacle, int) or not 0 <= obstacle < len(obstacles):
            raise ScenarioError(
                f"{where}.obstacle must be the index of an obstacle (0..{len(obstacles) - 1}), "
                f"got {obstacle!r}"
                if obstacles
                else f"{where}.obstacle {obstacle!r}: the scenario has no obstacles"
            )
        out.append(Coupling(str(kind), (min(ids), max(ids)), int(obstacle)))
    return tuple(out)


def format_point(p, dimension: int) -> str:
    """``(x, y[, z])`` to 0.1 m, for messages."""
    return "(" + ", ".join(f"{float(v):.1f}" for v in list(p)[:dimension]) + ")"
