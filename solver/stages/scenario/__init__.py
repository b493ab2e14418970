"""The ``scenario`` stage: the validated, resolved scenario (read and checked by
:mod:`solver.scenario`), stored for the stages after it and for the reader."""

from __future__ import annotations

from .config import ScenarioConfig

__all__ = ["ScenarioConfig"]
