"""Compiled inner loop of the rigid-body multirotor plant (:mod:`solver.stages.fidelity.rigid`):
the geometric attitude controller and the rigid body with its rotors, stepped by RK4. The
formulas are documented there; the tests check the body against RotorPy's ``Multirotor`` and
against a closed-form hover and climb.

State per drone, in ``x`` (n, 17): position (3), velocity (3), attitude quaternion ``[x, y, z,
w]`` (4, body to world), body rates (3), rotor speeds (4).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

G = 9.81
LEAD_FILTER = 0.01
COMPENSATE = False
"""Time constant ``tau_f`` [s] of the motor-lag compensation (see :func:`attitude_command`)."""


@njit(cache=True)
def _rot(q, R):
    """Rotation matrix (3, 3) of the unit quaternion ``q = [x, y, z, w]`` into ``R``."""
    x, y, z, w = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - z * w)
    R[0, 2] = 2 * (x * z + y * w)
    R[1, 0] = 2 * (x * y + z * w)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - x * w)
    R[2, 0] = 2 * (x * z - y * w)
    R[2, 1] = 2 * (y * z + x * w)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def _deriv(s, cmd, wind, mass, J, f_to_TM, k_eta, tau_m, drag, out, R):
    """``out = ds/dt`` at state ``s`` (17,) with rotor speed commands ``cmd`` (4,)."""
    _rot(s[6:10], R)
    thrust = 0.0
    f = np.empty(4)
    for i in range(4):
        f[i] = k_eta * s[13 + i] * s[13 + i]
        thrust += f[i]
    rx = s[3] - wind[0]
    ry = s[4] - wind[1]
    rz = s[5] - wind[2]
    speed = math.sqrt(rx * rx + ry * ry + rz * rz)
    for c in range(3):
        out[c] = s[3 + c]
    out[3] = R[0, 2] * thrust / mass - drag * speed * rx
    out[4] = R[1, 2] * thrust / mass - drag * speed * ry
    out[5] = R[2, 2] * thrust / mass - G - drag * speed * rz
    # quaternion: q' = 0.5 q (x) [w_body, 0]
    qx, qy, qz, qw = s[6], s[7], s[8], s[9]
    wx, wy, wz = s[10], s[11], s[12]
    out[6] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[7] = 0.5 * (qw * wy + qz * wx - qx * wz)
    out[8] = 0.5 * (qw * wz + qx * wy - qy * wx)
    out[9] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    m = np.zeros(3)
    for r in range(3):
        for i in range(4):
            m[r] += f_to_TM[r + 1, i] * f[i]
    # J w' = M - w x J w
    jw0, jw1, jw2 = J[0] * wx, J[1] * wy, J[2] * wz
    out[10] = (m[0] - (wy * jw2 - wz * jw1)) / J[0]
    out[11] = (m[1] - (wz * jw0 - wx * jw2)) / J[1]
    out[12] = (m[2] - (wx * jw1 - wy * jw0)) / J[2]
    for i in range(4):
        out[13 + i] = (cmd[i] - s[13 + i]) / tau_m


@njit(cache=True)
def rk4_body(s, cmd, wind, h, mass, J, f_to_TM, k_eta, tau_m, drag):
    """One RK4 step of ``h`` [s] of the body (17,) under held rotor commands (4,); the quaternion
    renormalised after it. Returns the new state."""
    R = np.empty((3, 3))
    k1 = np.empty(17)
    k2 = np.empty(17)
    k3 = np.empty(17)
    k4 = np.empty(17)
    _deriv(s, cmd, wind, mass, J, f_to_TM, k_eta, tau_m, drag, k1, R)
    _deriv(s + 0.5 * h * k1, cmd, wind, mass, J, f_to_TM, k_eta, tau_m, drag, k2, R)
    _deriv(s + 0.5 * h * k2, cmd, wind, mass, J, f_to_TM, k_eta, tau_m, drag, k3, R)
    _deriv(s + h * k3, cmd, wind, mass, J, f_to_TM, k_eta, tau_m, drag, k4, R)
    out = s + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    nq = math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
    for c in range(6, 10):
        out[c] /= nq
    return out


@njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def _desired(acc, jerk, mass, Rd):
    """The desired attitude ``Rd`` (3, 3) of the acceleration ``acc`` (yaw 0), its thrust
    vector's norm, and the body rates (3,) of the jerk: ``h = (f' - (b3 . f') b3) / |f|``,
    ``w_d = (-h . b2, h . b1, 0)`` (Mellinger and Kumar 2011)."""
    f = np.array([mass * acc[0], mass * acc[1], mass * (acc[2] + G)])
    fn = math.sqrt(f[0] ** 2 + f[1] ** 2 + f[2] ** 2)
    if fn < 1e-9:
        f[2] = 1e-9
        fn = 1e-9
    b3 = f / fn
    b2 = _cross(b3, np.array([1.0, 0.0, 0.0]))
    b2 /= math.sqrt(b2[0] ** 2 + b2[1] ** 2 + b2[2] ** 2)
    b1 = _cross(b2, b3)
    for r in range(3):
        Rd[r, 0] = b1[r]
        Rd[r, 1] = b2[r]
        Rd[r, 2] = b3[r]
    fd = mass * jerk
    along = fd[0] * b3[0] + fd[1] * b3[1] + fd[2] * b3[2]
    hw = (fd - along * b3) / fn
    p_rate = -(hw[0] * b2[0] + hw[1] * b2[1] + hw[2] * b2[2])
    q_rate = hw[0] * b1[0] + hw[1] * b1[1] + hw[2] * b1[2]
    wd = np.array([p_rate, q_rate, 0.0])
    return f, wd


@njit(cache=True)
def attitude_command(s, acc, jerk, snap, ahead, jerk_ahead, snap_ahead, mass, J, TM_to_f, k_eta, w_min, w_max,
                     k_R, k_W, out):
    """Rotor speed commands ``out`` (4,) that fly the acceleration ``acc`` (3,) with the jerk and
    the snap fed forward as body rates and their rate of change (Lee, Leok and McClamroch 2010:
    ``M = -k_R e_R - k_W e_W + w x J w - J (w^ R^T Rd w_d - R^T Rd w_d')``; ``w_d'`` by a
    difference of ``w_d`` over 1 ms along the jerk and the snap), yaw held at 0; returns True
    when a command was clipped to ``[w_min, w_max]`` (a rotor saturated)."""
    R = np.empty((3, 3))
    _rot(s[6:10], R)
    Rd = np.empty((3, 3))
    f, wd = _desired(acc, jerk, mass, Rd)
    # the feed-forward (thrust, and the body rates' rate of change) from the plan a motor time
    # ahead: the rotors deliver it that much later
    eps = 1e-3
    Ra = np.empty((3, 3))
    R2 = np.empty((3, 3))
    fa, wa = _desired(ahead, jerk_ahead, mass, Ra)
    _, wa2 = _desired(ahead + eps * jerk_ahead, jerk_ahead + eps * snap_ahead, mass, R2)
    wdd = (wa2 - wa) / eps
    thrust = fa[0] * R[0, 2] + fa[1] * R[1, 2] + fa[2] * R[2, 2]
    if thrust < 0.0:
        thrust = 0.0
    # e_R = 0.5 vee(Rd^T R - R^T Rd), e_w = w - R^T Rd w_d
    E = Rd.T @ R - R.T @ Rd
    eR = 0.5 * np.array([E[2, 1], E[0, 2], E[1, 0]])
    RtRd = R.T @ Rd
    w = s[10:13]
    wr = RtRd @ wd
    ew = w - wr
    Jw = np.array([J[0] * w[0], J[1] * w[1], J[2] * w[2]])
    RtRa = R.T @ Ra
    ff = _cross(w, wr) - RtRa @ wdd  # w^ R^T Rd w_d - R^T Rd w_d'
    M = -k_R * eR - k_W * ew + _cross(w, Jw) - J * ff
    wrench = np.array([thrust, M[0], M[1], M[2]])
    forces = TM_to_f @ wrench
    clipped = False
    for i in range(4):
        fi = forces[i]
        wi = math.sqrt(fi / k_eta) if fi > 0.0 else 0.0
        if wi > w_max:
            wi = w_max
            clipped = True
        elif wi < w_min:
            wi = w_min
            clipped = True
        out[i] = wi
    return clipped


@njit(cache=True)
def rigid_steps(x, delta, ff0, ff1, j0, j1, fa0, fa1, ja0, ja1, wind, dt, inner, hold_z, mass, J,
                f_to_TM, TM_to_f, k_eta, w_min, w_max, tau_m, drag, k_R, k_W, stats, held, smoothing):
    """Advance every drone (rows of ``x`` (n, 17)) by ``dt`` in ``inner`` steps: at each, the
    controller flies the feed-forward interpolated over the step, ``ff0 + (ff1 - ff0) k /
    inner``, plus the MPC's correction ``delta`` (followed with the time constant
    ``smoothing``), with the jerk ``j0 + (j1 - j0) k / inner`` and the snap ``(j1 - j0) / dt``
    fed forward, and ``fa``, ``ja`` the same a motor time ahead (with ``hold_z`` the height held
    at 0 by a PD), then one RK4 step.
    Returns the mean propulsive acceleration over ``dt`` (n, 3). ``stats`` (n, 4) accumulates:
    seconds with a rotor saturated, the largest tilt [rad], body rate [rad/s] and thrust over
    the maximum."""
    n = x.shape[0]
    h = dt / inner
    mean = np.zeros((n, 3))
    cmd = np.empty(4)
    R = np.empty((3, 3))
    top = 4.0 * k_eta * w_max * w_max
    for i in range(n):
        s = x[i].copy()
        for k in range(inner):
            share = k / inner
            acc = np.empty(3)
            jr = np.empty(3)
            sn = np.empty(3)
            acc_a = np.empty(3)
            jr_a = np.empty(3)
            sn_a = np.empty(3)
            keep = math.exp(-h / smoothing) if smoothing > 0.0 else 0.0
            for c in range(3):
                held[i, c] = delta[i, c] + (held[i, c] - delta[i, c]) * keep
                acc[c] = held[i, c] + ff0[i, c] + (ff1[i, c] - ff0[i, c]) * share
                jr[c] = j0[i, c] + (j1[i, c] - j0[i, c]) * share
                sn[c] = (j1[i, c] - j0[i, c]) / dt
                acc_a[c] = held[i, c] + fa0[i, c] + (fa1[i, c] - fa0[i, c]) * share
                jr_a[c] = ja0[i, c] + (ja1[i, c] - ja0[i, c]) * share
                sn_a[c] = (ja1[i, c] - ja0[i, c]) / dt
            if hold_z:
                acc[2] = acc_a[2] = -4.0 * s[2] - 4.0 * s[5]
                jr[2] = sn[2] = jr_a[2] = sn_a[2] = 0.0
            if attitude_command(s, acc, jr, sn, acc_a, jr_a, sn_a, mass, J, TM_to_f, k_eta, w_min, w_max, k_R,
                                k_W, cmd):
                stats[i, 0] += h
            s = rk4_body(s, cmd, wind[i], h, mass, J, f_to_TM, k_eta, tau_m, drag)
            _rot(s[6:10], R)
            thrust = 0.0
            for r in range(4):
                thrust += k_eta * s[13 + r] * s[13 + r]
            for c in range(3):
                mean[i, c] += (R[c, 2] * thrust / mass - (G if c == 2 else 0.0)) / inner
            tilt = math.acos(min(1.0, max(-1.0, R[2, 2])))
            rate = math.sqrt(s[10] ** 2 + s[11] ** 2 + s[12] ** 2)
            stats[i, 1] = max(stats[i, 1], tilt)
            stats[i, 2] = max(stats[i, 2], rate)
            stats[i, 3] = max(stats[i, 3], thrust / top)
        x[i] = s
    return mean
