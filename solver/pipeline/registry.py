"""The stages in pipeline order: the one list.

Each line names a stage and the module that declares its ``STAGE`` (a
:class:`~solver.stages.base.Stage`). Adding a stage is a package under ``solver/stages/`` and one
line here (``docs/architecture.md`` shows an example). This module imports no stage: the command
line reads :data:`STAGE_NAMES` from it before it loads any (``solver validate`` reads a scenario
without numba, pulp or matplotlib); :func:`load_stages` imports them.
"""

from __future__ import annotations

import dataclasses
import functools
from importlib import import_module
from typing import Any

from ..config import build_config, parse_overrides
from ..errors import ConfigError
from ..scenario import Scenario
from ..stages.base import PSEUDO_INPUTS, Stage

REGISTRY: tuple[tuple[str, str], ...] = (
    ("scenario", "solver.stages.scenario.stage"),
    ("safety", "solver.stages.safety.stage"),
    ("paths", "solver.stages.paths.stage"),
    ("conflicts", "solver.stages.conflicts.stage"),
    ("schedule", "solver.stages.schedule.stage"),
    ("trajectory", "solver.stages.trajectory.stage"),
    ("fidelity", "solver.stages.fidelity.stage"),
    ("sensitivity", "solver.stages.sensitivity.stage"),
    ("study", "solver.stages.study.stage"),
    ("tables", "solver.stages.tables.stage"),
    ("animations", "solver.stages.animations.stage"),  # before figures: --until figures makes both
    ("figures", "solver.stages.figures.stage"),
    ("report", "solver.stages.report.stage"),
)
STAGE_NAMES = tuple(name for name, _ in REGISTRY)


@functools.cache
def load_stages() -> tuple[Stage, ...]:
    """The ``STAGE`` of every module of :data:`REGISTRY`, in order, checked by :func:`check_order`.

    Raises
    ------
    ImportError
        When a module declares a stage of another name, or the order does not hold.
    """
    stages = tuple(import_module(module).STAGE for _, module in REGISTRY)
    for (name, module), stage in zip(REGISTRY, stages):
        if stage.name != name:
            raise ImportError(f"{module}.STAGE is named {stage.name!r}, the registry says {name!r}")
    check_order(stages)
    return stages


def check_order(stages: tuple[Stage, ...]) -> None:
    """Raise ImportError unless the names are unique, every stage requires only stages before it
    (or pseudo-inputs, or its own outside inputs), and ``settings_of`` names stages after it."""
    seen: list[str] = []
    for s in stages:
        if s.name in seen or s.name in PSEUDO_INPUTS:
            raise ImportError(f"stage {s.name!r}: the name is taken")
        for r in s.requires:
            if r not in seen and r not in PSEUDO_INPUTS and r not in s.outside:
                raise ImportError(f"stage {s.name!r} requires {r!r}, which is not a stage before it")
        seen.append(s.name)
    for s in stages:
        for later in s.settings_of:
            if later not in seen or seen.index(later) <= seen.index(s.name):
                raise ImportError(f"stage {s.name!r}: settings_of names {later!r}, not a stage after it")


def lang_sections(stages: tuple[Stage, ...] | None = None) -> tuple[str, ...]:
    """The stages with a ``lang`` setting: one language choice sets them all."""
    stages = load_stages() if stages is None else stages
    return tuple(s.name for s in stages if "lang" in {f.name for f in dataclasses.fields(s.config)})


def stage_configs(
    overrides: list[str], stages: tuple[Stage, ...] | None = None
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Resolved config of every stage from ``--set`` items; and the parsed overrides.

    Raises
    ------
    ConfigError
        For unknown stages or settings and values of the wrong type or range.
    """
    stages = load_stages() if stages is None else stages
    sections = {s.name: s.config for s in stages if dataclasses.fields(s.config)}
    parsed = parse_overrides(overrides, sections)
    for name, given in parsed.items():
        for key in given:
            why = getattr(sections[name], "internal", {}).get(key)
            if why:
                raise ConfigError(f"{name}.{key} is set by the pipeline itself, not a setting: {why}")
    configs = {s.name: build_config(s.config, parsed.get(s.name, {}), s.name) for s in stages}
    return configs, parsed


def lang_overrides(
    scenario: Scenario, overrides: list[str], stages: tuple[Stage, ...] | None = None
) -> list[str]:
    """``overrides`` with the report language carried to every stage that has a ``lang``.

    The language is the last of: the scenario's ``report.lang``, then any ``<stage>.lang=``
    override given for ``report`` (``--lang`` gives all of them). A stage's own ``lang``
    override still wins for that stage.
    """
    lang = scenario.report_lang
    for item in overrides:
        if item.split("=", 1)[0].strip() == "report.lang":
            lang = item.split("=", 1)[1].strip()
    if lang not in ("en", "zh"):  # unset, or a bad value that the report's own setting refuses
        return overrides
    explicit = {item.split("=", 1)[0].strip() for item in overrides}
    carried = [f"{s}.lang={lang}" for s in lang_sections(stages) if f"{s}.lang" not in explicit]
    return carried + overrides
