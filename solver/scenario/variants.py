"""Variants of a scenario: one setting moved, the rest as given.

A *parameter* is a dotted path, or the name of an entry of the scenario's ``parameters:`` block
(used elsewhere in the file as ``${name}``). Into the scenario document (its first part a
top-level key):
``safety.separation``, ``drone_defaults.v_max``, ``world.resolution``, ``obstacles.2.radius``
(list items by index), ``drones.B.v_max`` (drones by id) or ``drones.*.v_max`` (every drone).
Or a stage setting, ``section.key`` such as ``schedule.objective``.

A *value* is a number, a word or a boolean, or a factor ``x0.8`` (also ``×0.8``) that multiplies
the current value: ``drones.*.v_max: [x0.8, x1, x1.2]`` scales each drone's own limit.

The sensitivity section of the report and the sweeps of a later stage both build on
:func:`make_variant`.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
from typing import Any

from ..errors import ScenarioError
from .model import DRONE_FIELD_DEFAULTS, MAX_SENSITIVITY_PARAMETERS, MAX_SENSITIVITY_VALUES, TOP_KEYS
from .problem import parse_problem, substitute_parameters

SENSITIVITY_STAGES = ("paths", "conflicts", "schedule")
"""The stages the sensitivity analysis runs: the only stage settings its parameters may name."""
FACTOR = re.compile(r"^\s*[x×*]\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*$")


@dataclasses.dataclass(frozen=True)
class Assignment:
    """One parameter set to one value."""

    path: str
    """Dotted parameter path, or the name of a ``parameters:`` entry (``dB`` is
    ``parameters.dB``)."""
    value: Any
    """As written: a number, word, boolean or factor text ``x0.8``."""

    def __post_init__(self) -> None:
        if "." not in self.path and self.path not in TOP_KEYS:
            object.__setattr__(self, "path", f"parameters.{self.path}")

    @property
    def is_stage_setting(self) -> bool:
        return self.path.split(".", 1)[0] not in TOP_KEYS

    @property
    def label(self) -> str:
        """The value for tables: ``×0.8`` for a factor, else the value."""
        factor = factor_of(self.value)
        if factor is not None:
            return f"×{factor:g}"
        if isinstance(self.value, float):
            return f"{self.value:g}"
        return str(self.value).lower() if isinstance(self.value, bool) else str(self.value)


def factor_of(value: Any) -> float | None:
    """The factor of ``x0.8`` / ``×0.8`` text; None for any other value."""
    if isinstance(value, str):
        m = FACTOR.match(value)
        if m:
            return float(m.group(1))
    return None


def parse_sensitivity(value: Any, scenario) -> tuple[tuple[str, tuple[Any, ...]], ...]:
    """Check a scenario's ``sensitivity:`` block, ``{path: [values]}``.

    Every value of a scenario parameter is applied and the variant validated here, so a bad
    value is reported when the file is loaded, naming the parameter and the value.

    Raises
    ------
    ScenarioError
        For a block that is not a mapping of non-empty lists, too many parameters or values, a
        path that does not lead to a setting, or a value that makes the scenario invalid.
    """
    if not isinstance(value, dict) or not value:
        raise ScenarioError("sensitivity must be a mapping of parameter paths to lists of values")
    if len(value) > MAX_SENSITIVITY_PARAMETERS:
        raise ScenarioError(
            f"sensitivity has {len(value)} parameters; at most {MAX_SENSITIVITY_PARAMETERS} "
            "(a full sweep is a job for its own command)"
        )
    out: list[tuple[str, tuple[Any, ...]]] = []
    for path, values in value.items():
        where = f"sensitivity.{path}"
        if not isinstance(path, str) or not re.fullmatch(r"[A-Za-z0-9_*-]+(\.[A-Za-z0-9_*-]+)*", path):
            raise ScenarioError(
                f"sensitivity: {path!r} is not a dotted parameter path like safety.separation"
            )
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where} must be a non-empty list of values, got {values!r}")
        if len(values) > MAX_SENSITIVITY_VALUES:
            raise ScenarioError(f"{where} has {len(values)} values; at most {MAX_SENSITIVITY_VALUES}")
        for v in values:
            if isinstance(v, (dict, list)) or v is None:
                raise ScenarioError(f"{where}: {v!r} is not a single number, word or factor like x0.8")
            if isinstance(v, float) and not math.isfinite(v):
                raise ScenarioError(f"{where}: {v!r} is not a finite number")
            a = Assignment(path, v)
            if not a.is_stage_setting:
                make_variant(scenario, [a])
        section = Assignment(path, 0).path.split(".", 1)[0]
        if Assignment(path, 0).is_stage_setting and section not in SENSITIVITY_STAGES:
            close = difflib.get_close_matches(section, list(TOP_KEYS) + list(SENSITIVITY_STAGES), n=1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ScenarioError(
                f"sensitivity.{path}: {section!r} is neither a part of the scenario nor a stage the "
                f"analysis runs ({', '.join(SENSITIVITY_STAGES)}){hint}"
            )
        out.append((path, tuple(values)))
    return tuple(out)


def make_variant(scenario, assignments: list[Assignment]):
    """The scenario with ``assignments`` applied, and the stage settings among them.

    Returns
    -------
    (Scenario, dict)
        The validated variant (its name unchanged) and ``{section: {key: value}}`` of the
        stage-setting assignments, to be checked by the stage's config.

    Raises
    ------
    ScenarioError
        Naming the parameter and value, when a path leads nowhere, a factor meets a value that
        is not a number, or the variant is not a valid scenario.
    """
    doc = scenario.problem_document()
    settings: dict[str, dict[str, Any]] = {}
    for a in assignments:
        where = f"{a.path} = {a.value}"
        if a.is_stage_setting:
            parts = a.path.split(".")
            if len(parts) != 2:
                raise ScenarioError(
                    f"{where}: a stage setting is written section.key, e.g. schedule.objective"
                )
            if factor_of(a.value) is not None:
                raise ScenarioError(f"{where}: factors apply to scenario values, give the setting itself")
            settings.setdefault(parts[0], {})[parts[1]] = a.value
            continue
        for container, key, current in _targets(doc, a.path.split("."), where):
            factor = factor_of(a.value)
            if factor is None:
                container[key] = a.value
            elif isinstance(current, bool) or not isinstance(current, (int, float)):
                raise ScenarioError(f"{where}: a factor needs a number there, found {current!r}")
            else:
                container[key] = float(current) * factor
    try:
        variant = parse_problem(doc)
    except ScenarioError as exc:
        given = ", ".join(f"{a.path} = {a.value}" for a in assignments if not a.is_stage_setting)
        raise ScenarioError(f"{given}: {exc}") from None
    variant = dataclasses.replace(
        variant, report_lang=scenario.report_lang, report_title=scenario.report_title,
        sensitivity=scenario.sensitivity,
    )
    return variant, settings


def _targets(doc: dict, parts: list[str], where: str) -> list[tuple[Any, Any, Any]]:
    """``(container, key, current value)`` of every place a path names; ``container`` is in the
    document as written (``${name}`` kept), the current value is the one the scenario means."""
    resolved = substitute_parameters(doc)
    if parts[0] == "parameters":
        declared = doc.get("parameters") or {}
        if len(parts) != 2 or parts[1] not in declared:
            known = ", ".join(map(str, declared)) or "none"
            name = ".".join(parts[1:])
            raise ScenarioError(f"{where}: {name!r} is not declared in parameters (declared: {known})")
        return [(declared, parts[1], declared[parts[1]])]
    if parts[0] == "drones":
        return _drone_targets(doc, resolved, parts, where)
    return _section_target(doc, resolved, parts, where)


def _drone_targets(doc: dict, resolved: dict, parts: list[str], where: str) -> list[tuple[Any, Any, Any]]:
    """The targets of ``drones.<id or *>.<field>``: the field of the drone with that id, or of
    every drone (a fixed-speed drone's ``v_max`` is its ``speed``)."""
    if len(parts) != 3:
        raise ScenarioError(f"{where}: a drone setting is written drones.<id or *>.<field>")
    ident, key = parts[1], parts[2]
    pairs = list(zip(doc["drones"], resolved["drones"]))
    chosen = [(raw, res) for raw, res in pairs if ident == "*" or str(res.get("id")) == ident]
    if not chosen:
        ids = ", ".join(str(res.get("id")) for _, res in pairs)
        raise ScenarioError(f"{where}: no drone has the id {ident!r}; ids: {ids}")
    defaults = resolved.get("drone_defaults") or {}
    out = []
    for raw, res in chosen:
        field = key
        if key == "v_max" and res.get("motion", defaults.get("motion")) == "fixed_speed":
            field = "speed"  # a fixed-speed drone's speed is its v_max
        out.append((raw, field, res.get(field, defaults.get(field, DRONE_FIELD_DEFAULTS.get(field)))))
    return out


def _section_target(doc: dict, resolved: dict, parts: list[str], where: str) -> list[tuple[Any, Any, Any]]:
    """The one target of a path through sections and list items (a missing section is made)."""
    node: Any = doc
    mirror: Any = resolved
    for k, part in enumerate(parts[:-1]):
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ScenarioError(
                    f"{where}: {'.'.join(parts[:k])} has items 0..{len(node) - 1}, not {part!r}"
                )
            node = node[int(part)]
            mirror = mirror[int(part)] if isinstance(mirror, list) and int(part) < len(mirror) else None
        elif isinstance(node, dict):
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
            mirror = mirror.get(part) if isinstance(mirror, dict) else None
        else:
            raise ScenarioError(f"{where}: {'.'.join(parts[: k + 1])} is not a section")
    last = parts[-1]
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise ScenarioError(f"{where}: no item {last!r}")
        current = mirror[int(last)] if isinstance(mirror, list) and int(last) < len(mirror) else None
        return [(node, int(last), current)]
    if not isinstance(node, dict):
        raise ScenarioError(f"{where}: {'.'.join(parts[:-1])} is not a section")
    return [(node, last, mirror.get(last) if isinstance(mirror, dict) else None)]
