"""The direction of flight as a yaw angle, for the exports that carry one.

The heading is ``psi = atan2(v_y, v_x)`` [rad] (from the scenario's x axis, counter-clockwise;
x east, y north, z up), unwrapped along the flight so it has no jumps of 2 pi. Where the drone
moves slower than :data:`MOVING` horizontally (take-off, landing, a stop, a vertical leg) the
direction is undefined and the heading is held at its last value (before the first motion: the
first), with no rate.

For a polynomial format each piece gets the degree-7 polynomial ``y(tau) = H(tau) + tau^2 (1 -
tau)^2 q(tau)``: ``H`` the cubic with the heading and its rate (``psi' = (v_x a_y - v_y a_x) /
(v_x^2 + v_y^2)``) at both ends, so that consecutive pieces meet in yaw and yaw rate, and ``q``
(cubic) the least-squares fit of the rest at :data:`PER_PIECE` points inside the piece. Its
largest error is measured (:func:`heading_pieces`) where the drone moves at least
:data:`MEANINGFUL` fast horizontally (slower, a direction of flight means little).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import NDArray

from ..motion.flight import evaluate
from ..stages.trajectory.model import DroneTrajectory

FloatArray = NDArray[np.float64]
MOVING = 0.05
"""[m/s] Horizontal speed below which the direction of flight is held."""
MEANINGFUL = 0.5
"""[m/s] Horizontal speed from which the fitted heading's error is measured."""
PER_PIECE = 16
"""Points inside each piece the polynomial heading is fitted to."""


def heading(v: FloatArray, a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(psi, psi')`` (m,) [rad, rad/s] at consecutive times of one flight from its velocities
    and accelerations (m, 3): unwrapped, held where the flight is slower than :data:`MOVING`."""
    vx, vy = v[:, 0], v[:, 1]
    speed_sq = vx * vx + vy * vy
    moving = speed_sq >= MOVING**2
    if not moving.any():
        return np.zeros(len(v)), np.zeros(len(v))
    last = np.maximum.accumulate(np.where(moving, np.arange(len(v)), -1))
    last = np.where(last < 0, int(np.argmax(moving)), last)  # before the first motion: the first
    psi = np.unwrap(np.arctan2(vy, vx)[last])
    rate = np.where(moving, (vx * a[:, 1] - vy * a[:, 0]) / np.where(moving, speed_sq, 1.0), 0.0)
    return psi, rate


@functools.cache
def _fit_matrices() -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(taus, hermite, lsq)``: the fit's points inside a piece (PER_PIECE,); the cubic's
    coefficients (4, 4) from ``[y0, m0, y1, m1]`` (value and slope in ``tau``); and ``L`` (8,
    PER_PIECE) mapping the residual at the points to the coefficients of ``tau^2 (1 - tau)^2
    q(tau)`` (degree 7, ascending)."""
    taus = np.arange(1, PER_PIECE + 1) / (PER_PIECE + 1)
    hermite = np.array(  # columns: y0, m0, y1, m1; rows: tau^0 .. tau^3
        [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [-3.0, -2.0, 3.0, -1.0], [2.0, 1.0, -2.0, 1.0]]
    )
    bubble = np.array([0.0, 0.0, 1.0, -2.0, 1.0])  # tau^2 (1 - tau)^2
    spread = np.zeros((8, 4))  # coefficients of bubble * tau^j, j = 0..3
    for j in range(4):
        spread[j : j + 5, j] = bubble
    basis = np.vander(taus, 8, increasing=True) @ spread
    return taus, hermite, spread @ np.linalg.pinv(basis)


def heading_pieces(tr: DroneTrajectory) -> tuple[FloatArray, float]:
    """``(coefficients, error)``: the heading of ``tr`` as one degree-7 polynomial per piece in
    the piece's own time ``u = t - breaks[k]`` [s] (``(pieces, 8)``, ascending), and its largest
    error at the fitted points where the drone moves at least :data:`MEANINGFUL` fast [rad]."""
    taus, hermite, lsq = _fit_matrices()
    n = len(tr.breaks) - 1
    dur = np.diff(tr.breaks)
    grid = np.concatenate([np.zeros(1), taus, np.ones(1)])[:-1]  # 0 and the inside of a piece
    t = np.append((tr.breaks[:-1, None] + grid[None, :] * dur[:, None]).ravel(), tr.breaks[-1])
    v, a = evaluate(tr.breaks, tr.coeffs, t, 1), evaluate(tr.breaks, tr.coeffs, t, 2)
    psi, rate = heading(v, a)
    step = len(grid)
    ends = np.arange(n + 1) * step
    y0, y1 = psi[ends[:-1]], psi[ends[1:]]
    m0, m1 = rate[ends[:-1]] * dur, rate[ends[1:]] * dur
    base = np.column_stack([y0, m0, y1, m1]) @ hermite.T  # (n, 4)
    inside = psi[:-1].reshape(n, step)[:, 1:]
    base_inside = base @ np.vander(taus, 4, increasing=True).T
    scaled = np.zeros((n, 8))
    scaled[:, :4] = base
    scaled += (inside - base_inside) @ lsq.T
    fitted = scaled @ np.vander(taus, 8, increasing=True).T
    fast = (v[:-1, 0] ** 2 + v[:-1, 1] ** 2 >= MEANINGFUL**2).reshape(n, step)[:, 1:]
    error = float(np.abs(fitted - inside)[fast].max(initial=0.0))
    return scaled / dur[:, None] ** np.arange(8)[None, :], error
