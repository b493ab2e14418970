"""Results of the ``schedule`` stage (its settings are in :mod:`.config`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ...motion.topp import Profile
from ...verify import Motion, Verification
from .config import ScheduleConfig
from .holds import FlightPlan

FloatArray = NDArray[np.float64]
STRATEGIES = ("milp", "prioritized", "baseline", "none")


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
