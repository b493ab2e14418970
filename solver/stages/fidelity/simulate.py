"""One closed-loop Monte Carlo run of all drones together (pure: a function of its job).

**Plant** per drone (``d`` = the scenario's dimension): position ``p``, velocity ``v`` and actual
acceleration ``a``,

    p' = v,   v' = a - k |v - w| (v - w),   a' = (sat(u) - a) / tau,   |sat(u)| <= a_max,

integrated with RK4 every ``dt`` (``a`` in closed form within the step, the command ``u`` held
over the control period). The wind ``w`` at each drone is the mean wind plus an
Ornstein-Uhlenbeck gust, advanced exactly: ``w+ = w_mean + phi (w - w_mean) + s_g sqrt(1 -
phi^2) n``.

**Sensors.** The accelerometer reads the mean propulsive acceleration over each step plus a
bias that walks randomly, plus white noise (the drag is not in the reading: a simplification
the EKF shares, see :mod:`.estimator`); GPS reads the position every control period with
noise ``N(0, R)``, ``R = diag(var_xy, var_xy, var_z)``.

**Loop**, every control period for each airborne drone: GPS update, then the controller on the
estimate (never the truth), then ``dt`` plant steps each followed by an EKF prediction with the
accelerometer. A drone is airborne from the first control instant at or after its departure to
the last one at or before its arrival; its truth starts at the reference plus an error drawn
from the filter's initial covariance (so the NEES is consistent from the start). Each MPC
avoids the other drones' positions predicted by their MPCs one period earlier.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...geometry import segment_clearance
from ...scenario import Scenario
from ...verify import Motion, pair_min_distance
from ..trajectory import DroneTrajectory
from .config import FidelityConfig
from .controller import MPC, MPCSettings, pd_command
from .estimator import EKFBank, RawGpsBank
from .point_mass_kernel import plant_step
from .rigid import RigidBody, RigidFleet

FloatArray = NDArray[np.float64]
SLACK_ACTIVE = 1e-3
"""A slack above this [m or m/s] counts as an active (violated) soft constraint."""


@dataclass(frozen=True)
class Reference:
    """The plan on the control grid, held at the start before departure and at the goal after."""

    t: FloatArray
    """(n_ticks + N + 1,) control instants [s], ``t[n] = t0 + n h``."""
    p: FloatArray
    """(n_drones, n, d) [m]."""
    v: FloatArray
    """(n_drones, n, d) [m/s]."""
    a: FloatArray
    """(n_drones, n, d) [m/s^2]."""
    j: FloatArray
    """(n_drones, n, d) jerk [m/s^3]."""
    first: NDArray[np.int64]
    """(n_drones,) first airborne tick."""
    last: NDArray[np.int64]
    """(n_drones,) last airborne tick."""
    n_ticks: int
    """Ticks simulated (the horizon's extension excluded)."""
    fine_a: FloatArray | None = None
    """(n_drones, n_ticks substeps + 1, d) the acceleration every plant step [m/s^2] (for the
    rigid plant's autopilot, which flies the plan at its own rate); None: not sampled."""
    fine_j: FloatArray | None = None
    """(n_drones, n_ticks substeps + 1, d) the jerk every plant step [m/s^3]; None: not sampled."""


def build_reference(
    trajectories: tuple[DroneTrajectory, ...], dimension: int, h: float, horizon: int, substeps: int = 0
) -> Reference:
    """Sample every drone's trajectory on one control grid (see :class:`Reference`), and with
    ``substeps`` its acceleration and jerk on the plant's grid too."""
    dep = np.array([tr.breaks[0] for tr in trajectories])
    arr = np.array([tr.breaks[-1] for tr in trajectories])
    t0 = float(dep.min())
    first = np.ceil((dep - t0) / h - 1e-9).astype(np.int64)
    last = np.floor((arr - t0) / h + 1e-9).astype(np.int64)
    last = np.maximum(last, first + 1)
    n_ticks = int(last.max()) + 1
    t = t0 + h * np.arange(n_ticks + horizon + 1)
    d = dimension
    out = [np.stack([tr.evaluate(t, r)[:, :d] for tr in trajectories]) for r in range(4)]
    fine = [None, None]
    if substeps:
        tf = t0 + (h / substeps) * np.arange(n_ticks * substeps + 1)
        fine = [np.stack([tr.evaluate(tf, r)[:, :d] for tr in trajectories]) for r in (2, 3)]
    return Reference(t, out[0], out[1], out[2], out[3], first, last, n_ticks, fine[0], fine[1])


@dataclass(frozen=True)
class RunJob:
    """Everything one run needs (picklable, for worker processes)."""

    scenario: Scenario
    reference: Reference
    cfg: FidelityConfig
    run: int
    record: bool
    """Keep the full histories of this run."""


@dataclass(frozen=True)
class RunResult:
    """What one run measured. Arrays over ticks hold NaN where a drone is not airborne."""

    run: int
    tracking_err: NDArray[np.float32]
    """(n_drones, n_ticks) ``|p - r|`` [m]."""
    estimation_err: NDArray[np.float32]
    """(n_drones, n_ticks) ``|p_hat - p|`` [m]."""
    truth_p: NDArray[np.float32]
    """(n_drones, n_ticks, d) flown positions at the control instants [m]."""
    nees: NDArray[np.float32]
    """(n_drones, n_ticks) after each GPS update; NaN without a covariance (raw GPS)."""
    min_clearance: FloatArray
    """(n_drones,) least obstacle clearance of the flown path [m] (+inf without obstacles)."""
    min_separation: FloatArray
    """(n_drones, n_drones) least distance of each pair [m] (+inf on the diagonal and for
    pairs never airborne together)."""
    max_speed_ratio: FloatArray
    """(n_drones,) largest ``|v| / v_max`` flown."""
    slack_steps: NDArray[np.int64]
    """(n_drones,) MPC steps with an active slack."""
    qp_steps: NDArray[np.int64]
    """(n_drones,) MPC steps that needed the QP solver (a constraint was active)."""
    failures: NDArray[np.int64]
    """(n_drones,) MPC steps the solver did not solve (the PD command was used)."""
    solve_ms: NDArray[np.float32]
    """(n_solves,) wall time of every MPC solve [ms] (not deterministic)."""
    solve_qp: NDArray[np.bool_]
    """(n_solves,) whether that solve needed the conic solver (else the unconstrained optimum)."""
    history: dict[str, np.ndarray] | None
    """Full histories (only for recorded runs): ``truth_p, truth_v, est_p, est_v, est_std,
    command, gps`` (n_drones, n_ticks, d), ``slack`` (n_drones, n_ticks); with the rigid plant
    also ``thrust`` (n_drones, n_ticks: the thrust over the largest) and ``rates`` (n_drones,
    n_ticks, 3: the body rates [rad/s])."""
    rigid: FloatArray | None = None
    """``rigid`` plant: (n_drones, 4) seconds with a rotor saturated, largest tilt [rad], body
    rate [rad/s] and thrust over the largest; None for the point mass."""
    airborne_s: FloatArray | None = None
    """(n_drones,) seconds each drone flew in the loop."""


def _wind_mean(cfg: FidelityConfig, d: int) -> FloatArray:
    ang = math.radians(cfg.wind_direction_deg)
    mean = cfg.wind_scale * cfg.wind_speed * np.array([math.cos(ang), math.sin(ang), 0.0])
    return mean[:d]


def _gust_std(cfg: FidelityConfig, d: int) -> FloatArray:
    std = cfg.wind_scale * cfg.gust_std * np.array([1.0, 1.0, 0.5])
    return std[:d]


def _drag(v: FloatArray, w: FloatArray, k: float) -> FloatArray:
    """``-k |v - w| (v - w)`` row-wise, (n, d)."""
    r = v - w
    return -k * np.linalg.norm(r, axis=-1, keepdims=True) * r


class _Plant:
    """Truth of the airborne drones, stepped together (vectorised over drones): the point mass
    with its lag, or the rigid bodies (:mod:`.rigid`)."""

    def __init__(self, cfg: FidelityConfig, d: int, n: int, rng: np.random.Generator) -> None:
        self.cfg, self.d, self.rng = cfg, d, rng
        self.rigid: RigidFleet | None = None
        if cfg.plant == "rigid":
            body = RigidBody(
                thrust_to_weight=cfg.thrust_to_weight, motor_time=cfg.motor_time,
                bandwidth=cfg.attitude_bandwidth,
            )
            self.rigid = RigidFleet(body, n, d, cfg.drag)
        self.p = np.zeros((n, d))
        self.v = np.zeros((n, d))
        self.a = np.zeros((n, d))
        self.b = np.zeros((n, d))
        self.w = np.zeros((n, d))
        self.w_mean = _wind_mean(cfg, d)
        self.g_std = _gust_std(cfg, d)
        self.phi = math.exp(-cfg.dt / cfg.gust_time)
        s = cfg.noise_scale
        self.accel_std = s * cfg.accel_std
        self.walk_std = s * cfg.accel_bias_walk * math.sqrt(cfg.dt)
        self.correction = np.zeros((n, d))  # the MPC's command less its feed-forward (rigid plant)

    def start(self, i: int, p: FloatArray, v: FloatArray, a: FloatArray) -> None:
        """Drone ``i`` takes off at ``p``, ``v`` with the propulsive acceleration ``a``."""
        self.p[i], self.v[i], self.a[i] = p, v, a
        if self.rigid is not None:
            self.rigid.start(i, p, v, a)

    def step(self, idx: NDArray[np.int64], u: FloatArray, feed=None, jerk=None, ahead=None) -> FloatArray:
        """Advance drones ``idx`` by ``dt`` under commands ``u`` (saturated) with
        :func:`solver.stages.fidelity.point_mass_kernel.plant_step`, or the rigid bodies (the feed-forward
        ``feed`` and the reference ``jerk``, pairs at the start and the end of the step, plus
        the MPC's correction: the command ``u`` less the feed-forward at its control instant,
        ``u - u_ff``, held); return their accelerometer readings (len(idx), d); then walk the
        biases and advance the gusts."""
        cfg = self.cfg
        w = self.w[idx]
        if self.rigid is None:
            p, v, a, mean_acc = plant_step(
                self.p[idx], self.v[idx], self.a[idx], w, u, cfg.dt, cfg.actuator_lag, cfg.drag
            )
        else:
            mean_acc = self.rigid.step(idx, self.correction[idx], feed, jerk, w, cfg.dt, ahead)
            p, v, a = self.rigid.position(idx), self.rigid.velocity(idx), mean_acc
        self.p[idx], self.v[idx], self.a[idx] = p, v, a
        n = len(idx)
        meas = mean_acc + self.b[idx] + self.accel_std * self.rng.standard_normal((n, self.d))
        self.b[idx] += self.walk_std * self.rng.standard_normal((n, self.d))
        gust = self.g_std * math.sqrt(1.0 - self.phi**2) * self.rng.standard_normal((n, self.d))
        self.w[idx] = self.w_mean + self.phi * (w - self.w_mean) + gust
        return meas


def nees_states(cfg: FidelityConfig, d: int) -> NDArray[np.int64]:
    """Indices of the EKF states whose truth is random under ``cfg``: the NEES is taken over
    them only (a state with no randomness has a floored variance and no error, and would only
    lower the NEES). Position and velocity are random with any noise or gust; the bias with
    bias noise; the wind with gusts."""
    noisy = cfg.noise_scale > 0 and (
        cfg.gps_var_xy > 0 or cfg.gps_var_z > 0 or cfg.accel_std > 0 or cfg.initial_position_std > 0
    )
    gusty = cfg.wind_scale > 0 and cfg.gust_std > 0
    biased = cfg.noise_scale > 0 and (cfg.accel_bias_std > 0 or cfg.accel_bias_walk > 0)
    blocks = [noisy or gusty, noisy or gusty, biased, gusty]
    return np.array([b * d + j for b, on in enumerate(blocks) if on for j in range(d)], dtype=np.int64)


def simulate_run(job: RunJob) -> RunResult:
    """Fly every drone once through noise and wind; measure tracking, estimation, safety."""
    return _Flight(job).fly()


def _lift(points: FloatArray) -> FloatArray:
    """(n, d) -> (n, 3) with z = 0 in 2D (the geometry works in 3D)."""
    if points.shape[1] == 3:
        return points
    return np.column_stack([points, np.zeros(len(points))])


class _Flight:
    """The state of one run: plant, filters, controller and recorders, all drones in arrays
    and stepped together (the drones airborne at a tick form the rows of every step)."""

    def __init__(self, job: RunJob) -> None:
        sc, cfg = job.scenario, job.cfg
        self.job, self.sc, self.cfg, self.ref = job, sc, cfg, job.reference
        d = self.d = sc.dimension
        nd = self.nd = len(sc.drones)
        n_ticks = self.ref.n_ticks
        n_h = self.n_h = cfg.horizon
        self.h = cfg.control_dt
        self.rng = np.random.default_rng([cfg.seed, job.run, *([cfg.stream] if cfg.stream else [])])
        plant = self.plant = _Plant(cfg, d, nd, self.rng)
        s = cfg.noise_scale
        self.gps_std = s * np.sqrt(np.array([cfg.gps_var_xy, cfg.gps_var_xy, cfg.gps_var_z])[:d])
        # truth's initial errors, and the filter's model of them (floored: P0 stays invertible)
        self.init_std = s * np.array([cfg.initial_position_std, cfg.initial_velocity_std, cfg.accel_bias_std])
        floors = np.maximum(self.init_std, [1e-4, 1e-4, 1e-5])
        g_std = np.maximum(plant.g_std, 1e-4)
        self.P0 = np.diag(np.concatenate([np.repeat(floors, d), g_std]) ** 2)
        gps_cov = np.diag(np.maximum(self.gps_std**2, 1e-8))
        self.nees_states = nees_states(cfg, d)
        self.ekf = cfg.estimator == "ekf"
        if self.ekf:
            self.filters: EKFBank | RawGpsBank = EKFBank(
                nd, d, cfg.dt, cfg.drag, plant.w_mean, cfg.gust_time, g_std**2,
                max(plant.accel_std**2, 1e-10), max(plant.walk_std**2 / cfg.dt, 1e-12), gps_cov,
            )
        else:
            self.filters = RawGpsBank(nd, d, plant.w_mean)
        self.v_max = np.array([dr.v_max for dr in sc.drones])
        self.a_max = np.array([dr.a_max for dr in sc.drones])
        self.mpc: MPC | None = None
        # the lag the controller models: the point mass's, or the rigid body's motors
        self.lag = cfg.motor_time if cfg.plant == "rigid" else cfg.actuator_lag
        self.drag_ff = np.zeros((nd, d))  # the drag the feed-forward holds against, per drone
        self.lead = int(round(cfg.motor_time / cfg.dt))  # plant steps a motor time spans
        if cfg.controller == "mpc":  # one condensed model for all drones; their limits per solve
            self.mpc = MPC(
                MPCSettings(
                    dimension=d, horizon=n_h, block=cfg.input_block, step=self.h,
                    lag=self.lag, v_max=float(self.v_max[0]), a_max=float(self.a_max[0]),
                    w_position=cfg.w_position, w_velocity=cfg.w_velocity, w_input=cfg.w_input,
                    w_terminal=cfg.w_terminal, slack_linear=cfg.slack_penalty,
                    slack_quadratic=0.1 * cfg.slack_penalty, obstacle_slots=cfg.obstacle_slots,
                    neighbour_slots=cfg.neighbour_slots,
                )
            )
        self.act_model = np.zeros((nd, d))
        self.predicted = np.zeros((nd, n_h + 1, d))
        self.has_pred = np.zeros(nd, dtype=bool)
        self.trk = np.full((nd, n_ticks), np.nan, dtype=np.float32)
        self.est = np.full((nd, n_ticks), np.nan, dtype=np.float32)
        self.truth_p = np.full((nd, n_ticks, d), np.nan, dtype=np.float32)
        self.nees = np.full((nd, n_ticks), np.nan, dtype=np.float32)
        self.slack_steps = np.zeros(nd, dtype=np.int64)
        self.qp_steps = np.zeros(nd, dtype=np.int64)
        self.failures = np.zeros(nd, dtype=np.int64)
        self.max_speed = np.zeros(nd)
        self.solve_ms: list[FloatArray] = []
        self.solve_qp: list[NDArray[np.bool_]] = []
        self.hist: dict[str, np.ndarray] | None = None
        if job.record:
            names = ("truth_p", "truth_v", "est_p", "est_v", "est_std", "command", "gps")
            self.hist = {name: np.full((nd, n_ticks, d), np.nan) for name in names}
            self.hist["slack"] = np.full((nd, n_ticks), np.nan)
            if cfg.plant == "rigid":
                self.hist["thrust"] = np.full((nd, n_ticks), np.nan)
                self.hist["rates"] = np.full((nd, n_ticks, 3), np.nan)
        # the flown positions are checked at every control instant and every half period
        sub = cfg.substeps
        per_check = max(1, sub // 2)
        self.check_steps = [k for k in range(sub) if (k + 1) % per_check == 0 and k + 1 < sub]
        offsets = np.array([0.0] + [(k + 1) * cfg.dt for k in self.check_steps])
        self.check_t = self.ref.t[:n_ticks, None] + offsets[None, :]
        self.check_p = np.full((nd, n_ticks, len(offsets), d), np.nan)
        self.reach = sc.obstacle_clearance + self.v_max * n_h * self.h + 5.0
        boxes = [o.aabb() for o in sc.obstacles]
        self.obs_lo = np.array([lo for lo, _ in boxes]).reshape(-1, 3)
        self.obs_hi = np.array([hi for _, hi in boxes]).reshape(-1, 3)

    # -- the loop ------------------------------------------------------------------------------

    def fly(self) -> RunResult:
        ref, cfg, d = self.ref, self.cfg, self.d
        plant, filters = self.plant, self.filters
        for n in range(ref.n_ticks):
            for i in np.flatnonzero(ref.first == n):
                self._start(int(i), n)
            air = np.flatnonzero((ref.first <= n) & (n <= ref.last))
            if len(air) == 0:
                continue
            z = plant.p[air] + self.gps_std * self.rng.standard_normal((len(air), d))
            filters.update(air, z)
            commands, pred, solved = self._control(air, n, z)
            self.has_pred[air] = solved
            if pred is not None:
                self.predicted[air[solved]] = pred[solved]
            self.check_p[air, n, 0] = plant.p[air]
            going = ref.last[air] > n
            self.has_pred[air[~going]] = False  # landed: no longer an obstacle to the others
            flying = air[going]
            if len(flying) == 0:
                continue
            u_fly = commands[going]
            check = 1
            for step in range(cfg.substeps):
                feed = jerk = None
                ahead = None
                if plant.rigid is not None:  # the plan at the plant's rate, with the MPC's correction
                    q = n * cfg.substeps + step
                    last = ref.fine_a.shape[1] - 1
                    jerk = (ref.fine_j[flying, q], ref.fine_j[flying, q + 1])
                    feed = tuple(ref.fine_a[flying, q + k] + self.drag_ff[flying] for k in (0, 1))
                    # and a motor time ahead, for the feed-forward the rotors deliver that late
                    qa = [min(q + self.lead + k, last) for k in (0, 1)]
                    ahead = (tuple(ref.fine_a[flying, i] + self.drag_ff[flying] for i in qa),
                             tuple(ref.fine_j[flying, i] for i in qa))
                meas = plant.step(flying, u_fly, feed, jerk, ahead)
                filters.predict(flying, meas)
                if check < self.check_p.shape[2] and step == self.check_steps[check - 1]:
                    self.check_p[flying, n, check] = plant.p[flying]
                    check += 1
        clearance, separation = self._safety()
        return RunResult(
            run=self.job.run,
            tracking_err=self.trk,
            estimation_err=self.est,
            truth_p=self.truth_p,
            nees=self.nees,
            min_clearance=clearance,
            min_separation=separation,
            max_speed_ratio=self.max_speed,
            slack_steps=self.slack_steps,
            qp_steps=self.qp_steps,
            failures=self.failures,
            solve_ms=np.concatenate([np.zeros(0), *self.solve_ms]).astype(np.float32),
            solve_qp=np.concatenate([np.zeros(0, bool), *self.solve_qp]),
            history=self.hist,
            rigid=None if plant.rigid is None else plant.rigid.stats.copy(),
            airborne_s=(ref.last - ref.first).astype(float) * self.h,
        )

    def _start(self, i: int, n: int) -> None:
        """Drone i takes off at tick n: truth = reference + initial errors; its filter."""
        ref, cfg, d, plant, rng = self.ref, self.cfg, self.d, self.plant, self.rng
        sp, sv, sb = self.init_std
        p = ref.p[i, n] + sp * rng.standard_normal(d)
        v = ref.v[i, n] + sv * rng.standard_normal(d)
        plant.b[i] = sb * rng.standard_normal(d)
        plant.w[i] = plant.w_mean + plant.g_std * rng.standard_normal(d)
        # the thrust that holds the reference acceleration against the drag (known to the autopilot)
        plant.start(i, p, v, ref.a[i, n] - _drag(ref.v[i, n], plant.w[i], cfg.drag))
        self.act_model[i] = plant.a[i]
        self.filters.start(i, np.concatenate([ref.p[i, n], ref.v[i, n], np.zeros(d), plant.w_mean]), self.P0)
        self.has_pred[i] = False

    def _control(
        self, air: NDArray[np.int64], n: int, z: FloatArray
    ) -> tuple[FloatArray, FloatArray | None, NDArray[np.bool_]]:
        """Record the state of drones ``air`` at tick n and compute their commands (len(air), d),
        their MPC predictions (len(air), N + 1, d) or None, and where the MPC solved."""
        ref, cfg, d, n_h, plant, filters = self.ref, self.cfg, self.d, self.n_h, self.plant, self.filters
        if not self.ekf:
            filters.x[air, d : 2 * d] = ref.v[air, n]
        x = filters.x[air]
        p_hat, v_hat, w_hat = x[:, :d], x[:, d : 2 * d], x[:, 3 * d :]
        if self.ekf and len(self.nees_states):
            truth = np.concatenate([plant.p[air], plant.v[air], plant.b[air], plant.w[air]], axis=1)
            self.nees[air, n] = filters.nees(air, truth, self.nees_states)
        self.trk[air, n] = np.linalg.norm(plant.p[air] - ref.p[air, n], axis=1)
        self.truth_p[air, n] = plant.p[air]
        self.est[air, n] = np.linalg.norm(p_hat - plant.p[air], axis=1)
        speed = np.linalg.norm(plant.v[air], axis=1) / self.v_max[air]
        self.max_speed[air] = np.maximum(self.max_speed[air], speed)
        ks = slice(n, n + n_h + 1)
        r_p, r_v, r_a, r_j = ref.p[air, ks], ref.v[air, ks], ref.a[air, ks], ref.j[air, ks]
        dist = _drag(r_v, w_hat[:, None, :], cfg.drag)
        a_ref = r_a - dist
        u_ff = a_ref + self.lag * r_j
        self.drag_ff[air] = -dist[:, 0]
        pd = pd_command(p_hat, v_hat, r_p[:, 0], r_v[:, 0], u_ff[:, 0], cfg.pd_kp, cfg.pd_kd)
        slack = np.zeros(len(air))
        pred = None
        solved = np.zeros(len(air), dtype=bool)
        if self.mpc is None:
            u = pd
        else:
            x0 = np.concatenate([p_hat, v_hat, self.act_model[air]], axis=1)
            own = self.predicted[air]
            shifted = np.concatenate([own[:, 2:], own[:, -1:]], axis=1)  # steps 1..N of this period
            guess = np.where(self.has_pred[air][:, None, None], shifted, r_p[:, 1:])
            normals, bounds = self._avoidance(air, guess, p_hat)
            sol = self.mpc.solve_many(
                x0, np.concatenate([r_p, r_v, a_ref], axis=2), u_ff[:, :-1], dist[:, :-1], normals, bounds,
                self.v_max[air], self.a_max[air],
            )
            self.solve_ms.append(sol.solve_ms)
            self.solve_qp.append(sol.iterations > 0)
            self.qp_steps[air] += sol.iterations > 0
            solved = sol.ok
            self.failures[air] += ~solved
            u = np.where(solved[:, None], sol.commands, pd)
            slack = np.where(solved, sol.slack, 0.0)
            self.slack_steps[air] += slack > SLACK_ACTIVE
            pred = sol.positions
        norm = np.linalg.norm(u, axis=1)
        lim = self.a_max[air]
        over = norm > lim
        u[over] *= (lim[over] / norm[over])[:, None]
        self.act_model[air] = u + (self.act_model[air] - u) * math.exp(-self.h / self.lag)
        plant.correction[air] = u - u_ff[:, 0]
        if self.hist is not None:
            hst = self.hist
            hst["truth_p"][air, n] = plant.p[air]
            hst["truth_v"][air, n] = plant.v[air]
            hst["est_p"][air, n] = p_hat
            hst["est_v"][air, n] = v_hat
            if self.ekf:
                hst["est_std"][air, n] = filters.position_std(air)
            hst["command"][air, n] = u
            hst["gps"][air, n] = z
            hst["slack"][air, n] = slack
            if plant.rigid is not None:
                x, b = plant.rigid.x[air], plant.rigid.body
                hst["thrust"][air, n] = (x[:, 13:] ** 2).sum(axis=1) / (4 * b.rotor_speed_max**2)
                hst["rates"][air, n] = x[:, 10:13]
        return u, pred, solved

    def _avoidance(
        self, air: NDArray[np.int64], guess: FloatArray, p_hat: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Half-spaces ``n . p_k >= lb`` of drones ``air`` for steps 1..N, linearised at
        ``guess`` (len(air), N, d): normals (len(air), N, slots, d) and bounds (len(air), N, slots).

        Obstacle slot (the nearest obstacles within reach of the estimate ``p_hat``): ``c`` the
        obstacle point nearest to ``guess_k``, ``n`` the unit vector from it, ``lb = n . c +
        clearance`` (the tangent plane of a convex obstacle, shifted). Neighbour slot (the
        nearest other drones within reach): ``q_k`` the other drone's predicted position, ``n``
        the unit vector from it, ``lb = n . q_k + separation``.
        """
        cfg, d, n_h, sc = self.cfg, self.d, self.n_h, self.sc
        m = len(air)
        slots = cfg.obstacle_slots + cfg.neighbour_slots
        normals = np.zeros((m, n_h, slots, d))
        bounds = np.full((m, n_h, slots), -np.inf)
        if cfg.obstacle_slots and sc.obstacles:
            pts = _lift(p_hat)
            reach = self.reach[air, None]
            # the distance to an obstacle's bounding box is at most the distance to it: only
            # the obstacles whose box is within reach need the exact distance
            out = np.maximum(self.obs_lo[None] - pts[:, None], pts[:, None] - self.obs_hi[None])
            sd = np.where(np.linalg.norm(np.maximum(out, 0.0), axis=2) < reach, 0.0, np.inf)
            for o in np.flatnonzero(np.isfinite(sd).any(axis=0)):
                rows = np.flatnonzero(np.isfinite(sd[:, o]))
                sd[rows, o] = sc.obstacles[o].signed_distance(pts[rows])
            order, valid = _nearest(np.where(sd < reach, sd, np.inf), cfg.obstacle_slots)
            for o in np.unique(order[valid]):
                rows, slot = np.nonzero((order == o) & valid)
                c = _surface_points(sc.obstacles[o], guess[rows].reshape(-1, d)).reshape(len(rows), n_h, d)
                _fill(normals, bounds, rows, slot, guess[rows], c, sc.obstacle_clearance)
        if cfg.neighbour_slots and m > 1:
            gap = np.linalg.norm(p_hat[:, None] - p_hat[None], axis=2)
            vm = self.v_max[air]
            reach = sc.separation + (vm[:, None] + vm[None]) * n_h * self.h
            np.fill_diagonal(reach, -np.inf)
            order, valid = _nearest(np.where(gap < reach, gap, np.inf), cfg.neighbour_slots)
            own = self.predicted[air]
            trajs = np.where(
                self.has_pred[air][:, None, None],
                np.concatenate([own[:, 2:], own[:, -1:]], axis=1),
                np.repeat(p_hat[:, None], n_h, axis=1),
            )
            for k in range(order.shape[1]):
                rows = np.flatnonzero(valid[:, k])
                _fill(normals, bounds, rows, cfg.obstacle_slots + k, guess[rows], trajs[order[rows, k]],
                      sc.separation)
        return normals, bounds

    def _safety(self) -> tuple[FloatArray, FloatArray]:
        """Least clearance per drone and distance per pair of the flown (piecewise-linear) paths."""
        sc, nd, d = self.sc, self.nd, self.d
        t_all = self.check_t.reshape(-1)
        motions = []
        for i in range(nd):
            p = self.check_p[i].reshape(-1, d)
            keep = np.isfinite(p[:, 0])
            motions.append(Motion(sc.drones[i].id, t_all[keep], _lift(p[keep])))
        clearance = np.full(nd, np.inf)
        if sc.obstacles:
            for i, m in enumerate(motions):
                clr, _ = segment_clearance(sc.obstacles, m.p[:-1], m.p[1:])
                clearance[i] = float(clr.min())
        separation = np.full((nd, nd), np.inf)
        for i in range(nd):
            for j in range(i + 1, nd):
                dist, _, _ = pair_min_distance(motions[i], motions[j])
                separation[i, j] = separation[j, i] = dist
        return clearance, separation


def _nearest(key: FloatArray, k: int) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Per row, the columns of the ``k`` least finite ``key`` values in order (ties by column)
    and which of them exist: (rows, min(k, columns)) each."""
    order = np.argsort(key, axis=1, kind="stable")[:, :k]
    return order, np.isfinite(np.take_along_axis(key, order, axis=1))


def _surface_points(obstacle, guess: FloatArray) -> FloatArray:
    """The obstacle point nearest to each guess (k, d) outside it; for a guess inside, the
    surface point along the outward gradient of the signed distance (central differences), so
    that the plane from it to the guess points out of the obstacle."""
    d = guess.shape[1]
    pts = _lift(guess)
    c = obstacle.closest_point(pts)[:, :d]
    sd = obstacle.signed_distance(pts)
    inside = sd < 0
    if inside.any():
        q = pts[inside]
        grad = np.zeros((len(q), 3))
        eps = 1e-4
        for j in range(d):
            step = np.zeros(3)
            step[j] = eps
            grad[:, j] = (obstacle.signed_distance(q + step) - obstacle.signed_distance(q - step)) / (2 * eps)
        norm = np.linalg.norm(grad, axis=1, keepdims=True)
        grad = np.where(norm > 0, grad / np.where(norm > 0, norm, 1.0), 0.0)
        c[inside] = (q - sd[inside, None] * grad)[:, :d]
    return c


def _fill(normals: FloatArray, bounds: FloatArray, rows: NDArray[np.int64], slot, guess: FloatArray,
          anchor: FloatArray, distance: float) -> None:
    """Half-spaces ``n_k . p_k >= n_k . anchor_k + distance`` with ``n_k`` from anchor to guess,
    into ``rows`` and ``slot`` (an int or one per row); ``guess``, ``anchor`` (len(rows), N, d).
    Where the two coincide there is no direction, and the slot stays unused."""
    diff = guess - anchor
    norm = np.linalg.norm(diff, axis=2)
    ok = norm > 1e-9
    unit = np.where(ok[..., None], diff / np.where(ok, norm, 1.0)[..., None], 0.0)
    normals[rows, :, slot] = unit
    bounds[rows, :, slot] = np.where(ok, np.einsum("rkj,rkj->rk", unit, anchor) + distance, -np.inf)
