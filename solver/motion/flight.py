"""A flight: a :class:`~solver.motion.flightpath.FlightPath` flown with a speed profile
(:class:`~solver.motion.topp.Profile`) from a departure time, as degree-7 polynomial pieces.

The pieces follow the profile's own pieces, so that no piece straddles a switch of the
acceleration or a joint of a line and an arc:

* on a line where the tangential acceleration ``c`` is constant the motion is a polynomial:
  ``p(t) = p_0 + u (sdot_0 tau + c tau^2 / 2)``, written exactly;
* on an arc, or where the profile follows ``x = A sin(theta)``, the piece is cut into parts of
  at most ``MAX_ANGLE`` of turn (and ``MAX_DURATION``, and where the speed changes
  ``SCALE_SHARE`` of the motion's time scale ``sqrt(R / a)``), and each part is the degree-7
  polynomial that matches position, velocity, acceleration and jerk of the exact motion at both
  of its ends (Hermite), from ``v = p' sdot``, ``a = p'' sdot^2 + p' sddot``,
  ``j = p''' sdot^3 + 3 p'' sdot sddot + p' sdddot``; the difference from the exact motion is
  about 1e-9 m, and its speed and acceleration stray by at most about 1e-7 of themselves;
* a hover is a constant piece.

The coefficients are in scaled time, ``p(t) = sum_j c_j tau^j`` with ``tau = (t - t_k) / T_k``,
as everywhere in the trajectory stage.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..linalg import exact_inverse, mat_mul
from .flightpath import FlightPath
from .topp import LIN, Profile, piece_time

FloatArray = NDArray[np.float64]
MAX_ANGLE = 0.1
"""Largest turn [rad] of one Hermite part on an arc."""
MAX_DURATION = 1.0
"""Largest duration [s] of one Hermite part."""
SCALE_SHARE = 0.05
"""Largest duration of a Hermite part on an arc where the speed changes, as a share of the
motion's time scale ``sqrt(R / a)``."""
DEGREE = 7


def hermite7() -> FloatArray:
    """``M`` (8, 8): coefficients of the degree-7 polynomial on ``[0, 1]`` from its value and
    first three derivatives at 0 and at 1 (in that order)."""
    rows = []
    for tau in (0.0, 1.0):
        for r in range(4):
            row = np.zeros(8)
            for j in range(r, 8):
                row[j] = math.factorial(j) / math.factorial(j - r) * (tau ** (j - r) if j > r else 1.0)
            rows.append(row)
    return exact_inverse(np.array(rows))


_HERMITE = hermite7()


def fly(path: FlightPath, prof: Profile, t0: float) -> tuple[FloatArray, FloatArray]:
    """Breaks (m + 1,) [s] from the departure ``t0`` and coefficients (m, 8, 3) of the flight."""
    starts = path.starts
    # each hover before the piece that starts where it is (a cap of zero makes a boundary there)
    at_piece: dict[int, float] = {}
    for h, w in prof.hovers:
        k = int(np.argmin(np.abs(prof.s[:-1] - h)))
        at_piece[k] = at_piece.get(k, 0.0) + w
    breaks = [t0]
    coeffs: list[FloatArray] = []
    t = t0
    for k in range(len(prof.kind)):
        s0, s1 = float(prof.s[k]), float(prof.s[k + 1])
        w = at_piece.get(k, 0.0)
        if w > 0:
            c = np.zeros((DEGREE + 1, 3))
            c[0] = path.position(np.array([s0]))[0]
            coeffs.append(c)
            t += w
            breaks.append(t)
        seg = int(
            np.clip(np.searchsorted(starts, 0.5 * (s0 + s1), side="right") - 1, 0, len(path.segments) - 1)
        )
        segment = path.segments[seg]
        duration = piece_time(int(prof.kind[k]), prof.p1[k], prof.p2[k], prof.p3[k], s1 - s0)
        if duration <= 1e-12:
            continue
        if segment.center is None and prof.kind[k] == LIN:
            sd0, sdd, _ = prof.state_in(k, s0)
            p0 = path.kinematics(s0, 0.0, 0.0, 0.0, segment=seg)[0]
            c = np.zeros((DEGREE + 1, 3))
            c[0] = p0
            c[1] = segment.direction * sd0 * duration
            c[2] = segment.direction * 0.5 * sdd * duration**2
            coeffs.append(c)
            t += duration
            breaks.append(t)
            continue
        turn = (s1 - s0) / segment.radius if segment.center is not None else 0.0
        parts = max(1, math.ceil(turn / MAX_ANGLE), math.ceil(duration / MAX_DURATION))
        if segment.center is not None and prof.kind[k] != LIN:
            # speeding up or braking on an arc: the motion's own time scale is sqrt(R / a)
            # (``p1 = a / kappa``), short where the drone is slow on a tight arc
            scale = segment.radius / math.sqrt(max(prof.p1[k], 1e-300))
            parts = max(parts, math.ceil(duration / (SCALE_SHARE * scale)))
        grid = s0 + (s1 - s0) * np.arange(parts + 1) / parts
        tq = [0.0]
        for q in range(parts):
            tq.append(tq[-1] + _sub_time(prof, k, grid[q] - s0, grid[q + 1] - s0))
        tq[-1] = duration  # the same quadrature as the profile's, to the last digit
        ends = [path.kinematics(float(g), *prof.state_in(k, float(g)), segment=seg) for g in grid]
        for q in range(parts):
            dur = tq[q + 1] - tq[q]
            if dur <= 1e-12:
                continue
            scale = dur ** np.arange(4)[:, None]
            coeffs.append(mat_mul(_HERMITE, np.concatenate([ends[q] * scale, ends[q + 1] * scale])))
            breaks.append(t + tq[q + 1])
        t += duration
    return np.array(breaks), np.array(coeffs).reshape(-1, DEGREE + 1, 3)


def _sub_time(prof: Profile, k: int, a: float, b: float) -> float:
    """Time [s] from ``s[k] + a`` to ``s[k] + b`` on piece ``k``."""
    if prof.kind[k] == LIN:
        x0 = prof.p1[k] + 2.0 * prof.p2[k] * a
        return piece_time(LIN, x0, prof.p2[k], 0.0, b - a)
    return piece_time(int(prof.kind[k]), prof.p1[k], prof.p2[k] + prof.p3[k] * a, prof.p3[k], b - a)


def evaluate(breaks: FloatArray, coeffs: FloatArray, t: FloatArray, r: int = 0) -> FloatArray:
    """``r``-th time derivative (k, 3) of piecewise polynomials in scaled time at times (k,)."""
    return _derivatives(breaks, coeffs, t, (r,))[0]


def _derivatives(
    breaks: FloatArray, coeffs: FloatArray, t: FloatArray, orders: tuple[int, ...]
) -> list[FloatArray]:
    """:func:`evaluate` for each order of ``orders`` at once: the pieces, the scaled times and
    their powers found once. With ``d`` the degree and ``tau = (t - t_k) / T_k``, the ``r``-th
    derivative is ``sum_{j >= r} j! / (j - r)! tau^(j - r) c_kj / T_k^r``."""
    t = np.clip(np.asarray(t, dtype=float), breaks[0], breaks[-1])
    k = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
    dur = breaks[k + 1] - breaks[k]
    tau = (t - breaks[k]) / dur
    degree = coeffs.shape[1] - 1
    j = np.arange(degree + 1)
    powers = np.power(tau[:, None], j[None, :])
    picked = coeffs[k]
    out = []
    for r in orders:
        fall = np.ones(degree + 1)
        for q in range(r):
            fall *= j - q
        fall = np.where(j >= r, fall, 0.0)
        basis = fall[None, :] * powers[:, np.where(j >= r, j - r, 0)]
        out.append(np.einsum("mj,mjc->mc", basis, picked) / (dur**r)[:, None])
    return out


def sample(
    breaks: FloatArray, coeffs: FloatArray, dt: float
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Times (m,) every ``dt`` from the first break to the last (both included), and positions,
    velocities and accelerations (m, 3) there."""
    t0, t1 = float(breaks[0]), float(breaks[-1])
    n = int(math.floor((t1 - t0) / dt + 1e-9))
    t = t0 + dt * np.arange(n + 1)
    if t1 - t[-1] > 1e-9:
        t = np.append(t, t1)
    else:
        t[-1] = t1
    return (t, *_derivatives(breaks, coeffs, t, (0, 1, 2)))


__all__ = ["evaluate", "fly", "hermite7", "sample"]
