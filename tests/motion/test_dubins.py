"""Line-and-arc curves of fixed-speed drones against closed-form lengths, exact end points, and
dense sampling of the flown polynomial pieces (speed, curvature, finite differences)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from solver.motion import dubins
from solver.stages.trajectory import DroneTrajectory
from solver.stages.trajectory.polynomials import endpoint_maps

HERMITE = endpoint_maps(4)[0]
SPEED = 10.0
RADIUS = 30.0
RHO = RADIUS * dubins.RADIUS_FACTOR  # the radius the arcs are flown at


def fly_segments(segments, speed=SPEED, t0=3.0) -> DroneTrajectory:
    breaks, coeffs = dubins.to_pieces(segments, speed, t0, HERMITE)
    return DroneTrajectory("x", breaks, coeffs, 0.0, "dubins", 0.0)


def _times(tr: DroneTrajectory, n: int = 20_001) -> np.ndarray:
    """Dense sample times, plus both sides of every break (where pieces meet)."""
    eps = 1e-7
    near = np.concatenate([tr.breaks[1:-1] - eps, tr.breaks[1:-1] + eps])
    return np.sort(np.concatenate([np.linspace(tr.breaks[0], tr.breaks[-1], n), near]))


def _flown_length(tr: DroneTrajectory, n: int = 200_001) -> float:
    """Length of the flown curve as the sum of chords of dense position samples."""
    p = tr.evaluate(np.linspace(tr.breaks[0], tr.breaks[-1], n), 0)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def check_motion(tr: DroneTrajectory, speed: float, radius: float) -> None:
    """Constant speed, curvature within 1 / radius, velocity the finite difference of the
    evaluated positions (also across breaks, so a jump in position would show), acceleration
    that of the velocities within pieces."""
    t = _times(tr)
    v = tr.evaluate(t, 1)
    a = tr.evaluate(t, 2)
    sp = np.linalg.norm(v, axis=1)
    np.testing.assert_array_less(np.abs(sp / speed - 1.0), 1e-6)
    curvature = np.linalg.norm(np.cross(v, a), axis=1) / sp**3
    assert curvature.max() <= (1.0 / radius) * (1 + 1e-4)
    # central differences, away from the ends (evaluate clamps t to the curve's span)
    h = 1e-4
    inner = t[(t > tr.breaks[0] + 2 * h) & (t < tr.breaks[-1] - 2 * h)]
    fd_v = (tr.evaluate(inner + h, 0) - tr.evaluate(inner - h, 0)) / (2 * h)
    # across a jump of the acceleration the difference is off by up to h |jump| / 2
    np.testing.assert_allclose(fd_v, tr.evaluate(inner, 1), atol=h * speed**2 / radius)
    # pieces meet in position and velocity: the left piece at tau = 1 against the right at 0
    dur = np.diff(tr.breaks)
    left_p = tr.coeffs[:-1].sum(axis=1)
    left_v = (np.arange(8)[None, :, None] * tr.coeffs[:-1]).sum(axis=1) / dur[:-1, None]
    np.testing.assert_allclose(left_p, tr.coeffs[1:, 0], atol=1e-9)
    np.testing.assert_allclose(left_v, tr.coeffs[1:, 1] / dur[1:, None], atol=1e-9 * speed)
    # the acceleration jumps where a line meets an arc (curvature 0 to 1 / R): no difference
    # across a break
    gap = np.abs(inner[:, None] - tr.breaks[None, :]).min(axis=1)
    smooth = inner[gap > 2 * h]
    fd_a = (tr.evaluate(smooth + h, 1) - tr.evaluate(smooth - h, 1)) / (2 * h)
    np.testing.assert_allclose(fd_a, tr.evaluate(smooth, 2), atol=1e-5 * speed**2 / radius)


# ---------------------------------------------------------------------------------------------
# Fillets
# ---------------------------------------------------------------------------------------------

RIGHT_ANGLE = np.array([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0], [200.0, 150.0, 0.0]])


def test_right_angle_fillet_has_the_closed_form_length():
    segs = dubins.fillet(RIGHT_ANGLE, RADIUS)
    # two legs, less the two tangent lengths R tan(45 deg) = R, plus a quarter circle
    expected = 200.0 + 150.0 - 2 * RHO + math.pi * RHO / 2
    assert dubins.curve_length(segs) == pytest.approx(expected, rel=1e-12)
    tr = fly_segments(segs)
    assert tr.breaks[-1] - tr.breaks[0] == pytest.approx(expected / SPEED, rel=1e-12)
    assert _flown_length(tr) == pytest.approx(expected, rel=1e-6)
    # line, quarter arc centred R inside the corner, line
    assert [s.center is None for s in segs] == [True, False, True]
    np.testing.assert_allclose(segs[1].center, [200.0 - RHO, RHO, 0.0], atol=1e-9)
    assert segs[1].radius == pytest.approx(RHO)


def test_general_corners_in_3d_have_the_closed_form_length():
    pts = np.array(
        [[0.0, 0.0, 0.0], [300.0, 0.0, 20.0], [350.0, 250.0, 60.0], [100.0, 400.0, 60.0], [0.0, 700.0, 10.0]]
    )
    legs = np.diff(pts, axis=0)
    lengths = np.linalg.norm(legs, axis=1)
    units = legs / lengths[:, None]
    theta = np.arccos(np.einsum("ij,ij->i", units[:-1], units[1:]))
    # each corner of turn theta trades 2 R tan(theta / 2) of line for R theta of arc
    expected = lengths.sum() - np.sum(2 * RHO * np.tan(theta / 2) - RHO * theta)
    segs = dubins.fillet(pts, RADIUS)
    assert dubins.curve_length(segs) == pytest.approx(expected, rel=1e-12)
    tr = fly_segments(segs)
    assert _flown_length(tr) == pytest.approx(expected, rel=1e-6)
    check_motion(tr, SPEED, RADIUS)
    ends = tr.evaluate(tr.breaks[[0, -1]], 0)
    np.testing.assert_allclose(ends, pts[[0, -1]], atol=1e-9)
    # every point of the flown curve is within the corner bulge of the polyline: no farther from
    # it than an arc from its corner, R (1 / cos(theta / 2) - 1)
    p = tr.evaluate(np.linspace(tr.breaks[0], tr.breaks[-1], 5001), 0)
    t = np.clip(np.einsum("nkc,kc->nk", p[:, None, :] - pts[None, :-1], units) / lengths, 0, 1)
    near = pts[None, :-1] + t[..., None] * legs[None]
    dist = np.linalg.norm(p[:, None, :] - near, axis=2).min(axis=1)
    assert dist.max() <= RHO * (1 / np.cos(theta / 2) - 1).max() + 1e-6


def test_collinear_key_points_are_not_corners():
    pts = np.array(
        [[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [120.0, 0.0, 0.0], [120.0, 0.0, 0.0], [120.0, 90.0, 0.0]]
    )
    segs = dubins.fillet(pts, RADIUS)
    assert [s.center is None for s in segs] == [True, False, True]
    assert dubins.curve_length(segs) == pytest.approx(120.0 + 90.0 - 2 * RHO + math.pi * RHO / 2, rel=1e-12)


def test_right_angle_start_and_end_are_exact_and_motion_is_smooth():
    tr = fly_segments(dubins.fillet(RIGHT_ANGLE, RADIUS))
    np.testing.assert_array_equal(tr.evaluate(tr.breaks[:1], 0)[0], RIGHT_ANGLE[0])
    np.testing.assert_allclose(tr.evaluate(tr.breaks[-1:], 0)[0], RIGHT_ANGLE[-1], atol=1e-9)
    # leaves along the first leg, arrives along the last, at speed
    np.testing.assert_allclose(tr.evaluate(tr.breaks[:1], 1)[0], [SPEED, 0, 0], atol=1e-9)
    np.testing.assert_allclose(tr.evaluate(tr.breaks[-1:], 1)[0], [0, SPEED, 0], atol=1e-9)
    check_motion(tr, SPEED, RADIUS)


def test_a_short_leg_between_two_turns_is_refused():
    # two right-angle turns 40 m apart need 2 R = 60 m of leg
    pts = np.array([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0], [200.0, 40.0, 0.0], [400.0, 40.0, 0.0]])
    with pytest.raises(
        dubins.CurveError, match=r"leg 1 \(40\.0 m\) is shorter than the 60\.0 m its two turns need"
    ):
        dubins.fillet(pts, RADIUS)
    # a first leg shorter than its one turn's tangent length
    with pytest.raises(dubins.CurveError, match=r"leg 0 \(20\.0 m\)"):
        dubins.fillet(np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [20.0, 100.0, 0.0]]), RADIUS)
    # just long enough is fine
    pts[2, 1] = 2 * RHO + 1e-6
    pts[3, 1] = pts[2, 1]
    assert dubins.curve_length(dubins.fillet(pts, RADIUS)) > 0


def test_a_reversal_is_refused():
    pts = np.array([[0.0, 0.0, 0.0], [200.0, 0.0, 0.0], [100.0, 0.0, 0.0]])
    with pytest.raises(dubins.CurveError, match="turns back on itself"):
        dubins.fillet(pts, RADIUS)


# ---------------------------------------------------------------------------------------------
# Holds
# ---------------------------------------------------------------------------------------------


def test_hold_options_pick_loiter_or_bump():
    circle = 2 * math.pi * RADIUS * dubins.RADIUS_FACTOR
    assert dubins.hold_options(0.0, RADIUS) == [("none", 0)]
    assert [k for k, _ in dubins.hold_options(circle * 0.5, RADIUS)] == ["bump", "bump"]
    assert [k for k, _ in dubins.hold_options(circle * 1.01, RADIUS)] == ["loiter", "loiter"]
    assert {s for _, s in dubins.hold_options(circle * 3, RADIUS)} == {0, 1}


@pytest.mark.parametrize(
    "extra", [5.0, 60.0, 150.0, 2 * math.pi * RADIUS * 1.5, 1000.0, 2 * math.pi * RADIUS * 4.01]
)
def test_hold_adds_exactly_the_extra_length(extra):
    base = dubins.fillet(RIGHT_ANGLE, RADIUS)
    base_length = 200.0 + 150.0 - 2 * RHO + math.pi * RHO / 2
    options = dubins.hold_options(extra, RADIUS)
    assert len(options) == 2
    for option in options:
        segs = dubins.with_hold(base, extra, RADIUS, option)
        assert dubins.curve_length(segs) == pytest.approx(base_length + extra, rel=1e-12)
        tr = fly_segments(segs)
        assert tr.breaks[-1] - tr.breaks[0] == pytest.approx((base_length + extra) / SPEED, rel=1e-12)
        assert _flown_length(tr) == pytest.approx(base_length + extra, rel=1e-6)
        ends = tr.evaluate(tr.breaks[[0, -1]], 0)
        np.testing.assert_allclose(ends, RIGHT_ANGLE[[0, -1]], atol=1e-9)
        check_motion(tr, SPEED, RADIUS)


@pytest.mark.parametrize("side", [0, 1])
def test_loiter_returns_to_the_start_with_its_heading(side):
    extra = 2.5 * 2 * math.pi * RADIUS  # two circles of radius extra / (4 pi) = 1.25 R
    segs = dubins.with_hold(dubins.fillet(RIGHT_ANGLE, RADIUS), extra, RADIUS, ("loiter", side))
    tr = fly_segments(segs)
    t_back = tr.breaks[0] + extra / SPEED
    np.testing.assert_allclose(tr.evaluate(np.array([t_back]), 0)[0], RIGHT_ANGLE[0], atol=1e-7)
    np.testing.assert_allclose(tr.evaluate(np.array([t_back]), 1)[0], [SPEED, 0, 0], atol=1e-7)
    # circles of radius extra / (2 pi n), n = 2 full turns, to the left (+y) or the right (-y)
    p = tr.evaluate(np.linspace(tr.breaks[0], t_back, 4001), 0)
    rho = extra / (2 * math.pi * 2)
    center = np.array([0.0, rho if side == 0 else -rho, 0.0])
    np.testing.assert_allclose(np.linalg.norm(p - center, axis=1), rho, rtol=1e-9)
    assert rho >= RADIUS


def _chain_gaps(segments) -> list[float]:
    """Distance from where each segment ends to where the next begins, and the heading change
    there (both 0 for a curve flown without jumps or kinks)."""
    out = []
    for a, b in zip(segments, segments[1:]):
        p, h = a.end()
        out += [float(np.linalg.norm(p - b.start)), float(np.linalg.norm(h - b.direction))]
    return out


@pytest.mark.parametrize("extra", [5.0, 40.0, 68.0, 70.0, 100.0, 150.0, 185.0, 200.0, 1000.0])
@pytest.mark.parametrize("side", [0, 1])
def test_held_curve_is_one_chain_of_tangent_segments(extra, side):
    base = dubins.fillet(np.array([[0.0, 0.0, 0.0], [600.0, 0.0, 0.0], [600.0, 300.0, 0.0]]), RADIUS)
    kind = dubins.hold_options(extra, RADIUS)[side][0]
    segs = dubins.with_hold(base, extra, RADIUS, (kind, side))
    assert max(_chain_gaps(segs)) < 1e-9
    for seg in segs:
        if seg.center is not None:
            assert seg.radius >= RADIUS
            # the centre lies along the start normal, which is perpendicular to the heading
            assert abs(seg.normal @ seg.direction) < 1e-12


@pytest.mark.parametrize("extra", [25.0, 100.0])
@pytest.mark.parametrize("side", [0, 1])
def test_bump_rejoins_the_first_leg_with_the_closed_form_shape(side, extra):
    # S-bump of arcs turning +phi, -2 phi, +phi at radius R: adds 4 R (phi - sin phi) of path
    # over a base of 4 R sin phi, and peaks 2 R (1 - cos phi) off the leg
    phi = brentq(lambda x: 4 * RHO * (x - math.sin(x)) - extra, 1e-9, math.pi, xtol=1e-15)
    base = 4 * RHO * math.sin(phi)
    segs = dubins.with_hold(dubins.fillet(RIGHT_ANGLE, RADIUS), extra, RADIUS, ("bump", side))
    tr = fly_segments(segs)
    t_back = tr.breaks[0] + (base + extra) / SPEED
    np.testing.assert_allclose(tr.evaluate(np.array([t_back]), 0)[0], [base, 0.0, 0.0], atol=1e-7)
    np.testing.assert_allclose(tr.evaluate(np.array([t_back]), 1)[0], [SPEED, 0.0, 0.0], atol=1e-7)
    y = tr.evaluate(np.linspace(tr.breaks[0], t_back, 20001), 0)[:, 1]
    peak = 2 * RHO * (1 - math.cos(phi))
    assert np.abs(y).max() == pytest.approx(peak, rel=1e-6)
    assert (y[np.argmax(np.abs(y))] > 0) == (side == 0)  # side 0 bulges left (+y)
    check_motion(tr, SPEED, RADIUS)


def test_bump_longer_than_the_first_leg_is_refused():
    pts = np.array([[0.0, 0.0, 0.0], [50.0, 0.0, 0.0], [50.0, 200.0, 0.0]])
    segs = dubins.fillet(pts, RADIUS)  # 50 - R = 20 m of straight first leg
    extra = 2 * math.pi * RADIUS * 0.9  # a bump this long needs far more base than that
    with pytest.raises(
        dubins.CurveError, match=r"a hold of 169\.6 m needs .* m of straight first leg, which has 20\.0 m"
    ):
        dubins.with_hold(segs, extra, RADIUS, ("bump", 0))


def test_bump_on_a_path_that_turns_at_once_is_refused():
    # the first leg is exactly the tangent length: the curve starts on the arc
    pts = np.array([[0.0, 0.0, 0.0], [RHO, 0.0, 0.0], [RHO, 200.0, 0.0]])
    segs = dubins.fillet(pts, RADIUS)
    assert segs[0].center is not None
    with pytest.raises(dubins.CurveError, match="no straight leg to lengthen"):
        dubins.with_hold(segs, 10.0, RADIUS, ("bump", 0))
    # a loiter needs no straight leg
    looped = dubins.with_hold(segs, 2 * math.pi * RADIUS * 1.2, RADIUS, ("loiter", 1))
    check_motion(fly_segments(looped), SPEED, RADIUS)


def test_pieces_follow_the_speed_and_start_time():
    segs = dubins.fillet(RIGHT_ANGLE, RADIUS)
    for speed, t0 in [(10.0, 0.0), (37.5, 120.0)]:
        tr = fly_segments(segs, speed=speed, t0=t0)
        assert tr.breaks[0] == t0
        assert np.all(np.diff(tr.breaks) > 0)
        assert tr.coeffs.shape == (len(tr.breaks) - 1, 8, 3)
        # no piece turns more than MAX_PIECE_ANGLE: a piece of the arc lasts at most
        # MAX_PIECE_ANGLE R / v, and the quarter circle needs at least (pi / 2) / MAX_PIECE_ANGLE
        arc_time = (math.pi * RHO / 2) / speed
        line1 = (200.0 - RHO) / speed
        on_arc = (tr.breaks[:-1] >= t0 + line1 - 1e-9) & (tr.breaks[1:] <= t0 + line1 + arc_time + 1e-9)
        assert on_arc.sum() >= math.ceil((math.pi / 2) / dubins.MAX_PIECE_ANGLE)
        assert np.diff(tr.breaks)[on_arc].max() <= dubins.MAX_PIECE_ANGLE * RHO / speed * (1 + 1e-12)
        assert tr.breaks[-1] - t0 == pytest.approx((350.0 - 2 * RHO) / speed + arc_time, rel=1e-12)
        check_motion(tr, speed, RADIUS)


def test_the_tangent_graphs_arcs_are_flown_as_arcs():
    """A shortest path among three disks (segments, arcs, a bitangent between two disks) as the
    tangent graph writes it (arcs as polylines of 5 degree steps): flown with its disks named,
    its length is the exact one of the graph (1e-9), every arc has its disk's radius and centre
    and the curve is tangent-continuous; without them, the polyline's corners are rounded."""
    from solver.geometry.tangent import shortest_path_among_disks

    centers = np.array([[0.0, 0.0], [400.0, 150.0], [900.0, -60.0]])
    radii = np.array([120.0, 90.0, 150.0])
    path = shortest_path_among_disks(np.array([-500.0, 20.0]), np.array([1500.0, 40.0]), centers, radii)
    pts = np.column_stack([path.polyline, np.zeros(len(path.polyline))])
    segs = dubins.fillet(pts, RADIUS, tuple(map(tuple, centers)))
    assert dubins.curve_length(segs) == pytest.approx(path.length, rel=1e-9, abs=1e-6)
    arcs = [s for s in segs if s.center is not None]
    assert len(arcs) >= 2 and all(
        any(np.allclose(s.center[:2], c) and s.radius == pytest.approx(r, rel=1e-9) for c, r in zip(centers, radii))
        for s in arcs
    )
    for a, b in zip(segs, segs[1:]):
        end, heading = a.end()
        np.testing.assert_allclose(end, b.start, atol=1e-6)
        np.testing.assert_allclose(heading, b.direction, atol=1e-6)
    rounded = dubins.fillet(pts, RADIUS)
    assert dubins.curve_length(rounded) > path.length + 1e-2


def test_points_are_derivatives_first_row_to_the_bit():
    rng = np.random.default_rng(4)
    pts = rng.uniform(-50, 50, size=(6, 3))
    segments = list(dubins.fillet(pts, 4.0))
    segments.append(dubins.line(np.array([-0.0, 1.0, 2.0]), np.array([3.0, -4.0, 5.0])))
    assert any(s.center is not None for s in segments)
    for seg in segments:
        sigma = np.concatenate([[0.0, seg.length], rng.uniform(0, seg.length, 50)])
        want = np.array([seg.start if x == 0.0 else seg.derivatives(float(x), 1.0)[0] for x in sigma])
        got = seg.points(sigma)
        np.testing.assert_array_equal(got, want)
        assert np.array_equal(np.signbit(got), np.signbit(want))
