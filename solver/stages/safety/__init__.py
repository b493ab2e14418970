"""The ``safety`` stage: buffers on the clearance and the separation, sized from the closed
loop so that the flown plan keeps the problem's distances. The stage's settings, result,
sizing formulas and artifacts live here; the loop that plans and flies is
:mod:`solver.stages.planning.margins`, above the stages it runs."""

from ..distances import station_room
from .config import SafetyConfig
from .result import SafetyResult, SafetyRound, SafetyValidation
from .sizing import clopper_pearson, gumbel_fit, runs_for_claim, size_buffer, tail_quantile, upper_bound
from .without_loop import provisional_margins, smoothing_allowance

__all__ = [
    "SafetyConfig",
    "SafetyResult",
    "SafetyRound",
    "SafetyValidation",
    "clopper_pearson",
    "gumbel_fit",
    "provisional_margins",
    "runs_for_claim",
    "size_buffer",
    "smoothing_allowance",
    "station_room",
    "tail_quantile",
    "upper_bound",
]
