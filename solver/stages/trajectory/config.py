"""The ``trajectory`` stage's settings (:class:`TrajectoryConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ...errors import ConfigError


@dataclass(frozen=True)
class TrajectoryConfig:
    """Settings of the ``trajectory`` stage."""

    method: Literal["smooth", "topp", "minsnap"] = "smooth"
    """``smooth``: the schedule's plan averaged over a short window, continuous in acceleration
    and jerk within ``j_max`` (:mod:`.smoothing`); ``topp``: the plan as it is, the
    time-optimal profile along each flight path (its acceleration steps); ``minsnap``: a
    minimum-snap curve through the timetable's key points (an ablation; the settings below up
    to ``clearance_margin`` are its own)."""
    jerk_reserve: float = 0.2
    """``smooth``: the jerk is held this share below each drone's ``j_max``. 0.2: with 0.1 a
    rigid-body quadrotor (thrust over weight 2, 50 ms motors) saturated a rotor for a few
    milliseconds as it took off climbing (2 drones of a generated city, still air); at 0.2 none
    of the eight benchmark scenarios saturates, for 0.03-0.09 s more makespan
    (docs/benchmarks.md)."""
    window_share: float = 1.0
    """``smooth``: the second window's width over the first's, ``tau2 / tau1`` in (0, 1]; the
    snap is at most ``2 j / tau2``."""
    order: Literal["snap", "jerk"] = "snap"
    """Derivative whose squared integral is minimised."""
    degree: int = 7
    """Polynomial degree per piece (7..15)."""
    samples_per_piece: int = 12
    """Points per piece where limits and corridor are imposed (>= 10)."""
    max_deviation: float = 3.0
    """Tube radius R of the corridor around each segment [m] (> 0)."""
    sample_dt: float = 0.05
    """Spacing of ``samples.csv`` and of the verification samples [s]."""
    repair_rounds: int = 6
    """Verification-and-repair rounds before giving up."""
    stretch_step: float = 1.05
    """Factor by which all times are stretched when the limits cannot be met."""
    max_stretch: float = 4.0
    """Largest total stretch factor."""
    time_gap_step: float = 1.0
    """Time gap added to the schedule's (``schedule.time_gap``) when a line-of-sight repair is
    needed [s]."""
    widen_step: float = 2.0
    """Extra distance, beyond its shortfall, that a pair of drones that came too close gets in
    the separation of its conflict boxes before the schedule is solved again [m]."""
    workers: int = 0
    """Processes for the per-drone problems (0: one per core; 1: here). The results do not
    depend on it."""
    max_piece_time: float = 1.5
    """Pieces longer than this are split by free C^3 joints (better conditioning) [s]."""
    time_weight: float = 0.0
    """Weight rho of a time term: minimise ``J + rho sum_i (arrival_i - departure_i)`` over the
    common stretch as well [m^2 s^-8 for snap]; 0 flies as fast as the limits allow."""
    limit_margin: float = 0.02
    """Speed and acceleration are held this fraction below their limits at the samples, so
    that the curve between samples keeps the limits."""
    clearance_margin: float = 0.0
    """The corridor's obstacle half-spaces keep this much more than the clearance at the
    samples, so that the curve between samples (and the solver's tolerance) keeps it [m]
    (0 leaves curves that touch the clearance to the repair rounds; 0.01 spares those rounds
    but leaves drone D15 of ``benchmarks/inputs/forest_20.yaml`` without a feasible stretch)."""

    bend_evaluations: int = 100
    """Tries of the search for bent routes of fixed-speed drones (:func:`.fixed_speed._bent`: a route ridden
    further along its circle so that a holding drone holds less; 0: off)."""

    unhashed = ("workers",)
    renamed = {"buffer_step": "time_gap_step", "margin_step": "widen_step"}
    """Settings that change how, not what, the stage computes: left out of the input hash."""

    def __post_init__(self) -> None:
        if self.method not in ("smooth", "topp", "minsnap"):
            raise ConfigError(f"trajectory.method must be smooth, topp or minsnap, got {self.method!r}")
        if not 0 <= self.jerk_reserve < 0.9:
            raise ConfigError(f"trajectory.jerk_reserve must be in [0, 0.9), got {self.jerk_reserve}")
        if not 0 < self.window_share <= 1:
            raise ConfigError(f"trajectory.window_share must be in (0, 1], got {self.window_share}")
        # degree 7 carries position and three derivatives at both ends of a piece, which the
        # constrained problem's free variables are (see free_map)
        if not 7 <= self.degree <= 15:
            raise ConfigError(f"trajectory.degree must be in 7..15, got {self.degree}")
        if not 10 <= self.samples_per_piece <= 200:
            raise ConfigError(
                f"trajectory.samples_per_piece must be in 10..200, got {self.samples_per_piece}"
            )
        if not (self.time_weight >= 0 and math.isfinite(self.time_weight)):
            raise ConfigError(f"trajectory.time_weight must be >= 0, got {self.time_weight}")
        if not 0 <= self.limit_margin < 0.5:
            raise ConfigError(f"trajectory.limit_margin must be in [0, 0.5), got {self.limit_margin}")
        if not 0 <= self.workers <= 256:
            raise ConfigError(f"trajectory.workers must be in 0..256 (0: the cores), got {self.workers}")
        if not (0 <= self.clearance_margin <= 1):
            raise ConfigError(f"trajectory.clearance_margin must be in [0, 1] m, got {self.clearance_margin}")
        for name in ("max_deviation", "sample_dt", "time_gap_step", "widen_step", "max_piece_time"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"trajectory.{name} must be positive, got {value}")
        if not 0 <= self.bend_evaluations <= 10000:
            raise ConfigError(f"trajectory.bend_evaluations must be in 0..10000, got {self.bend_evaluations}")
        if not 0 <= self.repair_rounds <= 20:
            raise ConfigError(f"trajectory.repair_rounds must be in 0..20, got {self.repair_rounds}")
        if not (1 < self.stretch_step <= 2 and 1 <= self.max_stretch <= 100):
            raise ConfigError("trajectory.stretch_step must be in (1, 2] and max_stretch in [1, 100]")
