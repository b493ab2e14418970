"""Compiled inner steps of the ``fidelity`` simulation: the EKF's transition and Jacobian, and
one RK4 step of the plant. They run a hundred times per simulated second for every drone, where
NumPy's per-call overhead on 3-vectors dominated. The formulas are documented in
:mod:`solver.stages.fidelity.estimator` and :mod:`solver.stages.fidelity.simulate`; the tests
check these kernels against plain NumPy versions of the same formulas.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def ekf_transition(x, m, d, dt, k, wind_mean, phi):
    """``f(x, m)``: ``a = m - b - k |v - w| (v - w)``; ``p + v dt + a dt^2 / 2``, ``v + a dt``,
    ``b``, ``w_mean + phi (w - w_mean)``. ``x`` (4d,), ``m`` (d,)."""
    out = np.empty_like(x)
    speed = 0.0
    for j in range(d):
        r = x[d + j] - x[3 * d + j]
        speed += r * r
    speed = math.sqrt(speed)
    for j in range(d):
        v = x[d + j]
        w = x[3 * d + j]
        a = m[j] - x[2 * d + j] - k * speed * (v - w)
        out[j] = x[j] + v * dt + 0.5 * dt * dt * a
        out[d + j] = v + a * dt
        out[2 * d + j] = x[2 * d + j]
        out[3 * d + j] = wind_mean[j] + phi * (w - wind_mean[j])
    return out


@njit(cache=True)
def ekf_jacobian(x, f0, d, dt, k):
    """``F = df/dx`` at ``x``: ``f0`` (the drag-free part) plus the drag blocks with
    ``J = k (|r| I + r r^T / |r|)``, ``r = v - w``."""
    f = f0.copy()
    if k == 0.0:
        return f
    r = np.empty(d)
    speed = 0.0
    for j in range(d):
        r[j] = x[d + j] - x[3 * d + j]
        speed += r[j] * r[j]
    speed = math.sqrt(speed)
    if speed == 0.0:
        return f
    h2 = 0.5 * dt * dt
    for i in range(d):
        for j in range(d):
            jac = k * r[i] * r[j] / speed
            if i == j:
                jac += k * speed
            f[i, d + j] -= h2 * jac
            f[i, 3 * d + j] = h2 * jac
            f[d + i, d + j] -= dt * jac
            f[d + i, 3 * d + j] = dt * jac
    return f


@njit(cache=True)
def plant_step(p, v, a0, w, u, dt, lag, k):
    """One RK4 step of ``p' = v``, ``v' = a(s) - k |v - w| (v - w)`` for every row (drone),
    with ``a(s) = u + (a0 - u) exp(-s / lag)`` in closed form and ``w``, ``u`` held.

    Returns the new ``p``, ``v``, ``a`` and the mean of ``a`` over the step (what the
    accelerometer senses), each (n, d)."""
    n, d = p.shape
    p_new = np.empty_like(p)
    v_new = np.empty_like(v)
    a_new = np.empty_like(a0)
    a_mean = np.empty_like(a0)
    e_half = math.exp(-0.5 * dt / lag)
    e_full = math.exp(-dt / lag)
    gain = lag / dt * (1.0 - e_full)
    kv = np.empty((4, d))
    kp = np.empty((4, d))
    vel = np.empty(d)
    for i in range(n):
        for stage in range(4):
            if stage == 0:
                for j in range(d):
                    vel[j] = v[i, j]
                decay = 1.0
            elif stage == 3:
                for j in range(d):
                    vel[j] = v[i, j] + dt * kv[2, j]
                decay = e_full
            else:
                for j in range(d):
                    vel[j] = v[i, j] + 0.5 * dt * kv[stage - 1, j]
                decay = e_half
            speed = 0.0
            for j in range(d):
                r = vel[j] - w[i, j]
                speed += r * r
            speed = math.sqrt(speed)
            for j in range(d):
                acc = u[i, j] + (a0[i, j] - u[i, j]) * decay
                kv[stage, j] = acc - k * speed * (vel[j] - w[i, j])
                kp[stage, j] = vel[j]
        for j in range(d):
            p_new[i, j] = p[i, j] + dt / 6.0 * (kp[0, j] + 2 * kp[1, j] + 2 * kp[2, j] + kp[3, j])
            v_new[i, j] = v[i, j] + dt / 6.0 * (kv[0, j] + 2 * kv[1, j] + 2 * kv[2, j] + kv[3, j])
            a_new[i, j] = u[i, j] + (a0[i, j] - u[i, j]) * e_full
            a_mean[i, j] = u[i, j] + (a0[i, j] - u[i, j]) * gain
    return p_new, v_new, a_new, a_mean


@njit(cache=True)
def ekf_predict_rows(x, P, rows, m, f0, q, d, dt, k, wind_mean, phi):
    """In place, for each ``r``: drone ``i = rows[r]`` predicts with reading ``m[r]``:
    ``F = df/dx`` at the prior, ``x_i = f(x_i, m_r)``, ``P_i = F P_i F^T + Q``."""
    for r in range(len(rows)):
        i = rows[r]
        f = ekf_jacobian(x[i], f0, d, dt, k)
        x[i] = ekf_transition(x[i], m[r], d, dt, k, wind_mean, phi)
        P[i] = (f @ P[i]) @ np.ascontiguousarray(f.T) + q


@njit(cache=True)
def ekf_update_rows(x, P, rows, z, R):
    """In place, for each ``r``: drone ``i = rows[r]`` takes the position fix ``z[r]``
    (``H = [I 0]``): ``K = P H^T (H P H^T + R)^-1``, ``x += K (z - H x)`` and the Joseph form
    ``P = (I - K H) P (I - K H)^T + K R K^T``."""
    d = z.shape[1]
    n = x.shape[1]
    eye = np.eye(n)
    for r in range(len(rows)):
        i = rows[r]
        pht = P[i][:, :d].copy()
        s = pht[:d, :].copy() + R
        gain = pht @ np.linalg.inv(s)
        y = z[r] - x[i, :d]
        x[i] = x[i] + gain @ y
        ikh = eye.copy()
        ikh[:, :d] -= gain
        P[i] = (ikh @ P[i]) @ np.ascontiguousarray(ikh.T) + (gain @ R) @ np.ascontiguousarray(gain.T)
