"""The exact time-optimal profile against toppra, the textbook trapezoid and a quadrature."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.motion import dubins
from solver.motion.topp import Track, envelope, profile
from tests.oracles import toppra_time


def _track(segs, v, a) -> Track:
    return Track(
        np.array([s.length for s in segs]),
        np.array([0.0 if s.center is None else 1.0 / s.radius for s in segs]),
        v,
        a,
    )


@pytest.mark.parametrize(
    "points, radius, v, a",
    [
        ([[0, 0, 0], [100, 0, 0]], 1.0, 10.0, 2.0),  # a straight line
        ([[0, 0, 0], [60, 0, 0], [60, 60, 0]], 5.0, 10.0, 2.0),  # one tight corner
        ([[0, 0, 0], [60, 0, 0], [120, 20, 0]], 80.0, 10.0, 2.0),  # a gentle one, at v_max
        ([[0, 0, 0], [15, 0, 0], [30, 8, 0]], 30.0, 10.0, 2.0),  # gentle, short legs: it speeds up on the arc
        ([[0, 0, 0], [30, 0, 0], [50, 20, 0], [80, 20, 0], [100, 0, 0]], 8.0, 10.0, 3.0),  # a zig-zag
        ([[0, 0, 0], [30, 0, 0], [50, 20, 0], [80, 20, 0], [100, 0, 0]], 18.0, 15.0, 5.0),
    ],
)
def test_the_profile_is_time_optimal_as_toppra_brackets_it(points, radius, v, a):
    # toppra with the circle of accelerations as a polygon from inside (slower than the truth)
    # and from outside (faster): the exact time lies between, up to toppra's grid
    segs = dubins.fillet(np.asarray(points, dtype=float), radius)
    ours = profile(_track(segs, v, a)).duration
    inner = toppra_time(segs, v, a, inner=True)
    outer = toppra_time(segs, v, a, inner=False)
    grid = 2e-4 * ours
    assert outer - grid <= ours <= inner + grid


@pytest.mark.parametrize("length, v, a", [(100.0, 10.0, 2.0), (10.0, 10.0, 2.0), (300.0, 15.0, 5.0)])
def test_a_line_is_the_textbook_trapezoid(length, v, a):
    prof = profile(Track(np.array([length]), np.array([0.0]), v, a))
    expected = length / v + v / a if length >= v * v / a else 2 * math.sqrt(length / a)
    assert prof.duration == pytest.approx(expected, rel=1e-12)


def test_a_stop_splits_the_flight_into_two_trapezoids_and_a_hover_adds_its_time():
    v, a = 10.0, 2.0
    tr = Track(np.array([100.0, 60.0]), np.array([0.0, 0.0]), v, a)
    prof = profile(tr, caps=[(70.0, 0.0)], hovers=[(70.0, 4.0)])

    def trap(L):
        return L / v + v / a if L >= v * v / a else 2 * math.sqrt(L / a)

    assert prof.duration == pytest.approx(trap(70.0) + 4.0 + trap(90.0), rel=1e-12)
    assert prof.time(np.array([70.0]))[0] == pytest.approx(trap(70.0), rel=1e-12)
    assert prof.time(np.array([70.0]), leave=True)[0] == pytest.approx(trap(70.0) + 4.0, rel=1e-12)
    assert prof.x(np.array([70.0]))[0] == pytest.approx(0.0, abs=1e-12)


def test_times_equal_a_quadrature_of_the_speed_and_the_limits_hold():
    segs = dubins.fillet(np.array([[0, 0, 0], [30, 0, 0], [50, 20, 0], [80, 20, 0], [100, 0, 0.0]]), 12.0)
    v, a = 12.0, 4.0
    tr = _track(segs, v, a)
    prof = profile(tr)
    s = np.linspace(0.0, tr.total, 200001)
    x = prof.x(s)
    speed = np.sqrt(x)
    # time by the trapezoid rule on 1 / sdot, away from the rests at the ends (integrable there)
    inner = (s > 1.0) & (s < tr.total - 1.0)
    t_quad = np.concatenate([[0.0], np.cumsum(np.diff(s[inner]) * 0.5 * (1 / speed[inner][1:] + 1 / speed[inner][:-1]))])
    t_prof = prof.time(s[inner][[0, -1]])
    assert t_prof[1] - t_prof[0] == pytest.approx(t_quad[-1], rel=1e-6)
    # limits: speed, and the tangential (x' / 2) and normal (kappa x) accelerations together
    k = np.clip(np.searchsorted(tr.starts, s, side="right") - 1, 0, len(segs) - 1)
    kappa = tr.curvature[k]
    assert speed.max() <= v * (1 + 1e-12)
    tangential = np.gradient(x, s) / 2
    total = np.hypot(tangential, kappa * x)
    smooth = np.ones(len(s), dtype=bool)
    for b in tr.starts:  # the acceleration jumps at joints and switches: skip a few samples there
        smooth &= np.abs(s - b) > 1e-3
    assert total[smooth & inner].max() <= a * (1 + 1e-3)


@pytest.mark.parametrize("seed", range(4))
def test_what_one_more_cap_changes_is_what_the_whole_profile_with_it_says(seed):
    # oracle: the profile built again with the cap, its duration, and where it lies below the
    # profile without it, on a dense grid
    rng = np.random.default_rng(seed)
    points = np.cumsum(np.c_[rng.uniform(20, 80, 6), rng.uniform(-40, 40, 6), np.zeros(6)], axis=0)
    tr = _track(dubins.fillet(points, 15.0), 12.0, 4.0)
    rests = [float(tr.starts[2])] if seed % 2 else []
    env = envelope(tr, rests)
    base = profile(tr, [(s, 0.0) for s in rests])
    assert np.array_equal(env.profile.s, base.s) and np.array_equal(env.profile.t, base.t)
    grid = np.linspace(0.0, tr.total, 20001)
    for s_cap in rng.uniform(5.0, tr.total - 5.0, 6):
        top = float(base.x(np.array([s_cap]))[0])
        for x_cap in (0.0, 0.3 * top, 0.9 * top, 1.1 * top):
            loss, z_s, z_e = env.cap_change(float(s_cap), x_cap)
            capped = profile(tr, [(s, 0.0) for s in rests] + [(float(s_cap), x_cap)])
            assert loss == pytest.approx(capped.duration - base.duration, abs=1e-6)
            below = grid[capped.x(grid) < base.x(grid) - 1e-6 * np.maximum(1.0, base.x(grid))]
            if x_cap >= top:
                assert loss == 0.0 and not len(below)
                continue
            assert z_s <= s_cap <= z_e
            assert z_s <= below.min() + 1e-9 and below.max() <= z_e + 1e-9
            step = grid[1]
            assert below.min() - z_s <= 2 * step + 0.05 and z_e - below.max() <= 2 * step + 0.05
