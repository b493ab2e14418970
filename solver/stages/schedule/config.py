"""The ``schedule`` stage's settings (:class:`ScheduleConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ...errors import ConfigError
from ...scenario import parse_objective


@dataclass(frozen=True)
class ScheduleConfig:
    """Settings of the ``schedule`` stage."""

    strategy: Literal["milp", "prioritized", "baseline", "none"] = "milp"
    """How the timetable is decided (see the package docstring)."""
    objective: str = ""
    """Empty: the scenario's ``objective`` (makespan by default); otherwise ``makespan``,
    ``total_time``, ``sum_of_arrivals``, ``first_arrival`` or a weighted mix such as
    ``makespan:1,total_time:0.1``."""
    time_gap: float = 0.0
    """Time gap ``tau_b`` between one drone leaving a box and the other entering it [s]."""
    holds: bool = True
    """Let a multirotor dip or stop before its conflicts (false: it gives way only by leaving
    later, an ablation)."""
    speed_reserve: float = 0.03
    """Share of a multirotor's ``v_max`` the plan leaves unused, for the controller to catch up
    with (the plan cruises at ``(1 - speed_reserve) v_max``); in [0, 0.5]."""
    accel_reserve: float = 0.1
    """Share of a multirotor's ``a_max`` the plan leaves unused, for the controller to reject
    wind and errors with (the plan accelerates and turns at ``(1 - accel_reserve) a_max``); in
    [0, 0.9]."""
    solver: Literal["highs", "cbc"] = "highs"
    """MILP solver: HiGHS (through highspy) or CBC (bundled with PuLP)."""
    time_limit: float = 60.0
    """Time budget of the stage [s], from its start (the lower bound and the timing models
    included): its solves (the prioritized start, the route rounds, the components, each model's
    building included) share the first 90 % of it, each solve at least 0.5 s and the
    tie-breaking LP at least 30 s, and the rest is left for the tie-breaking, the verification and
    the comparison; at the limit the best timetable found is used, and said. The first
    prioritized pass places every drone even past the budget (without it there is no plan), and
    each other strategy of the comparison gets a budget of its own."""
    mip_gap: float = 1e-4
    """Relative MIP gap at which the solver stops."""
    lns_size: int = 0
    """Drones per neighbourhood of the large-neighbourhood search that goes on from a large MILP
    stopped at its limit (:mod:`.lns`: the last drone and those it waits for solved again, the
    others fixed), in the last half of the MILP's time; 0: none."""
    node_limit: int = 0
    """Branch-and-bound nodes after which each HiGHS search stops (0: no limit), with the best
    timetable found and the status ``node_limit``: unlike the time limit, the same nodes on any
    machine, so the same timetable."""
    priority: Literal["length", "order"] = "length"
    """Order of the prioritized strategy's first pass: decreasing flight time, or scenario
    order."""
    priority_passes: int = 3
    """Passes of the prioritized strategy (and of the MILP's start from it): each pass after the
    first places the drones in decreasing order of the time they lost in the passes before (the
    one that waited longest first); the best pass is kept, and the passes stop early when no
    drone loses time. Then, unless nobody waits, the best order on each of the two route sets of
    one sense round the obstacles (:mod:`.senses`), and where one does better up to this many
    passes less one more on it. 1: the single pass in ``priority`` order (and the two of one
    sense)."""
    reinsert_rounds: int = 300
    """Rounds of reinsertion after the prioritized passes (:mod:`.reinsert`: the drone the
    objective turns on and those it waits for placed again, the others fixed; a round is kept
    only when it does better), within the passes' budget, at each turn of the rounds and the
    flip search; 0: none."""
    flip_steps: int = 3000
    """Most steps of each flip search (:mod:`.flips`: a tabu search over the passing orders of
    the prioritized plan's critical paths, each set of orders timed exactly), made after the
    reinsertion rounds, and the two in turn again while a turn gains and time is left; 0:
    none. The search also stops after 300 steps without a better plan."""
    split: bool = True
    """Solve the MILP of each connected component of the conflict graph (drones joined by a
    box or a coupling) on its own, when the objective allows it (makespan, total time, sum of
    arrivals): the same optimum, in smaller problems."""
    warm_start: int = 100
    """Give HiGHS the prioritized timetable as its first solution when a component has at least
    this many passing-order binaries (box groups; 0: never). Small problems solve to optimality
    without it."""
    compare: bool = True
    """Also compute the other strategies for the comparison table (``strategies.csv``)."""
    key_snap: float = 1.0
    """Box boundaries within this distance of a key point snap onto it, growing the box [m]."""
    baseline_step: float = 0.5
    """Departure delays of the ``baseline`` strategy are multiples of this [s]."""
    workers: int = 0
    """Processes that build the tracks' timing models (their holds), and the forked process
    that computes the comparison's baseline while the main strategy solves; 0: a process per
    core from 16 multirotor tracks (and the baseline aside from 16 multirotors) on; 1: all
    here. The results are the same either way."""

    unhashed = ("workers",)
    renamed = {"buffer": "time_gap"}  # a buffer is metres (safety); this is seconds
    """Settings that change how, not what, the stage computes: left out of the input hash."""

    def __post_init__(self) -> None:
        if self.objective:
            object.__setattr__(
                self, "objective", parse_objective(self.objective, "schedule.objective", ConfigError)
            )
        self._check()

    def _check(self) -> None:
        if not (self.time_gap >= 0 and math.isfinite(self.time_gap)):
            raise ConfigError(f"schedule.time_gap must be >= 0, got {self.time_gap}")
        if self.warm_start < 0:
            raise ConfigError(f"schedule.warm_start must be >= 0 binaries (0: never), got {self.warm_start}")
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise ConfigError(f"schedule.time_limit must be positive, got {self.time_limit}")
        if not 1 <= self.priority_passes <= 20:
            raise ConfigError(f"schedule.priority_passes must be in 1..20, got {self.priority_passes}")
        if not (0 <= self.key_snap <= 100):
            raise ConfigError(f"schedule.key_snap must be in [0, 100], got {self.key_snap}")
        for name, most, unit in (
            ("lns_size", 40, " drones"), ("reinsert_rounds", 100000, ""), ("flip_steps", 100000, "")
        ):
            value = getattr(self, name)
            if not 0 <= value <= most:
                raise ConfigError(f"schedule.{name} must be in 0..{most}{unit} (0: none), got {value}")
        if self.node_limit < 0:
            raise ConfigError(f"schedule.node_limit must be >= 0 (0: none), got {self.node_limit}")
        if self.node_limit and self.solver != "highs":
            raise ConfigError(f"schedule.node_limit needs schedule.solver=highs, not {self.solver}")
        if not 0 <= self.mip_gap < 1:
            raise ConfigError(f"schedule.mip_gap must be in [0, 1), got {self.mip_gap}")
        if not (0 <= self.speed_reserve <= 0.5):
            raise ConfigError(f"schedule.speed_reserve must be in [0, 0.5], got {self.speed_reserve}")
        if not (0 <= self.accel_reserve <= 0.9):
            raise ConfigError(f"schedule.accel_reserve must be in [0, 0.9], got {self.accel_reserve}")
        if not 0 <= self.workers <= 256:
            raise ConfigError(f"schedule.workers must be in 0..256 (0: the cores), got {self.workers}")
        if not (0.01 <= self.baseline_step <= 60):
            raise ConfigError(f"schedule.baseline_step must be in [0.01, 60] s, got {self.baseline_step}")
