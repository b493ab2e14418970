"""The smooth flight (solver/motion/smooth.py) against dense quadrature of its defining average, its
bounds in closed form, and the verifier's exact checks (which must catch a bang-bang flight)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from solver.motion.flight import evaluate, fly
from solver.motion.flightpath import round_corners
from solver.motion.smooth import MIN_PIECE, Window, allowance, smooth
from solver.motion.smooth import window as search_window
from solver.motion.smooth_kernel import averaged
from solver.motion.topp import profile
from solver.stages.trajectory import DroneTrajectory
from solver.stages.trajectory.checks import continuity_excursion, jerk_excursion, largest_norm

CASES = [
    # a right-angle corner, a hairpin stop with a hover, a short leg (no cruise) and a long line
    ([[0, 0, 5], [60, 0, 5], [60, 40, 5]], [], 10.0, 3.0),
    ([[0, 0, 5], [50, 0, 5], [50, 1, 5]], [0.5], 10.0, 3.0),
    ([[0, 0, 5], [8, 0, 5], [8, 6, 9]], [], 12.0, 4.0),
    ([[0, 0, 0], [300, 0, 0]], [], 15.0, 5.0),
]


def _flight(points, stops, v, a):
    path = round_corners(np.array(points, dtype=float), (), 0.5, 0.02)
    stop = [(share * path.length, 0.0) for share in stops]
    prof = profile(path.track(v, a), stop, [(s, 1.5) for s, _ in stop])
    return fly(path, prof, 2.0)


def _dense_average(breaks, coeffs, window, t, r, n=40001):
    """``int k(s) x^(r)(t + s) ds`` by the trapezoid rule on ``n`` points, ``k`` sampled from the
    convolution of the two boxes written out as a clipped ramp."""
    h = window.half
    s = np.linspace(-h, h, n)
    g = 0.5 * (window.tau1 - window.tau2)
    k = np.clip((h - np.abs(s)) / window.tau2, 0.0, 1.0) / window.tau1
    if g == 0:
        k = np.clip(h - np.abs(s), 0.0, None) / (window.tau1 * window.tau2)
    u = t + s
    x = evaluate(breaks, coeffs, np.clip(u, breaks[0], breaks[-1]), r)
    x[(u < breaks[0]) | (u > breaks[-1])] = 0.0 if r else x[(u < breaks[0]) | (u > breaks[-1])]
    w = np.full(n, s[1] - s[0])
    w[[0, -1]] *= 0.5
    return np.einsum("i,i,ic->c", w, k, x)


@pytest.mark.parametrize("points, stops, v, a", CASES[:3])
def test_the_kernel_is_the_average_a_dense_quadrature_gives(points, stops, v, a):
    breaks, coeffs = _flight(points, stops, v, a)
    window = Window(0.3, 0.1)
    rng = np.random.default_rng(0)
    times = np.concatenate([rng.uniform(breaks[0] - 0.2, breaks[-1] + 0.2, 6), breaks[1:4]])
    start, goal = coeffs[0, 0], evaluate(breaks, coeffs, breaks[-1:], 0)[0]
    got = averaged(breaks, coeffs, start, goal, window.corners, 1.0 / window.tau1, times)
    for q, t in enumerate(times):
        for r in range(3):
            want = _dense_average(breaks, coeffs, window, t, r)
            # the trapezoid rule's error at a step of the acceleration is about its spacing
            tol = (1e-7, 1e-6, 1e-4)[r] * max(1.0, np.abs(want).max())
            assert np.allclose(got[q, r], want, atol=tol), (t, r)


@pytest.mark.parametrize("points, stops, v, a", CASES)
def test_the_smooth_flight_is_c3_within_its_bounds_and_close_to_the_flight(points, stops, v, a):
    breaks, coeffs = _flight(points, stops, v, a)
    for window in (Window.for_limits(a, 20.0), Window(a / 20.0, 0.5 * a / 20.0), Window(0.2, 0.2)):
        b, c = smooth(breaks, coeffs, window)
        tr = DroneTrajectory("x", b, c, math.nan, "smooth", 0.0)
        assert c.shape[1] == 8 and np.diff(b).min() >= MIN_PIECE - 1e-12
        assert b[0] == pytest.approx(breaks[0] - window.half) and b[-1] == pytest.approx(breaks[-1] + window.half)
        # C3 everywhere, take-off and landing included (at rest outside)
        assert continuity_excursion(tr, a, 20.0, rel=1e-7) is None
        # the limits the average keeps, exactly on the polynomials
        assert largest_norm(tr, 1)[0] <= v * (1 + 1e-7)
        assert largest_norm(tr, 2)[0] <= a * (1 + 1e-6)
        assert largest_norm(tr, 3)[0] <= window.jerk_bound(a) * (1 + 1e-6)
        # within a sigma^2 / 2 of the flight at the same time (dense sampling)
        t = np.linspace(b[0], b[-1], 20001)
        x = evaluate(breaks, coeffs, np.clip(t, breaks[0], breaks[-1]), 0)
        assert np.linalg.norm(tr.evaluate(t, 0) - x, axis=1).max() <= window.deviation(a) * (1 + 1e-6) + 1e-9
        # the polynomial is the average: dense quadrature at random times
        for q in np.random.default_rng(1).uniform(b[0], b[-1], 4):
            want = _dense_average(breaks, coeffs, window, q, 0)
            assert np.allclose(tr.evaluate(np.array([q]), 0)[0], want, atol=1e-5)


def test_a_straight_flight_becomes_the_jerk_limited_s_curve():
    # a rest-to-rest line reaching full speed: one box of tau1 = a / j turns the trapezoid into
    # the time-optimal jerk-limited profile (Biagiotti and Melchiorri), T + a / j; the second box
    # adds tau2. Its jerk is exactly j on the ramps.
    v, a, j, length = 10.0, 4.0, 20.0, 200.0
    breaks, coeffs = _flight([[0, 0, 0], [length, 0, 0]], [], v, a)
    trapezoid = length / v + v / a
    assert breaks[-1] - breaks[0] == pytest.approx(trapezoid, rel=1e-12)
    window = Window(a / j, 0.05)
    b, c = smooth(breaks, coeffs, window)
    assert b[-1] - b[0] == pytest.approx(trapezoid + a / j + 0.05, rel=1e-12)
    tr = DroneTrajectory("x", b, c, math.nan, "smooth", 0.0)
    assert largest_norm(tr, 3)[0] == pytest.approx(j, rel=1e-6)
    assert largest_norm(tr, 2)[0] == pytest.approx(a, rel=1e-9)


def test_the_checks_catch_the_bang_bang_flight():
    # the time-optimal flight itself steps its acceleration: the continuity check must fail it
    breaks, coeffs = _flight(*CASES[0])
    tr = DroneTrajectory("x", breaks, coeffs, math.nan, "topp", 0.0)
    row = continuity_excursion(tr, 3.0, 20.0)
    assert row is not None and row[0] == "continuity" and row[-2] > 0.5
    # and a window too narrow for the jerk limit is caught by the jerk check
    b, c = smooth(breaks, coeffs, Window(0.02, 0.02))
    rows, ratio = jerk_excursion(DroneTrajectory("x", b, c, math.nan, "smooth", 0.0), 20.0)
    assert rows and ratio > 2


def test_the_allowance_bounds_the_widest_window_and_is_reached():
    # two multirotors and a fixed-speed drone (not smoothed, however large its limits): the
    # allowance is the larger multirotor's a sigma^2 / 2 at its widest window, which a flight
    # accelerating longer than the window reaches in the middle of its ramp (x = a t^2 / 2
    # averages to x + a sigma^2 / 2), and no window of the search exceeds (dense sampling)
    drones = [
        SimpleNamespace(a_max=3.0, j_max=40.0, fixed_speed=False),
        SimpleNamespace(a_max=5.0, j_max=30.0, fixed_speed=False),
        SimpleNamespace(a_max=50.0, j_max=1.0, fixed_speed=True),
    ]
    share = 0.5
    e = allowance(drones, 0.1, 0.1, share)
    assert allowance(drones[2:], 0.1, 0.1, share) == 0.0
    seen = 0.0
    for d in drones[:2]:
        a, j = d.a_max * 0.9, d.j_max * 0.9
        breaks, coeffs = _flight(*CASES[3][:2], 15.0, a)
        for tau1 in np.linspace(a / j, 2 * a / j, 4):
            w = search_window(tau1, share)
            b, c = smooth(breaks, coeffs, w)
            tr = DroneTrajectory("x", b, c, math.nan, "smooth", 0.0)
            t = np.linspace(b[0], b[-1], 40001)
            x = evaluate(breaks, coeffs, np.clip(t, breaks[0], breaks[-1]), 0)
            gap = np.linalg.norm(tr.evaluate(t, 0) - x, axis=1).max()
            assert gap <= e * (1 + 1e-6) + 1e-12
            seen = max(seen, gap)
    assert seen == pytest.approx(e, rel=1e-3)
