"""The rigid-body quadrotor (solver/stages/fidelity/rigid.py, solver/stages/fidelity/rigid_kernel.py) against
RotorPy's Multirotor, a closed-form hover and climb, and the saturation a bang-bang flight must
cause where its smooth version causes none."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.motion.flight import evaluate, fly
from solver.motion.flightpath import round_corners
from solver.motion.smooth import Window, smooth
from solver.motion.topp import profile
from solver.stages.fidelity.rigid import RigidBody, RigidFleet
from solver.stages.fidelity.rigid_kernel import G, rk4_body

BODY = RigidBody()


def _rotorpy_params(b: RigidBody) -> dict:
    s = b.arm / math.sqrt(2.0)
    return {
        "mass": b.mass, "Ixx": b.inertia[0], "Iyy": b.inertia[1], "Izz": b.inertia[2],
        "Ixy": 0.0, "Iyz": 0.0, "Ixz": 0.0, "num_rotors": 4, "rotor_radius": 0.1,
        "rotor_pos": {"r1": np.array([s, s, 0]), "r2": np.array([s, -s, 0]), "r3": np.array([-s, -s, 0]),
                      "r4": np.array([-s, s, 0])},
        "rotor_directions": np.array([1, -1, 1, -1]), "rI": np.zeros(3),
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0, "k_eta": b.k_eta, "k_m": b.k_eta * b.yaw_ratio,
        "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0, "tau_m": b.motor_time,
        "rotor_speed_min": b.rotor_speed_min, "rotor_speed_max": b.rotor_speed_max, "motor_noise_std": 0.0,
        "k_w": 1, "k_v": 10, "kp_att": 544, "kd_att": 46.64,
    }


def test_the_body_moves_as_rotorpys_multirotor():
    multirotor = pytest.importorskip("rotorpy.vehicles.multirotor")
    q0 = np.array([0.1, -0.05, 0.02, 1.0])
    q0 /= np.linalg.norm(q0)
    state = {"x": np.array([1.0, 2.0, 3.0]), "v": np.array([0.5, -0.2, 0.1]), "q": q0,
             "w": np.array([0.3, -0.4, 0.2]), "wind": np.zeros(3), "rotor_speeds": np.full(4, BODY.hover_speed)}
    vehicle = multirotor.Multirotor(_rotorpy_params(BODY), initial_state=state, aero=False,
                                    integrator_kwargs={"method": "RK45", "rtol": 1e-10, "atol": 1e-12})
    cmd = BODY.hover_speed * np.array([1.05, 0.98, 1.02, 0.97])  # pitch, roll and yaw at once
    theirs = dict(state)
    for _ in range(50):
        theirs = vehicle.step(theirs, {"cmd_motor_speeds": cmd}, 0.01)
    x = np.concatenate([state["x"], state["v"], q0, state["w"], state["rotor_speeds"]])
    f_to_tm, _ = BODY.mixer()
    for _ in range(250):
        x = rk4_body(x, cmd, np.zeros(3), 0.002, BODY.mass, np.array(BODY.inertia), f_to_tm, BODY.k_eta,
                     BODY.motor_time, 0.0)
    assert np.linalg.norm(theirs["x"] - state["x"]) > 0.3  # it did move and turn
    np.testing.assert_allclose(x[:3], theirs["x"], atol=1e-6)
    np.testing.assert_allclose(x[3:6], theirs["v"], atol=1e-6)
    np.testing.assert_allclose(x[6:10], theirs["q"], atol=1e-6)
    np.testing.assert_allclose(x[10:13], theirs["w"], atol=1e-5)
    np.testing.assert_allclose(x[13:], theirs["rotor_speeds"], rtol=1e-8)


def test_it_hovers_at_the_hover_speed_and_climbs_as_the_closed_form_says():
    f_to_tm, _ = BODY.mixer()
    J = np.array(BODY.inertia)
    x = np.zeros(17)
    x[9], x[13:] = 1.0, BODY.hover_speed
    still = x.copy()
    for _ in range(1000):
        still = rk4_body(still, np.full(4, BODY.hover_speed), np.zeros(3), 0.002, BODY.mass, J, f_to_tm,
                         BODY.k_eta, BODY.motor_time, 0.0)
    assert np.abs(still[:13] - x[:13]).max() < 1e-9
    # all rotors commanded from the hover speed w0 to w1: w(t) = w1 + (w0 - w1) e^(-t/tau), and
    # z'' = 4 k w(t)^2 / m - g, integrated twice in closed form
    w0, w1, tau, k, m = BODY.hover_speed, 1.2 * BODY.hover_speed, BODY.motor_time, BODY.k_eta, BODY.mass
    d = w0 - w1
    for _ in range(500):  # 1 s
        x = rk4_body(x, np.full(4, w1), np.zeros(3), 0.002, m, J, f_to_tm, k, tau, 0.0)
    t = 1.0
    e1, e2 = math.exp(-t / tau), math.exp(-2 * t / tau)
    c = 4 * k / m
    v = c * (w1**2 * t + 2 * w1 * d * tau * (1 - e1) + d**2 * tau / 2 * (1 - e2)) - G * t
    z = c * (w1**2 * t**2 / 2 + 2 * w1 * d * tau * (t - tau * (1 - e1)) + d**2 * tau / 2 * (t - tau / 2 * (1 - e2))) \
        - G * t**2 / 2
    assert x[5] == pytest.approx(v, rel=1e-8) and x[2] == pytest.approx(z, rel=1e-8)
    assert np.abs(x[[0, 1, 3, 4, 10, 11, 12]]).max() < 1e-9


def _plan(breaks, coeffs, t):
    """Acceleration and jerk (len(t), 3) of the flight, at rest after it."""
    tt = np.clip(t, breaks[0], breaks[-1])
    a, j = evaluate(breaks, coeffs, tt, 2), evaluate(breaks, coeffs, tt, 3)
    a[t > breaks[-1]] = 0.0
    j[t > breaks[-1]] = 0.0
    return a, j


def _tracked(breaks, coeffs, body=BODY):
    """Seconds with a rotor saturated, largest tilt [rad], body rate, thrust share, flying the
    flight's acceleration and jerk (every 10 ms, the feed-forward a motor time ahead, as the
    closed loop's autopilot) with no correction."""
    fleet = RigidFleet(body, 1, 3, 0.0)
    dt = 0.01
    t = np.arange(breaks[0], breaks[-1] + 0.5, dt)
    a, j = _plan(breaks, coeffs, t)
    al, jl = _plan(breaks, coeffs, t + body.motor_time)
    fleet.start(0, evaluate(breaks, coeffs, np.array([breaks[0]]))[0], np.zeros(3), np.zeros(3))
    for k in range(len(t) - 1):
        ahead = ((al[k][None], al[k + 1][None]), (jl[k][None], jl[k + 1][None]))
        fleet.step(np.array([0]), np.zeros((1, 3)), (a[k][None], a[k + 1][None]), (j[k][None], j[k + 1][None]),
                   np.zeros((1, 3)), dt, ahead)
    return fleet.stats[0]


def test_a_bang_bang_flight_saturates_the_rotors_and_its_smooth_version_does_not():
    path = round_corners(np.array([[0, 0, 10], [40, 0, 10], [40, 30, 10]], dtype=float), (), 0.5, 0.02)
    breaks, coeffs = fly(path, profile(path.track(10.0, 4.0), [], []), 0.0)
    bang = _tracked(breaks, coeffs)
    assert bang[0] > 0.01  # the acceleration steps: the rotors saturate (the check can fail)
    b, c = smooth(breaks, coeffs, Window(4.0 / 30.0, 4.0 / 30.0))  # j_max 30 m/s^3
    soft = _tracked(b, c)
    assert soft[0] == 0.0
    # and it follows the plan's tilt (22 degrees at 4 m/s^2) within a few degrees
    assert math.degrees(soft[1]) < 26.0 and soft[3] < 0.7


def test_with_fast_motors_the_feed_forward_tracks_a_smooth_flight_to_a_fraction_of_a_degree():
    # the jerk and snap fed forward as body rates and their rate are the flight's own: with
    # motors of 1 ms the thrust axis stays within half a degree of the one the flight needs
    from solver.stages.fidelity.rigid_kernel import _rot

    path = round_corners(np.array([[0, 0, 10], [40, 0, 10], [40, 30, 10]], dtype=float), (), 0.5, 0.02)
    breaks, coeffs = fly(path, profile(path.track(10.0, 4.0), [], []), 0.0)
    b, c = smooth(breaks, coeffs, Window(4.0 / 30.0, 4.0 / 30.0))
    fleet = RigidFleet(RigidBody(motor_time=0.001), 1, 3, 0.0)
    dt = 0.01
    t = np.arange(b[0], b[-1], dt)
    a, j = evaluate(b, c, t, 2), evaluate(b, c, t, 3)
    fleet.start(0, evaluate(b, c, t[:1])[0], np.zeros(3), np.zeros(3))
    R = np.empty((3, 3))
    worst = 0.0
    for k in range(len(t) - 1):
        fleet.step(np.array([0]), np.zeros((1, 3)), (a[k][None], a[k + 1][None]), (j[k][None], j[k + 1][None]),
                   np.zeros((1, 3)), dt)
        _rot(fleet.x[0, 6:10], R)
        want = a[k + 1] + np.array([0.0, 0.0, G])
        worst = max(worst, math.degrees(math.acos(min(1.0, R[:, 2] @ want / np.linalg.norm(want)))))
    assert worst < 0.5
