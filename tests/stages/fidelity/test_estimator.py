"""The EKF: equal to filterpy's linear Kalman filter on a linear model; its compiled transition
and Jacobian against plain formulas and finite differences."""

from __future__ import annotations

import math

import numpy as np
from filterpy.kalman import KalmanFilter

from solver.stages.fidelity.estimator import DroneEKF


def _ekf(d: int, drag: float, rng: np.random.Generator) -> DroneEKF:
    n = 4 * d
    P0 = np.diag(rng.uniform(0.1, 1.0, n))
    x0 = rng.normal(size=n)
    return DroneEKF(
        d, 0.01, drag, np.array([2.0, -1.0, 0.0])[:d], 5.0, np.full(d, 0.25), 0.02**2, 1e-6,
        np.diag([1.0, 1.0, 2.0])[:d, :d], x0, P0,
    )


def test_without_drag_the_ekf_is_filterpys_linear_kalman_filter():
    rng = np.random.default_rng(3)
    d, dt = 3, 0.01
    ekf = _ekf(d, 0.0, rng)
    kf = KalmanFilter(dim_x=4 * d, dim_z=d, dim_u=d)
    kf.x = ekf.x.copy()
    kf.P = ekf.P.copy()
    kf.Q = ekf.Q.copy()
    kf.R = ekf.R.copy()
    eye = np.eye(d)
    phi = math.exp(-dt / 5.0)
    F = np.eye(4 * d)
    F[:d, d : 2 * d] = dt * eye
    F[:d, 2 * d : 3 * d] = -0.5 * dt * dt * eye
    F[d : 2 * d, 2 * d : 3 * d] = -dt * eye
    F[3 * d :, 3 * d :] = phi * eye
    B = np.zeros((4 * d, d))
    B[:d] = 0.5 * dt * dt * eye
    B[d : 2 * d] = dt * eye
    kf.F = F
    kf.B = B
    kf.H = np.hstack([eye, np.zeros((d, 3 * d))])
    wind_mean = ekf.wind_mean
    for step in range(300):
        m = rng.normal(size=d)
        ekf.predict_accel(m)
        # the wind's mean enters as a constant input: x += (1 - phi) w_mean on the wind block
        kf.predict(u=m)
        kf.x[3 * d :] += (1 - phi) * wind_mean
        if step % 10 == 9:
            z = rng.normal(size=d)
            ekf.update_gps(z)
            kf.update(z)
        np.testing.assert_allclose(ekf.x, kf.x, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(ekf.P, kf.P, rtol=1e-10, atol=1e-14)


def _transition_oracle(x, m, d, dt, k, wind_mean, phi):
    p, v, b, w = x[:d], x[d : 2 * d], x[2 * d : 3 * d], x[3 * d :]
    r = v - w
    a = m - b - k * np.linalg.norm(r) * r
    return np.concatenate([p + v * dt + 0.5 * dt * dt * a, v + a * dt, b, wind_mean + phi * (w - wind_mean)])


def test_transition_matches_the_formula_and_the_jacobian_matches_finite_differences():
    rng = np.random.default_rng(5)
    for d in (2, 3):
        ekf = _ekf(d, 0.02, rng)
        for _ in range(20):
            x = rng.normal(scale=5.0, size=4 * d)
            m = rng.normal(size=d)
            got = ekf.transition(x, m)
            want = _transition_oracle(x, m, d, ekf.dt, ekf.k, ekf.wind_mean, ekf.phi)
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
            jac = ekf.jacobian(x)
            eps = 1e-6
            num = np.column_stack(
                [
                    (ekf.transition(x + eps * e, m) - ekf.transition(x - eps * e, m)) / (2 * eps)
                    for e in np.eye(4 * d)
                ]
            )
            np.testing.assert_allclose(jac, num, rtol=1e-6, atol=1e-8)


def test_nees_is_the_mahalanobis_distance():
    rng = np.random.default_rng(7)
    ekf = _ekf(3, 0.0, rng)
    truth = ekf.x + rng.normal(size=12)
    e = truth - ekf.x
    assert math.isclose(ekf.nees(truth), float(e @ np.linalg.inv(ekf.P) @ e), rel_tol=1e-9)


def test_the_bank_the_simulation_runs_is_the_filterpy_ekf_of_each_drone():
    """EKFBank (compiled, all drones in arrays) against one DroneEKF (filterpy) per drone, with
    drag, on a subset of the drones at each step; d = 2 and 3."""
    from solver.stages.fidelity.estimator import EKFBank

    rng = np.random.default_rng(11)
    for d in (2, 3):
        args = (d, 0.01, 0.02, np.array([2.0, -1.0, 0.0])[:d], 5.0, np.full(d, 0.25), 0.02**2, 1e-6,
                np.diag([1.0, 1.0, 2.0])[:d, :d])
        bank = EKFBank(3, *args)
        ekfs = []
        for i in range(3):
            P0 = np.diag(rng.uniform(0.1, 1.0, 4 * d))
            x0 = rng.normal(scale=3.0, size=4 * d)
            ekfs.append(DroneEKF(*args, x0, P0))
            bank.start(i, x0, P0)
        for step in range(200):
            rows = np.array([0, 2]) if step % 3 else np.arange(3)
            m = rng.normal(size=(len(rows), d))
            bank.predict(rows, m)
            for r, i in enumerate(rows):
                ekfs[i].predict_accel(m[r])
            if step % 10 == 9:
                z = rng.normal(size=(len(rows), d))
                bank.update(rows, z)
                for r, i in enumerate(rows):
                    ekfs[i].update_gps(z[r])
        truth = bank.x + rng.normal(size=bank.x.shape)
        states = np.arange(d, 4 * d)
        got = bank.nees(np.arange(3), truth, states)
        for i, ekf in enumerate(ekfs):
            np.testing.assert_allclose(bank.x[i], ekf.x, rtol=1e-10, atol=1e-12)
            np.testing.assert_allclose(bank.P[i], ekf.P, rtol=1e-10, atol=1e-14)
            assert math.isclose(got[i], ekf.nees(truth[i], states), rel_tol=1e-9)
            np.testing.assert_allclose(bank.position_std(np.array([i]))[0], np.sqrt(np.diag(ekf.P)[:d]))
