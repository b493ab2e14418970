"""Stage ``sensitivity``: how the schedule changes when one parameter moves.

Each parameter of the scenario's ``sensitivity:`` block (or, without one, the default pair
``safety.separation`` and ``drones.*.v_max`` at the factors of :class:`SensitivityConfig`) is
moved alone, value by value, with everything else as given. Each variant runs through
``paths → conflicts → schedule`` with the run's own settings of those stages; the paths are
re-planned only when the variant changes what the path planner reads (bounds, grid, clearance,
obstacles, stations, ``paths.*``). A variant without a solution is a row with its status and
message, and the analysis goes on.

The metrics of each variant (columns of :attr:`SensitivityResult.table`):

* ``makespan_s`` -- latest arrival ``max_i t_i^arr``; ``bound_s`` -- ``max_i (e_i + B_i)``, the
  lower bound that holds for any path (:mod:`solver.stages.schedule.bound`); ``own_path_s`` --
  ``max_i (e_i + T_i)``, each drone alone on its own path; ``delay_s`` = makespan - bound;
* ``total_time_s`` -- ``sum_i (t_i^arr - t_i^dep)``; ``waiting_s`` -- flight time beyond each
  drone's own least time, summed;
* ``boxes`` -- conflict boxes, ``binaries`` -- MILP order variables, ``path_m`` -- total path
  length; ``min_separation_m`` / ``min_clearance_m`` -- verified least distances of the
  timetable.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ...config import build_config
from ...errors import ConfigError, NoPathError, ScenarioError, SolverError
from ...scenario import Scenario
from ...scenario.variants import SENSITIVITY_STAGES as SWEEPABLE_STAGES
from ...scenario.variants import Assignment, make_variant
from ..conflicts import ConflictsConfig
from ..distances import Distances
from ..paths import PathsConfig, PathSet
from ..paths.flight_levels import level_heights
from ..planning import plan
from ..schedule import ScheduleConfig
from .config import SensitivityConfig

COLUMNS = (
    "parameter",
    "value",
    "status",
    "makespan_s",
    "bound_s",
    "own_path_s",
    "delay_s",
    "total_time_s",
    "waiting_s",
    "path_m",
    "boxes",
    "binaries",
    "min_separation_m",
    "min_clearance_m",
    "message",
)


@dataclass(frozen=True)
class SensitivityResult:
    """Output of the ``sensitivity`` stage."""

    table: pd.DataFrame
    """One row per (parameter, value), columns :data:`COLUMNS`, in the order given."""
    parameters: tuple[str, ...]
    """Parameter paths, in order."""
    source: str
    """``scenario`` (the file's block), ``default`` or ``off``."""
    solve_s: tuple[float, ...] = dataclasses.field(default=(), compare=False)
    """Wall time of each row [s] (volatile)."""

    def __post_init__(self) -> None:
        if tuple(self.table.columns) != COLUMNS:
            raise ValueError(f"SensitivityResult.table must have the columns {COLUMNS}")


def check_stage_settings(scenario: Scenario, parameters) -> None:
    """Refuse sensitivity parameters that are settings of stages the variants do not run.

    Raises
    ------
    ConfigError
        Naming the parameter, for a stage other than paths, conflicts, schedule, an unknown
        setting, or a value of the wrong type.
    """
    types = {"paths": PathsConfig, "conflicts": ConflictsConfig, "schedule": ScheduleConfig}
    for path, values in parameters:
        for value in values:
            a = Assignment(path, value)
            if not a.is_stage_setting:
                continue
            section = path.split(".", 1)[0]
            if section not in types:
                raise ConfigError(
                    f"sensitivity.{path}: the analysis runs through the schedule stage, so it can "
                    f"move settings of {', '.join(SWEEPABLE_STAGES)} and scenario values, not {section}.*"
                )
            try:
                _, settings = make_variant(scenario, [a])
            except ScenarioError as exc:
                raise ConfigError(f"sensitivity.{exc}") from None
            build_config(types[section], settings[section], section)


def _path_inputs(scenario: Scenario, cfg: PathsConfig) -> str:
    """What :func:`plan_paths` reads of a scenario, as text (equal text: equal paths): the
    separation only through the flight levels it spaces (``paths.flight_levels``)."""
    d = scenario.to_dict()
    stations = [(x["id"], x["start"], x["goal"]) for x in d["drones"]]
    levels = level_heights(scenario, cfg.smoothing_margin).tolist() if cfg.flight_levels else []
    return repr((d["world"], d["safety"]["obstacle_clearance"], d["obstacles"], stations, levels))


def analyse_sensitivity(
    scenario: Scenario,
    paths: PathSet,
    configs: dict[str, Any],
    cfg: SensitivityConfig,
    progress: Callable[[int, int], None] | None = None,
    distances: Distances | None = None,
) -> SensitivityResult:
    """Run every one-at-a-time variant through paths, conflicts and schedule.

    Parameters
    ----------
    scenario
        The base problem.
    paths
        The base problem's paths (reused by variants that do not change them).
    configs
        The run's resolved settings by stage (``paths``, ``conflicts``, ``schedule`` are used;
        the schedule's strategy comparison is switched off for variants).
    cfg
        This stage's settings.
    distances
        The plan's distances beyond the problem's own (the ``safety`` stage's buffers and
        smoothing allowance): every variant is planned for them on top of its own distances, by
        :func:`~solver.stages.planning.plan` (the clearance buffer held at the room the
        variant's stations leave).

    Raises
    ------
    ConfigError
        For a parameter naming a setting the variants cannot move.
    """
    if not cfg.enabled:
        return SensitivityResult(pd.DataFrame(columns=list(COLUMNS)), (), "off")
    distances = Distances() if distances is None else distances
    parameters = cfg.parameters(scenario)
    check_stage_settings(scenario, parameters)
    base_key = _path_inputs(distances.held(scenario).timing(scenario), configs["paths"])
    rows: list[dict[str, Any]] = []
    times: list[float] = []
    total = sum(len(v) for _, v in parameters)
    done = 0
    cache: dict[str, dict[str, Any]] = {}
    for path, values in parameters:
        for value in values:
            a = Assignment(path, value)
            t0 = time.perf_counter()
            variant, settings = make_variant(scenario, [a])
            key = repr((variant.digest(), sorted((k, sorted(v.items())) for k, v in settings.items())))
            if key not in cache:
                cache[key] = _evaluate(variant, settings, paths, base_key, configs, distances)
            rows.append({"parameter": path, "value": a.label, **cache[key]})
            times.append(time.perf_counter() - t0)
            done += 1
            if progress is not None:
                progress(done, total)
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    source = "scenario" if scenario.sensitivity else "default"
    return SensitivityResult(table, tuple(p for p, _ in parameters), source, tuple(times))


def _evaluate(
    variant: Scenario,
    settings: dict[str, dict[str, Any]],
    base_paths: PathSet,
    base_key: str,
    configs: dict[str, Any],
    distances: Distances,
) -> dict[str, Any]:
    cfgs = {name: dataclasses.replace(configs[name], **settings.get(name, {})) for name in SWEEPABLE_STAGES}
    cfgs["schedule"] = dataclasses.replace(cfgs["schedule"], compare=False)
    empty = {c: float("nan") for c in COLUMNS[3:-1]}
    timing = distances.held(variant).timing(variant)
    same_paths = "paths" not in settings and _path_inputs(timing, cfgs["paths"]) == base_key
    try:
        made = plan(variant, distances, cfgs, "schedule", base_paths if same_paths else None)
    except NoPathError as exc:
        return {**empty, "status": "no_path", "message": str(exc)}
    except SolverError as exc:
        status = getattr(exc, "status", None) or "infeasible"
        return {**empty, "status": status, "message": str(exc)}
    paths, conflicts, result = made.paths, made.conflicts, made.schedule
    table = result.timetable
    flight = table.arrivals - table.departures
    ver = result.verification
    return {
        "status": result.stats.status,
        "makespan_s": result.makespan,
        "bound_s": result.makespan_bound,
        "own_path_s": result.own_makespan,
        "delay_s": result.makespan - result.makespan_bound,
        "total_time_s": float(flight.sum()),
        "waiting_s": float(np.maximum(flight - result.own_times, 0.0).sum()),
        "path_m": float(paths.chosen(result.routes).lengths.sum()),
        "boxes": len(conflicts),
        "binaries": result.stats.binaries,
        "min_separation_m": ver.min_separation if np.isfinite(ver.min_separation) else float("nan"),
        "min_clearance_m": ver.min_clearance if np.isfinite(ver.min_clearance) else float("nan"),
        "message": "",
    }
