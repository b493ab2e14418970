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
from ...kernels.flight import plant_step
from ...scenario import Scenario
from ...verify import Motion, pair_min_distance
from ..trajectory import DroneTrajectory
from .config import FidelityConfig
from .controller import MPC, MPCSettings, pd_command
from .estimator import DroneEKF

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


def build_reference(
    trajectories: tuple[DroneTrajectory, ...], dimension: int, h: float, horizon: int
) -> Reference:
    """Sample every drone's trajectory on one control grid (see :class:`Reference`)."""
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
    return Reference(t, out[0], out[1], out[2], out[3], first, last, n_ticks)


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
    command, gps`` (n_drones, n_ticks, d), ``slack`` (n_drones, n_ticks)."""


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


def _saturate(u: FloatArray, limit: float) -> FloatArray:
    norm = float(np.sqrt(u @ u))
    return u if norm <= limit else u * (limit / norm)


class _Plant:
    """Truth of the airborne drones, stepped together (vectorised over drones)."""

    def __init__(self, cfg: FidelityConfig, d: int, n: int, rng: np.random.Generator) -> None:
        self.cfg, self.d, self.rng = cfg, d, rng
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

    def step(self, idx: NDArray[np.int64], u: FloatArray) -> FloatArray:
        """Advance drones ``idx`` by ``dt`` under commands ``u`` (saturated) with
        :func:`solver.kernels.flight.plant_step`; return their accelerometer readings
        (len(idx), d); then walk the biases and advance the gusts."""
        cfg = self.cfg
        w = self.w[idx]
        p, v, a, mean_acc = plant_step(
            self.p[idx], self.v[idx], self.a[idx], w, u, cfg.dt, cfg.actuator_lag, cfg.drag
        )
        self.p[idx], self.v[idx], self.a[idx] = p, v, a
        n = len(idx)
        meas = mean_acc + self.b[idx] + self.accel_std * self.rng.standard_normal((n, self.d))
        self.b[idx] += self.walk_std * self.rng.standard_normal((n, self.d))
        gust = self.g_std * math.sqrt(1.0 - self.phi**2) * self.rng.standard_normal((n, self.d))
        self.w[idx] = self.w_mean + self.phi * (w - self.w_mean) + gust
        return meas


class _RawGps:
    """The EKF ablation: the last raw fix as the position, the plan's velocity as the velocity
    (set by the controller each period), the mean wind as the wind. (Differencing 10 Hz fixes
    of 1 m noise gives velocities off by some 15 m/s, and the loop runs away.)"""

    def __init__(self, d: int, p0: FloatArray, v0: FloatArray, wind_mean: FloatArray) -> None:
        self.d = d
        self.x = np.concatenate([p0, v0, np.zeros(d), wind_mean])

    def predict_accel(self, m: FloatArray) -> None:
        """No estimator, so the accelerometer goes unused (the interface of :class:`DroneEKF`)."""

    def update_gps(self, z: FloatArray) -> None:
        self.x[: self.d] = z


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
    """The state of one run: plant, estimators, controllers and recorders."""

    def __init__(self, job: RunJob) -> None:
        sc, cfg = job.scenario, job.cfg
        self.job, self.sc, self.cfg, self.ref = job, sc, cfg, job.reference
        d = self.d = sc.dimension
        nd = self.nd = len(sc.drones)
        n_ticks = self.ref.n_ticks
        n_h = self.n_h = cfg.horizon
        self.h = cfg.control_dt
        self.rng = np.random.default_rng([cfg.seed, job.run])
        self.plant = _Plant(cfg, d, nd, self.rng)
        s = cfg.noise_scale
        self.gps_std = s * np.sqrt(np.array([cfg.gps_var_xy, cfg.gps_var_xy, cfg.gps_var_z])[:d])
        # truth's initial errors, and the filter's model of them (floored: P0 stays invertible)
        self.init_std = s * np.array([cfg.initial_position_std, cfg.initial_velocity_std, cfg.accel_bias_std])
        floors = np.maximum(self.init_std, [1e-4, 1e-4, 1e-5])
        g_std = np.maximum(self.plant.g_std, 1e-4)
        self.P0 = np.diag(np.concatenate([np.repeat(floors, d), g_std]) ** 2)
        self.gps_cov = np.diag(np.maximum(self.gps_std**2, 1e-8))
        self.nees_states = nees_states(cfg, d)
        self.estimators: list = [None] * nd
        self.mpcs: list[MPC | None] = [None] * nd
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
        self.solve_ms: list[float] = []
        self.solve_qp: list[bool] = []
        self.hist: dict[str, np.ndarray] | None = None
        if job.record:
            names = ("truth_p", "truth_v", "est_p", "est_v", "est_std", "command", "gps")
            self.hist = {name: np.full((nd, n_ticks, d), np.nan) for name in names}
            self.hist["slack"] = np.full((nd, n_ticks), np.nan)
        self.check_t: list[list[float]] = [[] for _ in range(nd)]
        self.check_p: list[list[FloatArray]] = [[] for _ in range(nd)]
        self.reach = np.array([sc.obstacle_clearance + dr.v_max * n_h * self.h + 5.0 for dr in sc.drones])

    # -- the loop ------------------------------------------------------------------------------

    def fly(self) -> RunResult:
        ref, cfg, d = self.ref, self.cfg, self.d
        sub = cfg.substeps
        per_check = max(1, sub // 2)
        plant = self.plant
        for n in range(ref.n_ticks):
            t = float(ref.t[n])
            for i in np.flatnonzero(ref.first == n):
                self._start(int(i), n)
            airborne = np.flatnonzero((ref.first <= n) & (n <= ref.last))
            if len(airborne) == 0:
                continue
            z_all = plant.p[airborne] + self.gps_std * self.rng.standard_normal((len(airborne), d))
            for row, i in enumerate(airborne):
                self.estimators[i].update_gps(z_all[row])
            sd = self._obstacle_distances(airborne)
            commands = np.zeros((len(airborne), d))
            new_pred: dict[int, FloatArray | None] = {}
            for row, i in enumerate(airborne):
                commands[row], new_pred[int(i)] = self._control(int(i), n, airborne, sd[row], z_all[row])
            for i, pred in new_pred.items():
                self.has_pred[i] = pred is not None
                if pred is not None:
                    self.predicted[i] = pred
            for i in airborne:
                self.check_t[i].append(t)
                self.check_p[i].append(plant.p[i].copy())
            landed = airborne[ref.last[airborne] <= n]
            self.has_pred[landed] = False  # no longer an obstacle to the others
            flying = airborne[ref.last[airborne] > n]
            if len(flying) == 0:
                continue
            u_fly = commands[np.searchsorted(airborne, flying)]
            for step in range(sub):
                meas = plant.step(flying, u_fly)
                for row, i in enumerate(flying):
                    self.estimators[i].predict_accel(meas[row])
                if (step + 1) % per_check == 0 and step + 1 < sub:
                    for i in flying:
                        self.check_t[i].append(t + (step + 1) * cfg.dt)
                        self.check_p[i].append(plant.p[i].copy())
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
            solve_ms=np.array(self.solve_ms, dtype=np.float32),
            solve_qp=np.array(self.solve_qp, dtype=bool),
            history=self.hist,
        )

    def _start(self, i: int, n: int) -> None:
        """Drone i takes off at tick n: truth = reference + initial errors; filter and MPC."""
        ref, cfg, d, plant, rng = self.ref, self.cfg, self.d, self.plant, self.rng
        sp, sv, sb = self.init_std
        plant.p[i] = ref.p[i, n] + sp * rng.standard_normal(d)
        plant.v[i] = ref.v[i, n] + sv * rng.standard_normal(d)
        plant.b[i] = sb * rng.standard_normal(d)
        plant.w[i] = plant.w_mean + plant.g_std * rng.standard_normal(d)
        # the thrust that holds the reference acceleration against the drag (known to the autopilot)
        plant.a[i] = ref.a[i, n] - _drag(ref.v[i, n], plant.w[i], cfg.drag)
        self.act_model[i] = plant.a[i]
        x0 = np.concatenate([ref.p[i, n], ref.v[i, n], np.zeros(d), plant.w_mean])
        if cfg.estimator == "ekf":
            self.estimators[i] = DroneEKF(
                d, cfg.dt, cfg.drag, plant.w_mean, cfg.gust_time, np.maximum(plant.g_std, 1e-4) ** 2,
                max(plant.accel_std**2, 1e-10), max(plant.walk_std**2 / cfg.dt, 1e-12), self.gps_cov,
                x0, self.P0,
            )
        else:
            self.estimators[i] = _RawGps(d, ref.p[i, n], ref.v[i, n], plant.w_mean)
        if cfg.controller == "mpc":
            dr = self.sc.drones[i]
            self.mpcs[i] = MPC(
                MPCSettings(
                    dimension=d, horizon=self.n_h, block=cfg.input_block, step=self.h,
                    lag=cfg.actuator_lag, v_max=dr.v_max, a_max=dr.a_max, w_position=cfg.w_position,
                    w_velocity=cfg.w_velocity, w_input=cfg.w_input, w_terminal=cfg.w_terminal,
                    slack_linear=cfg.slack_penalty,
                    slack_quadratic=0.1 * cfg.slack_penalty, obstacle_slots=cfg.obstacle_slots,
                    neighbour_slots=cfg.neighbour_slots,
                )
            )
        self.has_pred[i] = False

    def _obstacle_distances(self, airborne: NDArray[np.int64]) -> FloatArray:
        """(n_airborne, n_obstacles) signed distances of the estimates."""
        d = self.d
        pts = _lift(np.array([self.estimators[i].x[:d] for i in airborne]))
        if not self.sc.obstacles:
            return np.zeros((len(airborne), 0))
        return np.column_stack([o.signed_distance(pts) for o in self.sc.obstacles])

    def _control(
        self, i: int, n: int, airborne: NDArray[np.int64], sd: FloatArray, z: FloatArray
    ) -> tuple[FloatArray, FloatArray | None]:
        """Record the state at tick n and compute drone i's command (and its MPC prediction)."""
        ref, cfg, d, n_h, plant = self.ref, self.cfg, self.d, self.n_h, self.plant
        e = self.estimators[i]
        if isinstance(e, _RawGps):
            e.x[d : 2 * d] = ref.v[i, n]
        p_hat, v_hat, w_hat = e.x[:d], e.x[d : 2 * d], e.x[3 * d :]
        if isinstance(e, DroneEKF):
            truth = np.concatenate([plant.p[i], plant.v[i], plant.b[i], plant.w[i]])
            if len(self.nees_states):
                self.nees[i, n] = e.nees(truth, self.nees_states)
        self.trk[i, n] = np.linalg.norm(plant.p[i] - ref.p[i, n])
        self.truth_p[i, n] = plant.p[i]
        self.est[i, n] = np.linalg.norm(p_hat - plant.p[i])
        dr = self.sc.drones[i]
        self.max_speed[i] = max(self.max_speed[i], float(np.linalg.norm(plant.v[i])) / dr.v_max)
        ks = slice(n, n + n_h + 1)
        r_p, r_v, r_a, r_j = ref.p[i, ks], ref.v[i, ks], ref.a[i, ks], ref.j[i, ks]
        dist = _drag(r_v, w_hat, cfg.drag)
        a_ref = r_a - dist
        u_ff = a_ref + cfg.actuator_lag * r_j
        slack = 0.0
        pred = None
        mpc = self.mpcs[i]
        if mpc is None:
            u = pd_command(p_hat, v_hat, r_p[0], r_v[0], u_ff[0], cfg.pd_kp, cfg.pd_kd)
        else:
            x0 = np.concatenate([p_hat, v_hat, self.act_model[i]])
            if self.has_pred[i]:
                own = self.predicted[i]
                guess = np.vstack([own[2:], own[-1:]])  # steps 1..N of this period
            else:
                guess = r_p[1:]
            normals, bounds = self._avoidance(i, guess, p_hat, sd, airborne)
            sol = mpc.solve(x0, np.hstack([r_p, r_v, a_ref]), u_ff[:-1], dist[:-1], normals, bounds)
            self.solve_ms.append(sol.solve_ms)
            self.solve_qp.append(sol.iterations > 0)
            if sol.iterations > 0:
                self.qp_steps[i] += 1
            if sol.ok:
                u, slack, pred = sol.command, sol.slack, sol.positions
            else:
                self.failures[i] += 1
                u = pd_command(p_hat, v_hat, r_p[0], r_v[0], u_ff[0], cfg.pd_kp, cfg.pd_kd)
            if slack > SLACK_ACTIVE:
                self.slack_steps[i] += 1
        u = _saturate(u, dr.a_max)
        self.act_model[i] = u + (self.act_model[i] - u) * math.exp(-self.h / cfg.actuator_lag)
        if self.hist is not None:
            hst = self.hist
            hst["truth_p"][i, n] = plant.p[i]
            hst["truth_v"][i, n] = plant.v[i]
            hst["est_p"][i, n] = p_hat
            hst["est_v"][i, n] = v_hat
            if isinstance(e, DroneEKF):
                hst["est_std"][i, n] = np.sqrt(np.diag(e.P)[:d])
            hst["command"][i, n] = u
            hst["gps"][i, n] = z
            hst["slack"][i, n] = slack
        return u, pred

    def _avoidance(
        self, i: int, guess: FloatArray, p_hat: FloatArray, sd: FloatArray, airborne: NDArray[np.int64]
    ) -> tuple[FloatArray, FloatArray]:
        """Half-spaces ``n . p_k >= lb`` of drone i for steps 1..N, linearised at ``guess``.

        Obstacle slot: ``c`` the obstacle point nearest to ``guess_k``, ``n`` the unit vector
        from it, ``lb = n . c + clearance`` (the tangent plane of a convex obstacle, shifted).
        Neighbour slot: ``q_k`` the other drone's predicted position, ``n`` the unit vector
        from it, ``lb = n . q_k + separation``.
        """
        cfg, d, n_h, sc = self.cfg, self.d, self.n_h, self.sc
        slots = cfg.obstacle_slots + cfg.neighbour_slots
        normals = np.zeros((n_h, slots, d))
        bounds = np.full((n_h, slots), -np.inf)
        if cfg.obstacle_slots and len(sd):
            near = np.flatnonzero(sd < self.reach[i])
            near = near[np.argsort(sd[near], kind="stable")][: cfg.obstacle_slots]
            for slot, o in enumerate(near):
                c = _surface_points(sc.obstacles[o], guess)
                _fill(normals, bounds, slot, guess, c, sc.obstacle_clearance)
        if cfg.neighbour_slots:
            others = [int(j) for j in airborne if j != i]
            if others:
                est_pos = np.array([self.estimators[j].x[:d] for j in others])
                gap = np.linalg.norm(est_pos - p_hat, axis=1)
                v_i = sc.drones[i].v_max
                rng_ = np.array([sc.separation + (v_i + sc.drones[j].v_max) * n_h * self.h for j in others])
                pick = np.flatnonzero(gap < rng_)
                pick = pick[np.argsort(gap[pick], kind="stable")][: cfg.neighbour_slots]
                for k, q in enumerate(pick):
                    j = others[q]
                    if self.has_pred[j]:
                        traj = np.vstack([self.predicted[j][2:], self.predicted[j][-1:]])
                    else:
                        traj = np.repeat(est_pos[q][None, :], n_h, axis=0)
                    _fill(normals, bounds, cfg.obstacle_slots + k, guess, traj, sc.separation)
        return normals, bounds

    def _safety(self) -> tuple[FloatArray, FloatArray]:
        """Least clearance per drone and distance per pair of the flown (piecewise-linear) paths."""
        sc, nd = self.sc, self.nd
        motions = [
            Motion(sc.drones[i].id, np.array(self.check_t[i]), _lift(np.array(self.check_p[i])))
            for i in range(nd)
        ]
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


def _fill(normals: FloatArray, bounds: FloatArray, slot: int, guess: FloatArray, anchor: FloatArray,
          distance: float) -> None:
    """Half-spaces ``n_k . p_k >= n_k . anchor_k + distance`` with ``n_k`` from anchor to guess."""
    diff = guess - anchor
    norm = np.linalg.norm(diff, axis=1)
    ok = norm > 1e-9
    normals[ok, slot] = diff[ok] / norm[ok, None]
    bounds[ok, slot] = np.einsum("kj,kj->k", normals[ok, slot], anchor[ok]) + distance
