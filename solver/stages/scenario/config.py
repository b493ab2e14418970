"""The ``scenario`` stage's settings (:class:`ScenarioConfig`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ScenarioConfig:
    """The ``scenario`` stage has no settings: it stores the validated, resolved scenario."""
