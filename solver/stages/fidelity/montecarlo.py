"""Monte Carlo of the closed loop and its metrics (the ``fidelity`` stage's entry point).

**Metrics**, over all runs and drones (samples every control period while airborne):

* tracking error ``|p - r|`` of the truth against the reference: RMSE, 95th percentile, max;
* estimation error ``|p_hat - p|``: RMSE;
* NEES ``e^T P^-1 e`` of the EKF state after each GPS update, over the states whose truth is
  random (all n = 4d of them by default; without wind the wind states drop out, and so on).
  For a consistent filter the average over ``K`` runs at one instant is ``chi^2(K n) / K``
  distributed; its 95% bounds are ``chi2.ppf([0.025, 0.975], K n) / K`` (Bar-Shalom's
  average-NEES test), and ``nees_inside_fraction`` is the share of (drone, instant) averages
  inside them (about 0.95 for a consistent filter);
* least separation of every pair and clearance of every drone along the flown paths (exact on
  the piecewise-linear truth sampled every half control period); a *violation* is a run in
  which a pair comes closer than the scenario's separation (or a drone closer to an obstacle
  than its clearance) -- the planning distances, which also hold the margin for the errors
  measured here; ``violation_probability`` is the share of runs with any violation, and
  ``separation_margin_p95_m`` / ``clearance_margin_p95_m`` the 95th percentile over runs of the
  worst breach: what to add to the planning distances so that 95% of runs keep the scenario's;
* with the rigid plant (``fidelity.plant: rigid``): ``rotor_saturation_fraction``, the share of
  the airborne time (all runs and drones) with a rotor's speed command clipped, and the worst
  drone's share in a run; the largest tilt [deg], body rate [rad/s] and thrust over the
  largest (NaN with the point mass);
* MPC wall time per solve (all steps, and the steps that needed the conic solver because a
  constraint was active; the drones airborne at an instant share one batched fast path, whose
  time is split evenly among them), and the steps where a slack was active (a soft constraint
  given up).
  The ``mpc_*_ms_*`` keys (:data:`TIMING_KEYS`) are wall times, the only metrics that differ
  between two runs of the same input.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.stats import chi2

from ...pool import process_pool
from ...scenario import Scenario
from ...verify import TOLERANCE
from ..trajectory import DroneTrajectory, TrajectorySet
from .config import FidelityConfig
from .simulate import Reference, RunJob, RunResult, build_reference, nees_states, simulate_run

FloatArray = NDArray[np.float64]
TIMING_KEYS = (
    "mpc_solve_ms_median",
    "mpc_solve_ms_p95",
    "mpc_solve_ms_max",
    "mpc_qp_solve_ms_median",
    "mpc_qp_solve_ms_max",
)
"""Metrics that are wall times (not reproducible); every other metric is."""


@dataclass(frozen=True)
class FidelityResult:
    """Output of the ``fidelity`` stage."""

    metrics: dict[str, float | int | str | list]
    """Aggregates (keys in :func:`aggregate`); JSON-ready."""
    per_drone: pd.DataFrame
    """One row per drone (columns in :func:`aggregate`)."""
    per_run: pd.DataFrame
    """One row per run."""
    histories: dict[str, np.ndarray]
    """Arrays for the figures: ``t`` (n_ticks,) [s]; ``reference_p`` (n_drones, n_ticks, d);
    ``tracking_err``, ``estimation_err``, ``nees`` (runs, n_drones, n_ticks); ``truth_p``
    (runs, n_drones, n_ticks, d) float32; ``nees_avg`` (n_drones, n_ticks); and per recorded run
    ``r<k>_<name>`` (see :class:`RunResult`)."""
    config: FidelityConfig
    solve_ms: NDArray[np.float32]
    """(n_solves,) wall time of every MPC solve of every run [ms] (not reproducible)."""


def check_fidelity(
    scenario: Scenario,
    trajectories: TrajectorySet,
    cfg: FidelityConfig,
    progress: Callable[[int, int], None] | None = None,
) -> FidelityResult:
    """Fly the plan ``cfg.runs`` times with noise, wind, EKF and MPC; measure it.

    Runs go to ``cfg.workers`` processes (0: one per core); each is deterministic for its seed
    ``[cfg.seed, k]``, so the results do not depend on how they are spread.
    """
    return fly_plan(scenario, trajectories.drones, cfg, progress)


def fly_plan(
    scenario: Scenario,
    drones: tuple[DroneTrajectory, ...],
    cfg: FidelityConfig,
    progress: Callable[[int, int], None] | None = None,
) -> FidelityResult:
    """:func:`check_fidelity` for bare trajectories (one per drone, scenario order)."""
    ref = build_reference(
        drones, scenario.dimension, cfg.control_dt, cfg.horizon, cfg.substeps if cfg.plant == "rigid" else 0
    )
    jobs = [RunJob(scenario, ref, cfg, k, k < cfg.record_runs) for k in range(cfg.runs)]
    workers = cfg.workers or (os.cpu_count() or 1)
    workers = max(1, min(workers, cfg.runs))
    results: list[RunResult] = []
    if workers == 1:
        for k, job in enumerate(jobs):
            results.append(simulate_run(job))
            if progress:
                progress(k + 1, len(jobs))
    else:
        with process_pool(workers, "fidelity.workers") as pool:
            for k, res in enumerate(pool.map(simulate_run, jobs)):
                results.append(res)
                if progress:
                    progress(k + 1, len(jobs))
    return aggregate(scenario, ref, cfg, results)


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(np.square(x, dtype=np.float64)))) if len(x) else math.nan


def _max(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.max()) if len(x) else math.nan


def _p95(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.percentile(x.astype(np.float64), 95)) if len(x) else math.nan


def _mean(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.mean(x, dtype=np.float64)) if len(x) else math.nan


def _margin(breach: np.ndarray) -> float:
    """95th percentile over runs of a run's worst breach (0 where kept): how much larger a
    planning distance must be for 19 runs in 20 to keep the scenario's distance."""
    breach = np.where(np.isfinite(breach), np.maximum(breach, 0.0), 0.0)
    return float(np.percentile(breach, 95)) if len(breach) else 0.0


@dataclass(frozen=True)
class _Runs:
    """The runs' records stacked: ``K`` runs, ``nd`` drones, ``T`` ticks."""

    tracking: FloatArray
    """(K, nd, T) [m]"""
    estimation: FloatArray
    """(K, nd, T) [m]"""
    nees: FloatArray
    """(K, nd, T)"""
    clearance: FloatArray
    """(K, nd) least clearance [m]"""
    separation: FloatArray
    """(K, nd, nd) least distance of each pair [m]"""
    solve_ms: FloatArray
    """(steps,) every MPC solve [ms]"""
    qp_ms: FloatArray
    """(qp steps,) the solves that ran the QP [ms]"""
    slack: NDArray
    """(K, nd) steps with the MPC's slack active"""
    qp: NDArray
    """(K, nd) steps that ran the QP"""
    failures: NDArray
    """(K, nd)"""
    speed: FloatArray
    """(K, nd) largest ``|v| / v_max``"""

    @classmethod
    def stack(cls, results: list[RunResult]) -> _Runs:
        solve = np.concatenate([r.solve_ms for r in results]) if results else np.zeros(0)
        return cls(
            np.stack([r.tracking_err for r in results]),
            np.stack([r.estimation_err for r in results]),
            np.stack([r.nees for r in results]),
            np.stack([r.min_clearance for r in results]),
            np.stack([r.min_separation for r in results]),
            solve,
            solve[np.concatenate([r.solve_qp for r in results])] if results else np.zeros(0),
            np.stack([r.slack_steps for r in results]),
            np.stack([r.qp_steps for r in results]),
            np.stack([r.failures for r in results]),
            np.stack([r.max_speed_ratio for r in results]),
        )


def _rotor_metrics(results: list[RunResult]) -> tuple[dict[str, float], dict[str, FloatArray]]:
    """The rigid body's figures over all runs, and per drone (none for the point mass)."""
    rigid = [r.rigid for r in results if r.rigid is not None]
    if not (rigid and len(rigid) == len(results)):
        return dict.fromkeys(
            ("rotor_saturation_fraction", "rotor_saturation_max_fraction", "max_tilt_deg",
             "max_body_rate_rad_s", "max_thrust_ratio"), math.nan), {}
    body = np.stack(rigid)  # (K, nd, 4)
    flown = np.stack([r.airborne_s for r in results])  # (K, nd)
    share = np.where(flown > 0, body[..., 0] / np.where(flown > 0, flown, 1.0), 0.0)
    rotor = {
        "rotor_saturation_fraction": float(body[..., 0].sum() / max(flown.sum(), 1e-12)),
        "rotor_saturation_max_fraction": float(share.max()),
        "max_tilt_deg": float(np.degrees(body[..., 1].max())),
        "max_body_rate_rad_s": float(body[..., 2].max()),
        "max_thrust_ratio": float(body[..., 3].max()),
    }
    per_rotor = {
        "rotor_saturation_fraction": share.max(axis=0),
        "max_tilt_deg": np.degrees(body[..., 1].max(axis=0)),
        "max_body_rate_rad_s": body[..., 2].max(axis=0),
        "max_thrust_ratio": body[..., 3].max(axis=0),
    }
    return rotor, per_rotor


def _nees_metrics(nees: FloatArray, dof: int, k_runs: int) -> tuple[dict[str, float | int], FloatArray]:
    """The filter's consistency: the mean NEES over runs at each tick against its 95 % chi-square
    band, and that mean (nd, T)."""
    has_nees = bool(np.isfinite(nees).any()) and dof > 0
    lo, hi = (math.nan, math.nan)
    if dof:
        lo, hi = (chi2.ppf([0.025, 0.975], k_runs * dof) / k_runs).tolist()
    with np.errstate(all="ignore"):
        counts = np.isfinite(nees).sum(axis=0)
        total = np.nansum(nees, axis=0, dtype=np.float64)
        nees_avg = np.where(counts > 0, total / np.maximum(counts, 1), np.nan)
    full = np.isfinite(nees_avg) & (counts == k_runs)
    inside = float(np.mean((nees_avg[full] >= lo) & (nees_avg[full] <= hi))) if full.any() else math.nan
    return {
        "nees_mean": _mean(nees) if has_nees else math.nan,
        "nees_dof": dof if has_nees else 0,
        "nees_lower_95": lo if has_nees else math.nan,
        "nees_upper_95": hi if has_nees else math.nan,
        "nees_inside_fraction": inside if has_nees else math.nan,
    }, nees_avg


def aggregate(
    scenario: Scenario, ref: Reference, cfg: FidelityConfig, results: list[RunResult]
) -> FidelityResult:
    """Metrics, tables and histories of the runs (see the module docstring)."""
    ids = scenario.drone_ids
    nd = len(ids)
    k_runs = len(results)
    st = _Runs.stack(results)
    trk, est, nees, clr, sep = st.tracking, st.estimation, st.nees, st.clearance, st.separation
    rotor, per_rotor = _rotor_metrics(results)
    consistency, nees_avg = _nees_metrics(nees, len(nees_states(cfg, scenario.dimension)), k_runs)

    sep_limit = scenario.separation - TOLERANCE
    iu = np.triu_indices(nd, 1)
    pair_sep = sep[:, iu[0], iu[1]]  # (K, pairs)
    sep_viol = pair_sep < sep_limit
    clr_viol = clr < scenario.obstacle_clearance - TOLERANCE
    run_viol = sep_viol.any(axis=1) | clr_viol.any(axis=1)
    min_sep = float(pair_sep.min()) if pair_sep.size else math.inf
    min_clr = float(clr.min()) if clr.size else math.inf
    solve, conic = st.solve_ms, st.qp_ms

    metrics: dict[str, float | int | str | list] = {
        "runs": k_runs,
        "drones": nd,
        "seed": cfg.seed,
        "controller": cfg.controller,
        "estimator": cfg.estimator,
        "noise_scale": cfg.noise_scale,
        "wind_scale": cfg.wind_scale,
        "horizon": cfg.horizon,
        "tracking_rmse_m": _rms(trk),
        "tracking_p95_m": _p95(trk),
        "tracking_max_m": _max(trk),
        "estimation_rmse_m": _rms(est),
        **consistency,
        "min_separation_m": min_sep,
        "min_clearance_m": min_clr,
        "separation_required_m": scenario.separation,
        "clearance_required_m": scenario.obstacle_clearance,
        "separation_violations": int(sep_viol.sum()),
        "clearance_violations": int(clr_viol.sum()),
        "violation_probability": float(run_viol.mean()) if k_runs else math.nan,
        "max_separation_breach_m": max(0.0, scenario.separation - min_sep) if pair_sep.size else 0.0,
        "max_clearance_breach_m": max(0.0, scenario.obstacle_clearance - min_clr) if clr.size else 0.0,
        "separation_margin_p95_m": (
            _margin(scenario.separation - pair_sep.min(axis=1)) if pair_sep.size else 0.0
        ),
        "clearance_margin_p95_m": _margin(scenario.obstacle_clearance - clr.min(axis=1)) if clr.size else 0.0,
        "max_speed_ratio": float(st.speed.max()) if st.speed.size else math.nan,
        "plant": cfg.plant,
        **rotor,
        "mpc_solve_ms_median": float(np.median(solve)) if len(solve) else math.nan,
        "mpc_solve_ms_p95": float(np.percentile(solve, 95)) if len(solve) else math.nan,
        "mpc_solve_ms_max": float(solve.max()) if len(solve) else math.nan,
        "mpc_qp_solve_ms_median": float(np.median(conic)) if len(conic) else math.nan,
        "mpc_qp_solve_ms_max": float(conic.max()) if len(conic) else math.nan,
        "mpc_steps": int(len(solve)),
        "mpc_qp_steps": int(st.qp.sum()),
        "mpc_slack_active_steps": int(st.slack.sum()),
        "mpc_failures": int(st.failures.sum()),
    }
    per_drone = _per_drone(ids, st, sep_limit, clr_viol, per_rotor)
    per_run = _per_run(results, cfg, ids, st, pair_sep, sep_viol, clr_viol)
    histories = _histories(ref, cfg, results, st, nees_avg)
    return FidelityResult(metrics, per_drone, per_run, histories, cfg, solve.astype(np.float32))


def _per_drone(
    ids: tuple[str, ...], st: _Runs, sep_limit: float, clr_viol: NDArray, per_rotor: dict[str, FloatArray]
) -> pd.DataFrame:
    """One row per drone over all runs."""
    nd = len(ids)
    trk, est, nees, clr, sep = st.tracking, st.estimation, st.nees, st.clearance, st.separation
    return pd.DataFrame(
        {
            "drone": list(ids),
            "tracking_rmse_m": [_rms(trk[:, i]) for i in range(nd)],
            "tracking_p95_m": [_p95(trk[:, i]) for i in range(nd)],
            "tracking_max_m": [_max(trk[:, i]) for i in range(nd)],
            "estimation_rmse_m": [_rms(est[:, i]) for i in range(nd)],
            "nees_mean": [_mean(nees[:, i]) for i in range(nd)],
            "min_clearance_m": clr.min(axis=0),
            "clearance_violation_runs": clr_viol.sum(axis=0),
            "min_separation_m": [float(np.min(np.delete(sep[:, i], i, axis=1))) if nd > 1 else math.inf
                                 for i in range(nd)],
            "separation_violation_runs": [
                int((np.delete(sep[:, i], i, axis=1) < sep_limit).any(axis=1).sum()) if nd > 1 else 0
                for i in range(nd)
            ],
            "max_speed_ratio": st.speed.max(axis=0),
            "mpc_qp_steps": st.qp.sum(axis=0),
            "mpc_slack_active_steps": st.slack.sum(axis=0),
            "mpc_failures": st.failures.sum(axis=0),
            **per_rotor,
        }
    )


def _per_run(
    results: list[RunResult], cfg: FidelityConfig, ids: tuple[str, ...], st: _Runs, pair_sep: FloatArray,
    sep_viol: NDArray, clr_viol: NDArray,
) -> pd.DataFrame:
    """One row per run: its errors, its closest pair and drone, its breaches."""
    nd = len(ids)
    iu = np.triu_indices(nd, 1)
    rows = []
    for k, r in enumerate(results):
        if pair_sep.size:
            q = int(np.argmin(pair_sep[k]))
            pair = f"{ids[iu[0][q]]}-{ids[iu[1][q]]}"
            s_min = float(pair_sep[k, q])
        else:
            pair, s_min = "", math.inf
        rows.append(
            {
                "run": r.run,
                "seed": f"{cfg.seed}:{r.run}",
                "tracking_rmse_m": _rms(st.tracking[k]),
                "tracking_max_m": _max(st.tracking[k]),
                "estimation_rmse_m": _rms(st.estimation[k]),
                "nees_mean": _mean(st.nees[k]),
                "min_separation_m": s_min,
                "min_separation_pair": pair,
                "min_clearance_m": float(st.clearance[k].min()) if nd else math.inf,
                "min_clearance_drone": ids[int(np.argmin(st.clearance[k]))] if nd else "",
                "separation_violations": int(sep_viol[k].sum()),
                "clearance_violations": int(clr_viol[k].sum()),
                "mpc_slack_active_steps": int(st.slack[k].sum()),
            }
        )
    return pd.DataFrame(rows)


def _histories(
    ref: Reference, cfg: FidelityConfig, results: list[RunResult], st: _Runs, nees_avg: FloatArray
) -> dict[str, np.ndarray]:
    """The time series the figures draw: the reference, the errors, the NEES, the flown
    positions, and each run's own records where it kept them."""
    n_ticks = ref.n_ticks
    histories: dict[str, np.ndarray] = {
        "t": ref.t[:n_ticks].copy(),
        "reference_p": ref.p[:, :n_ticks].copy(),
        "tracking_err": st.tracking,
        "estimation_err": st.estimation,
        "nees": st.nees,
        "nees_avg": nees_avg.astype(np.float32),
        "truth_p": np.stack([r.truth_p for r in results]),
    }
    if cfg.plant == "rigid":  # the plan's thrust and body rates, for the rigid body's figure
        histories["reference_a"] = ref.a[:, :n_ticks].copy()
        histories["reference_j"] = ref.j[:, :n_ticks].copy()
    for r in results:
        if r.history is not None:
            for name, arr in r.history.items():
                histories[f"r{r.run}_{name}"] = arr
    return histories
