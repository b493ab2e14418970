"""Offboard setpoints (PX4 through MAVSDK or MAVROS, ArduPilot's guided mode): time, position,
velocity, acceleration and yaw at a fixed rate, from the polynomials, one CSV per drone.

Rows every ``1 / rate`` s of plan time from the drone's departure, and one at its arrival. The
scenario's frame is taken as ENU (x east, y north, z up). PX4's offboard setpoints
(``TrajectorySetpoint``, ``SET_POSITION_TARGET_LOCAL_NED``) are in its local NED frame, the
default: ``(north, east, down) = (y, x, -z)`` for positions, velocities and accelerations, and the
yaw from north, clockwise, ``pi / 2 - psi`` (wrapped to ``(-pi, pi]``). ``enu`` keeps the
scenario's axes and yaw (from east, counter-clockwise; ROS's convention). The header names the
frame in every column (``north_m``, ``v_east_m_s``, ...). A vehicle's local origin is where
its estimator started: shift the positions by the scenario point it stands for.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..motion.flight import sample
from ..stages.trajectory.model import DroneTrajectory
from .heading import heading

FloatArray = NDArray[np.float64]
FRAMES = ("ned", "enu")
AXES = {"ned": ("north", "east", "down"), "enu": ("east", "north", "up")}


def columns(frame: str) -> list[str]:
    """The header: ``t_s``, position, velocity and acceleration named by their axes, ``yaw_rad``."""
    axes = AXES[frame]
    return (
        ["t_s"] + [f"{a}_m" for a in axes] + [f"v_{a}_m_s" for a in axes] + [f"a_{a}_m_s2" for a in axes]
        + ["yaw_rad"]
    )


def setpoints(tr: DroneTrajectory, rate: float, frame: str, yaw: str) -> FloatArray:
    """(m, 11) rows of ``tr``: time [s], position [m], velocity [m/s], acceleration [m/s^2] in
    ``frame``, yaw [rad] (0, or the direction of flight, :mod:`.heading`)."""
    t, p, v, a = sample(tr.breaks, tr.coeffs, 1.0 / rate)
    psi = heading(v, a)[0] if yaw == "heading" else np.zeros(len(t))
    if frame == "ned":
        swap = [1, 0, 2]
        sign = np.array([1.0, 1.0, -1.0])
        p, v, a = p[:, swap] * sign, v[:, swap] * sign, a[:, swap] * sign
        if yaw == "heading":
            psi = math.pi / 2 - psi
    if yaw == "heading":
        psi = math.pi - np.mod(math.pi - psi, 2 * math.pi)  # into (-pi, pi]
    return np.column_stack([t, p, v, a, psi]) + 0.0  # + 0.0: no -0.0 in the file
