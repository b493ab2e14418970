"""The scenario model: load a YAML problem file, validate it, freeze it.

A scenario (format version 1) holds the world bounds and grid resolution, the safety distances,
the obstacles and the drones. Every check raises :class:`~solver.errors.ScenarioError` with one
line that names the field, the drone or the obstacle and the offending value.

In a 2D scenario (``world.dimension: 2``) every point is written ``[x, y]``; internally points
are 3D with ``z = 0`` and obstacles extend infinitely in ``z``, so later stages need no 2D
branch.
"""

from __future__ import annotations

from .fields import format_point
from .loading import load_scenario, parse_scenario, parse_scenario_text
from .model import (
    BOUNDS_KEYS,
    COUPLING_KEYS,
    COUPLING_TYPES,
    DEFAULT_KEYS,
    DRONE_FIELD_DEFAULTS,
    DRONE_FIELDS,
    DRONE_KEYS,
    FIXED_SPEED_FIELDS,
    LANGS,
    MAX_DRONES,
    MAX_FILE_BYTES,
    MAX_GRID_CELLS,
    MAX_OBSTACLES,
    MAX_SENSITIVITY_PARAMETERS,
    MAX_SENSITIVITY_VALUES,
    MAX_TEXT,
    MAX_VALUES,
    MOTIONS,
    NAME_PATTERN,
    OBJECTIVES,
    OBSTACLE_KEYS,
    OBSTACLE_REQUIRED,
    PARAMETER_NAME,
    PARAMETER_REF,
    REPORT_KEYS,
    REQUIRED_TOP,
    SAFETY_KEYS,
    STUDY_KEYS,
    TOP_KEYS,
    WORLD_KEYS,
    Coupling,
    Drone,
    Scenario,
)
from .problem import grid_shape, objective_weights, parse_objective, parse_problem, substitute_parameters

__all__ = [
    "BOUNDS_KEYS",
    "COUPLING_KEYS",
    "COUPLING_TYPES",
    "Coupling",
    "DEFAULT_KEYS",
    "DRONE_FIELDS",
    "DRONE_FIELD_DEFAULTS",
    "DRONE_KEYS",
    "Drone",
    "FIXED_SPEED_FIELDS",
    "LANGS",
    "MAX_DRONES",
    "MAX_FILE_BYTES",
    "MAX_GRID_CELLS",
    "MAX_OBSTACLES",
    "MAX_SENSITIVITY_PARAMETERS",
    "MAX_SENSITIVITY_VALUES",
    "MAX_TEXT",
    "MAX_VALUES",
    "MOTIONS",
    "NAME_PATTERN",
    "OBJECTIVES",
    "OBSTACLE_KEYS",
    "OBSTACLE_REQUIRED",
    "PARAMETER_NAME",
    "PARAMETER_REF",
    "REPORT_KEYS",
    "REQUIRED_TOP",
    "SAFETY_KEYS",
    "STUDY_KEYS",
    "Scenario",
    "TOP_KEYS",
    "WORLD_KEYS",
    "format_point",
    "grid_shape",
    "load_scenario",
    "objective_weights",
    "parse_objective",
    "parse_problem",
    "parse_scenario",
    "parse_scenario_text",
    "substitute_parameters",
]
