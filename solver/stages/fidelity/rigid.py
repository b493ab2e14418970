"""A rigid-body quadrotor for the closed loop (``fidelity.plant: rigid``).

**Body.** Mass ``m``, diagonal inertia ``J``, four rotors on an X of arm ``l`` (RotorPy's
layout), rotor ``i`` at speed ``Omega_i`` giving thrust ``f_i = k_eta Omega_i^2`` along the body
``z`` axis and a yaw moment ``+-k_m Omega_i^2``:

    p' = v,   m v' = R e3 sum f_i - m g e3 - m k |v - w| (v - w),
    R' = R [w]x,   J w' = M(f) - w x J w,   Omega_i' = (Omega_cmd,i - Omega_i) / tau_m,

the drag the point-mass plant's, ``R`` the attitude as a quaternion. Integrated by RK4 at
``RIGID_RATE`` steps per plant step (:func:`solver.stages.fidelity.rigid_kernel.rigid_steps`).

**Controller** (at the same rate, as an autopilot's): the acceleration to fly is the plan's at
the plant's rate (against the drag) plus the correction the MPC decided at the last control
instant (its command less its own feed-forward), followed with a lag of ``CORRECTION_TIME``; so
a smooth plan is flown smoothly, and a step of the command comes only from the feedback. The
geometric attitude controller of Lee, Leok and McClamroch (2010) turns it into a thrust and a
moment: ``f_d = m (a_d + g e3)``, ``b3_d = f_d / |f_d|``, yaw
0, ``M = -k_R e_R - k_W e_W + w x J w - J (w^ R^T R_d w_d - R^T R_d w_d')`` with ``e_R =
vee(R_d^T R - R^T R_d) / 2`` and ``e_W = w - R^T R_d w_d``; the reference jerk is fed forward as
the body rates ``w_d = (-h . b2_d, h . b1_d, 0)``, ``h = (m j - (b3_d . m j) b3_d) / |f_d|``
(Mellinger and Kumar 2011), and the snap as their rate ``w_d'``. The feed-forward parts, the
thrust ``f_d . R e3`` and ``w_d'``, are taken from the plan ``motor_time`` ahead: the rotors
deliver them that much later (without it, a smooth flight's tilt overshot the plan's by 5 to 10
degrees). The wrench is split into rotor thrusts by the mixer, and each rotor's speed command is
clipped to ``[Omega_min, Omega_max]``: a clip is a **saturation**. Gains ``k_R = J w_n^2``,
``k_W = 2 zeta w_n J``.

**Defaults** (the issue's quadrotor): 1 kg, thrust over weight 2, motors of 50 ms, arm 0.17 m,
inertia of RotorPy's Hummingbird scaled by the mass, ``w_n`` 20 rad/s, ``zeta`` 0.9. In a 2D
scenario the body flies in 3D with its height held at 0 by a PD.

**Measured per drone and run:** the seconds with a rotor saturated (over the airborne time:
the saturated fraction), the largest tilt, the largest body rate and the largest thrust over
the maximum.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .rigid_kernel import G, rigid_steps

FloatArray = NDArray[np.float64]
CORRECTION_TIME = 0.1
"""Time constant [s] with which the autopilot follows a new correction of the MPC (each
control period's), instead of stepping its attitude to it: a control period of the default
10 Hz. Measured in wind (4 runs): 0.05 s saturated swap's rotors 0.026 % of the time and
plane's 0.171 %, 0.1 s none and 0.061 %, at the same tracking error (0.52 and 0.41 m RMSE)."""
RIGID_RATE = 5
"""Rigid-body (and attitude controller) steps per plant step (500 Hz at ``dt`` = 0.01 s)."""


@dataclass(frozen=True)
class RigidBody:
    """The quadrotor's constants (see the module docstring)."""

    mass: float = 1.0
    """[kg]"""
    thrust_to_weight: float = 2.0
    """Largest total thrust over the weight."""
    motor_time: float = 0.05
    """Time constant ``tau_m`` of the rotor speeds [s]."""
    arm: float = 0.17
    """Distance of each rotor from the centre [m]."""
    inertia: tuple[float, float, float] = (7.3e-3, 7.36e-3, 1.406e-2)
    """Diagonal of ``J`` [kg m^2] (the Hummingbird's, scaled by the mass)."""
    rotor_speed_max: float = 1500.0
    """[rad/s]; ``k_eta`` follows from it and the thrust over weight."""
    rotor_speed_min: float = 0.0
    """[rad/s]"""
    yaw_ratio: float = 0.0244
    """``k_m / k_eta`` [m] (the Hummingbird's)."""
    bandwidth: float = 20.0
    """``w_n`` of the attitude loop [rad/s]."""
    damping: float = 0.9
    """``zeta`` of the attitude loop."""

    @property
    def k_eta(self) -> float:
        """Thrust coefficient [N s^2 / rad^2]: four rotors at full speed lift ``thrust_to_weight``
        times the weight."""
        return self.thrust_to_weight * self.mass * G / (4.0 * self.rotor_speed_max**2)

    @property
    def hover_speed(self) -> float:
        """Rotor speed that holds the weight [rad/s]."""
        return math.sqrt(self.mass * G / (4.0 * self.k_eta))

    def mixer(self) -> tuple[FloatArray, FloatArray]:
        """``(f_to_TM, TM_to_f)`` (4, 4): rotor thrusts to ``[T, Mx, My, Mz]`` and back."""
        s = self.arm / math.sqrt(2.0)
        pos = np.array([[s, s], [s, -s], [-s, -s], [-s, s]])
        dirs = np.array([1.0, -1.0, 1.0, -1.0])
        f_to_tm = np.vstack([np.ones(4), pos[:, 1], -pos[:, 0], self.yaw_ratio * dirs])
        return f_to_tm, np.linalg.inv(f_to_tm)

    def gains(self) -> tuple[FloatArray, FloatArray]:
        """``(k_R, k_W)`` (3,)."""
        J = np.array(self.inertia)
        return J * self.bandwidth**2, 2.0 * self.damping * self.bandwidth * J


class RigidFleet:
    """The rigid bodies of all drones of a run, stepped together (see the module docstring)."""

    def __init__(self, body: RigidBody, n: int, d: int, drag: float) -> None:
        self.body, self.d, self.drag = body, d, drag
        self.x = np.zeros((n, 17))
        self.x[:, 9] = 1.0
        self.stats = np.zeros((n, 4))
        self.held = np.zeros((n, 3))  # the MPC's correction as the autopilot follows it
        self.f_to_tm, self.tm_to_f = body.mixer()
        self.k_R, self.k_W = body.gains()
        self.J = np.array(body.inertia)

    def start(self, i: int, p: FloatArray, v: FloatArray, a: FloatArray) -> None:
        """Drone ``i`` at ``p``, ``v`` (d,), its thrust axis along ``a + g e3`` (yaw 0), not
        turning, its rotors at the speed of that thrust."""
        x = np.zeros(17)
        x[: self.d], x[3 : 3 + self.d] = p, v
        acc = np.zeros(3)
        acc[: self.d] = a
        f = acc + np.array([0.0, 0.0, G])
        b3 = f / np.linalg.norm(f)
        b2 = np.cross(b3, [1.0, 0.0, 0.0])
        b2 /= np.linalg.norm(b2)
        R = np.column_stack([np.cross(b2, b3), b2, b3])
        x[6:10] = _quaternion(R)
        x[13:] = math.sqrt(self.body.mass * np.linalg.norm(f) / (4.0 * self.body.k_eta))
        self.x[i] = x

    def step(self, idx, delta, feed, jerk, wind: FloatArray, dt: float, ahead=None) -> FloatArray:
        """Advance drones ``idx`` by ``dt``: flying the MPC's correction ``delta`` (len(idx), d)
        on the feed-forward acceleration ``feed`` and with the reference jerk ``jerk``, each a
        pair (at the step's start and end) interpolated in between, and ``ahead`` the same pairs
        a motor time later (None: ``(feed, jerk)``); returns their mean propulsive acceleration
        (len(idx), d)."""
        b, d = self.body, self.d
        x = self.x[idx]
        stats = self.stats[idx]
        held = self.held[idx]
        args = []
        if ahead is None:  # the plan a motor time later, for the feed-forward: here the plan now
            ahead = (feed, jerk)
        for part in (delta, feed[0], feed[1], jerk[0], jerk[1], ahead[0][0], ahead[0][1], ahead[1][0],
                     ahead[1][1], wind):
            full = np.zeros((len(idx), 3))
            full[:, :d] = part
            args.append(full)
        mean = rigid_steps(
            x, *args, dt, RIGID_RATE, d == 2, b.mass, self.J, self.f_to_tm, self.tm_to_f,
            b.k_eta, b.rotor_speed_min, b.rotor_speed_max, b.motor_time, self.drag, self.k_R, self.k_W, stats,
            held, CORRECTION_TIME,
        )
        self.held[idx] = held
        self.x[idx] = x
        self.stats[idx] = stats
        return mean[:, :d]

    def position(self, idx) -> FloatArray:
        return self.x[idx, : self.d]

    def velocity(self, idx) -> FloatArray:
        return self.x[idx, 3 : 3 + self.d]


def _quaternion(R: FloatArray) -> FloatArray:
    """``[x, y, z, w]`` of a rotation matrix (Shepperd's method)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        return np.array([(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s])
    k = int(np.argmax(np.diag(R)))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        return np.array([0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s])
    if k == 1:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        return np.array([(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s])
    s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
    return np.array([(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s])


__all__ = ["RIGID_RATE", "RigidBody", "RigidFleet"]
