"""The ``sensitivity`` stage's settings (:class:`SensitivityConfig`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ...errors import ConfigError
from ...scenario import Scenario


def _factors(text: str, where: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ConfigError(f"{where} must be a comma list of numbers like 0.8,1,1.2, got {text!r}") from None
    if not values or any(not (0 < v <= 100) for v in values):
        raise ConfigError(f"{where} must be positive factors like 0.8,1,1.2, got {text!r}")
    return values


@dataclass(frozen=True)
class SensitivityConfig:
    """Settings of the ``sensitivity`` stage."""

    enabled: bool = True
    """False skips the analysis (the report then says it was not run)."""
    separation_factors: str = "0.5,0.75,1,1.25,1.5"
    """Default sweep: factors of ``safety.separation`` (used without a ``sensitivity:`` block)."""
    v_max_factors: str = "0.8,0.9,1,1.1,1.2"
    """Default sweep: factors of every drone's ``v_max``."""

    def __post_init__(self) -> None:
        _factors(self.separation_factors, "sensitivity.separation_factors")
        _factors(self.v_max_factors, "sensitivity.v_max_factors")

    def parameters(self, scenario: Scenario) -> tuple[tuple[str, tuple[Any, ...]], ...]:
        """The scenario's own parameters, else the default pair (as factors ``x<f>``)."""
        if scenario.sensitivity:
            return scenario.sensitivity
        sep = _factors(self.separation_factors, "sensitivity.separation_factors")
        vmax = _factors(self.v_max_factors, "sensitivity.v_max_factors")
        return (
            ("safety.separation", tuple(f"x{f:g}" for f in sep)),
            ("drones.*.v_max", tuple(f"x{f:g}" for f in vmax)),
        )
