"""Bent routes (solver.stages.trajectory.bend) against the independent closed-form geometry of the 2023 Shenzhen
Cup C (tests/stages/contest_wider_geometry.py: the big circle, the 30 m fillets, lines), dense
sampling of the flown curve, and the search on functions with a known minimum."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.geometry import tangent
from solver.motion import dubins
from solver.stages.trajectory import bend
from tests.motion.test_dubins import check_motion, fly_segments
from tests.stages import contest_wider_geometry as g

RADIUS = g.RMIN / dubins.RADIUS_FACTOR  # so that the fillets are flown at exactly 30 m
CIRCLES = (np.zeros(2),)


def _route(start, goal, up: bool) -> np.ndarray:
    """The shortest route round the circle of radius 500 on the upper (``up``) or lower side,
    in the tangent graph's format (n, 3)."""
    side = np.array([0.0, -1.0 if up else 1.0])
    path = tangent.shortest_path_among_disks(
        np.asarray(start, float), np.asarray(goal, float), np.zeros((1, 2)), np.array([g.R]),
        blocked=[(0, side)],
    )
    return np.column_stack([path.polyline, np.zeros(len(path.polyline))])


def _flown(points) -> list:
    return dubins.fillet(points, RADIUS, CIRCLES)


def test_the_ends_are_the_tangent_points_and_what_the_stations_see():
    ends = bend.ends(_route(g.SA, g.SB, up=True), RADIUS, CIRCLES)
    assert ends.entry is ends.exit  # one run: from the start's tangent point to the goal's
    assert math.degrees(ends.entry.a_in) == pytest.approx(120.0, abs=1e-6)
    assert math.degrees(ends.exit.a_out) == pytest.approx(math.degrees(g.ALPHA_B), abs=1e-6)
    assert ends.entry.turn == -1.0  # clockwise over the top
    assert ends.entry_limit == pytest.approx(2 * g.ALPHA_A) and ends.exit_limit == pytest.approx(2 * g.ALPHA_B)


@pytest.mark.parametrize("beta_deg", [70.0, 47.43, 14.12, -30.0])
def test_a_later_exit_is_the_closed_form_route_of_riding_on_and_a_fillet_to_the_goal(beta_deg):
    ends = bend.ends(_route(g.SA, g.SB, up=True), RADIUS, CIRCLES)
    beta = math.radians(beta_deg)
    segments = _flown(bend.bent(ends, RADIUS, 0.0, g.ALPHA_B - beta))
    oracle = g.route_A(beta=beta)
    assert dubins.curve_length(segments) == pytest.approx(oracle.length, abs=1e-6)
    big = [s for s in segments if s.center is not None and s.radius > 100]
    assert len(big) == 1 and big[0].length == pytest.approx(g.R * (2 * math.pi / 3 - beta), abs=1e-6)
    tr = fly_segments(segments)
    check_motion(tr, 10.0, g.RMIN)
    p = tr.evaluate(np.linspace(tr.breaks[0], tr.breaks[-1], 200_001), 0)
    assert np.linalg.norm(p[:, :2], axis=1).min() >= g.R - 1e-6
    np.testing.assert_allclose(p[[0, -1], :2], [g.SA, g.SB], atol=1e-9)


@pytest.mark.parametrize("beta_deg", [-70.0, -14.11, 20.0])
def test_an_earlier_entry_is_the_closed_form_route_of_a_fillet_onto_the_circle(beta_deg):
    ends = bend.ends(_route(g.SB, g.SA, up=False), RADIUS, CIRCLES)
    beta = math.radians(beta_deg)
    segments = _flown(bend.bent(ends, RADIUS, beta + g.ALPHA_B, 0.0))
    assert dubins.curve_length(segments) == pytest.approx(g.route_B(beta=beta).length, abs=1e-6)
    tr = fly_segments(segments)
    check_motion(tr, 10.0, g.RMIN)
    p = tr.evaluate(np.linspace(tr.breaks[0], tr.breaks[-1], 200_001), 0)
    assert np.linalg.norm(p[:, :2], axis=1).min() >= g.R - 1e-6


def test_no_move_is_the_route_itself_and_a_move_past_the_limit_is_refused():
    route = _route(g.SA, g.SB, up=True)
    ends = bend.ends(route, RADIUS, CIRCLES)
    assert dubins.curve_length(_flown(bend.bent(ends, RADIUS))) == pytest.approx(
        dubins.curve_length(_flown(route)), abs=1e-9
    )
    with pytest.raises(dubins.CurveError, match="exit cannot move"):
        bend.bent(ends, RADIUS, 0.0, ends.exit_limit + 0.01)
    straight = np.array([[0.0, 600.0, 0.0], [100.0, 600.0, 0.0]])
    none = bend.ends(straight, RADIUS, CIRCLES)
    assert none.entry is None and none.exit is None
    with pytest.raises(dubins.CurveError, match="entry cannot move"):
        bend.bent(none, RADIUS, 0.1, 0.0)


def test_the_search_finds_a_minimum_inside_the_box_and_on_its_edge_within_the_budget():
    calls = []

    def f(e):
        calls.append(e.copy())
        return float((e[0] - 0.6) ** 2 + 3 * (e[1] - 0.25) ** 2 + (e[0] - 0.6) * (e[1] - 0.25))

    e, value = bend.search([1.0, 2.0], f, 200)
    assert e == pytest.approx([0.6, 0.25], abs=1e-3) and value < 1e-6
    assert len(calls) <= 200 and all(0 <= x[0] <= 1 and 0 <= x[1] <= 2 for x in calls)
    again, _ = bend.search([1.0, 2.0], f, 200)
    assert again.tolist() == e.tolist()  # deterministic

    def edge(e):  # the best feasible point is where a constraint starts to bind
        return math.inf if e[0] > 0.7 else 10.0 - e[0]

    e, value = bend.search([1.0], edge, 60)
    assert 0.69 <= e[0] <= 0.7 and value == pytest.approx(10.0 - e[0])


def test_the_search_keeps_no_move_when_nothing_beats_it():
    e, value = bend.search([1.0, 1.0], lambda e: 1.0 + e.sum(), 40)
    assert e.tolist() == [0.0, 0.0] and value == 1.0
