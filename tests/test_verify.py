"""The verifier against dense sampling and planted violations."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from solver.scenario import parse_scenario
from solver.verify import Motion, min_time_from_rest, rest_to_rest_time, verify


def _scenario(separation=10.0, clearance=2.0, obstacles=(), v_max=10.0, a_max=2.0, n=2, v_min=0.0):
    drones = [{"id": f"D{k}", "start": [k, -400, 0], "goal": [k, -401, 0]} for k in range(n)]
    return parse_scenario(
        {
            "name": "v",
            "world": {"bounds": {"min": [-500, -500, -500], "max": [500, 500, 500]}, "resolution": 50.0},
            "safety": {"obstacle_clearance": clearance, "separation": separation},
            "drone_defaults": {"v_max": v_max, "a_max": a_max, "v_min": v_min},
            "obstacles": list(obstacles),
            "drones": drones,
        }
    )


coord = st.floats(-50, 50, allow_nan=False, allow_infinity=False)
pts = st.lists(st.tuples(coord, coord, coord), min_size=2, max_size=5)
gaps = st.lists(st.floats(0.5, 10.0), min_size=4, max_size=4)


@settings(max_examples=60, deadline=None)
@given(pts, pts, gaps, gaps, st.floats(0, 10), st.floats(0, 10))
def test_pairwise_distance_is_exact_against_dense_sampling(p, q, dp, dq, t0p, t0q):
    P, Q = np.array(p), np.array(q)
    tp = t0p + np.concatenate([[0.0], np.cumsum(dp[: len(P) - 1])])
    tq = t0q + np.concatenate([[0.0], np.cumsum(dq[: len(Q) - 1])])
    a, b = Motion("D0", tp, P), Motion("D1", tq, Q)
    scenario = _scenario(separation=1e6, v_max=1e6, a_max=1e6)
    ver = verify(scenario, [a, b])
    lo, hi = max(tp[0], tq[0]), min(tp[-1], tq[-1])
    if hi - lo <= 1e-9:
        assert math.isinf(ver.min_separation)
        return
    ts = np.linspace(lo, hi, 20001)
    sampled = np.linalg.norm(a.position(ts) - b.position(ts), axis=1).min()
    assert ver.min_separation <= sampled + 1e-9
    speed = max(np.abs(np.diff(P, axis=0)).max(), np.abs(np.diff(Q, axis=0)).max()) * 4
    assert sampled - ver.min_separation <= speed * (hi - lo) / 20000 + 1e-9


def test_head_on_pass_is_caught_between_samples():
    # two drones swap along x at 10 m/s; they meet at t = 5 between the key times 0 and 10
    a = Motion("D0", np.array([0.0, 10.0]), np.array([[-50.0, 0, 0], [50.0, 0, 0]]))
    b = Motion("D1", np.array([0.0, 10.0]), np.array([[50.0, 1, 0], [-50.0, 1, 0]]))
    ver = verify(_scenario(v_max=20.0, a_max=100.0), [a, b])
    assert ver.min_separation == pytest.approx(1.0)
    assert ver.min_separation_time == pytest.approx(5.0)
    assert ver.count("separation") == 1 and len(ver.violations) == 1
    row = ver.violations[0]
    assert row[:3] == ("separation", "D0", "D1") and row[4:7] == pytest.approx((0.0, 0.5, 0.0))


def test_landing_as_the_other_takes_off_is_not_a_meeting():
    a = Motion("D0", np.array([0.0, 10.0]), np.array([[-50.0, 0, 0], [0.0, 0, 0]]))
    b = Motion("D1", np.array([10.0, 20.0]), np.array([[0.0, 0, 0], [50.0, 0, 0]]))
    assert verify(_scenario(), [a, b]).count("separation") == 0


def test_clearance_speed_and_reachability_violations_are_reported():
    scenario = _scenario(obstacles=[{"type": "sphere", "center": [0, 5, 0], "radius": 2}], n=1)
    m = Motion("D0", np.array([0.0, 5.0, 6.0]), np.array([[-50.0, 0, 0], [0.0, 0, 0], [20.0, 0, 0]]))
    ver = verify(scenario, [m])
    kinds = {row[0] for row in ver.violations}
    assert ver.min_clearance == pytest.approx(3.0)
    assert "speed" in kinds  # 20 m/s on both pieces against v_max 10
    assert "acceleration" in kinds  # 50 m from rest in 5 s needs more than a_max 2
    assert "clearance" not in kinds
    tight = _scenario(clearance=4.0, obstacles=[{"type": "sphere", "center": [0, 5, 0], "radius": 2}], n=1)
    assert verify(tight, [m]).count("clearance") == 1


def test_min_speed_is_checked():
    m = Motion("D0", np.array([0.0, 100.0]), np.array([[0.0, 0, 0], [100.0, 0, 0]]))
    assert verify(_scenario(n=1, v_min=2.0), [m]).count("min_speed") == 1
    assert verify(_scenario(n=1), [m]).count("min_speed") == 0


def test_sampled_motion_checks_velocity_and_acceleration():
    t = np.linspace(0, 10, 101)
    p = np.stack([t**2, np.zeros_like(t), np.zeros_like(t)], axis=1)
    v = np.stack([2 * t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    a = np.stack([np.full_like(t, 2.0), np.zeros_like(t), np.zeros_like(t)], axis=1)
    ver = verify(_scenario(n=1, v_max=25.0, a_max=1.5), [Motion("D0", t, p, v, a)], piecewise_linear=False)
    assert ver.max_accel_ratio == pytest.approx(2.0 / 1.5)
    assert ver.count("acceleration") == 1 and ver.count("speed") == 0


def test_a_memo_of_each_motions_checks_gives_what_a_fresh_verification_gives():
    # three drones past a sphere, too fast and too close: one motion at a time is replaced, as the
    # fixed-speed search does, and each verification with the memo equals one without
    scenario = _scenario(obstacles=[{"type": "sphere", "center": [0, 5, 0], "radius": 2}], n=3)
    t = np.array([0.0, 5.0, 6.0])

    def motion(k, dy):
        return Motion(f"D{k}", t, np.array([[-50.0, dy, 0], [0.0, dy, 0], [20.0, dy, 0]]) + [0, 3 * k, 0])

    motions = [motion(k, 0.0) for k in range(3)]
    memo: dict = {}
    for k, dy in [(None, 0.0), (1, 4.0), (2, -1.0), (1, 0.5)]:
        if k is not None:
            motions[k] = motion(k, dy)
        got = verify(scenario, motions, memo=memo)
        assert got == verify(scenario, list(motions)) and got.violations
    assert len(memo) == 6  # each motion met was checked once


def test_time_formulas():
    # trapezoid: accelerate for v/a, cruise, brake for v/a
    assert rest_to_rest_time(100.0, 10.0, 2.0) == pytest.approx(100 / 10 + 10 / 2)
    # triangle: 2 sqrt(L / a)
    assert rest_to_rest_time(10.0, 10.0, 2.0) == pytest.approx(2 * math.sqrt(5.0))
    assert min_time_from_rest(np.array([4.0]), 10.0, 2.0)[0] == pytest.approx(2.0)
    assert min_time_from_rest(np.array([100.0]), 10.0, 2.0)[0] == pytest.approx(100 / 10 + 10 / 4)


def _box_world():
    return parse_scenario(
        {
            "name": "bounds",
            "world": {"bounds": {"min": [0, 0, 0], "max": [100, 100, 40]}, "resolution": 5.0},
            "safety": {"obstacle_clearance": 0.0, "separation": 1.0},
            "drone_defaults": {"v_max": 50.0, "a_max": 50.0},
            "drones": [{"id": "A", "start": [2, 50, 20], "goal": [98, 50, 20]}],
        }
    )


def test_a_point_outside_the_world_is_a_bounds_violation():
    s = _box_world()
    t = np.array([0.0, 1.0, 2.0, 3.0])
    p = np.array([[2, 50, 20], [-0.5, 50, 20], [50, 50, 41.25], [98, 50, 20]], dtype=float)
    ver = verify(s, [Motion("A", t, p)])
    rows = [r for r in ver.violations if r[0] == "bounds"]
    assert len(rows) == 1 and rows[0][7] == pytest.approx(1.25)  # the worst: 1.25 m above the top
    inside = p.copy()
    inside[1, 0], inside[2, 2] = 0.0, 40.0  # on the boundary is inside
    assert not [r for r in verify(s, [Motion("A", t, inside)]).violations if r[0] == "bounds"]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=8 * 3 * 2, max_size=8 * 3 * 2), st.floats(0.5, 5))
def test_polynomial_bounds_excursion_against_dense_sampling(raw, duration):
    from solver.stages.trajectory import DroneTrajectory, bounds_excursion

    s = _box_world()
    c = np.array(raw).reshape(2, 8, 3)
    c[:, 0, :] += [1.0, 50.0, 20.0]  # each piece starts near the west edge, x = 1 m
    tr = DroneTrajectory("A", np.array([0.0, duration, 2 * duration]), c, 0.0, "qp", 0.0)
    t = np.linspace(0.0, 2 * duration, 200_001)
    p = tr.evaluate(t, 0)
    dense = float(np.maximum(s.bounds_min - p, p - s.bounds_max).max())
    row = bounds_excursion(s, tr)
    if dense > 1e-3:
        assert row is not None and row[7] >= dense - 1e-9  # exact: never below what sampling sees
        assert row[7] <= dense + 1e-3  # and the samples 1e-5 of the time apart get close to it
    elif dense < -1e-3:
        assert row is None


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-3, 3), min_size=8 * 3 * 2, max_size=8 * 3 * 2), st.floats(0.5, 5))
def test_polynomial_speed_and_acceleration_maxima_against_dense_sampling(raw, duration):
    from solver.stages.trajectory import DroneTrajectory, limit_excursions

    tr = DroneTrajectory("A", np.array([0.0, duration, 2 * duration]), np.array(raw).reshape(2, 8, 3), 0.0, "qp", 0.0)
    # each closed piece sampled on its own (random pieces do not join: a joint has two values)
    tau = np.linspace(0.0, 1.0, 100_001)[:, None]
    j = np.arange(8)[None, :]
    vs, accs = [], []
    for c in tr.coeffs:
        vs.append(np.linalg.norm((j[:, 1:] * tau ** (j[:, 1:] - 1)) @ c[1:] / duration, axis=1).max())
        d2 = (j[:, 2:] * (j[:, 2:] - 1) * tau ** (j[:, 2:] - 2)) @ c[2:] / duration**2
        accs.append(np.linalg.norm(d2, axis=1).max())
    v, a = max(vs), max(accs)
    rows, v_ratio, a_ratio = limit_excursions(tr, 1.0, 1.0)
    assert v - 1e-9 <= v_ratio <= v * (1 + 1e-6) + 1e-9  # exact: at least what sampling sees, and close
    assert a - 1e-9 <= a_ratio <= a * (1 + 1e-6) + 1e-9
    kinds = {r[0] for r in rows}
    assert ("speed" in kinds) == (v_ratio > 1 + 1e-6) and ("acceleration" in kinds) == (a_ratio > 1 + 1e-6)


@pytest.mark.parametrize("seed", range(3))
def test_the_time_buckets_skip_no_pair_that_is_closest_or_too_close(seed):
    # oracle: every pair measured; the buckets' boxes only skip pairs they prove farther
    from solver import verify as V

    rng = np.random.default_rng(seed)
    n = 30
    motions = []
    for k in range(n):
        start = rng.uniform(0, 40)
        t = start + np.cumsum(np.r_[0.0, rng.uniform(0.5, 6.0, 8)])
        p = np.cumsum(rng.uniform(-30, 30, (9, 3)), axis=0) + rng.uniform(-150, 150, 3)
        motions.append(Motion(f"D{k}", t, p))
    scenario = _scenario(separation=40.0, n=n, v_max=1e3, a_max=1e3)
    lo, hi = V._bucket_boxes(motions)
    dense = np.linspace(0, 100, 40001)
    for m, a, b in zip(motions, lo, hi, strict=True):  # every position lies in its bucket's box
        t = dense[(dense >= m.t[0]) & (dense <= m.t[-1])]
        edges = np.linspace(min(x.t[0] for x in motions), max(x.t[-1] for x in motions), V.BUCKETS + 1)
        q = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, V.BUCKETS - 1)
        p = m.position(t)
        assert np.all(p >= a[q] - 1e-9) and np.all(p <= b[q] + 1e-9)
    rows: list = []
    best, pair, when, close = V._separation(scenario, motions, 10.0, rows)
    every = [
        (V.pair_min_distance(motions[i], motions[j])[0], motions[i].drone, motions[j].drone)
        for i in range(n)
        for j in range(i + 1, n)
    ]
    assert best == min(d for d, *_ in every)
    assert pair == min(every)[1:]
    assert sorted((a, b) for a, b, _ in close) == sorted((a, b) for d, a, b in every if d < 50.0)
    too_close = sorted((a, b) for d, a, b in every if d < 40.0 - 1e-6)
    assert too_close and sorted(r[1:3] for r in rows) == too_close


def test_a_sample_that_is_not_finite_is_outside_the_world():
    # a NaN position (a broken trajectory) is no clearance and no place: a bounds row, not a pass
    cyl = {"type": "cylinder", "center": [0.0, 30.0], "radius": 5.0, "z_min": -100.0, "z_max": 100.0}
    p = np.array([[-50.0, 0, 0], [0.0, 0, np.nan], [50.0, 0, 0]])
    a = Motion("D0", np.array([0.0, 5.0, 10.0]), p)
    b = Motion("D1", np.array([0.0, 10.0]), np.array([[-50.0, 200, 0], [50.0, 200, 0]]))
    ver = verify(_scenario(v_max=20.0, a_max=100.0, obstacles=[cyl]), [a, b])
    rows = [r for r in ver.violations if r[0] == "bounds"]
    assert len(rows) == 1 and rows[0][1] == "D0" and rows[0][3] == 5.0 and math.isinf(rows[0][7])
