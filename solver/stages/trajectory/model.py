"""The trajectory stage's results: one drone's piecewise polynomial (:class:`DroneTrajectory`)
and the set the stage hands on (its settings are in :mod:`.config`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...motion.flight import evaluate as _evaluate_pieces
from ...motion.flight import sample as _sample_pieces
from ...verify import Verification
from ..schedule import ScheduleResult

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DroneTrajectory:
    """Piecewise polynomial of one drone."""

    drone: str
    breaks: FloatArray
    """(n + 1,) [s] piece boundaries (absolute times); departure first, arrival last."""
    coeffs: FloatArray
    """(n, D + 1, 3) coefficients in scaled time: ``p(t) = sum_j c[k, j] tau^j``,
    ``tau = (t - breaks[k]) / (breaks[k + 1] - breaks[k])`` [m]."""
    cost: float
    """Integral of the squared snap (or jerk) [m^2 / s^7 (s^5)] of a minimum-snap curve; NaN
    for a flight whose acceleration jumps (``topp``: its snap is not finite)."""
    method: str
    """``topp`` (the time-optimal flight), ``corners`` (the baseline's, stopping at each
    corner), ``dubins...`` (a fixed-speed drone), or ``closed_form`` / ``qp`` (minimum snap)."""
    solve_time_s: float
    iteration_limits: int = 0
    """Stretches of this drone's search at which Clarabel stopped the full QP at its iteration
    limit, counted as infeasible there (the search went on to a longer stretch; minimum snap
    only, 0 elsewhere)."""

    def __post_init__(self) -> None:
        n = len(self.breaks) - 1
        if n < 1 or self.coeffs.ndim != 3 or self.coeffs.shape[0] != n or self.coeffs.shape[2] != 3:
            raise ValueError("DroneTrajectory: coeffs must be (pieces, degree + 1, 3)")

    def evaluate(self, t: FloatArray, r: int = 0) -> FloatArray:
        """``r``-th time derivative (k, 3) at times (k,) within ``[breaks[0], breaks[-1]]``."""
        return _evaluate_pieces(self.breaks, self.coeffs, t, r)


@dataclass(frozen=True)
class TrajectorySet:
    """Output of the ``trajectory`` stage."""

    drones: tuple[DroneTrajectory, ...]
    stretch: float
    """Common time stretch applied to the schedule (1: none)."""
    time_gap: float
    """The schedule's time gap in the end (``schedule.time_gap``, raised by line-of-sight
    repairs) [s]."""
    repair_rounds: int
    """Rounds of repair that were needed (0: verified at once)."""
    verification: Verification
    schedule: ScheduleResult
    """The timetable the trajectories pass through (re-solved if the time gap was raised)."""
    sample_dt: float
    """[s]"""
    widened: tuple[tuple[str, str, float], ...] = ()
    """Drone pairs whose conflict boxes the separation repair rebuilt wider, and by how much
    [m] (``schedule`` avoids the wider boxes)."""
    delay: float = 0.0
    """``smooth``: the delay of every trajectory against the schedule [s] (0: none)."""
    windows: tuple[tuple[str, float, float], ...] = ()
    """``smooth``: each multirotor's window ``(drone, tau1, tau2)`` [s]."""
    fallback: str = ""
    """Why the ``smooth`` method flew the time-optimal flights instead: all of them (a missed time
    window, a failed check), or the drones it names, each delayed like the smooth ones (a check
    of its own flight failed); ``""``: every multirotor flies smooth."""

    def samples(self, i: int) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Times (m,), positions, velocities and accelerations (m, 3) of drone i every
        ``sample_dt`` from departure to arrival (both included)."""
        tr = self.drones[i]
        return sample_trajectory(tr, self.sample_dt)


def sample_trajectory(tr: DroneTrajectory, dt: float):
    return _sample_pieces(tr.breaks, tr.coeffs, dt)


