"""The timing model of holds: the closed forms of a stop and a dip in a cruise, and the model's
bounds against the flown profile."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.motion.flightpath import round_corners
from solver.stages.schedule.holds import timing


def _line(length: float):
    return round_corners(np.array([[0.0, 0, 0], [length, 0, 0]]), (), 0.0, 0.0)


def test_a_stop_in_a_cruise_costs_v_over_a_and_its_zone_ends_at_the_entry():
    v, a, e = 10.0, 2.0, 100.0
    tm = timing(_line(300.0), v, a, np.array([0.0, e, 300.0]), np.array([e]))
    (hold,) = tm.holds
    knee = v * v / (2 * a)  # 25 m to brake, 25 m to speed up again
    assert hold.s == pytest.approx(e - knee, abs=1e-9)
    assert hold.zone == pytest.approx((e - 2 * knee, e), abs=1e-6)
    # braking and speeding up over 2 knees takes 2 v / a where the cruise took 2 knee / v
    assert hold.stop_loss == pytest.approx(2 * v / a - 2 * knee / v, abs=1e-9)
    assert hold.stop_loss == pytest.approx(v / a, abs=1e-9)


@pytest.mark.parametrize("loss", [0.5, 2.0, 4.9])
def test_a_dip_costs_its_loss_and_slows_to_the_closed_form_speed(loss):
    # a dip from the cruise speed v to v' and back loses (v - v')^2 / (a v)
    v, a, e = 10.0, 2.0, 100.0
    tm = timing(_line(300.0), v, a, np.array([0.0, e, 300.0]), np.array([e]))
    plan = tm.plan(0.0, np.array([loss]))
    prof = plan.profile(tm.path)
    assert prof.duration == pytest.approx(tm.duration + loss, abs=1e-9)
    (held,) = plan.holds
    expected = v - math.sqrt(loss * a * v)
    assert math.sqrt(held.cap) == pytest.approx(expected, abs=1e-6) and held.hover == 0.0
    # back at full speed at the entry
    assert prof.x(np.array([e]))[0] == pytest.approx(v * v, abs=1e-6)


def test_a_long_wait_is_a_stop_and_a_hover():
    v, a, e = 10.0, 2.0, 100.0
    tm = timing(_line(300.0), v, a, np.array([0.0, e, 300.0]), np.array([e]))
    plan = tm.plan(0.0, np.array([12.0]))
    (held,) = plan.holds
    assert held.cap == 0.0 and held.hover == pytest.approx(12.0 - v / a, abs=1e-9)
    assert plan.profile(tm.path).duration == pytest.approx(tm.duration + 12.0, abs=1e-9)


@pytest.mark.parametrize("share", [0.0, 0.3, 0.999, 1.0, 2.5])
def test_the_bounds_hold_the_flown_times_at_every_key(share):
    # an L-shaped path (a line, an arc, a line), keys every metre, entries after the corner: for
    # dips and stops alike, every key's time flown lies between the model's earliest and latest
    path = round_corners(np.array([[0.0, 0, 0], [120, 0, 0], [120, 150, 0]]), (), 0.0, 0.0)
    keys = np.append(np.arange(0.0, path.length, 1.0), path.length)
    entries = np.array([60.0, 170.0, 230.0])
    tm = timing(path, 12.0, 3.0, keys, entries)
    assert len(tm.holds) >= 2
    losses = np.array([share * h.stop_loss for h in tm.holds])
    prof = tm.plan(2.0, losses).profile(path)
    arrive = 2.0 + prof.time(keys)
    leave = 2.0 + prof.time(keys, leave=True)
    up = 2.0 + tm.tau + tm.up_coef @ losses
    lo = 2.0 + tm.tau + tm.lo_coef @ losses
    assert np.all(arrive <= up + 1e-9)
    assert np.all(leave >= lo - 1e-9)
    # and outside the zones the model is exact
    outside = np.ones(len(keys), dtype=bool)
    for h in tm.holds:
        outside &= (keys <= h.zone[0]) | (keys >= h.zone[1])
    np.testing.assert_allclose(arrive[outside], up[outside], atol=1e-9)
    np.testing.assert_allclose(leave[outside], lo[outside], atol=1e-9)


def test_a_hover_is_flown_at_rest_where_the_plan_stops():
    from solver.motion.flight import evaluate, fly

    v, a, e = 10.0, 2.0, 100.0
    tm = timing(_line(300.0), v, a, np.array([0.0, e, 300.0]), np.array([e]))
    plan = tm.plan(3.0, np.array([12.0]))
    prof = plan.profile(tm.path)
    breaks, coeffs = fly(tm.path, prof, plan.departure)
    assert breaks[-1] - breaks[0] == pytest.approx(prof.duration, abs=1e-9)
    (held,) = plan.holds
    arrive = plan.departure + prof.time(np.array([held.s]))[0]
    t = np.linspace(arrive, arrive + held.hover, 50)
    np.testing.assert_allclose(evaluate(breaks, coeffs, t), np.tile([held.s, 0.0, 0.0], (50, 1)), atol=1e-9)
    np.testing.assert_allclose(evaluate(breaks, coeffs, t, 1), 0.0, atol=1e-9)


def test_a_hold_far_along_a_long_path_is_placed():
    # element boundaries past 16.4 km, where 1e-12 m is below a float's step: the walk back from
    # the entry must still move from element to element (it used to loop for ever there)
    path = round_corners(np.array([[0.0, 0, 0], [17000.0, 0, 0], [17000.0, 400, 0]]), (), 1.0, 0.0)
    e = path.starts[1] + 5.0
    tm = timing(path, 15.0, 2.0, np.array([0.0, e, path.length]), np.array([e]))
    assert len(tm.holds) == 1 and tm.holds[0].zone[1] <= e + 1e-6
