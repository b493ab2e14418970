"""The problem a scenario file states: every block but the analyses (``sensitivity``, ``study``),
checked and frozen; the variants of those analyses are problems too (:mod:`.variants`)."""

from __future__ import annotations

import difflib
import json
import math
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from ..errors import ScenarioError
from .fields import (
    as_mapping,
    as_number,
    as_point,
    check_keys,
    drone_entry,
    drone_number,
    format_point,
    motion_kind,
    obstacle_entry,
    read_couplings,
    type_name,
)
from .model import (
    BOUNDS_KEYS,
    DEFAULT_KEYS,
    LANGS,
    MAX_DRONES,
    MAX_GRID_CELLS,
    MAX_OBSTACLES,
    MAX_TEXT,
    NAME_PATTERN,
    OBJECTIVES,
    PARAMETER_NAME,
    PARAMETER_REF,
    REPORT_KEYS,
    REQUIRED_TOP,
    SAFETY_KEYS,
    STUDY_KEYS,
    TOP_KEYS,
    WORLD_KEYS,
    Drone,
    Scenario,
)


def parse_problem(data: Any) -> Scenario:
    """Validate a parsed YAML document and build a :class:`Scenario` of its problem: every block
    but ``sensitivity`` and ``study``, which :func:`solver.scenario.loading.parse_scenario` adds
    (they build on this function: their variants are problems).

    Checks, each raising :class:`ScenarioError` that names the field and the value: a mapping at
    the top, missing and unknown keys (with the nearest known key), types, finite numbers,
    positive speeds, accelerations, radii and resolution, ordered bounds, obstacle types,
    point dimensions, unique drone ids, stations inside the bounds and clear of obstacles by
    ``obstacle_clearance``, a plain ``name``, and a grid that fits in memory.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"the top level must be a mapping of keys, got {type_name(data)}")
    check_keys(data, TOP_KEYS, REQUIRED_TOP, "")
    given = data
    data = substitute_parameters(data)

    name, description = _name_block(data)
    dimension, lo, hi, resolution = _world_block(data["world"])

    safety = as_mapping(data["safety"], "safety")
    check_keys(safety, SAFETY_KEYS, SAFETY_KEYS, "safety")
    clearance = as_number(safety["obstacle_clearance"], "safety.obstacle_clearance", nonneg=True)
    separation = as_number(safety["separation"], "safety.separation", nonneg=True)

    _check_grid_size(lo, hi, resolution, dimension)

    defaults = _defaults_block(data.get("drone_defaults") or {})
    obstacles = _obstacles_block(data.get("obstacles") or [], dimension)
    drones = _drones_block(data["drones"], dimension, defaults)

    couplings = read_couplings(data.get("couplings"), drones, obstacles)
    objective = parse_objective(data.get("objective", "makespan"), "objective", ScenarioError)
    report_lang, report_title = _report_block(data.get("report"))
    problem = {k: v for k, v in given.items() if k not in STUDY_KEYS}  # ${name} kept, for variants
    try:
        source = json.dumps(problem, sort_keys=True, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError):  # a value JSON cannot hold: variants use the resolved form
        source = ""

    scenario = Scenario(
        name=name,
        description=description.strip(),
        dimension=dimension,
        bounds_min=lo,
        bounds_max=hi,
        resolution=resolution,
        obstacle_clearance=clearance,
        separation=separation,
        obstacles=obstacles,
        drones=tuple(drones),
        objective=objective,
        couplings=couplings,
        report_lang=report_lang,
        report_title=report_title,
        settings=_settings_block(data.get("settings")),
        source=source,
    )
    for k, drone in enumerate(scenario.drones):
        for name in ("start", "goal"):
            _check_station(scenario, k, drone, name)
    return scenario


def _name_block(data: dict) -> tuple[str, str]:
    """``name`` (a plain name: it names the output folder) and ``description`` (text, '' when
    missing)."""
    name = data["name"]
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ScenarioError(
            f"name {name!r} is not a plain name: use 1-64 letters, digits, '_' or '-' "
            "(it names the output folder)"
        )
    description = data.get("description", "")
    if description is None:
        description = ""
    if not isinstance(description, str):
        raise ScenarioError(f"description must be text, got {type_name(description)}")
    if len(description) > MAX_TEXT:
        raise ScenarioError(f"description has {len(description):,} characters; at most {MAX_TEXT:,}")
    return name, description


def _world_block(value: Any) -> tuple[int, NDArray[np.float64], NDArray[np.float64], float]:
    """The ``world`` block: its dimension (2 or 3), bounds ``min < max`` on every axis [m] and
    grid resolution [m]."""
    world = as_mapping(value, "world")
    check_keys(world, WORLD_KEYS, ("bounds", "resolution"), "world")
    dimension = world.get("dimension", 3)
    if isinstance(dimension, bool) or dimension not in (2, 3):
        raise ScenarioError(f"world.dimension must be 2 or 3, got {dimension!r}")
    bounds = as_mapping(world["bounds"], "world.bounds")
    check_keys(bounds, BOUNDS_KEYS, BOUNDS_KEYS, "world.bounds")
    lo = as_point(bounds["min"], dimension, "world.bounds.min")
    hi = as_point(bounds["max"], dimension, "world.bounds.max")
    for k in range(dimension):
        if not lo[k] < hi[k]:
            axis = "xyz"[k]
            raise ScenarioError(f"world.bounds: min.{axis} = {lo[k]:g} is not below max.{axis} = {hi[k]:g}")
    resolution = as_number(world["resolution"], "world.resolution", positive=True)
    return dimension, lo, hi, resolution


def _defaults_block(value: Any) -> dict:
    """The ``drone_defaults`` mapping, each of its values checked as a drone's would be."""
    defaults = as_mapping(value, "drone_defaults")
    check_keys(defaults, DEFAULT_KEYS, (), "drone_defaults")
    for key, item in defaults.items():
        if key == "motion":
            motion_kind(item, "drone_defaults.motion")
        else:
            drone_number(key, item, "drone_defaults")
    return defaults


def _obstacles_block(value: Any, dimension: int) -> tuple:
    """The ``obstacles`` list (at most ``MAX_OBSTACLES``), each obstacle checked."""
    if not isinstance(value, list):
        raise ScenarioError(f"obstacles must be a list, got {type_name(value)}")
    if len(value) > MAX_OBSTACLES:
        raise ScenarioError(f"obstacles: {len(value):,} obstacles; at most {MAX_OBSTACLES:,}")
    return tuple(obstacle_entry(item, k, dimension) for k, item in enumerate(value))


def _drones_block(value: Any, dimension: int, defaults: dict) -> list[Drone]:
    """The ``drones`` list: 1 to ``MAX_DRONES`` drones, each checked, with unique ids."""
    if not isinstance(value, list) or not value:
        raise ScenarioError(
            f"drones must be a non-empty list, got {type_name(value)}"
            if not isinstance(value, list)
            else "drones is empty: a scenario needs at least one drone"
        )
    if len(value) > MAX_DRONES:
        raise ScenarioError(
            f"drones: {len(value):,} drones; at most {MAX_DRONES:,} (the pairwise conflict "
            "search and the schedule grow with the square of the fleet)"
        )
    drones: list[Drone] = []
    seen_ids: dict[str, int] = {}
    for k, item in enumerate(value):
        drone = drone_entry(item, k, dimension, defaults)
        if drone.id in seen_ids:
            raise ScenarioError(
                f"drones[{k}]: id {drone.id!r} is already used by drones[{seen_ids[drone.id]}]"
            )
        seen_ids[drone.id] = k
        drones.append(drone)
    return drones


def _settings_block(value: Any) -> tuple[str, ...]:
    """``{section: {key: value}}`` as ``section.key=value`` items (checked by the runner)."""
    if value is None:
        return ()
    block = as_mapping(value, "settings")
    out = []
    for section, items in block.items():
        for key, item in as_mapping(items, f"settings.{section}").items():
            if isinstance(item, (dict, list)):
                raise ScenarioError(f"settings.{section}.{key} must be a plain value, got {type_name(item)}")
            if isinstance(item, str):
                text = item  # as --set takes it: text settings are read as given
            else:
                text = yaml.safe_dump(item, default_flow_style=True).strip()
                text = text[: -len("...")].strip() if text.endswith("...") else text
            out.append(f"{section}.{key}={text}")
    return tuple(out)


def substitute_parameters(data: dict) -> dict:
    """The document with every ``${name}`` replaced by the value of ``parameters.name``.

    Only a document with a ``parameters`` block is touched (elsewhere ``${...}`` is plain
    text). A string that is exactly ``${name}`` takes the value itself, so a number stays a
    number; in a longer string the value's text is put in and the string stays text. The
    ``parameters`` block is left out of the result; ``report`` and ``sensitivity`` are kept as
    they are.

    Raises
    ------
    ScenarioError
        For a ``parameters`` block that is not a mapping of names to single values, or a
        ``${name}`` that it does not declare (naming where it is used).
    """
    block = data.get("parameters")
    if block is None:
        return dict(data)
    block = as_mapping(block, "parameters")
    values: dict[str, Any] = {}
    for name, value in block.items():
        if not isinstance(name, str) or not PARAMETER_NAME.match(name):
            raise ScenarioError(f"parameters: {name!r} is not a plain name (letters, digits, '_')")
        if isinstance(value, (dict, list)) or value is None:
            raise ScenarioError(f"parameters.{name} must be a single number, word or boolean, got {value!r}")
        values[name] = value

    def walk(node: Any, where: str) -> Any:
        if isinstance(node, dict):
            return {k: walk(v, f"{where}.{k}" if where else str(k)) for k, v in node.items()}
        if isinstance(node, list):
            return [walk(v, f"{where}[{k}]") for k, v in enumerate(node)]
        if isinstance(node, str) and "${" in node:
            for name in PARAMETER_REF.findall(node):
                if name not in values:
                    known = ", ".join(values) or "none"
                    raise ScenarioError(
                        f"{where}: ${{{name}}} is not declared in parameters (declared: {known})"
                    )
            whole = PARAMETER_REF.fullmatch(node.strip())
            if whole:
                return values[whole.group(1)]
            return PARAMETER_REF.sub(lambda m: str(values[m.group(1)]), node)
        return node

    out = {k: walk(v, k) for k, v in data.items() if k != "parameters" and k not in STUDY_KEYS}
    return out | {k: data[k] for k in STUDY_KEYS if k in data}


def _report_block(value: Any) -> tuple[str | None, str]:
    if value is None:
        return None, ""
    block = as_mapping(value, "report")
    check_keys(block, REPORT_KEYS, (), "report")
    lang = block.get("lang")
    if lang is not None and lang not in LANGS:
        raise ScenarioError(f"report.lang must be one of {', '.join(LANGS)}, got {lang!r}")
    title = block.get("title", "") or ""
    if not isinstance(title, str):
        raise ScenarioError(f"report.title must be text, got {type_name(title)}")
    return lang, title.strip()


def parse_objective(value: Any, where: str, error: type[Exception] = ScenarioError) -> str:
    """Normalise an objective: a name, a mapping ``{name: weight}`` or ``"name:w,name:w"``.

    Returns the canonical text: a bare name for a single objective of weight 1, otherwise
    ``"name:w,..."`` in the order of :data:`OBJECTIVES`.

    Raises
    ------
    error
        For an unknown name, a weight that is not a positive finite number, or no term at all.
    """
    weights = objective_weights(value, where, error)
    if len(weights) == 1 and next(iter(weights.values())) == 1.0:
        return next(iter(weights))
    return ",".join(f"{k}:{weights[k]:g}" for k in OBJECTIVES if k in weights)


def objective_weights(value: Any, where: str, error: type[Exception] = ScenarioError) -> dict[str, float]:
    """The weights ``{name: w}`` of an objective given in any form :func:`parse_objective` takes."""
    if isinstance(value, str):
        items: list[tuple[Any, Any]] = []
        for part in value.split(","):
            name, _, weight = part.strip().partition(":")
            items.append((name.strip(), float(weight) if _is_float(weight) else (weight or 1.0)))
    elif isinstance(value, dict):
        items = list(value.items())
    else:
        raise error(
            f"{where} must be one of {', '.join(OBJECTIVES)} or a mapping of weights, got {type_name(value)}"
        )
    weights: dict[str, float] = {}
    for name, weight in items:
        if name not in OBJECTIVES:
            close = difflib.get_close_matches(str(name), list(OBJECTIVES), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise error(f"{where}: {name!r} is not an objective{hint}; objectives: {', '.join(OBJECTIVES)}")
        if (
            isinstance(weight, bool)
            or not isinstance(weight, (int, float))
            or not (math.isfinite(weight) and weight > 0)
        ):
            raise error(f"{where}: the weight of {name} must be a positive number, got {weight!r}")
        weights[name] = float(weight)
    return weights


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _check_station(scenario: Scenario, k: int, drone: Drone, field: str) -> None:
    p = getattr(drone, field)
    where = f"drones[{k}] (id {drone.id}): {field} {format_point(p, scenario.dimension)}"
    dim = scenario.dimension
    if np.any(p[:dim] < scenario.bounds_min[:dim]) or np.any(p[:dim] > scenario.bounds_max[:dim]):
        raise ScenarioError(
            f"{where} lies outside world.bounds "
            f"{format_point(scenario.bounds_min, dim)}..{format_point(scenario.bounds_max, dim)}"
        )
    for j, obs in enumerate(scenario.obstacles):
        sd = float(obs.signed_distance(p[None, :])[0])
        if sd < 0.0:
            raise ScenarioError(f"{where} lies inside obstacle {j} ({obs.kind})")
        if sd < scenario.obstacle_clearance:
            raise ScenarioError(
                f"{where} is {sd:.2f} m from obstacle {j} ({obs.kind}), needs "
                f"{scenario.obstacle_clearance:g} m clearance (safety.obstacle_clearance)"
            )


def grid_shape(
    bounds_min: NDArray[np.float64], bounds_max: NDArray[np.float64], resolution: float, dimension: int
) -> tuple[int, int, int]:
    """Cells per axis: ``n_k = max(1, floor((max_k - min_k) / resolution))``; ``n_z = 1`` in 2D."""
    extent = np.asarray(bounds_max, dtype=float) - np.asarray(bounds_min, dtype=float)
    with np.errstate(over="ignore"):
        n = [max(1, math.floor(float(e) / resolution + 1e-9)) for e in extent[:dimension]]
    if dimension == 2:
        n.append(1)
    return int(n[0]), int(n[1]), int(n[2])


def _check_grid_size(lo, hi, resolution: float, dimension: int) -> None:
    extent = (np.asarray(hi) - np.asarray(lo))[:dimension]
    cells_per_axis = [float(e) / resolution for e in extent]
    total = math.prod(max(1.0, c) for c in cells_per_axis)
    if not math.isfinite(total) or total > MAX_GRID_CELLS:
        suggestion = resolution * (total / MAX_GRID_CELLS) ** (1.0 / dimension)
        axes = " x ".join(f"{max(1.0, c):.0f}" for c in cells_per_axis)
        raise ScenarioError(
            f"world.resolution {resolution:g} gives a grid of {total:.3g} cells ({axes}); at most "
            f"{MAX_GRID_CELLS:.0e} fit in memory: use a resolution of at least "
            f"{suggestion:.3g} m"
        )


