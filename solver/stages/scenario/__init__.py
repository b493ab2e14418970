"""The ``scenario`` stage: the validated, resolved scenario (read and checked by
:mod:`solver.scenario`), stored for the stages after it and for the reader."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ScenarioConfig:
    """The ``scenario`` stage has no settings: it stores the validated, resolved scenario."""


__all__ = ["ScenarioConfig"]
