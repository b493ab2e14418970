"""The scenario model: load a YAML problem file, validate it, freeze it.

A scenario (format version 1) holds the world bounds and grid resolution, the safety distances,
the obstacles and the drones. Every check raises :class:`~solver.errors.ScenarioError` with one
line that names the field, the drone or the obstacle and the offending value.

In a 2D scenario (``world.dimension: 2``) every point is written ``[x, y]``; internally points
are 3D with ``z = 0`` and obstacles extend infinitely in ``z``, so later stages need no 2D
branch.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numpy.typing import NDArray

from .errors import ScenarioError
from .geometry import Box, Cylinder, Obstacle, Sphere

NAME_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
MAX_FILE_BYTES = 2_000_000
"""Largest scenario file read (a generated 200-drone forest is 18 kB)."""
MAX_VALUES = 1_000_000
"""Most values (mappings, lists and scalars) a document may hold once its YAML aliases are
expanded: a few aliases of aliases ("billion laughs") would otherwise expand beyond memory."""
MAX_DRONES = 1000
MAX_OBSTACLES = 10_000
MAX_TEXT = 10_000
"""Longest ``description`` [characters]."""
MAX_GRID_CELLS = 50_000_000
"""Largest A* grid accepted. The grid keeps 5 bytes per cell (occupancy, edge mask) and a search
24 more (cost, parent, heap position) plus 24 per queued cell, so this is at most about 2.6 GB."""

TOP_KEYS = (
    "name",
    "description",
    "world",
    "safety",
    "drone_defaults",
    "obstacles",
    "drones",
    "objective",
    "couplings",
    "parameters",
    "report",
    "sensitivity",
    "study",
    "settings",
)
STUDY_KEYS = ("report", "sensitivity", "study", "settings")
"""Top-level blocks that say how to study and report the problem, not what the problem is: they
are kept out of :meth:`Scenario.to_dict` and :meth:`Scenario.digest`, so editing them does not
re-plan anything."""
REPORT_KEYS = ("lang", "title")
PARAMETER_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]{0,63}$")
PARAMETER_REF = re.compile(r"\$\{([^}]*)\}")
LANGS = ("en", "zh")
MAX_SENSITIVITY_PARAMETERS = 6
MAX_SENSITIVITY_VALUES = 12
OBJECTIVES = ("makespan", "total_time", "sum_of_arrivals", "first_arrival")
REQUIRED_TOP = ("name", "world", "safety", "drones")
WORLD_KEYS = ("bounds", "resolution", "dimension")
BOUNDS_KEYS = ("min", "max")
SAFETY_KEYS = ("obstacle_clearance", "separation")
DRONE_FIELDS = ("v_max", "a_max", "earliest_departure", "latest_departure", "latest_arrival", "v_min")
MOTIONS = ("multirotor", "fixed_speed")
FIXED_SPEED_FIELDS = ("speed", "min_turn_radius")
"""The limits of a ``motion: fixed_speed`` drone, in place of ``v_max`` and ``a_max``."""
DRONE_KEYS = ("id", "start", "goal", "motion") + DRONE_FIELDS + FIXED_SPEED_FIELDS
DEFAULT_KEYS = ("motion",) + DRONE_FIELDS + FIXED_SPEED_FIELDS
COUPLING_TYPES = ("line_of_sight_blocked",)
COUPLING_KEYS = ("type", "drones", "obstacle")
DRONE_FIELD_DEFAULTS: dict[str, float] = {
    "earliest_departure": 0.0,
    "latest_departure": math.inf,
    "latest_arrival": math.inf,
    "v_min": 0.0,
}
OBSTACLE_KEYS = {
    "cylinder": ("type", "center", "radius", "z_min", "z_max"),
    "box": ("type", "min", "max"),
    "sphere": ("type", "center", "radius"),
}
OBSTACLE_REQUIRED = {
    "cylinder": ("center", "radius"),
    "box": ("min", "max"),
    "sphere": ("center", "radius"),
}


@dataclass(frozen=True)
class Drone:
    """One drone: its stations and its limits."""

    id: str
    """Unique name."""
    start: NDArray[np.float64]
    """(3,) [m]; departure point, at rest (z = 0 in 2D)."""
    goal: NDArray[np.float64]
    """(3,) [m]; arrival point, at rest."""
    v_max: float
    """Speed limit [m/s], > 0."""
    a_max: float
    """Acceleration limit [m/s^2], > 0."""
    earliest_departure: float = 0.0
    """Earliest time the drone may leave its start [s], >= 0."""
    latest_departure: float = math.inf
    """Latest time the drone may leave its start [s]; +inf when unbounded."""
    latest_arrival: float = math.inf
    """Deadline for reaching the goal [s]; +inf when unbounded."""
    v_min: float = 0.0
    """Least speed while airborne [m/s]; 0 lets a multirotor slow down and hover."""
    motion: str = "multirotor"
    """``multirotor`` (may slow down and hover) or ``fixed_speed`` (always flies at ``v_max``,
    its ``speed``; a wait is a holding pattern or a longer path)."""
    min_turn_radius: float = 0.0
    """Least radius of curvature of the flown path [m]; > 0 for a fixed-speed drone, whose
    ``a_max`` is then the centripetal ``speed^2 / min_turn_radius``; 0 for a multirotor."""

    @property
    def fixed_speed(self) -> bool:
        """True for a ``motion: fixed_speed`` drone."""
        return self.motion == "fixed_speed"

    def __post_init__(self) -> None:
        for field in ("start", "goal"):
            value = np.asarray(getattr(self, field), dtype=float)
            if value.shape != (3,):
                raise ValueError(f"Drone.{field} must have shape (3,), got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, field, value)


@dataclass(frozen=True)
class Coupling:
    """A constraint that ties two drones together beyond their separation."""

    type: str
    """``line_of_sight_blocked``: while both are airborne, the segment joining the two drones
    meets the obstacle (they never see each other)."""
    drones: tuple[int, int]
    """Indices of the two drones in :attr:`Scenario.drones`, in the file's order."""
    obstacle: int
    """Index of the obstacle in :attr:`Scenario.obstacles`."""


@dataclass(frozen=True)
class Scenario:
    """A validated problem: world, safety distances, obstacles and drones."""

    name: str
    """Plain name (letters, digits, '_' and '-'); names the output folder."""
    description: str
    """Free text."""
    dimension: int
    """2 or 3."""
    bounds_min: NDArray[np.float64]
    """(3,) [m]; in 2D the z entry is 0."""
    bounds_max: NDArray[np.float64]
    """(3,) [m]; in 2D the z entry is 0."""
    resolution: float
    """A* grid cell edge [m]."""
    obstacle_clearance: float
    """Least distance from a drone's centre to any obstacle surface [m]."""
    separation: float
    """Least centre-to-centre distance of two airborne drones [m]."""
    obstacles: tuple[Obstacle, ...]
    """Obstacles in file order; their index is their name in messages."""
    drones: tuple[Drone, ...]
    """Drones in file order."""
    objective: str = "makespan"
    """What the schedule minimises: a name of :data:`OBJECTIVES` or a weighted mix
    ``"makespan:1,total_time:0.1"`` (see :func:`parse_objective`)."""
    report_lang: str | None = None
    """``report.lang``: language of the report, tables and figures (None: not set, English)."""
    report_title: str = ""
    """``report.title``: the paper's title ("" for the default title)."""
    couplings: tuple[Coupling, ...] = ()
    """Couplings between drones (``couplings``), in file order."""
    sensitivity: tuple[tuple[str, tuple[Any, ...]], ...] = ()
    """``sensitivity``: (parameter path, values) pairs, in file order (see :mod:`solver.variants`);
    empty for the default sweep."""
    settings: tuple[str, ...] = ()
    """``settings``: stage settings the file recommends, as ``section.key=value`` items; ``--set``
    items given on the command line come after them and win."""
    study: Any = None
    """``study``: the parametric study block (:mod:`solver.stages.study`), or None."""
    source: str = dataclasses.field(default="", compare=False, repr=False)
    """The problem part of the document as given (JSON, study blocks left out); variants are
    made from it, so that ``drone_defaults`` keep their meaning. "" for a scenario built in code."""
    clearance_buffer: float = 0.0
    """Part of :attr:`obstacle_clearance` that is a planning buffer [m] (:meth:`buffered`): the
    problem's own clearance is ``obstacle_clearance - clearance_buffer``."""
    separation_buffer: float = 0.0
    """Part of :attr:`separation` that is a planning buffer [m] (:meth:`buffered`)."""

    def __post_init__(self) -> None:
        for field in ("bounds_min", "bounds_max"):
            value = np.asarray(getattr(self, field), dtype=float)
            if value.shape != (3,):
                raise ValueError(f"Scenario.{field} must have shape (3,), got {value.shape}")
            value.setflags(write=False)
            object.__setattr__(self, field, value)

    @property
    def drone_ids(self) -> tuple[str, ...]:
        return tuple(d.id for d in self.drones)

    def buffered(self, clearance: float, separation: float) -> Scenario:
        """The planning scenario: this problem with its clearance and separation raised by the
        buffers ``clearance`` and ``separation`` [m] (>= 0), on top of any buffers it has."""
        if clearance == 0.0 and separation == 0.0:
            return self
        return dataclasses.replace(
            self,
            obstacle_clearance=self.obstacle_clearance + clearance,
            separation=self.separation + separation,
            clearance_buffer=self.clearance_buffer + clearance,
            separation_buffer=self.separation_buffer + separation,
        )

    def distance_words(self, which: str) -> str:
        """``"8 m"`` or ``"8.7 m (8 m and a 0.7 m buffer)"``: the clearance (``which`` =
        ``"clearance"``) or the separation, for messages."""
        value, buffer = (
            (self.obstacle_clearance, self.clearance_buffer)
            if which == "clearance"
            else (self.separation, self.separation_buffer)
        )
        if buffer == 0.0:
            return f"{value:g} m"
        return f"{value:.3g} m ({value - buffer:g} m and a {buffer:.2g} m buffer)"

    def to_dict(self) -> dict[str, Any]:
        """Canonical plain form (the resolved scenario), written in the file's own format."""
        k = self.dimension

        def pt(p: NDArray[np.float64]) -> list[float]:
            return [float(v) for v in p[:k]]

        obstacles: list[dict[str, Any]] = []
        for o in self.obstacles:
            if isinstance(o, Cylinder):
                item: dict[str, Any] = {"type": "cylinder", "center": list(o.center), "radius": o.radius}
                if k == 3 and not math.isinf(o.z_min):
                    item["z_min"] = o.z_min
                if k == 3 and not math.isinf(o.z_max):
                    item["z_max"] = o.z_max
            elif isinstance(o, Box):
                item = {"type": "box", "min": list(o.lo[:k]), "max": list(o.hi[:k])}
            else:
                item = {"type": "sphere", "center": list(o.center[:k]), "radius": o.radius}
            obstacles.append(item)

        def drone(d: Drone) -> dict[str, Any]:
            out: dict[str, Any] = {"id": d.id, "start": pt(d.start), "goal": pt(d.goal)}
            if d.fixed_speed:
                out.update(motion=d.motion, speed=d.v_max, min_turn_radius=d.min_turn_radius)
            else:
                out.update(v_max=d.v_max, a_max=d.a_max)
            out["earliest_departure"] = d.earliest_departure
            for key in ("latest_departure", "latest_arrival"):
                if math.isfinite(getattr(d, key)):
                    out[key] = getattr(d, key)
            if d.v_min > 0:
                out["v_min"] = d.v_min
            return out

        out = {
            "name": self.name,
            "description": self.description,
            "world": {
                "bounds": {"min": pt(self.bounds_min), "max": pt(self.bounds_max)},
                "resolution": self.resolution,
                "dimension": self.dimension,
            },
            "safety": {
                "obstacle_clearance": self.obstacle_clearance,
                "separation": self.separation,
            },
            "obstacles": obstacles,
            "drones": [drone(d) for d in self.drones],
            "objective": self.objective,
        }
        if self.clearance_buffer or self.separation_buffer:  # a planning scenario (buffered)
            out["safety"]["buffers"] = {
                "obstacle_clearance": self.clearance_buffer,
                "separation": self.separation_buffer,
            }
        if self.couplings:  # only when present, so older problems keep their digest
            ids = self.drone_ids
            out["couplings"] = [
                {"type": c.type, "drones": [ids[c.drones[0]], ids[c.drones[1]]], "obstacle": c.obstacle}
                for c in self.couplings
            ]
        return out

    def digest(self) -> str:
        """SHA-256 of the canonical form: equal for files that mean the same problem."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def study_dict(self) -> dict[str, Any]:
        """The ``report``, ``sensitivity`` and ``study`` blocks, resolved (JSON-ready)."""
        out: dict[str, Any] = {
            "report": {"lang": self.report_lang, "title": self.report_title},
            "sensitivity": [[path, list(values)] for path, values in self.sensitivity],
        }
        if self.study is not None:
            out["study"] = self.study.to_dict()
        return out

    def problem_document(self) -> dict[str, Any]:
        """A fresh copy of the problem as given (``to_dict()`` for a scenario built in code)."""
        return json.loads(self.source) if self.source else self.to_dict()


# ----------------------------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read, parse and validate a scenario file.

    Raises
    ------
    ScenarioError
        For a missing or unreadable file, a YAML syntax error (with its line and column), or any
        invalid content (see :func:`parse_scenario`).
    """
    path = Path(path)
    try:
        size = path.stat().st_size if path.is_file() else 0
    except OSError:
        size = 0
    if size > MAX_FILE_BYTES:
        raise ScenarioError(
            f"{path}: {size:,} bytes is too large for a scenario file (at most {MAX_FILE_BYTES:,})"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a scenario file") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read ({exc.strerror})") from None
    return parse_scenario_text(text, source=str(path))


def parse_scenario_text(text: str, source: str = "<scenario>") -> Scenario:
    """Parse YAML text into a validated :class:`Scenario` (see :func:`parse_scenario`)."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = exc.problem or exc.context or "invalid YAML"
        raise ScenarioError(f"{source}: YAML syntax error at {where}{problem}") from None
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise ScenarioError(
            f"{source}: character #x{char:04x} at position {exc.position} is not allowed in YAML text"
        ) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{source}: YAML error: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: YAML nesting too deep") from None
    if data is None:
        raise ScenarioError(f"{source}: the file is empty")
    size = _expanded_size(data, MAX_VALUES)
    if size < 0:
        raise ScenarioError(f"{source}: a YAML alias refers to a value that contains it (a cycle)")
    if size > MAX_VALUES:
        raise ScenarioError(
            f"{source}: its YAML aliases expand to more than {MAX_VALUES:,} values (aliases of "
            "aliases); write the values out"
        )
    try:
        return parse_scenario(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _expanded_size(data: Any, limit: int) -> int:
    """Number of values in ``data`` with every alias expanded (shared objects counted once per
    reference), any number above ``limit`` once that is exceeded, or -1 when a value contains
    itself (``&a [*a]``: an endless expansion).

    ``size(node) = 1 + sum(size(child))``, memoised by object identity, so the cost is that of
    the distinct objects, not of the expansion."""
    sizes: dict[int, int] = {}
    open_: set[int] = set()  # entered, not yet sized: met again below itself, a cycle
    stack: list[tuple[Any, bool]] = [(data, False)]
    while stack:
        node, ready = stack.pop()
        if not isinstance(node, (dict, list)) or id(node) in sizes:
            continue
        items = node.values() if isinstance(node, dict) else node
        children = [c for c in items if isinstance(c, (dict, list))]
        if not ready:
            if id(node) in open_:
                return -1
            open_.add(id(node))
            stack.append((node, True))
            for c in children:
                if id(c) in open_:
                    return -1
                if id(c) not in sizes:
                    stack.append((c, False))
            continue
        open_.discard(id(node))
        total = 1 + len(node) - len(children) + sum(sizes.get(id(c), 1) for c in children)
        sizes[id(node)] = min(total, limit + 1)
    return sizes.get(id(data), 1)


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys in a mapping (YAML itself keeps the last one)."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "a mapping key must be a plain value", key_node.start_mark
            ) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def parse_scenario(data: Any) -> Scenario:
    """Validate a parsed YAML document and build a :class:`Scenario`.

    Checks, each raising :class:`ScenarioError` that names the field and the value: a mapping at
    the top, missing and unknown keys (with the nearest known key), types, finite numbers,
    positive speeds, accelerations, radii and resolution, ordered bounds, obstacle types,
    point dimensions, unique drone ids, stations inside the bounds and clear of obstacles by
    ``obstacle_clearance``, a plain ``name``, and a grid that fits in memory.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"the top level must be a mapping of keys, got {_type_name(data)}")
    _check_keys(data, TOP_KEYS, REQUIRED_TOP, "")
    given = data
    data = substitute_parameters(data)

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
        raise ScenarioError(f"description must be text, got {_type_name(description)}")
    if len(description) > MAX_TEXT:
        raise ScenarioError(f"description has {len(description):,} characters; at most {MAX_TEXT:,}")

    world = _mapping(data["world"], "world")
    _check_keys(world, WORLD_KEYS, ("bounds", "resolution"), "world")
    dimension = world.get("dimension", 3)
    if isinstance(dimension, bool) or dimension not in (2, 3):
        raise ScenarioError(f"world.dimension must be 2 or 3, got {dimension!r}")
    bounds = _mapping(world["bounds"], "world.bounds")
    _check_keys(bounds, BOUNDS_KEYS, BOUNDS_KEYS, "world.bounds")
    lo = _point(bounds["min"], dimension, "world.bounds.min")
    hi = _point(bounds["max"], dimension, "world.bounds.max")
    for k in range(dimension):
        if not lo[k] < hi[k]:
            axis = "xyz"[k]
            raise ScenarioError(f"world.bounds: min.{axis} = {lo[k]:g} is not below max.{axis} = {hi[k]:g}")
    resolution = _number(world["resolution"], "world.resolution", positive=True)

    safety = _mapping(data["safety"], "safety")
    _check_keys(safety, SAFETY_KEYS, SAFETY_KEYS, "safety")
    clearance = _number(safety["obstacle_clearance"], "safety.obstacle_clearance", nonneg=True)
    separation = _number(safety["separation"], "safety.separation", nonneg=True)

    _check_grid_size(lo, hi, resolution, dimension)

    defaults_raw = data.get("drone_defaults") or {}
    defaults = _mapping(defaults_raw, "drone_defaults")
    _check_keys(defaults, DEFAULT_KEYS, (), "drone_defaults")
    for key, value in defaults.items():
        if key == "motion":
            _motion(value, "drone_defaults.motion")
        else:
            _drone_number(key, value, "drone_defaults")

    obstacles_raw = data.get("obstacles") or []
    if not isinstance(obstacles_raw, list):
        raise ScenarioError(f"obstacles must be a list, got {_type_name(obstacles_raw)}")
    if len(obstacles_raw) > MAX_OBSTACLES:
        raise ScenarioError(f"obstacles: {len(obstacles_raw):,} obstacles; at most {MAX_OBSTACLES:,}")
    obstacles = tuple(_obstacle(item, k, dimension) for k, item in enumerate(obstacles_raw))

    drones_raw = data["drones"]
    if not isinstance(drones_raw, list) or not drones_raw:
        raise ScenarioError(
            f"drones must be a non-empty list, got {_type_name(drones_raw)}"
            if not isinstance(drones_raw, list)
            else "drones is empty: a scenario needs at least one drone"
        )
    if len(drones_raw) > MAX_DRONES:
        raise ScenarioError(
            f"drones: {len(drones_raw):,} drones; at most {MAX_DRONES:,} (the pairwise conflict "
            "search and the schedule grow with the square of the fleet)"
        )
    drones: list[Drone] = []
    seen_ids: dict[str, int] = {}
    for k, item in enumerate(drones_raw):
        drone = _drone(item, k, dimension, defaults)
        if drone.id in seen_ids:
            raise ScenarioError(
                f"drones[{k}]: id {drone.id!r} is already used by drones[{seen_ids[drone.id]}]"
            )
        seen_ids[drone.id] = k
        drones.append(drone)

    couplings = _couplings(data.get("couplings"), drones, obstacles)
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
    if data.get("sensitivity") is not None:
        from .variants import parse_sensitivity  # variants build on this module

        sensitivity = parse_sensitivity(data["sensitivity"], scenario)
        scenario = dataclasses.replace(scenario, sensitivity=sensitivity)
    if data.get("study") is not None:
        from .study_block import parse_study  # the study block builds on this module

        scenario = dataclasses.replace(scenario, study=parse_study(data["study"], scenario))
    return scenario


def _settings_block(value: Any) -> tuple[str, ...]:
    """``{section: {key: value}}`` as ``section.key=value`` items (checked by the runner)."""
    if value is None:
        return ()
    block = _mapping(value, "settings")
    out = []
    for section, items in block.items():
        for key, item in _mapping(items, f"settings.{section}").items():
            if isinstance(item, (dict, list)):
                raise ScenarioError(f"settings.{section}.{key} must be a plain value, got {_type_name(item)}")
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
    block = _mapping(block, "parameters")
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
    block = _mapping(value, "report")
    _check_keys(block, REPORT_KEYS, (), "report")
    lang = block.get("lang")
    if lang is not None and lang not in LANGS:
        raise ScenarioError(f"report.lang must be one of {', '.join(LANGS)}, got {lang!r}")
    title = block.get("title", "") or ""
    if not isinstance(title, str):
        raise ScenarioError(f"report.title must be text, got {_type_name(title)}")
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
            f"{where} must be one of {', '.join(OBJECTIVES)} or a mapping of weights, got {_type_name(value)}"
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


# ----------------------------------------------------------------------------------------------
# Field readers
# ----------------------------------------------------------------------------------------------


def _type_name(value: Any) -> str:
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


def _check_keys(mapping: dict, allowed, required, where: str) -> None:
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


def _mapping(value: Any, where: str) -> dict:
    if not isinstance(value, dict):
        raise ScenarioError(f"{where} must be a mapping, got {_type_name(value)}")
    return value


def _number(value: Any, where: str, positive: bool = False, nonneg: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where} must be a number, got {_type_name(value)}")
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


def _point(value: Any, dimension: int, where: str) -> NDArray[np.float64]:
    if not isinstance(value, list):
        raise ScenarioError(f"{where} must be a list of {dimension} numbers, got {_type_name(value)}")
    if len(value) != dimension:
        world = f"{dimension}D world (world.dimension: {dimension})"
        raise ScenarioError(f"{where} has {len(value)} coordinates, a point in this {world} has {dimension}")
    coords = [_number(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if dimension == 2:
        coords.append(0.0)
    return np.array(coords, dtype=float)


def _drone_number(key: str, value: Any, where: str) -> float:
    if key in ("earliest_departure", "latest_departure", "latest_arrival", "v_min"):
        return _number(value, f"{where}.{key}", nonneg=True)
    return _number(value, f"{where}.{key}", positive=True)


def _obstacle(item: Any, k: int, dimension: int) -> Obstacle:
    where = f"obstacles[{k}]"
    item = _mapping(item, where)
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
    _check_keys(item, OBSTACLE_KEYS[kind], OBSTACLE_REQUIRED[kind], where)
    if kind == "cylinder":
        center = _point(item["center"], 2, f"{where}.center")
        radius = _number(item["radius"], f"{where}.radius", positive=True)
        if dimension == 2 and ("z_min" in item or "z_max" in item):
            raise ScenarioError(f"{where}: z_min and z_max have no meaning in a 2D world")
        z_min = _number(item["z_min"], f"{where}.z_min") if "z_min" in item else -math.inf
        z_max = _number(item["z_max"], f"{where}.z_max") if "z_max" in item else math.inf
        if not z_min < z_max:
            raise ScenarioError(f"{where}: z_min = {z_min:g} is not below z_max = {z_max:g}")
        return Cylinder((float(center[0]), float(center[1])), radius, z_min, z_max)
    if kind == "box":
        lo = _point(item["min"], dimension, f"{where}.min")
        hi = _point(item["max"], dimension, f"{where}.max")
        for a in range(dimension):
            if not lo[a] < hi[a]:
                axis = "xyz"[a]
                raise ScenarioError(f"{where}: min.{axis} = {lo[a]:g} is not below max.{axis} = {hi[a]:g}")
        if dimension == 2:
            lo[2], hi[2] = -math.inf, math.inf
        return Box(tuple(float(v) for v in lo), tuple(float(v) for v in hi))
    center = _point(item["center"], dimension, f"{where}.center")
    radius = _number(item["radius"], f"{where}.radius", positive=True)
    if dimension == 2:
        # A circle in the plane: the same as an infinite vertical cylinder.
        return Cylinder((float(center[0]), float(center[1])), radius)
    return Sphere((float(center[0]), float(center[1]), float(center[2])), radius)


def _drone(item: Any, k: int, dimension: int, defaults: dict) -> Drone:
    where = f"drones[{k}]"
    item = _mapping(item, where)
    ident = item.get("id")
    if ident is None:
        raise ScenarioError(f"missing key {where}.id")
    if isinstance(ident, bool) or not isinstance(ident, (str, int)):
        raise ScenarioError(f"{where}.id must be text, got {_type_name(ident)}")
    ident = str(ident)
    if not NAME_PATTERN.match(ident):
        raise ScenarioError(f"{where}.id {ident!r} is not a plain name: use 1-64 letters, digits, '_' or '-'")
    where = f"{where} (id {ident})"
    _check_keys(item, DRONE_KEYS, ("start", "goal"), where)
    start = _point(item["start"], dimension, f"{where}.start")
    goal = _point(item["goal"], dimension, f"{where}.goal")
    if np.linalg.norm(np.asarray(start, dtype=float) - np.asarray(goal, dtype=float)) < 1e-3:
        # (closer than a millimetre: nothing to fly)
        raise ScenarioError(f"{where}: start and goal are the same point {format_point(start, dimension)}")
    if "motion" in item:
        motion = _motion(item["motion"], f"{where}.motion")
    else:
        motion = _motion(defaults.get("motion", "multirotor"), "drone_defaults.motion")
    # a fixed-speed drone has a speed and a turning radius in place of v_max and a_max; the
    # other kind's keys are refused on the drone itself and ignored in drone_defaults
    own, other = (FIXED_SPEED_FIELDS, ("v_max", "a_max", "v_min"))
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
            values[field] = _drone_number(field, item[field], where)
        elif field in defaults:
            values[field] = _drone_number(field, defaults[field], "drone_defaults")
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
    return Drone(id=ident, start=start, goal=goal, **values)


def _motion(value: Any, where: str) -> str:
    if value not in MOTIONS:
        close = difflib.get_close_matches(str(value), list(MOTIONS), n=1, cutoff=0.6)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ScenarioError(f"{where} {value!r} is not a known motion{hint}; known: {', '.join(MOTIONS)}")
    return str(value)


def _couplings(raw: Any, drones: list[Drone], obstacles: tuple[Obstacle, ...]) -> tuple[Coupling, ...]:
    """The ``couplings`` list: each names its type, two distinct drones and an obstacle index."""
    if raw is None:
        return ()
    if not isinstance(raw, list):
        raise ScenarioError(f"couplings must be a list, got {_type_name(raw)}")
    index = {d.id: k for k, d in enumerate(drones)}
    out: list[Coupling] = []
    for k, item in enumerate(raw):
        where = f"couplings[{k}]"
        item = _mapping(item, where)
        _check_keys(item, COUPLING_KEYS, COUPLING_KEYS, where)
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
