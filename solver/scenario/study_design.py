"""The scenario's ``study:`` block (see :mod:`solver.stages.study`, which answers it): its
objectives and sweeps, checked against the scenario when the file is read."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

from ..errors import ConfigError, ScenarioError
from .model import Scenario
from .problem import parse_objective
from .values import parse_values
from .variants import Assignment, make_variant

MAX_STUDY_VARIANTS = 2000


@dataclass(frozen=True)
class StudyObjective:
    objective: str
    """Canonical objective (see :func:`solver.scenario.parse_objective`)."""
    label: str
    """Name in the report (``Q1``); the objective when not given."""


@dataclass(frozen=True)
class StudySweep:
    label: str
    parameters: tuple[str, ...]
    """One or two parameter paths (as for ``solver sweep``)."""
    values: tuple[tuple[Any, ...], ...]
    """Values per parameter; two parameters make a grid."""
    tolerance: float
    """Width to which a change of answer is bracketed (one-parameter sweeps) [parameter units]."""
    objectives: tuple[str, ...]
    """Objectives of this sweep (labels' objectives; default all of the study's)."""


@dataclass(frozen=True)
class Study:
    objectives: tuple[StudyObjective, ...]
    sweeps: tuple[StudySweep, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "objectives": [{"objective": o.objective, "label": o.label} for o in self.objectives],
            "sweeps": [
                {
                    "label": s.label,
                    "parameters": list(s.parameters),
                    "values": [list(v) for v in s.values],
                    "tolerance": s.tolerance,
                    "objectives": list(s.objectives),
                }
                for s in self.sweeps
            ],
        }


def parse_study(value: Any, scenario: Scenario) -> Study:
    """Check the ``study:`` block against the scenario.

    Raises
    ------
    ScenarioError
        Naming the item, for unknown keys, objectives, parameters that lead nowhere or values
        that make an invalid problem (the first value of every parameter is tried).
    """
    if not isinstance(value, dict):
        raise ScenarioError("study must be a mapping with objectives and sweeps")
    unknown = set(value) - {"objectives", "sweeps"}
    if unknown:
        raise ScenarioError(f"study: unknown key {sorted(unknown)[0]!r}; keys: objectives, sweeps")
    objectives = _study_objectives(value.get("objectives") or [scenario.objective])
    by_label = {o.label: o.objective for o in objectives} | {o.objective: o.objective for o in objectives}
    sweeps = [
        _study_sweep(k, item, scenario, objectives, by_label)
        for k, item in enumerate(value.get("sweeps") or [])
    ]
    return Study(tuple(objectives), tuple(sweeps))


def _study_objectives(items: list) -> list[StudyObjective]:
    """``study.objectives``: each an objective name or ``{objective, label}``, none twice."""
    objectives = []
    for k, item in enumerate(items):
        where = f"study.objectives[{k}]"
        if isinstance(item, str):
            item = {"objective": item}
        if not isinstance(item, dict) or "objective" not in item or set(item) - {"objective", "label"}:
            raise ScenarioError(f"{where} must be an objective name or {{objective: NAME, label: TEXT}}")
        name = parse_objective(item["objective"], f"{where}.objective", ScenarioError)
        objectives.append(StudyObjective(name, str(item.get("label") or name)))
    if len({o.objective for o in objectives}) != len(objectives):
        raise ScenarioError("study.objectives: an objective is listed twice")
    return objectives


def _study_sweep(
    k: int, item: Any, scenario: Scenario, objectives: list[StudyObjective], by_label: dict[str, str]
) -> StudySweep:
    """``study.sweeps[k]``: one or two parameters with their values (at most
    ``MAX_STUDY_VARIANTS`` variants), a tolerance ``>= 0`` and objectives of the study."""
    where = f"study.sweeps[{k}]"
    if not isinstance(item, dict):
        raise ScenarioError(f"{where} must be a mapping with parameter and values")
    extra = set(item) - {"label", "parameter", "values", "tolerance", "objectives"}
    if extra:
        raise ScenarioError(f"{where}: unknown key {sorted(extra)[0]!r}")
    if "parameter" not in item or "values" not in item:
        raise ScenarioError(f"{where} needs parameter and values")
    params = item["parameter"] if isinstance(item["parameter"], list) else [item["parameter"]]
    raw = item["values"] if len(params) > 1 else [item["values"]]
    if not 1 <= len(params) <= 2 or not isinstance(raw, list) or len(raw) != len(params):
        raise ScenarioError(f"{where}: one or two parameters, each with its values")
    values = [_sweep_values(scenario, str(p), v, where) for p, v in zip(params, raw)]
    if math.prod(len(v) for v in values) > MAX_STUDY_VARIANTS:
        raise ScenarioError(f"{where}: more than {MAX_STUDY_VARIANTS} variants")
    tol = item.get("tolerance", 0.0)
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol >= 0:
        raise ScenarioError(f"{where}.tolerance must be a number >= 0, got {tol!r}")
    names = item.get("objectives") or [o.label for o in objectives]
    if not isinstance(names, list) or any(str(n) not in by_label for n in names):
        known = ", ".join(o.label for o in objectives)
        raise ScenarioError(f"{where}.objectives must name objectives of the study ({known})")
    return StudySweep(
        str(item.get("label") or f"sweep {k + 1}"),
        tuple(str(p) for p in params),
        tuple(values),
        float(tol),
        tuple(by_label[str(n)] for n in names),
    )


def _sweep_values(scenario: Scenario, path: str, raw: Any, where: str) -> tuple:
    """The values of one swept parameter (a list, or text as ``solver sweep`` takes it), each
    tried alone on the scenario (a grid's pairs are checked as they run)."""
    text = ",".join(str(x) for x in raw) if isinstance(raw, list) else str(raw)
    try:
        vals = parse_values(text, f"{where}.values")
    except ConfigError as exc:
        raise ScenarioError(str(exc)) from None
    for v in vals:
        _check_assignment(scenario, path, v, where)
    return vals


def label_key(label: str) -> str:
    """A study label as a key (``Q1``, ``Q 3`` -> ``Q_3``): letters, digits and ``_``."""
    return re.sub(r"[^A-Za-z0-9]+", "_", str(label))


def sweep_name(label: str) -> str:
    """The file stem of a sweep's table and figure: ``study_<label>``."""
    return "study_" + (label_key(label).strip("_") or "sweep")


def _check_assignment(scenario: Scenario, path: str, value: Any, where: str) -> None:
    a = Assignment(path, value)
    if a.is_stage_setting:
        raise ScenarioError(f"{where}: {path} is a stage setting; a study sweeps the problem itself")
    try:
        make_variant(scenario, [a])
    except ScenarioError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
