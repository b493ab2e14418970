"""Flight paths: rounded corners against their geometry and dense sampling of the clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.geometry import Box, Cylinder
from solver.motion.flightpath import round_corners
from tests.oracles import min_clearance


def _dense(path, step=0.05):
    s = np.append(np.arange(0.0, path.length, step), path.length)
    return s, path.position(s)


def test_a_free_corner_takes_the_widest_arc_its_legs_allow():
    # legs of 100 m (first, to the corner) and 60 m (last): each end leg gives 95 % of itself,
    # so the tangent length is 0.95 * 60 = 57 m and the radius 57 / tan(45 deg) for a right angle
    path = round_corners(np.array([[0.0, 0, 0], [100, 0, 0], [100, 60, 0]]), (), 1.0, 0.0)
    kinds = [seg.center is not None for seg in path.segments]
    assert kinds == [False, True, False]
    arc = path.segments[1]
    assert arc.radius == pytest.approx(0.95 * 60.0, rel=1e-12)
    assert path.length == pytest.approx(100 - 57 + 0.5 * math.pi * 57 + 60 - 57, rel=1e-12)
    np.testing.assert_allclose(path.position(np.array([0.0, path.length])), [[0, 0, 0], [100, 60, 0]], atol=1e-12)
    # continuous position and heading at the joints
    for b in path.starts[1:-1]:
        eps = 1e-7
        p = path.position(np.array([b - eps, b + eps]))
        assert np.linalg.norm(p[1] - p[0]) <= 3e-7
        d = path.position(np.array([b - 2 * eps, b - eps, b + eps, b + 2 * eps]))
        u0, u1 = d[1] - d[0], d[3] - d[2]
        assert u0 @ u1 / (np.linalg.norm(u0) * np.linalg.norm(u1)) == pytest.approx(1.0, abs=1e-6)


def test_the_arc_keeps_the_clearance_from_an_obstacle_inside_the_corner():
    # a pillar inside the turn; the polyline keeps 5 m, the arc must keep 5 m plus its margin
    pillar = Cylinder((80.0, 20.0), 8.0, -100.0, 100.0)
    pts = np.array([[0.0, 0, 0], [100, 0, 0], [100, 100, 0]])
    assert min_clearance((pillar,), pts) > 5.0
    path = round_corners(pts, (pillar,), 5.0, 0.02)
    arc = [seg for seg in path.segments if seg.center is not None]
    assert arc, "the corner is rounded"
    _, dense = _dense(path)
    assert min_clearance((pillar,), dense) >= 5.0 + 0.02 - 1e-6
    # and it is smaller than it would be without the pillar
    free = round_corners(pts, (), 5.0, 0.02)
    assert arc[0].radius < [seg for seg in free.segments if seg.center is not None][0].radius


def test_a_turn_back_is_a_stop():
    # a hairpin that turns back on itself: no arc rounds it, the drone stops there
    pts = np.array([[0.0, 0, 0], [100, 0, 0], [0, 0.01, 0]])
    path = round_corners(pts, (), 1.0, 0.02)
    assert all(seg.center is None for seg in path.segments)
    assert path.stops == pytest.approx((100.0,))


def test_a_tight_inner_corner_gets_a_small_arc_that_keeps_the_clearance():
    # both legs run along faces of a block inside the turn at exactly the clearance; the
    # rounded clearance zone round the block's edge leaves a little room at the corner
    c = 5.0
    block = Box((-50.0, c, -50.0), (-c, 50.0, 50.0))
    pts = np.array([[-100.0, 0, 0], [0, 0, 0], [0, 100, 0]])
    path = round_corners(pts, (block,), c, 0.02)
    (arc,) = [seg for seg in path.segments if seg.center is not None]
    assert arc.radius < 10.0
    _, dense = _dense(path, 0.01)
    assert min_clearance((block,), dense) >= c - 1e-9


def test_chords_lie_within_their_sagitta_of_the_path():
    path = round_corners(np.array([[0.0, 0, 0], [50, 0, 10], [50, 80, 10], [0, 120, 30]]), (), 1.0, 0.0)
    pts, sigma, worst = path.chords(0.01)
    assert 0 < worst <= 0.01
    np.testing.assert_allclose(path.position(sigma), pts, atol=1e-9)
    # the point of the path at each fraction of a chord is within the sagitta of the chord point
    # at the same fraction
    for k in range(len(pts) - 1):
        f = np.linspace(0.0, 1.0, 21)
        on_path = path.position(sigma[k] + f * (sigma[k + 1] - sigma[k]))
        on_chord = pts[k] + f[:, None] * (pts[k + 1] - pts[k])
        assert np.linalg.norm(on_path - on_chord, axis=1).max() <= worst + 1e-9


@pytest.mark.parametrize(
    "points, v, a",
    [([[0, 0, 5], [10, 0, 5], [10, 10, 5]], 5.0, 2.0), ([[0, 0, 5], [50, 0, 5], [50, 1, 5]], 10.0, 3.0)],
)
def test_flown_arcs_keep_the_limits_exactly_even_from_rest(points, v, a):
    # tight arcs entered slowly (short legs, a stop and a hover mid-way): the polynomial pieces
    # stay within the verifier's tolerance of the limits (an earlier cut overshot by 6e-5)
    from solver.motion.flight import fly
    from solver.motion.topp import profile
    from solver.stages.trajectory import DroneTrajectory, limit_excursions

    path = round_corners(np.array(points, dtype=float), (), 0.5, 0.02)
    for stop in ([], [(0.5 * path.length, 0.0)]):
        prof = profile(path.track(v, a), stop, [(s, 2.0) for s, _ in stop])
        breaks, coeffs = fly(path, prof, 0.0)
        rows, v_ratio, a_ratio = limit_excursions(DroneTrajectory("x", breaks, coeffs, math.nan, "topp", 0.0), v, a)
        assert not rows and v_ratio <= 1 + 5e-7 and a_ratio <= 1 + 5e-7  # the verifier: 1e-6 absolute


@pytest.mark.parametrize("theta", [3e-9, 1.2e-8, 4e-8, 1e-6, 0.3, math.pi / 2, math.pi - 0.01])
def test_a_corner_of_any_turn_is_rounded_by_an_arc_of_that_turn(theta):
    # oracle: the angle the polyline was built with; acos of the dot product could not tell a
    # turn under about 1e-8 rad from none (3e-9 came out as 0, 1.2e-8 as 1.49e-8)
    a, c = np.array([0.0, 0.0, 0.0]), np.array([700.0, 0.0, 0.0])
    goal = c + 500.0 * np.array([math.cos(theta), math.sin(theta), 0.0])
    path = round_corners(np.array([a, c, goal]), (), 1.0, 0.0)
    arcs = [seg for seg in path.segments if seg.center is not None]
    assert len(arcs) == 1
    assert arcs[0].length / arcs[0].radius == pytest.approx(theta, rel=1e-9)
    np.testing.assert_allclose(path.position(np.array([path.length])), [goal], atol=1e-9)
