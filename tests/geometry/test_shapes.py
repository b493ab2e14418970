"""Segment distances and conflict intervals against dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.geometry import (
    Box,
    Cylinder,
    Sphere,
    point_segment_distance,
    segment_clearance,
    segment_interval_within,
    segment_segment_closest,
)
from tests.oracles import independent_sd as _independent_sd

T = np.linspace(0.0, 1.0, 2001)

coord = st.floats(-20, 20, allow_nan=False, allow_infinity=False)
point = st.tuples(coord, coord, coord).map(np.array)


def _sample(p0, p1, t=T):
    return p0 + t[:, None] * (p1 - p0)


T_PAIR = np.linspace(0.0, 1.0, 401)


def _brute_segment_distance(p0, p1, q0, q1):
    a = _sample(p0, p1, T_PAIR)
    b = _sample(q0, q1, T_PAIR)
    return np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2).min()


@settings(max_examples=150, deadline=None)
@given(point, point, point, point)
def test_segment_segment_distance_matches_sampling(p0, p1, q0, q1):
    d, s, t = segment_segment_closest(p0[None], p1[None], q0[None], q1[None])
    brute = _brute_segment_distance(p0, p1, q0, q1)
    # exact is never above the sampled minimum, and sampling at 1/400 is within a step of it
    step = (np.linalg.norm(p1 - p0) + np.linalg.norm(q1 - q0)) / 400
    assert d[0] <= brute + 1e-9
    assert brute - d[0] <= step + 1e-9
    # the reported parameters attain the distance
    cp = p0 + s[0] * (p1 - p0)
    cq = q0 + t[0] * (q1 - q0)
    assert np.linalg.norm(cp - cq) == pytest.approx(d[0], abs=1e-9)


def test_parallel_and_degenerate_segments():
    z = np.zeros(3)
    ex = np.array([1.0, 0, 0])
    cases = [
        # parallel, overlapping in x, offset 2 in y
        (z, 10 * ex, np.array([3.0, 2, 0]), np.array([6.0, 2, 0]), 2.0),
        # parallel, disjoint along x
        (z, ex, np.array([4.0, 0, 0]), np.array([6.0, 0, 0]), 3.0),
        # antiparallel collinear overlap
        (z, 5 * ex, np.array([4.0, 0, 0]), np.array([2.0, 0, 0]), 0.0),
        # both points
        (z, z, np.array([3.0, 4, 0]), np.array([3.0, 4, 0]), 5.0),
        # point against segment
        (np.array([2.0, 3, 0]), np.array([2.0, 3, 0]), z, 4 * ex, 3.0),
        (z, 4 * ex, np.array([7.0, 4, 0]), np.array([7.0, 4, 0]), 5.0),
        # nearly parallel, sharing an endpoint (found by hypothesis)
        (
            np.array([16.5, 0, 1e-5]),
            np.array([0.0, 1, 0]),
            np.array([16.5, 0, 0]),
            np.array([0.0, 1, 0]),
            0.0,
        ),
    ]
    for p0, p1, q0, q1, expected in cases:
        d, _, _ = segment_segment_closest(p0[None], p1[None], q0[None], q1[None])
        assert d[0] == pytest.approx(expected, abs=1e-12)


@settings(max_examples=150, deadline=None)
@given(point, point, point, point, st.floats(0.5, 15))
def test_interval_within_matches_sampling(p0, p1, q0, q1, d):
    lo, hi, nonempty = segment_interval_within(p0[None], p1[None], q0[None], q1[None], d)
    dist = point_segment_distance(_sample(p0, p1), q0, q1)
    inside = dist <= d
    if inside.any():
        assert nonempty[0]
        # every sampled point within d lies in the interval ...
        assert lo[0] <= T[inside].min() + 1e-9 and hi[0] >= T[inside].max() - 1e-9
        # ... and the interval is not larger than the set by more than a sampling step
        # (far from tangency; near it the set is thin and sampling may miss it)
    if nonempty[0] and hi[0] - lo[0] > 0.01:
        mid = np.linspace(lo[0], hi[0], 101)[1:-1]
        assert np.all(point_segment_distance(_sample(p0, p1, mid), q0, q1) <= d + 1e-7)
    if not nonempty[0]:
        assert not inside.any()


OBSTACLES = [
    Cylinder((0.0, 0.0), 5.0, 0.0, 10.0),
    Cylinder((1.0, -2.0), 4.0),
    Cylinder((0.0, 0.0), 3.0, -math.inf, 4.0),
    Box((-3.0, -2.0, -1.0), (4.0, 5.0, 6.0)),
    Box((-3.0, -2.0, -math.inf), (4.0, 5.0, math.inf)),
    Sphere((1.0, 2.0, 3.0), 4.0),
]


@pytest.mark.parametrize("obs", OBSTACLES, ids=lambda o: f"{o.kind}")
def test_point_signed_distance_matches_independent_formula(obs):
    pts = np.random.default_rng(3).uniform(-12, 12, size=(4000, 3))
    assert np.allclose(obs.signed_distance(pts), _independent_sd(obs, pts), atol=1e-9)


@pytest.mark.parametrize("obs", OBSTACLES, ids=lambda o: f"{o.kind}")
def test_segment_obstacle_distance_matches_sampling(obs):
    rng = np.random.default_rng(11)
    p0 = rng.uniform(-15, 15, size=(300, 3))
    p1 = rng.uniform(-15, 15, size=(300, 3))
    p1[:20] = p0[:20]  # zero-length segments
    p1[20:40, :2] = p0[20:40, :2]  # vertical segments
    exact = obs.segment_distance(p0, p1)
    for k in range(len(p0)):
        sampled = _independent_sd(obs, _sample(p0[k], p1[k])).min()
        step = np.linalg.norm(p1[k] - p0[k]) / 2000
        assert exact[k] <= sampled + 1e-9
        assert sampled - exact[k] <= step + 1e-9


@pytest.mark.parametrize("obs", OBSTACLES, ids=lambda o: f"{o.kind}")
def test_a_floor_leaves_every_answer_to_a_clearance_check_as_dense_sampling_gives_it(obs):
    # a check of clearance >= floor: exact at or above the floor, below it wherever the truth is
    rng = np.random.default_rng(12)
    p0 = rng.uniform(-15, 15, size=(300, 3))
    p1 = rng.uniform(-15, 15, size=(300, 3))
    p1[:20, 2] = p0[:20, 2]  # level segments, which cross a cylinder within its height
    floor = 1.5
    fast, _ = segment_clearance((obs,), p0, p1, floor=floor)
    exact, _ = segment_clearance((obs,), p0, p1)
    for k in range(len(p0)):
        sampled = _independent_sd(obs, _sample(p0[k], p1[k])).min()
        step = np.linalg.norm(p1[k] - p0[k]) / 2000
        if sampled >= floor + step:
            assert fast[k] == exact[k] >= floor
        elif sampled < floor - 1e-9:
            assert fast[k] < floor
    closed = obs.kind == "sphere" or getattr(obs, "infinite", False)  # no search to skip
    assert (fast != exact).any() or closed  # the search for the depth was skipped


def test_segment_clearance_reports_nearest_obstacle():
    p0 = np.array([[-20.0, 0.0, 20.0]])
    p1 = np.array([[20.0, 0.0, 20.0]])
    obstacles = (Sphere((0.0, 3.0, 20.0), 1.0), Box((-1.0, -9.0, 0.0), (1.0, -8.0, 30.0)))
    dist, nearest = segment_clearance(obstacles, p0, p1)
    assert dist[0] == pytest.approx(2.0) and nearest[0] == 0
    far, none = segment_clearance(obstacles, p0 + 100, p1 + 100, reach=5.0)
    assert math.isinf(far[0]) and none[0] == -1
