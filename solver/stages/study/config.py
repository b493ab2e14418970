"""The ``study`` stage's settings (:class:`StudyConfig`)."""

from __future__ import annotations

from dataclasses import dataclass

from ...errors import ConfigError


@dataclass(frozen=True)
class StudyConfig:
    """Settings of the ``study`` stage."""

    enabled: bool = True
    """False skips the study (the report then leaves its section out)."""
    workers: int = 0
    """Processes for the sweep variants (0: the machine's cores; 1: in this process)."""
    sight_step_factor: float = 2.0
    """Sweep variants use line-of-sight cells this many times coarser than the run's
    (``conflicts.sight_step``; 1 keeps them); the answers use the run's own."""

    def __post_init__(self) -> None:
        if not 0 <= self.workers <= 64:
            raise ConfigError(f"study.workers must be in 0..64 (0: the cores), got {self.workers}")
        if not 1 <= self.sight_step_factor <= 10:
            raise ConfigError(f"study.sight_step_factor must be in [1, 10], got {self.sight_step_factor}")
