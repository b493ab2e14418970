"""One closed-loop run: perfect conditions track the plan; seeds reproduce; a planted near-miss
is caught; the compiled plant step against a plain RK4."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.scenario import parse_scenario
from solver.stages.fidelity import FidelityConfig
from solver.stages.fidelity.montecarlo import fly_plan
from solver.stages.fidelity.point_mass_kernel import plant_step
from solver.stages.fidelity.simulate import RunJob, build_reference, simulate_run
from solver.stages.trajectory import DroneTrajectory

SMOOTH = np.array([0, 0, 0, 0, 35, -84, 70, -20], dtype=float)
"""Degree-7 rest-to-rest blend: value 0 -> 1, first three derivatives zero at both ends."""


def straight(drone: str, a, b, t0: float, t1: float) -> DroneTrajectory:
    a, b = np.asarray(a, float), np.asarray(b, float)
    coeffs = np.zeros((1, 8, 3))
    coeffs[0] = np.outer(SMOOTH, b - a)
    coeffs[0, 0] += a
    return DroneTrajectory(drone, np.array([t0, t1]), coeffs, 0.0, "closed_form", 0.0)


def scenario(separation: float = 10.0, obstacles=()):
    return parse_scenario(
        {
            "name": "fid",
            "world": {"bounds": {"min": [0, 0, 0], "max": [400, 400, 60]}, "resolution": 5.0},
            "safety": {"obstacle_clearance": 5.0, "separation": separation},
            "drone_defaults": {"v_max": 12.0, "a_max": 4.0},
            "obstacles": list(obstacles),
            "drones": [
                {"id": "A", "start": [20, 100, 30], "goal": [380, 100, 30]},
                {"id": "B", "start": [200, 20, 30], "goal": [200, 380, 30]},
            ],
        }
    )


PLAN = (  # peak speed 11.25 m/s, within v_max; they cross (200, 100) 10 s apart
    straight("A", [20, 100, 30], [380, 100, 30], 0.0, 70.0),
    straight("B", [200, 20, 30], [200, 380, 30], 0.0, 70.0),
)


NEAR_MISS = (
    straight("A", [20, 100, 30], [380, 100, 30], 0.0, 70.0),
    straight("B", [200, 20, 33], [200, 180, 33], 15.0, 55.0),
)


def _run(cfg: FidelityConfig, plan=PLAN, sc=None, run: int = 0, record: bool = False):
    sc = sc or scenario(obstacles=[{"type": "box", "min": [100, 110, 0], "max": [140, 150, 60]}])
    ref = build_reference(plan, sc.dimension, cfg.control_dt, cfg.horizon)
    return simulate_run(RunJob(sc, ref, cfg, run, record))


def test_without_noise_and_wind_the_closed_loop_tracks_within_5_cm():
    for controller in ("mpc", "pd"):
        res = _run(FidelityConfig(noise_scale=0.0, wind_scale=0.0, controller=controller))
        assert np.nanmax(res.tracking_err) <= 0.05, controller
        assert np.nanmax(res.estimation_err) <= 0.01


def test_the_same_seed_gives_the_same_numbers_and_another_seed_does_not():
    cfg = FidelityConfig(runs=2)
    a, b = _run(cfg, run=1), _run(cfg, run=1)
    for name in ("tracking_err", "estimation_err", "nees", "min_clearance", "min_separation"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    c = _run(cfg, run=0)
    assert not np.array_equal(a.tracking_err, c.tracking_err, equal_nan=True)


def test_a_planted_near_miss_is_caught_as_a_separation_violation():
    # B flies 3 m above A's line and passes A's position at t = 35 s: a miss of 3 m
    plan = NEAR_MISS
    cfg = FidelityConfig(runs=2, workers=1, neighbour_slots=0, noise_scale=0.0, wind_scale=0.0)
    res = fly_plan(scenario(separation=10.0), plan, cfg)
    m = res.metrics
    assert m["separation_violations"] == 2  # the pair, in both runs
    assert m["violation_probability"] == 1.0
    assert m["min_separation_m"] == pytest.approx(3.0, abs=0.1)
    assert res.per_run["min_separation_pair"].tolist() == ["A-B", "A-B"]


def test_with_neighbour_avoidance_the_mpc_widens_the_near_miss():
    plan = NEAR_MISS
    off = fly_plan(scenario(), plan, FidelityConfig(runs=1, workers=1, neighbour_slots=0, noise_scale=0.0,
                                                    wind_scale=0.0))
    on = fly_plan(scenario(), plan, FidelityConfig(runs=1, workers=1, noise_scale=0.0, wind_scale=0.0))
    assert on.metrics["min_separation_m"] > off.metrics["min_separation_m"] + 2.0
    assert on.metrics["mpc_slack_active_steps"] > 0  # 10 m cannot be kept: the slack says so


def _rk4_oracle(p, v, a0, w, u, dt, lag, k):
    def acc(s):
        return u + (a0 - u) * math.exp(-s / lag)

    def f(vel, s):
        r = vel - w
        return acc(s) - k * np.linalg.norm(r, axis=1, keepdims=True) * r

    k1 = f(v, 0)
    k2 = f(v + 0.5 * dt * k1, 0.5 * dt)
    k3 = f(v + 0.5 * dt * k2, 0.5 * dt)
    k4 = f(v + dt * k3, dt)
    p1 = p + dt / 6 * (v + 2 * (v + 0.5 * dt * k1) + 2 * (v + 0.5 * dt * k2) + (v + dt * k3))
    v1 = v + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return p1, v1


def test_plant_step_is_rk4_with_the_lag_in_closed_form():
    rng = np.random.default_rng(2)
    p, v, a0, w, u = (rng.normal(scale=3.0, size=(4, 3)) for _ in range(5))
    p1, v1, a1, mean = plant_step(p, v, a0, w, u, 0.01, 0.1, 0.02)
    want_p, want_v = _rk4_oracle(p, v, a0, w, u, 0.01, 0.1, 0.02)
    np.testing.assert_allclose(p1, want_p, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(v1, want_v, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(a1, u + (a0 - u) * math.exp(-0.1), rtol=1e-13)
    # the mean over the step, against a fine quadrature of the closed form
    s = np.linspace(0, 0.01, 20001)
    quad = np.trapezoid(u[None] + (a0 - u)[None] * np.exp(-s / 0.1)[:, None, None], s, axis=0) / 0.01
    np.testing.assert_allclose(mean, quad, rtol=1e-8)
