"""The ``conflicts`` stage's settings (:class:`ConflictsConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ...errors import ConfigError


@dataclass(frozen=True)
class ConflictsConfig:
    """Settings of the ``conflicts`` stage."""

    extra_separation: float = 0.0
    """Extra distance added to ``safety.separation`` when building boxes [m], >= 0 (room for the
    later smoothing of the paths)."""
    cover: Literal["staircase", "box"] = "staircase"
    """How the forbidden set of a pair is covered (see the module docstring): strips that share
    one passing order, or one bounding box per connected set (an ablation, the earlier
    default)."""
    strip: float = 0.0
    """Largest strip of the staircase cover along the first drone's path [m]; 0: ``d / 4``."""
    merge: bool = True
    """With ``cover: box``, merge overlapping boxes of a pair into their bounding box (false keeps
    one box per segment pair, an ablation)."""
    sight_margin: float = 0.5
    """Line of sight counts as blocked only where the joining segment passes at least this deep
    inside the obstacle [m], >= 0: room for the turns and holds of the flown trajectory."""
    sight_step: float = 0.0
    """Largest cell edge of the line-of-sight grid in arc length [m]; 0: the shorter path's
    length / 1000 (at least 0.25 m)."""
    sight_strip: int = 2
    """Cells per staircase step along the second drone's path (>= 1): the cover exceeds the
    exact region by at most this many cells plus one."""

    workers: int = 0
    """Processes that measure the route pairs (0: one per core from
    :data:`~solver.stages.conflicts.find.POOL_PAIRS` pairs on; 1: here). The boxes do not
    depend on it."""

    unhashed = ("workers",)
    """Settings that change how, not what, the stage computes: left out of the input hash."""
    renamed = {"margin": "extra_separation"}  # "margin" is the safety stage's mode

    def __post_init__(self) -> None:
        if not (self.extra_separation >= 0 and math.isfinite(self.extra_separation)):
            raise ConfigError(f"conflicts.extra_separation must be >= 0, got {self.extra_separation}")
        if not (self.sight_margin >= 0 and math.isfinite(self.sight_margin)):
            raise ConfigError(f"conflicts.sight_margin must be >= 0, got {self.sight_margin}")
        if not (self.sight_step >= 0 and math.isfinite(self.sight_step)):
            raise ConfigError(f"conflicts.sight_step must be >= 0 (0: auto), got {self.sight_step}")
        if not (self.strip >= 0 and math.isfinite(self.strip)):
            raise ConfigError(f"conflicts.strip must be >= 0 m (0: auto), got {self.strip}")
        if not 0 <= self.workers <= 256:
            raise ConfigError(f"conflicts.workers must be in 0..256 (0: the cores), got {self.workers}")
        if not 1 <= self.sight_strip <= 100:
            raise ConfigError(f"conflicts.sight_strip must be in 1..100, got {self.sight_strip}")
