"""A smooth flight: the time-optimal flight averaged over a short moving window, flown as
degree-7 polynomials continuous in position, velocity, acceleration and jerk (C3).

The flight ``x(t)`` (:func:`solver.motion.flight.fly`: C1, its acceleration bounded by ``a`` and
stepping where the profile switches) is at rest before its departure and after its arrival.
Its average over two moving windows of widths ``tau1 >= tau2``,

    ``y(t) = (k * x)(t) = int k(s) x(t + s) ds``,  ``k = box(tau1) * box(tau2)``,

``k`` the trapezoid of height ``1 / tau1`` on ``[-h, h]``, ``h = (tau1 + tau2) / 2``, with
corners at ``+-h`` and ``+-(tau1 - tau2) / 2``, is the filter-based jerk-limited profile of
Biagiotti and Melchiorri (2012): a moving average turns a step of the acceleration into a ramp.
Because ``k >= 0`` and ``int k = 1``, every derivative of ``y`` is an average of that of ``x``:

* ``|y'| <= max |x'|`` and ``|y''| <= max |x''|``: the speed and acceleration limits hold;
* ``y''' = (k' * x'') `` with ``k = box(tau2) * box(tau1)``: ``y'''(t) = (A(t + tau1/2) -
  A(t - tau1/2)) / tau1`` with ``A = box(tau2) * x''``, so ``|y'''| <= 2 a / tau1``: the jerk is
  bounded by ``j`` when ``tau1 = 2 a / j``; in closed form, ``y''' = (x'(t + c3) - x'(t + c2)
  - x'(t + c1) + x'(t + c0)) / (tau1 tau2)`` at the corners ``c0 < c1 < c2 < c3``;
* ``y''''`` is bounded by ``2 j / tau2``, so ``y'''`` is continuous (``y`` is C3);
* ``|y(t) - x(t)| <= a sigma^2 / 2`` with ``sigma^2 = (tau1^2 + tau2^2) / 12`` the variance of
  ``k`` (Taylor: ``x(t + s) = x(t) + s x'(t) + R``, ``|R| <= a s^2 / 2``, and ``int s k = 0``):
  the smooth flight stays within that distance of the time-optimal one at the same time;
* ``y`` is at rest (velocity, acceleration, jerk zero) before ``t0 - h`` and after
  ``t1 + h``; delayed by ``h`` (the trajectory stage delays every drone alike, which keeps
  every pair's relative timing) it leaves at ``t0`` and lands ``2 h`` later than ``x``.

``y`` is a piecewise polynomial whose pieces end at the breaks of ``x`` shifted by each corner;
where ``x`` steps its acceleration or its jerk (a profile switch, a line meeting an arc, a
hover) those four images are knots of ``y``'s pieces, so a degree-7 Hermite piece between them
matches ``y`` (to about 1e-9 where ``x`` is an arc, exactly on lines: there ``y`` has degree
4). The pieces are the Hermite interpolants of ``y, y', y'', y'''`` at the knots
(:func:`solver.motion.flight.hermite7`): C3 by construction. Knots closer than ``MIN_PIECE`` merge
(the later one goes), and a piece longer than ``MAX_PIECE`` is cut.

``y``, ``y'`` and ``y''`` at a knot are integrals of ``x``'s pieces against the trapezoid
(:func:`solver.motion.smooth_kernel.averaged`, Gauss-Legendre, exact); ``y'''`` is the difference
of velocities above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .flight import evaluate, hermite7
from .smooth_kernel import averaged, velocities

FloatArray = NDArray[np.float64]
MIN_PIECE = 0.01
"""Least duration of a piece [s]."""
MAX_PIECE = 0.5
"""Longest piece [s] (a Hermite piece on an arc keeps about 1e-9 m within that)."""
STEP = 1e-9
"""A jump of acceleration or jerk (relative to the largest) below this is none."""
SHORTEST = 4 * MIN_PIECE
"""Narrowest box of a window [s] (a very large ``j_max`` would ask for less)."""
_HERMITE = hermite7()


@dataclass(frozen=True)
class Window:
    """The averaging window of a smooth flight: two boxes of widths ``tau1 >= tau2`` [s]."""

    tau1: float
    tau2: float

    @staticmethod
    def for_limits(a: float, j: float, share: float = 0.5) -> Window:
        """The window that keeps the jerk within ``j`` [m/s^3] for a flight whose acceleration
        stays within ``a`` [m/s^2]: ``tau1 = 2 a / j``, ``tau2 = share tau1``."""
        tau1 = 2.0 * a / j
        return Window(tau1, share * tau1)

    @property
    def half(self) -> float:
        """``h = (tau1 + tau2) / 2`` [s]: the delay, and half the time the window adds."""
        return 0.5 * (self.tau1 + self.tau2)

    @property
    def corners(self) -> FloatArray:
        """The trapezoid's corners ``c0 < c1 < c2 < c3`` [s]."""
        h, g = self.half, 0.5 * (self.tau1 - self.tau2)
        return np.array([-h, -g, g, h])

    def deviation(self, a: float) -> float:
        """Largest distance [m] of the smooth flight from the flight it averages, at the same
        time, for an acceleration within ``a``: ``a sigma^2 / 2``."""
        return a * (self.tau1**2 + self.tau2**2) / 24.0

    def jerk_bound(self, a: float) -> float:
        """``2 a / tau1`` [m/s^3]."""
        return 2.0 * a / self.tau1


def window(tau1: float, share: float) -> Window:
    """The window ``(tau1, share tau1)``, each box at least ``SHORTEST`` wide and the two a
    triangle where they would differ by less: the images of a step under the corners then lie
    ``SHORTEST`` apart at least, and no knot between them is thinned away (which would put a
    kink of the average inside a piece)."""
    tau1 = max(tau1, SHORTEST)
    tau2 = max(share * tau1, SHORTEST)
    if tau1 - tau2 < SHORTEST:
        tau2 = tau1
    return Window(tau1, tau2)


def smoothing_limits(drone, accel_reserve: float, jerk_reserve: float) -> tuple[float, float]:
    """``(a, j)``: the acceleration [m/s^2] a multirotor's plan flies at, ``a_max (1 -
    accel_reserve)``, and the jerk [m/s^3] its smooth flight keeps, ``j_max (1 -
    jerk_reserve)``."""
    return drone.a_max * (1 - accel_reserve), drone.j_max * (1 - jerk_reserve)


def widest(a: float, j: float, share: float) -> Window:
    """The widest window of the search, ``window(2 a / j, share)``: any flight within ``a``
    keeps ``j`` under it."""
    return window(2.0 * a / j, share)


def allowance(drones, accel_reserve: float, jerk_reserve: float, share: float) -> float:
    """The most [m] a smooth flight can keep from its time-optimal flight at the same time,
    whatever the flight, over the multirotors of ``drones`` (objects with ``a_max``, ``j_max``,
    ``fixed_speed``; fixed-speed drones are not smoothed): ``a sigma^2 / 2`` at the planned
    acceleration ``a = a_max (1 - accel_reserve)`` and the widest window that keeps any flight
    within ``j = j_max (1 - jerk_reserve)``, ``window(2 a / j, share)``; 0 without multirotors.
    A plan whose time-optimal flights keep the clearance plus this and the separation plus
    twice this gives smooth flights that keep the clearance and the separation."""
    out = 0.0
    for d in drones:
        if not d.fixed_speed:
            a, j = smoothing_limits(d, accel_reserve, jerk_reserve)
            out = max(out, widest(a, j, share).deviation(a))
    return out


def _steps(breaks: FloatArray, coeffs: FloatArray) -> NDArray[np.bool_]:
    """(m + 1,) True at the breaks where the acceleration or the jerk steps (the ends: the
    flight is at rest outside)."""
    out = np.ones(len(breaks), dtype=bool)
    inner = breaks[1:-1]
    if len(inner) == 0:
        return out
    # evaluate() at a break takes the piece that starts there; the piece before it is found
    # at the largest float below the break
    keep = np.zeros(len(inner), dtype=bool)
    for r in (2, 3):
        lo = evaluate(breaks, coeffs, np.nextafter(inner, -np.inf), r)
        hi = evaluate(breaks, coeffs, inner, r)
        scale = max(float(np.abs(lo).max(initial=0.0)), float(np.abs(hi).max(initial=0.0)), 1e-12)
        keep |= np.abs(hi - lo).max(axis=1) > STEP * scale
    out[1:-1] = keep
    return out


def _knots(breaks: FloatArray, coeffs: FloatArray, window: Window) -> FloatArray:
    """The knots of the smooth flight (not delayed). First the steps' images under every
    corner (where ``y`` is not a polynomial across), thinned to ``MIN_PIECE``; then, at least
    ``MIN_PIECE`` from those and from each other, the other breaks of the flight (where ``y``
    is smooth to its sixth derivative: they keep the pieces on an arc as short as the
    flight's), and cuts of the pieces still longer than ``MAX_PIECE``."""
    steps = _steps(breaks, coeffs)
    images = np.unique((breaks[steps][:, None] + window.corners[None, :]).ravel())
    first, last = float(images[0]), float(images[-1])
    kept = [first]
    for x in images[1:-1]:
        if x - kept[-1] >= MIN_PIECE and last - x >= MIN_PIECE:
            kept.append(float(x))
    kept.append(last)
    hard = np.array(kept)
    soft = []
    for x in breaks[~steps]:
        k = int(np.searchsorted(hard, x))
        gap = min(x - hard[k - 1] if k > 0 else np.inf, hard[k] - x if k < len(hard) else np.inf)
        if gap >= MIN_PIECE and (not soft or x - soft[-1] >= MIN_PIECE):
            soft.append(float(x))
    knots = np.union1d(hard, np.array(soft))
    out = [knots[0]]
    for a, b in zip(knots[:-1], knots[1:]):
        n = max(1, math.ceil((b - a) / MAX_PIECE))
        out.extend(a + (b - a) * np.arange(1, n + 1) / n)
    out[-1] = last
    return np.array(out)


def smooth(breaks: FloatArray, coeffs: FloatArray, window: Window) -> tuple[FloatArray, FloatArray]:
    """The smooth flight of the flight ``(breaks, coeffs)`` (see the module docstring), centred
    on it (not delayed: it leaves ``window.half`` before it): breaks (n + 1,) [s] and degree-7
    coefficients (n, 8, 3) in scaled time."""
    breaks = np.ascontiguousarray(breaks, dtype=float)
    coeffs = np.ascontiguousarray(coeffs, dtype=float)
    start = coeffs[0, 0].copy()
    goal = evaluate(breaks, coeffs, breaks[-1:], 0)[0]
    knots = _knots(breaks, coeffs, window)
    corners = window.corners
    derivs = np.empty((len(knots), 4, 3))
    derivs[:, :3] = averaged(breaks, coeffs, start, goal, corners, 1.0 / window.tau1, knots)
    v = [velocities(breaks, coeffs, start, goal, knots + c) for c in corners]
    derivs[:, 3] = (v[3] - v[2] - v[1] + v[0]) / (window.tau1 * window.tau2)
    # at rest before the first knot and after the last: exactly
    derivs[0] = 0.0
    derivs[0, 0] = start
    derivs[-1] = 0.0
    derivs[-1, 0] = goal
    dur = np.diff(knots)
    scale = dur[:, None] ** np.arange(4)[None, :]  # d^r/dtau^r = T^r d^r/dt^r
    ends = np.concatenate([derivs[:-1] * scale[:, :, None], derivs[1:] * scale[:, :, None]], axis=1)
    # positions relative to the piece's start, so that the high coefficients (and the jerk at
    # the ends, divided by T^3) do not carry the rounding of the absolute position
    origin = ends[:, 0].copy()
    ends[:, 0] = 0.0
    ends[:, 4] -= origin
    out = np.einsum("ij,mjc->mic", _HERMITE, ends)  # einsum, not BLAS: the same bits everywhere
    out[:, 0] += origin
    return knots, out


__all__ = ["MAX_PIECE", "MIN_PIECE", "Window", "smooth"]
