"""The scenario's frozen model: constants, drones, couplings and the :class:`Scenario`."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..geometry import Box, Cylinder, Obstacle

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
DRONE_FIELDS = (
    "v_max", "a_max", "earliest_departure", "latest_departure", "latest_arrival", "v_min", "j_max"
)
MOTIONS = ("multirotor", "fixed_speed")
FIXED_SPEED_FIELDS = ("speed", "min_turn_radius")
"""The limits of a ``motion: fixed_speed`` drone, in place of ``v_max`` and ``a_max``."""
DRONE_KEYS = ("id", "start", "goal", "motion") + DRONE_FIELDS + FIXED_SPEED_FIELDS
DEFAULT_KEYS = ("motion",) + DRONE_FIELDS + FIXED_SPEED_FIELDS
COUPLING_TYPES = ("line_of_sight_blocked",)
COUPLING_KEYS = ("type", "drones", "obstacle")
J_MAX_DEFAULT = 30.0
"""Default jerk limit of a multirotor [m/s^3]: at hover thrust ``g`` a multirotor whose thrust
axis tilts at ``omega`` rad/s changes its acceleration at ``g omega``, and 30 m/s^3 is
``g x 3 rad/s`` (about 170 deg/s), a tilt rate well inside an ordinary quadrotor's
(docs/stages/trajectory.md)."""
DRONE_FIELD_DEFAULTS: dict[str, float] = {
    "j_max": J_MAX_DEFAULT,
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
    j_max: float = J_MAX_DEFAULT
    """Jerk limit of a multirotor [m/s^3], > 0 (the smooth flight keeps it; see
    :data:`J_MAX_DEFAULT`)."""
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
    """``sensitivity``: (parameter path, values) pairs, in file order (see :mod:`solver.scenario.variants`);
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
                if d.j_max != J_MAX_DEFAULT:
                    out["j_max"] = d.j_max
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


