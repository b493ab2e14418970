"""Shortest paths in distinct homotopy classes among disks (``route_candidates``) and blocked
side rays, against the analytic tangent-arc-tangent lengths, mirror symmetry and dense
sampling of the clearance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.geometry.tangent import route_candidates, shortest_path_among_disks


def _around_one_circle(a: float, b: float, r: float) -> float:
    """Start at distance a, goal at distance b from the centre on opposite sides of a line
    through it: tangents of length sqrt(a^2 - r^2) and sqrt(b^2 - r^2) touch the circle at
    angles acos(r/a) and acos(r/b) from the line, and the arc between them spans pi minus both."""
    return (
        math.sqrt(a * a - r * r)
        + math.sqrt(b * b - r * r)
        + r * (math.pi - math.acos(r / a) - math.acos(r / b))
    )


def _dense(poly: np.ndarray, per_segment: int = 400) -> np.ndarray:
    t = np.linspace(0.0, 1.0, per_segment)[:, None]
    return np.concatenate([p + (q - p) * t for p, q in zip(poly[:-1], poly[1:])])


def _min_distance(poly: np.ndarray, center) -> float:
    return float(np.linalg.norm(_dense(poly) - np.asarray(center, dtype=float), axis=1).min())


def _poly_length(poly: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(poly, axis=0), axis=1).sum())


def _y_at(poly: np.ndarray, x: float) -> float:
    """Height of a polyline where it crosses the vertical line at x (it crosses once)."""
    for p, q in zip(poly[:-1], poly[1:]):
        if (p[0] - x) * (q[0] - x) <= 0 and p[0] != q[0]:
            return float(p[1] + (x - p[0]) / (q[0] - p[0]) * (q[1] - p[1]))
    raise AssertionError(f"the polyline does not cross x = {x}")


START, GOAL = np.array([-1000.0, 0.0]), np.array([3500.0, 0.0])
ORIGIN = np.array([[0.0, 0.0]])


@pytest.mark.parametrize(("a", "b", "r"), [(1000, 3500, 500), (600, 600, 100), (51, 2000, 50)])
def test_one_disk_on_the_line_gives_two_mirror_routes_of_the_closed_form_length(a, b, r):
    routes = route_candidates(np.array([-a, 0.0]), np.array([b, 0.0]), ORIGIN, np.array([float(r)]), 2)
    assert len(routes) == 2
    exact = _around_one_circle(a, b, r)
    for route in routes:
        assert route.length == pytest.approx(exact, rel=1e-9)
        # the polyline's arc vertices lie outside the circle: a little longer, never inside
        assert route.length <= _poly_length(route.polyline) <= route.length * (1 + 1e-3)
        assert _min_distance(route.polyline, [0.0, 0.0]) >= r - 1e-9
        np.testing.assert_array_equal(route.polyline[0], [-a, 0.0])
        np.testing.assert_array_equal(route.polyline[-1], [b, 0.0])
    highs = sorted(route.polyline[:, 1].max() for route in routes)
    lows = sorted(route.polyline[:, 1].min() for route in routes)
    assert highs[0] <= 1e-9 < highs[1] and lows[0] < -1e-9 <= lows[1]  # one above, one below
    above = next(rt for rt in routes if rt.polyline[:, 1].max() > 0)
    below = next(rt for rt in routes if rt.polyline[:, 1].min() < 0)
    # mirror images in the line through start, goal and centre
    mirrored = below.polyline * np.array([1.0, -1.0])
    assert len(mirrored) == len(above.polyline)
    np.testing.assert_allclose(mirrored, above.polyline, atol=1e-9 * max(a, b))


def test_no_more_routes_than_there_are_classes():
    # around one disk a simple path passes above or below it; blocking both sides leaves none
    routes = route_candidates(START, GOAL, ORIGIN, np.array([500.0]), 6)
    assert 2 <= len(routes) <= 6
    sides = {np.sign(_y_at(rt.polyline, 0.0)) for rt in routes[:2]}
    assert sides == {1.0, -1.0}
    lengths = [rt.length for rt in routes]
    assert lengths == sorted(lengths)


def test_a_clear_line_is_the_first_route():
    # the disk is off the line: the straight segment is shortest, the way round the other side next
    routes = route_candidates(START, GOAL, np.array([[1000.0, 800.0]]), np.array([300.0]), 2)
    assert routes[0].length == pytest.approx(4500.0, rel=1e-12)
    assert len(routes[0].polyline) == 2
    assert _y_at(routes[1].polyline, 1000.0) > 800.0 + 300.0 - 1e-9


@pytest.mark.parametrize("offset", [60.0, 200.0, 450.0])
def test_off_line_disk_second_route_is_longer_and_both_avoid_it(offset):
    r = 500.0
    center = np.array([[0.0, offset]])
    routes = route_candidates(START, GOAL, center, np.array([r]), 2)
    assert len(routes) == 2
    first, second = routes
    assert second.length > first.length
    # the disk is shifted up: the shorter way passes below it, the longer above
    assert _y_at(first.polyline, 0.0) < offset - r + 1e-9
    assert _y_at(second.polyline, 0.0) > offset + r - 1e-9
    for route in routes:
        assert _min_distance(route.polyline, center[0]) >= r - 1e-9
        assert route.length <= _poly_length(route.polyline) <= route.length * (1 + 1e-3)
    assert first.length > 4500.0


def test_off_line_disk_lengths_match_tangent_arc_tangent():
    # start, goal and centre not collinear: each side's length is tangent + arc + tangent with
    # the tangent points at acos(r/d) from the direction to the start or goal
    r = 400.0
    c = np.array([300.0, 150.0])
    routes = route_candidates(START, GOAL, c[None, :], np.array([r]), 2)

    def side_length(sign: float) -> float:
        total = 0.0
        angles = []
        for p in (START, GOAL):
            v = p - c
            d = float(np.hypot(*v))
            total += math.sqrt(d * d - r * r)
            angles.append((math.atan2(v[1], v[0]), math.acos(r / d)))
        (phi_s, a_s), (phi_g, a_g) = angles
        # the tangent point on the side of `sign` (+1: the upper side, counter-clockwise of the
        # start direction when going round clockwise over the top)
        ts = phi_s - sign * a_s
        tg = phi_g + sign * a_g
        span = (ts - tg) % (2 * math.pi) if sign > 0 else (tg - ts) % (2 * math.pi)
        return total + r * span

    over, under = side_length(1.0), side_length(-1.0)
    assert sorted([rt.length for rt in routes]) == pytest.approx(sorted([over, under]), rel=1e-9)
    upper = next(rt for rt in routes if _y_at(rt.polyline, c[0]) > c[1])
    assert upper.length == pytest.approx(over, rel=1e-9)


def test_two_disks_give_four_classes_of_the_closed_form_lengths():
    # disks of radius r at (0, 0) and (D, 0), start at (-a, 0), goal at (D + b, 0)
    a, b, D, r = 500.0, 700.0, 1000.0, 100.0
    centers = np.array([[0.0, 0.0], [D, 0.0]])
    radii = np.array([r, r])
    routes = route_candidates(np.array([-a, 0.0]), np.array([D + b, 0.0]), centers, radii, 4)
    assert len(routes) == 4
    ta, tb = math.sqrt(a * a - r * r), math.sqrt(b * b - r * r)
    # same side of both: the outer bitangent, of length D, joins quarter-ish arcs
    same = ta + tb + D + r * (math.pi - math.acos(r / a) - math.acos(r / b))
    # opposite sides: the inner bitangent, of length sqrt(D^2 - 4 r^2), leaves at acos(2r / D)
    cross = (
        ta
        + tb
        + math.sqrt(D * D - 4 * r * r)
        + r * (2 * math.pi - math.acos(r / a) - math.acos(r / b) - 2 * math.acos(2 * r / D))
    )
    assert cross > same
    assert [rt.length for rt in routes] == pytest.approx([same, same, cross, cross], rel=1e-9)
    classes = {(np.sign(_y_at(rt.polyline, 0.0)), np.sign(_y_at(rt.polyline, D))) for rt in routes}
    assert classes == {(1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0)}
    for rt in routes[:2]:
        s = np.sign(_y_at(rt.polyline, 0.0))
        assert s == np.sign(_y_at(rt.polyline, D))
    for rt in routes:
        for c in centers:
            assert _min_distance(rt.polyline, c) >= r - 1e-9


def test_count_limits_the_routes():
    centers = np.array([[0.0, 0.0], [1000.0, 0.0]])
    radii = np.array([100.0, 100.0])
    assert len(route_candidates(np.array([-500.0, 0.0]), np.array([1700.0, 0.0]), centers, radii, 1)) == 1
    assert len(route_candidates(np.array([-500.0, 0.0]), np.array([1700.0, 0.0]), centers, radii, 3)) == 3


def test_blocking_the_upper_ray_sends_the_path_below():
    r = 500.0
    free = shortest_path_among_disks(START, GOAL, ORIGIN, np.array([r]))
    path = shortest_path_among_disks(START, GOAL, ORIGIN, np.array([r]), blocked=[(0, np.array([0.0, 1.0]))])
    assert path is not None
    assert path.polyline[:, 1].max() <= 1e-9 and path.polyline[:, 1].min() < -r + 1e-6
    assert path.length == pytest.approx(_around_one_circle(1000.0, 3500.0, r), rel=1e-9)
    assert path.length == pytest.approx(free.length, rel=1e-12)  # the two sides are equally long
    assert _min_distance(path.polyline, [0.0, 0.0]) >= r - 1e-9
    # and the lower ray sends it above
    up = shortest_path_among_disks(START, GOAL, ORIGIN, np.array([r]), blocked=[(0, np.array([0.0, -1.0]))])
    assert up.polyline[:, 1].min() >= -1e-9 and up.polyline[:, 1].max() > r - 1e-6


def test_blocking_forces_the_longer_side_of_an_off_line_disk():
    r, offset = 500.0, 200.0
    center = np.array([[0.0, offset]])
    free = shortest_path_among_disks(START, GOAL, center, np.array([r]))
    assert _y_at(free.polyline, 0.0) < 0  # below, the short way
    forced = shortest_path_among_disks(
        START, GOAL, center, np.array([r]), blocked=[(0, np.array([0.0, -1.0]))]
    )
    assert _y_at(forced.polyline, 0.0) > offset + r - 1e-9
    assert forced.length > free.length
    assert _min_distance(forced.polyline, center[0]) >= r - 1e-9


def test_blocking_both_sides_leaves_no_path():
    both = [(0, np.array([0.0, 1.0])), (0, np.array([0.0, -1.0]))]
    assert shortest_path_among_disks(START, GOAL, ORIGIN, np.array([500.0]), blocked=both) is None
