"""The ``safety`` stage: buffers on the clearance and the separation, sized from the closed
loop so that the flown plan keeps the problem's distances (see :mod:`.margins`)."""

from .config import SafetyConfig
from .margins import (
    Pipeline,
    SafetyResult,
    SafetyRound,
    SafetyValidation,
    plan_margins,
    provisional_margins,
    station_room,
)
from .sizing import clopper_pearson, gumbel_fit, runs_for_claim, size_buffer, tail_quantile, upper_bound

__all__ = [
    "Pipeline",
    "SafetyConfig",
    "SafetyResult",
    "SafetyRound",
    "SafetyValidation",
    "clopper_pearson",
    "gumbel_fit",
    "plan_margins",
    "provisional_margins",
    "runs_for_claim",
    "size_buffer",
    "station_room",
    "tail_quantile",
    "upper_bound",
]
