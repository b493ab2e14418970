"""Settings of the ``fidelity`` stage."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Literal

from ...errors import ConfigError


@dataclass(frozen=True)
class FidelityConfig:
    """Settings of the ``fidelity`` stage: Monte Carlo, plant, sensors, estimator, controller."""

    runs: int = 20
    """Monte Carlo runs K (each with its own seed)."""
    seed: int = 0
    """Base seed; run ``k`` draws from ``numpy.random.default_rng([seed, k])``."""
    stream: int = 0
    """Which draws: 0 those above; ``r > 0`` run ``k``'s from ``default_rng([seed, k, r])``, a
    stream of its own. The ``safety`` loop flies round ``r`` on stream ``r`` and the accepted
    plan's validation on stream 11, so the stage's own runs (stream 0) are draws that sized no
    buffer."""
    workers: int = 0
    """Worker processes (0: one per CPU core, at most ``runs``; 1: in this process)."""
    dt: float = 0.01
    """Plant, accelerometer and EKF-prediction step [s] (RK4; 100 Hz)."""
    control_dt: float = 0.1
    """MPC (and GPS) period [s]; a multiple of ``dt``."""
    horizon: int = 20
    """MPC horizon N [steps of ``control_dt``]."""
    input_block: int = 2
    """MPC move blocking: the command's deviation from the feed-forward is held over this many
    steps of the horizon (fewer decisions, a faster QP; 1 decides every step)."""
    controller: Literal["mpc", "pd"] = "mpc"
    """``mpc``, or ``pd`` (feed-forward plus PD on the estimate: the MPC ablation)."""
    estimator: Literal["ekf", "gps"] = "ekf"
    """``ekf``, or ``gps`` (the EKF ablation: the last raw fix as the position and the plan's
    velocity as the velocity)."""
    noise_scale: float = 1.0
    """Factor on every sensor noise and bias, and on the initial errors (0: perfect sensors)."""
    wind_scale: float = 1.0
    """Factor on the mean wind and the gusts (0: still air)."""
    # plant ----------------------------------------------------------------------------------
    plant: Literal["point_mass", "rigid"] = "point_mass"
    """``point_mass`` (the acceleration follows the command through ``actuator_lag``) or
    ``rigid`` (a quadrotor: thrust, attitude and rotors with their limits, flown by a geometric
    attitude controller, :mod:`.rigid`)."""
    thrust_to_weight: float = 2.0
    """``rigid``: the largest thrust over the weight."""
    motor_time: float = 0.05
    """``rigid``: time constant of the rotor speeds [s]."""
    attitude_bandwidth: float = 20.0
    """``rigid``: natural frequency of the attitude loop [rad/s] (damping 0.9)."""
    drag: float = 0.005
    """Quadratic drag ``k`` in ``a_drag = -k |v - w| (v - w)`` [1/m] (0.5 m/s^2 at 10 m/s)."""
    actuator_lag: float = 0.1
    """Time constant of the first-order lag from commanded to actual acceleration [s]."""
    wind_speed: float = 2.0
    """Mean wind speed [m/s] (horizontal)."""
    wind_direction_deg: float = 30.0
    """Direction the mean wind blows towards, counter-clockwise from +x [deg]."""
    gust_std: float = 0.4
    """Stationary standard deviation of the gusts per horizontal axis [m/s] (half of it
    vertically): 20% turbulence intensity at the mean wind speed."""
    gust_time: float = 5.0
    """Correlation time of the Ornstein-Uhlenbeck gusts [s]."""
    # sensors --------------------------------------------------------------------------------
    gps_var_xy: float = 1.0
    """GPS noise variance per horizontal axis [m^2]."""
    gps_var_z: float = 2.0
    """GPS noise variance vertically [m^2]."""
    accel_std: float = 0.02
    """Accelerometer white noise per axis and sample [m/s^2] (a MEMS part at 100 Hz)."""
    accel_bias_std: float = 0.02
    """Standard deviation of the initial accelerometer bias per axis [m/s^2] (2 mg)."""
    accel_bias_walk: float = 0.001
    """Random-walk intensity of the bias [m/s^2/sqrt(s)]."""
    initial_position_std: float = 0.3
    """Error of the initial position estimate per axis [m]."""
    initial_velocity_std: float = 0.05
    """Error of the initial velocity estimate per axis [m/s]."""
    # controllers ----------------------------------------------------------------------------
    w_position: float = 1.0
    """MPC weight on position error [1/m^2]."""
    w_velocity: float = 0.3
    """MPC weight on velocity error [s^2/m^2]."""
    w_input: float = 0.05
    """MPC weight on the deviation of the command from the feed-forward [s^4/m^2]."""
    w_terminal: float = 5.0
    """Factor on the last step's weights."""
    slack_penalty: float = 1000.0
    """Linear (exact) penalty of the avoidance and speed slacks; a tenth of it quadratically."""
    obstacle_slots: int = 2
    """Nearest obstacles given an avoidance half-space per horizon step."""
    neighbour_slots: int = 3
    """Nearest other drones given an avoidance half-space per horizon step."""
    pd_kp: float = 1.0
    """PD ablation: position gain [1/s^2]."""
    pd_kd: float = 1.8
    """PD ablation: velocity gain [1/s]."""
    # output ---------------------------------------------------------------------------------
    record_runs: int = 1
    """Runs whose full histories are kept in ``histories.npz`` (the first ones)."""

    def __post_init__(self) -> None:
        self._check_ranges()
        self._check_plant()
        self._check_weights()

    def _check_plant(self) -> None:
        """The plant's kind and the rigid body's constants in their ranges."""
        if self.plant not in ("point_mass", "rigid"):
            raise ConfigError(f"fidelity.plant must be point_mass or rigid, got {self.plant!r}")
        if not (1.05 <= self.thrust_to_weight <= 20):
            raise ConfigError(f"fidelity.thrust_to_weight must be in [1.05, 20], got {self.thrust_to_weight}")
        if not (1.0 <= self.attitude_bandwidth <= 100.0):
            raise ConfigError(
                f"fidelity.attitude_bandwidth must be in [1, 100] rad/s, got {self.attitude_bandwidth}"
            )
        if not (0.001 <= self.motor_time <= 0.5):
            raise ConfigError(f"fidelity.motor_time must be in [0.001, 0.5] s, got {self.motor_time}")

    def _check_ranges(self) -> None:
        """Counts, steps and times in their ranges; ``control_dt`` a multiple of ``dt``."""
        if not 1 <= self.runs <= 10000:
            raise ConfigError(f"fidelity.runs must be in 1..10000, got {self.runs}")
        if not 0 <= self.workers <= 256:
            raise ConfigError(f"fidelity.workers must be in 0..256, got {self.workers}")
        if not 2 <= self.horizon <= 200:
            raise ConfigError(f"fidelity.horizon must be in 2..200, got {self.horizon}")
        if not 1 <= self.input_block <= self.horizon:
            raise ConfigError(
                f"fidelity.input_block must be in 1..fidelity.horizon ({self.horizon}), "
                f"got {self.input_block}"
            )
        if self.seed < 0:
            raise ConfigError(f"fidelity.seed must be >= 0, got {self.seed}")
        if self.stream < 0:
            raise ConfigError(f"fidelity.stream must be >= 0, got {self.stream}")
        if not (0.001 <= self.dt <= 0.05):
            raise ConfigError(f"fidelity.dt must be in [0.001, 0.05] s, got {self.dt}")
        ratio = self.control_dt / self.dt
        if not (self.control_dt <= 1.0 and ratio >= 1 - 1e-9 and abs(ratio - round(ratio)) < 1e-6):
            raise ConfigError(
                f"fidelity.control_dt must be a multiple of fidelity.dt = {self.dt} s and at most 1 s, "
                f"got {self.control_dt}"
            )
        if not (0.005 <= self.actuator_lag <= 2.0):
            raise ConfigError(f"fidelity.actuator_lag must be in [0.005, 2] s, got {self.actuator_lag}")
        if not (self.gust_time > 0 and math.isfinite(self.gust_time)):
            raise ConfigError(f"fidelity.gust_time must be positive, got {self.gust_time}")
        if not (0 <= self.obstacle_slots <= 10 and 0 <= self.neighbour_slots <= 10):
            raise ConfigError("fidelity.obstacle_slots and fidelity.neighbour_slots must be in 0..10")
        if not 0 <= self.record_runs <= self.runs:
            raise ConfigError(
                f"fidelity.record_runs must be in 0..fidelity.runs ({self.runs}), got {self.record_runs}"
            )

    def _check_weights(self) -> None:
        """Scales, noise, wind and gains ``>= 0``; the MPC's weights and slack penalty ``> 0``."""
        nonneg = (
            "noise_scale", "wind_scale", "drag", "wind_speed", "gust_std", "gps_var_xy", "gps_var_z",
            "accel_std", "accel_bias_std", "accel_bias_walk", "initial_position_std",
            "initial_velocity_std", "w_velocity", "pd_kp", "pd_kd",
        )
        for name in nonneg:
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ConfigError(f"fidelity.{name} must be >= 0, got {value}")
        for name in ("w_position", "w_input", "w_terminal", "slack_penalty"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ConfigError(f"fidelity.{name} must be positive, got {value}")

    unhashed = ("workers",)
    internal = {"stream": "the safety loop's rounds fly streams 1, 2, ..., its validation stream 11, "
                          "a run's fidelity stage stream 0"}
    """Fields the pipeline sets and a user may not (``--set``, the scenario's ``settings``)."""
    """Settings that change how, not what, the stage computes: left out of the input hash."""

    @property
    def substeps(self) -> int:
        """Plant steps per control step."""
        return int(round(self.control_dt / self.dt))


FIELD_NAMES = tuple(f.name for f in fields(FidelityConfig))
