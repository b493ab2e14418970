"""What the ``safety`` stage gives: the buffers, the rounds of the loop that sized them and the
validation of the accepted plan (the loop itself: :mod:`solver.stages.planning.margins`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ...scenario import Scenario
from ..distances import Distances
from .sizing import runs_for_claim, upper_bound


@dataclass(frozen=True)
class SafetyRound:
    """One round of the loop: the plan made with these buffers, flown ``runs`` times."""

    round: int
    clearance_buffer: float
    """[m]"""
    separation_buffer: float
    """[m]"""
    runs: int
    violating_runs: int
    """Runs with a breach of the problem's clearance or separation."""
    clearance_runs: int
    """Runs that breach the clearance."""
    separation_runs: int
    """Runs that breach the separation."""
    probability: float
    """``violating_runs / runs``."""
    ci_low: float
    """Clopper-Pearson 95 % interval of the probability."""
    ci_high: float
    makespan: float
    """Latest arrival of the verified trajectories [s]."""
    clearance_deficit_max: float
    """Largest run deficit against the planning clearance [m] (-inf without obstacles)."""
    separation_deficit_max: float
    """Largest run deficit against the planning separation [m] (-inf with one drone)."""


@dataclass(frozen=True)
class SafetyValidation:
    """The accepted plan flown on draws that sized nothing (see the module docstring)."""

    runs: int
    violating_runs: int
    """Runs with a breach of the problem's clearance or separation."""
    clearance_runs: int
    separation_runs: int
    probability: float
    """``violating_runs / runs``."""
    clearance_deficit_max: float
    """Largest run deficit against the planning clearance [m] (-inf without obstacles)."""
    separation_deficit_max: float
    """Largest run deficit against the planning separation [m] (-inf with one drone)."""

    @property
    def upper(self) -> float:
        """The exact one-sided 95 % upper bound of the violation probability (Clopper-Pearson,
        :func:`.sizing.upper_bound`)."""
        return upper_bound(self.violating_runs, self.runs)

    def claims(self, target: float) -> bool:
        """Whether the runs show the violation probability at most ``target`` at 95 %."""
        return self.upper <= target + 1e-12


@dataclass(frozen=True)
class SafetyResult:
    """Output of the ``safety`` stage."""

    mode: str
    """``auto`` (sized by the loop), ``fixed`` (given buffers), ``off`` (no buffer),
    ``fixed-speed`` (``auto`` on a problem with fixed-speed drones: no buffer) or ``unsized``
    (``auto`` in a run that stops before the closed loop: no buffer, :func:`provisional_margins`)."""
    clearance_buffer: float
    """Added to the problem's obstacle clearance for planning [m]."""
    separation_buffer: float
    """Added to the problem's separation for planning [m]."""
    target: float
    """``safety.target_violation``."""
    rounds: tuple[SafetyRound, ...] = ()
    """The loop's rounds (``auto``), the last one the plan handed on."""
    note: str = ""
    """What limited the buffers, or why there are none."""
    deficits: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 4)), compare=False)
    """(runs of all rounds, 4): round, run, clearance deficit and separation deficit [m] of each
    run against its round's planning distances (-inf where there is nothing to measure)."""
    smoothing: float = 0.0
    """The smoothing allowance [m] (:func:`solver.motion.smooth.allowance`; 0 unless
    ``trajectory.method`` is ``smooth``): the time-optimal plan keeps it on top of the buffered
    clearance (as far as the stations allow) and twice on the separation, so that the smooth
    flights averaged from it keep the buffered distances (:meth:`timing`)."""
    validation: SafetyValidation | None = None
    """The accepted plan's validation runs (``auto`` with ``safety.validation_runs`` > 0)."""
    handover: dict[str, Any] = field(default_factory=dict, compare=False, repr=False)
    """The last round's stage results (name -> result), computed here and handed to the stages
    that would compute them again with the same inputs; never written. Not ``fidelity``'s: that
    stage flies draws of its own, none of which sized the buffers."""

    @property
    def distances(self) -> Distances:
        """The planning distances: the buffers and the smoothing allowance."""
        return Distances(self.clearance_buffer, self.separation_buffer, self.smoothing)

    def planning(self, scenario: Scenario) -> Scenario:
        """The scenario the trajectories are verified against (:meth:`Distances.planning`)."""
        return self.distances.planning(scenario)

    def timing(self, scenario: Scenario) -> Scenario:
        """The scenario the paths, the conflicts and the schedule plan with
        (:meth:`Distances.timing`)."""
        return self.distances.timing(scenario)

    @property
    def met(self) -> bool | None:
        """Whether the last round met the target (None without rounds)."""
        if not self.rounds:
            return None
        return self.rounds[-1].probability <= self.target + 1e-12

    @property
    def runs_for_claim(self) -> int:
        """Runs, none of them breaching, that would show the target at 95 % confidence."""
        return runs_for_claim(self.target)
