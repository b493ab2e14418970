"""Settings and results of the ``schedule`` stage."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ...errors import ConfigError
from ...motion.topp import Profile
from ...scenario import parse_objective
from ...verify import Motion, Verification
from .holds import FlightPlan

FloatArray = NDArray[np.float64]
STRATEGIES = ("milp", "prioritized", "baseline", "none")


@dataclass(frozen=True)
class ScheduleConfig:
    """Settings of the ``schedule`` stage."""

    strategy: Literal["milp", "prioritized", "baseline", "none"] = "milp"
    """How the timetable is decided (see the package docstring)."""
    objective: str = ""
    """Empty: the scenario's ``objective`` (makespan by default); otherwise ``makespan``,
    ``total_time``, ``sum_of_arrivals``, ``first_arrival`` or a weighted mix such as
    ``makespan:1,total_time:0.1``."""
    buffer: float = 0.0
    """Time buffer ``tau_b`` between one drone leaving a box and the other entering it [s]."""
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
    """Settings that change how, not what, the stage computes: left out of the input hash."""

    def __post_init__(self) -> None:
        if self.objective:
            object.__setattr__(
                self, "objective", parse_objective(self.objective, "schedule.objective", ConfigError)
            )
        if not (self.buffer >= 0 and math.isfinite(self.buffer)):
            raise ConfigError(f"schedule.buffer must be >= 0, got {self.buffer}")
        if self.warm_start < 0:
            raise ConfigError(f"schedule.warm_start must be >= 0 binaries (0: never), got {self.warm_start}")
        if not (self.time_limit > 0 and math.isfinite(self.time_limit)):
            raise ConfigError(f"schedule.time_limit must be positive, got {self.time_limit}")
        if not 1 <= self.priority_passes <= 20:
            raise ConfigError(f"schedule.priority_passes must be in 1..20, got {self.priority_passes}")
        if not (0 <= self.key_snap <= 100):
            raise ConfigError(f"schedule.key_snap must be in [0, 100], got {self.key_snap}")
        if not 0 <= self.lns_size <= 40:
            raise ConfigError(f"schedule.lns_size must be in 0..40 drones (0: none), got {self.lns_size}")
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


@dataclass(frozen=True)
class Timetable:
    """Times at every key point of every drone, in scenario order."""

    drone_ids: tuple[str, ...]
    s: tuple[FloatArray, ...]
    """Per drone, (n_k,) [m] arc length of each key point along its flight path, from 0 to the
    path length (a point where the drone hovers appears twice: arriving and leaving)."""
    t: tuple[FloatArray, ...]
    """Per drone, (n_k,) [s] time at each key point, strictly increasing."""
    points: tuple[FloatArray, ...]
    """Per drone, (n_k, 3) [m] position of each key point."""

    def __post_init__(self) -> None:
        for s, t, p in zip(self.s, self.t, self.points):
            if not (s.shape == t.shape and p.shape == (len(s), 3) and len(s) >= 2):
                raise ValueError("Timetable: s (n,), t (n,) and points (n, 3) per drone")

    @property
    def departures(self) -> FloatArray:
        return np.array([t[0] for t in self.t])

    @property
    def arrivals(self) -> FloatArray:
        return np.array([t[-1] for t in self.t])

    def motions(self) -> list[Motion]:
        return [Motion(d, t, p) for d, t, p in zip(self.drone_ids, self.t, self.points)]


STOPPED = ("time_limit", "node_limit")
"""Statuses of a search stopped short at a limit, with the best timetable it found."""
SOLVED = ("optimal", "feasible", *STOPPED)
"""Statuses with a timetable."""


def relative_gap(objective: float, bound: float) -> float:
    """``(objective - bound) / objective``, at least 0; NaN where the bound is unknown or the
    objective is not positive."""
    if not (math.isfinite(bound) and objective > 0):
        return math.nan
    return max((objective - bound) / objective, 0.0)


@dataclass(frozen=True)
class SolverStats:
    """How the timetable was found."""

    strategy: str
    solver: str
    """``highs``, ``cbc`` or ``-`` (no solver)."""
    status: str
    """``optimal``, ``time_limit`` or ``node_limit`` (the best found when the search stopped
    there), ``feasible`` or ``infeasible``."""
    objective: float
    """Objective value, tie-break term excluded [s]."""
    best_bound: float
    """Solver's best bound on the objective [s]; NaN where the solver does not report it."""
    gap: float
    """Relative gap ``(objective - bound) / objective``; NaN where unknown."""
    solve_time_s: float
    variables: int
    binaries: int
    constraints: int
    solves: int
    """Number of MILP solves (one per drone for ``prioritized``)."""

    @property
    def unsearched(self) -> bool:
        """Whether this is a MILP the budget left unsearched: its prioritized start stands
        (:func:`~.strategies.milp_rounds`)."""
        return self.strategy == "milp" and self.solves == 0


def unbounded_stats(
    strategy: str, solver: str, status: str, objective: float, seconds: float = 0.0, solves: int = 0
) -> SolverStats:
    """The statistics of a plan found without a bound on its objective (no gap, no model)."""
    return SolverStats(strategy, solver, status, objective, math.nan, math.nan, seconds, 0, 0, 0, solves)


@dataclass(frozen=True)
class StrategyRow:
    """One row of the strategy comparison."""

    strategy: str
    makespan: float
    total_time: float
    sum_of_arrivals: float
    delay_over_bound: float
    """Makespan minus its lower bound [s]."""
    solve_time_s: float
    separation_violations: int
    clearance_violations: int
    min_separation: float
    status: str
    sight_violations: int = 0
    """Samples where two coupled drones see each other."""


@dataclass(frozen=True)
class TrackPlan:
    """The decided timing of one drone (on one route): the times it reaches and leaves each key
    point of its track, and, for a multirotor, how it flies."""

    route: int
    s: FloatArray
    """(n_keys,) [m] arc lengths of the key points (along the path the drone flies)."""
    points: FloatArray
    """(n_keys, 3) [m] their positions."""
    arrive: FloatArray
    """(n_keys,) [s] time the drone reaches each key point."""
    leave: FloatArray
    """(n_keys,) [s] time it leaves it (later only where it hovers)."""
    flight: FlightPlan | None = None
    """Departure and holds of a multirotor (None: a fixed-speed drone, timed by ``arrive``)."""
    profile: Profile | None = None
    """Its flown profile (multirotors)."""

    @property
    def departure(self) -> float:
        return float(self.arrive[0])

    @property
    def arrival(self) -> float:
        return float(self.arrive[-1])


Result = tuple[dict[int, TrackPlan], NDArray[np.int8], SolverStats]
"""A strategy's plan: each drone's track plan, each box's passing order, and how it was found."""


@dataclass(frozen=True)
class ScheduleResult:
    """Output of the ``schedule`` stage."""

    timetable: Timetable
    objective: str
    """The canonical objective that was minimised."""
    box_first: NDArray[np.int8]
    """(n_boxes,) 1: drone i passes first, -1: drone j first, 0: undecided (strategy none)."""
    box_slack: FloatArray
    """(n_boxes,) [s] slack of the chosen side's constraint (negative: violated)."""
    own_times: FloatArray
    """(n_drones,) [s] own-path time: least flight time of each drone alone on its chosen
    route, the time-optimal flight along its own flight path (multirotors), ``L / v`` (fixed
    speed). Not a bound for other paths: :attr:`bounds` is."""
    earliest: FloatArray
    """(n_drones,) [s] earliest departures."""
    stats: SolverStats
    verification: Verification
    config: ScheduleConfig
    """The settings that made it (a later stage that re-solves starts from them)."""
    comparison: tuple[StrategyRow, ...] = field(default=())
    routes: NDArray[np.int64] | None = None
    """(n_drones,) route of each drone (index into :meth:`PathSet.routes`); None: all 0."""
    bounds: FloatArray | None = None
    """(n_drones,) [s] certified least flight time of each drone along any obstacle-free path
    (:mod:`.bound`), without the earliest departure; None: not known (results of an older
    version)."""
    plans: tuple[FlightPlan | None, ...] = ()
    """Per drone: how a multirotor flies (departure, holds); None for a fixed-speed drone.
    Empty: every drone flies its timetable (results of an older version)."""

    def __post_init__(self) -> None:
        if self.routes is None:
            n = len(self.timetable.drone_ids)
            object.__setattr__(self, "routes", np.zeros(n, dtype=np.int64))

    @property
    def makespan(self) -> float:
        return float(self.timetable.arrivals.max())

    @property
    def makespan_bound(self) -> float:
        """Lower bound of the makespan of any plan, ``max_i (e_i + B_i)`` with ``B_i`` the
        certified :attr:`bounds` [s]; NaN where they are not known."""
        if self.bounds is None:
            return math.nan
        return float(np.max(self.earliest + self.bounds))

    @property
    def own_makespan(self) -> float:
        """Own-path time of the makespan, ``max_i (e_i + T_i)`` with ``T_i`` the
        :attr:`own_times` [s]: what the drones alone would reach along the toolkit's paths."""
        return float(np.max(self.earliest + self.own_times))
