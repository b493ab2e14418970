"""Settings of the ``safety`` stage."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ...errors import ConfigError

MAX_ROUNDS = 10
"""Most rounds of the ``auto`` loop (``safety.rounds``)."""
VALIDATION_STREAM = MAX_ROUNDS + 1
"""The ``fidelity.stream`` of the validation runs: the rounds fly streams 1 to
:data:`MAX_ROUNDS`, the ``fidelity`` stage stream 0, so these draws sized nothing."""


@dataclass(frozen=True)
class SafetyConfig:
    """Settings of the ``safety`` stage: the buffers the plan keeps beyond the problem's
    clearance and separation, for the errors of the flight."""

    margin: str = "auto"
    """``auto``: buffers sized from the closed loop (plan, fly ``runs`` runs, size, plan
    again) until the violation probability meets ``target_violation``; a number [m]: that
    buffer on both distances, not flown here; two numbers ``c,s`` [m]: the clearance and the
    separation buffers; ``0``: none (the plan keeps the problem's distances exactly). ``auto``
    leaves a problem with fixed-speed drones without buffers: they fly their own model."""
    target_violation: float = 0.05
    """Largest share of closed-loop runs in which some pair comes closer than the separation or
    some drone closer to an obstacle than its clearance (``auto``)."""
    rounds: int = 3
    """Most rounds of the ``auto`` loop (each a plan and ``runs`` flights)."""
    runs: int = 20
    """Closed-loop runs of each round of the ``auto`` loop: its own Monte Carlo size, whatever
    ``fidelity.runs`` (the report's) is. Round ``r`` flies the draws of ``fidelity.stream`` ``r``:
    fresh ones each round, and none of them those the ``fidelity`` stage then flies."""
    design_share: float = 0.5
    """Share of ``target_violation`` the buffers are sized for (the rest is room for the
    estimate's own error); split evenly between the clearance and the separation."""
    step: float = 0.1
    """Least increase of a buffer after a round that breached that distance too often [m]."""
    validation_runs: int = 59
    """Closed-loop runs of the accepted plan on draws no round flew (``auto``; 0: none), whose
    exact one-sided 95 % bound on the violation probability is the claim the tables and the
    report make. 59 runs without a breach are the fewest that show the default target of 5 %
    (``ln 0.05 / ln(1 - p)`` for a target ``p``: 299 for 1 %)."""

    def __post_init__(self) -> None:
        self.buffers()  # checks the text
        if not 0.0 < self.target_violation < 1.0:
            raise ConfigError(f"safety.target_violation must be in (0, 1), got {self.target_violation}")
        if not 1 <= self.rounds <= MAX_ROUNDS:
            raise ConfigError(f"safety.rounds must be in 1..{MAX_ROUNDS}, got {self.rounds}")
        if not 1 <= self.runs <= 10000:
            raise ConfigError(f"safety.runs must be in 1..10000, got {self.runs}")
        if not 0 <= self.validation_runs <= 10000:
            raise ConfigError(f"safety.validation_runs must be in 0..10000, got {self.validation_runs}")
        if not 0.0 < self.design_share <= 1.0:
            raise ConfigError(f"safety.design_share must be in (0, 1], got {self.design_share}")
        if not (self.step > 0 and math.isfinite(self.step)):
            raise ConfigError(f"safety.step must be positive, got {self.step}")

    @property
    def auto(self) -> bool:
        return self.margin.strip().lower() == "auto"

    def buffers(self) -> tuple[float, float] | None:
        """``(clearance, separation)`` [m] of a fixed margin; None for ``auto``."""
        text = self.margin.strip().lower()
        if text == "auto":
            return None
        parts = [p.strip() for p in text.split(",")]
        try:
            values = [float(p) for p in parts]
        except ValueError:
            values = []
        if len(values) not in (1, 2) or not all(math.isfinite(v) and 0.0 <= v <= 1000.0 for v in values):
            raise ConfigError(
                f"safety.margin must be auto, a buffer in metres (0..1000) or two of them "
                f"'clearance,separation', got {self.margin!r}"
            )
        return (values[0], values[-1])
