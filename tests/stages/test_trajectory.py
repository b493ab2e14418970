"""Stage trajectory: the flown plan (``topp``) against the path and its profile; the
minimum-snap ablation (``minsnap``) with the closed form as oracle, continuity, limits,
corridors, stretch."""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
import pytest

from solver.motion.smooth import MIN_PIECE
from solver.scenario import load_scenario, parse_scenario
from solver.stages import trajectory as T
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule
from solver.stages.trajectory import TrajectoryConfig, closed_form, gram, plan_trajectories
from solver.stages.trajectory.knots import kept_key_points, knots_of, thinned
from tests.conftest import DATA
from tests.oracles import make_pathset, min_clearance


def test_single_piece_rest_to_rest_matches_the_textbook_polynomial():
    # the degree-7 rest-to-rest polynomial is L (35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7)
    pts = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    c, cost = closed_form(pts, np.array([0.0, 4.0]))
    expected = np.array([0, 0, 0, 0, 35, -84, 70, -20]) * 10.0
    assert c[0, :, 0] == pytest.approx(expected, abs=1e-8)
    assert np.allclose(c[0, :, 1:], 0.0, atol=1e-10)
    # cost = T^-7 c^T G_4 c
    assert cost == pytest.approx(expected @ gram(4, 7) @ expected / 4.0**7, rel=1e-10)


def _random_problem(seed, n=5):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-20, 20, size=(n + 1, 3)), axis=0)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(1.0, 6.0, size=n))])
    return pts, times


@pytest.mark.parametrize("seed", range(4))
def test_qp_without_active_inequalities_equals_the_closed_form(seed):
    pts, times = _random_problem(seed)
    scenario = parse_scenario(
        {
            "name": "q",
            "world": {"bounds": {"min": [-1e4, -1e4, -1e4], "max": [1e4, 1e4, 1e4]}, "resolution": 100.0},
            "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
            "drone_defaults": {"v_max": 1e6, "a_max": 1e6},
            "drones": [{"id": "A", "start": pts[0].tolist(), "goal": pts[-1].tolist()}],
        }
    )
    lay = T.polynomials.layout(pts, times, 4, 7)
    segments = np.stack([pts[:-1], pts[1:]], axis=1)
    none = [(np.zeros((0, 3)), np.zeros(0))] * (len(pts) - 1)
    smp = T.corridor.corridor_samples(lay, segments, none, np.full(len(pts) - 1, 10), np.full(len(pts) - 1, 1e5))
    c_qp = T.corridor.solve_qp(scenario, scenario.drones[0], lay, smp, 1.0)
    c_cf, cost_cf = closed_form(pts, times)
    cost_qp = float(np.einsum("ic,ij,jc->", c_qp, lay.hess, c_qp)) / lay.scale
    assert cost_qp == pytest.approx(cost_cf, rel=1e-6)
    assert c_qp.reshape(c_cf.shape) == pytest.approx(c_cf, abs=1e-4 * np.abs(c_cf).max())


def _trajectories(name, paths_cfg=None, **cfg):
    scenario = load_scenario(DATA / f"{name}.yaml")
    paths = plan_paths(scenario, paths_cfg or PathsConfig())
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    return scenario, sched, plan_trajectories(scenario, paths, conflicts, sched, TrajectoryConfig(**cfg))


@pytest.fixture(scope="module")
def sanity_result():
    # on the grid paths: on the level paths the minimum-snap ablation gets a piece of 0.6 ms at
    # A's corner, where Clarabel joins the jerk only to 0.24 m/s^3 (its short pieces, the
    # weakness issue 32 names; docs/stages/trajectory.md)
    return _trajectories("sanity", paths_cfg=PathsConfig(level_path=False), method="minsnap")


@pytest.fixture(scope="module")
def sanity_flight():
    return _trajectories("sanity", method="topp")


@pytest.fixture(scope="module")
def sanity_smooth():
    return _trajectories("sanity")  # the default: smooth


def test_the_smooth_plan_is_the_flight_averaged_and_delayed_alike(sanity_smooth, sanity_flight):
    # the default flies every drone smooth (C3, the jerk within j_max: the verifier's exact
    # checks), each within a sigma^2 / 2 of its time-optimal flight delayed by one common H,
    # leaving at its departure and landing at most 2 H later
    from solver.motion.smooth import Window

    scenario, sched, smooth = sanity_smooth
    _, _, flight = sanity_flight
    assert smooth.verification.ok and not smooth.fallback
    assert smooth.verification.max_jerk_ratio <= 1.0
    H = smooth.delay
    assert H == pytest.approx(max(0.5 * (t1 + t2) for _, t1, t2 in smooth.windows))
    for (d, tr, fl, (name, t1, t2)) in zip(scenario.drones, smooth.drones, flight.drones, smooth.windows):
        assert tr.method == "smooth" and name == d.id and tr.coeffs.shape[1] == 8
        assert tr.breaks[0] == pytest.approx(fl.breaks[0] + H - 0.5 * (t1 + t2), abs=1e-9)
        assert fl.breaks[-1] < tr.breaks[-1] <= fl.breaks[-1] + 2 * H + 1e-9
        t = np.linspace(tr.breaks[0], tr.breaks[-1], 20001)
        late = fl.evaluate(np.clip(t - H, fl.breaks[0], fl.breaks[-1]))
        a = d.a_max * (1 - sched.config.accel_reserve)
        assert np.linalg.norm(tr.evaluate(t) - late, axis=1).max() <= Window(t1, t2).deviation(a) * (1 + 1e-6)
        # the acceleration is continuous: no change over j_max x 1 ms between samples 1 ms apart
        u = np.arange(tr.breaks[0] - 1e-3, tr.breaks[-1] + 2e-3, 1e-3)
        acc = tr.evaluate(np.clip(u, tr.breaks[0], tr.breaks[-1]), 2)
        acc[(u < tr.breaks[0]) | (u > tr.breaks[-1])] = 0.0
        assert np.linalg.norm(np.diff(acc, axis=0), axis=1).max() <= d.j_max * 1e-3


def test_a_deadline_the_smoothing_would_miss_falls_back_to_the_time_optimal_flights():
    scenario = load_scenario(DATA / "sanity.yaml")
    paths = plan_paths(scenario, PathsConfig())
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    # the latest arrival of the last drone set to its time-optimal arrival: no room for the window
    k = int(np.argmax(sched.timetable.arrivals))
    drones = list(scenario.drones)
    drones[k] = dataclasses.replace(drones[k], latest_arrival=float(sched.timetable.arrivals[k]) + 1e-6)
    tight = dataclasses.replace(scenario, drones=tuple(drones))
    result = plan_trajectories(tight, paths, conflicts, sched, TrajectoryConfig())
    assert "latest_arrival" in result.fallback and result.delay == 0.0
    assert all(tr.method == "topp" for tr in result.drones) and result.verification.ok


def test_the_flight_follows_its_path_and_profile(sanity_flight):
    # positions on the flight path at the profile's speed; continuous position and velocity;
    # at rest at both ends; every key point of the timetable at its time; no stretch
    scenario, sched, result = sanity_flight
    assert result.stretch == 1.0 and result.verification.ok
    paths = plan_paths(scenario, PathsConfig())
    for i, tr in enumerate(result.drones):
        assert tr.method == "topp"
        d = scenario.drones[i]
        path = paths.flight(i)
        prof = sched.plans[i].profile(path)
        s = np.linspace(0.0, path.length, 400)
        t = sched.plans[i].departure + prof.time(s)
        np.testing.assert_allclose(tr.evaluate(t), path.position(s), atol=1e-6)
        speed = np.linalg.norm(tr.evaluate(t, 1), axis=1)
        np.testing.assert_allclose(speed, np.sqrt(prof.x(s)), atol=1e-6)
        for r in (0, 1):
            joints = tr.breaks[1:-1]
            jump = np.abs(tr.evaluate(joints - 1e-9, r) - tr.evaluate(joints + 1e-9, r)).max()
            assert jump <= 1e-6 * max(1.0, d.v_max)
        assert tr.evaluate(tr.breaks[:1])[0] == pytest.approx(d.start, abs=1e-9)
        assert tr.evaluate(tr.breaks[-1:])[0] == pytest.approx(d.goal, abs=1e-9)
        assert np.abs(tr.evaluate(tr.breaks[[0, -1]], 1)).max() <= 1e-9
        np.testing.assert_allclose(tr.evaluate(sched.timetable.t[i]), sched.timetable.points[i], atol=1e-6)


def test_the_flight_keeps_the_limits_and_the_clearance_at_dense_samples(sanity_flight):
    scenario, sched, result = sanity_flight
    for i, tr in enumerate(result.drones):
        d = scenario.drones[i]
        plan = sched.plans[i]
        assert plan.v_max <= d.v_max and plan.a_max <= d.a_max
        t = np.linspace(tr.breaks[0], tr.breaks[-1], 20001)
        assert np.linalg.norm(tr.evaluate(t, 1), axis=1).max() <= plan.v_max * (1 + 1e-9)
        assert np.linalg.norm(tr.evaluate(t, 2), axis=1).max() <= plan.a_max * (1 + 1e-9)
        assert min_clearance(scenario.obstacles, tr.evaluate(t)) >= scenario.obstacle_clearance - 1e-6


def test_flight_samples_every_dt_from_departure_to_arrival(sanity_flight):
    _, _, result = sanity_flight
    t, p, v, a = result.samples(0)
    assert t[0] == result.drones[0].breaks[0] and t[-1] == result.drones[0].breaks[-1]
    assert np.allclose(np.diff(t)[:-1], 0.05)
    assert np.abs(v[[0, -1]]).max() <= 1e-9  # at rest; its acceleration steps (a bang-bang profile)
    assert math.isnan(result.drones[0].cost)


def test_continuity_rest_and_key_points(sanity_result):
    scenario, sched, result = sanity_result
    for i, tr in enumerate(result.drones):
        d = scenario.drones[i]
        for r in range(4):
            at_joints = tr.breaks[1:-1]
            left = np.array([tr.evaluate(np.array([t - 0.0]), r)[0] for t in at_joints])
            # evaluate the left piece at its end explicitly
            k = np.arange(len(at_joints))
            dur = np.diff(tr.breaks)[k]
            basis = T.polynomials.basis(np.ones(len(k)), r, tr.coeffs.shape[1] - 1)
            left = np.einsum("mj,mjc->mc", basis, tr.coeffs[k]) / (dur**r)[:, None]
            basis0 = T.polynomials.basis(np.zeros(len(k)), r, tr.coeffs.shape[1] - 1)
            right = (
                np.einsum("mj,mjc->mc", basis0, tr.coeffs[k + 1]) / (np.diff(tr.breaks)[k + 1] ** r)[:, None]
            )
            assert np.abs(left - right).max() <= 1e-6 * max(1.0, np.abs(left).max())
        assert tr.evaluate(tr.breaks[:1])[0] == pytest.approx(d.start, abs=1e-6)
        assert tr.evaluate(tr.breaks[-1:])[0] == pytest.approx(d.goal, abs=1e-6)
        for r in (1, 2, 3):
            assert np.abs(tr.evaluate(tr.breaks[[0, -1]], r)).max() <= 1e-6
        # the kept key points are met at their (stretched) times, the others within the
        # drone's speed times the shortest piece; no piece is shorter than that
        key_t = result.stretch * sched.timetable.t[i]
        kept = kept_key_points(sched.timetable.t[i])
        assert tr.evaluate(key_t[kept]) == pytest.approx(sched.timetable.points[i][kept], abs=1e-5)
        off = np.linalg.norm(tr.evaluate(key_t) - sched.timetable.points[i], axis=1)
        assert off.max() <= d.v_max * MIN_PIECE + 1e-5
        assert np.diff(tr.breaks).min() >= MIN_PIECE * (1 - 1e-9)


def test_key_points_closer_than_the_shortest_piece_are_left_out():
    times = np.array([0.0, 0.004, 0.5, 0.505, 0.52, 1.0, 1.006])
    assert kept_key_points(times).tolist() == [0, 2, 4, 6]
    assert kept_key_points(np.array([0.0, 2.0])).tolist() == [0, 1]
    points = np.zeros((7, 3)) + times[:, None]
    per_piece, radius = np.array([10, 40, 12, 14, 20, 80]), np.array([3.0, 1.0, 3.0, 0.5, 2.0, 3.0])
    p, t, n, r = thinned(points, times, per_piece, radius)
    assert t.tolist() == times[[0, 2, 4, 6]].tolist() and np.array_equal(p, points[[0, 2, 4, 6]])
    # each span the most samples and the least radius of the segments it covers
    assert n.tolist() == [40, 14, 80] and r.tolist() == [1.0, 0.5, 2.0]
    _, ktimes, fixed, _, _ = knots_of(p, t, 1.5)
    assert np.diff(ktimes).min() >= MIN_PIECE and fixed.all()


def test_limits_and_clearance_hold_at_dense_samples(sanity_result):
    scenario, _, result = sanity_result
    for i, tr in enumerate(result.drones):
        d = scenario.drones[i]
        t = np.linspace(tr.breaks[0], tr.breaks[-1], 20001)
        assert np.linalg.norm(tr.evaluate(t, 1), axis=1).max() <= d.v_max * (1 + 1e-6)
        assert np.linalg.norm(tr.evaluate(t, 2), axis=1).max() <= d.a_max * (1 + 1e-6)
        assert min_clearance(scenario.obstacles, tr.evaluate(t)) >= scenario.obstacle_clearance - 1e-6
    assert result.verification.ok


def test_a_tight_timetable_is_stretched_by_one_common_factor(sanity_result):
    _, sched, result = sanity_result
    assert result.stretch > 1.0  # the schedule flies at full speed: a smooth curve needs longer
    for tr, t in zip(result.drones, sched.timetable.t):
        assert tr.breaks[0] == pytest.approx(result.stretch * t[0])
        assert tr.breaks[-1] == pytest.approx(result.stretch * t[-1])


def _corridor_against_free_curve(data: dict, polyline) -> tuple[float, float]:
    """Least clearance of the stage's trajectory along a fixed polyline, and of the
    unconstrained closed-form curve through the same key points at the same times."""
    scenario = parse_scenario(data)
    paths = make_pathset(polyline)
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    result = plan_trajectories(scenario, paths, conflicts, sched, TrajectoryConfig(method="minsnap"))
    tr = result.drones[0]
    assert tr.method == "qp" and result.verification.ok
    t = np.linspace(tr.breaks[0], tr.breaks[-1], 20001)
    times = result.stretch * sched.timetable.t[0]
    c, _ = closed_form(sched.timetable.points[0], times)
    free = T.DroneTrajectory("D0", times, c, 0.0, "closed_form", 0.0)
    return min_clearance(scenario.obstacles, tr.evaluate(t)), min_clearance(
        scenario.obstacles, free.evaluate(t)
    )


CORNER = {
    "name": "corner",
    "world": {"bounds": {"min": [-10, -30, -10], "max": [110, 110, 10]}, "resolution": 2.0},
    "safety": {"obstacle_clearance": 1.0, "separation": 5.0},
    "drone_defaults": {"v_max": 8.0, "a_max": 3.0},
    "obstacles": [{"type": "box", "min": [20, -12, -10], "max": [40, -3, 10]}],
    "drones": [{"id": "D0", "start": [0, 0, 0], "goal": [50, 50, 0]}],
}
"""An L-shaped path turning left at (50, 0) with a block 3 m beside its first leg (clearance 1 m)."""


def test_only_the_corridor_keeps_the_curve_off_an_obstacle_beside_a_bend():
    # an L-shaped path turning left at (50, 0); a block lies 3 m beside the first leg (clearance
    # 1 m). Through the corner at speed, a curve swings out along that leg and hits the block
    data = copy.deepcopy(CORNER)
    kept, free = _corridor_against_free_curve(data, [[0, 0, 0], [50, 0, 0], [50, 50, 0]])
    assert kept >= 1.0 - 1e-6
    assert free < 1.0  # the unconstrained curve through the same points at the same times


def test_same_input_same_trajectories(sanity_result):
    _, _, a = sanity_result
    _, _, b = _trajectories("sanity", paths_cfg=PathsConfig(level_path=False), method="minsnap")
    for x, y in zip(a.drones, b.drones):
        assert np.array_equal(x.breaks, y.breaks) and np.array_equal(x.coeffs, y.coeffs)


def test_samples_every_dt_from_departure_to_arrival(sanity_result):
    _, _, result = sanity_result
    t, p, v, a = result.samples(0)
    assert t[0] == result.drones[0].breaks[0] and t[-1] == result.drones[0].breaks[-1]
    assert np.allclose(np.diff(t)[:-1], 0.05)
    assert np.abs(v[[0, -1]]).max() <= 1e-6 and np.abs(a[[0, -1]]).max() <= 1e-6
    assert math.isfinite(result.drones[0].cost)


def test_small_window_in_a_wall_only_the_corridor_keeps_the_curve_out():
    # a wall at x in [98, 102] with an 8 m x 8 m window around (100, 100, 30); the path flies
    # straight through it and turns left 40 m later. Through the turn at speed, the unconstrained
    # curve swings sideways along the straight leg, into the wall beside the window
    w = 4.0
    data = {
        "name": "window",
        "world": {"bounds": {"min": [0, 0, 0], "max": [200, 200, 60]}, "resolution": 2.0},
        "safety": {"obstacle_clearance": 1.0, "separation": 5.0},
        "drone_defaults": {"v_max": 8.0, "a_max": 3.0},
        "obstacles": [
            {"type": "box", "min": [98, 0, 0], "max": [102, 100 - w, 60]},
            {"type": "box", "min": [98, 100 + w, 0], "max": [102, 200, 60]},
            {"type": "box", "min": [98, 100 - w, 0], "max": [102, 100 + w, 30 - w]},
            {"type": "box", "min": [98, 100 - w, 30 + w], "max": [102, 100 + w, 60]},
        ],
        "drones": [{"id": "D0", "start": [20, 100, 30], "goal": [140, 180, 30]}],
    }
    kept, free = _corridor_against_free_curve(data, [[20, 100, 30], [140, 100, 30], [140, 180, 30]])
    assert kept >= 1.0 - 1e-6
    assert free < 0.0  # the unconstrained curve goes into the wall


def test_time_term_trades_snap_for_time(sanity_result):
    scenario, sched, fast = sanity_result
    paths = plan_paths(scenario, PathsConfig(level_path=False))  # the paths of sanity_result
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    rho = 10.0
    slow = plan_trajectories(scenario, paths, conflicts, sched, TrajectoryConfig(method="minsnap", time_weight=rho))
    assert fast.stretch < slow.stretch < 4.0 and slow.verification.ok
    assert sum(t.cost for t in slow.drones) < sum(t.cost for t in fast.drones)
    # the chosen stretch minimises J1 a^-7 + rho T1 a, J1 the unconstrained cost and T1 the
    # flight time at the scheduled times (checked on the function itself), on the key points the
    # curves pass (the timetable's, and more along the arcs)
    tt = T.dense_on_arcs(paths, sched).timetable
    j1 = sum(closed_form(p, t)[1] for p, t in zip(tt.points, tt.t))
    t1 = float((tt.arrivals - tt.departures).sum())
    f = lambda a: j1 * a**-7 + rho * t1 * a  # noqa: E731
    assert f(slow.stretch) <= min(f(slow.stretch * 0.99), f(slow.stretch * 1.01))


def test_a_stiff_timetable_still_solves():
    # Drone D05 of `solver generate --kind forest --drones 50 --seed 1`: pieces from 0.02 s to
    # 1.5 s, so snap weights T^-7 spread over 10^13 and derivative rows over 10^6. Clarabel called
    # this feasible problem infeasible at every stretch until the rows were scaled and the weights'
    # spread bounded; the closed form here overshoots the speed limit eightfold.
    import json
    import math
    from pathlib import Path

    from solver.scenario import parse_scenario
    from solver.scenario.generate import generate
    from solver.stages import trajectory as tj

    data = json.loads((Path(__file__).parent.parent / "data" / "stiff_timetable.json").read_text())
    sc = parse_scenario(generate("forest", 50, None, 1))
    points, times = np.array(data["points"]), np.array(data["times"])
    cfg = tj.TrajectoryConfig()
    reach = sc.obstacle_clearance + math.sqrt(2.0) * cfg.max_deviation + 1e-6
    planes = tj.corridor_halfspaces(sc, points, reach)
    n = len(times) - 1
    problem = tj.corridor.DroneProblem(
        sc, data["drone"], points, times, cfg, np.full(n, cfg.samples_per_piece), np.full(n, cfg.max_deviation), planes
    )
    d = sc.drones[data["drone"]]
    closed_speed = np.linalg.norm(problem.smp.sv @ problem.closed, axis=1).max()
    assert closed_speed > 5 * d.v_max
    tr = problem.solve(4.0)
    assert tr is not None and tr.method == "qp"
    t = np.linspace(tr.breaks[0], tr.breaks[-1], 4000)
    assert np.linalg.norm(tr.evaluate(t, 1), axis=1).max() <= d.v_max * 1.01
    np.testing.assert_allclose(tr.evaluate(4.0 * times, 0), points, atol=1e-6)


def test_a_pair_still_too_close_gets_wider_boxes_and_a_new_schedule(monkeypatch):
    # the flown plan keeps the separation by construction; a violation is forced in the first
    # check, as if two drones had come 1 m too close between the schedule's samples: the stage
    # widens that pair's boxes, solves the schedule again and flies the new plan, verified
    scenario = load_scenario(DATA / "sanity.yaml")
    paths = plan_paths(scenario, PathsConfig())
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    real = T.checks.verify_all
    calls = []

    def verify_once_too_close(sc, trajs, dt, near=0.0):
        check = real(sc, trajs, dt, near)
        calls.append(1)
        if len(calls) > 1:
            return check
        a, b = sc.drone_ids[0], sc.drone_ids[1]
        row = ("separation", a, b, 1.0, 0.0, 0.0, 0.0, sc.separation - 1.0, sc.separation)
        from dataclasses import replace

        return replace(check, violations=(row,), close_pairs=((a, b, sc.separation - 1.0),))

    monkeypatch.setattr(T, "verify_all", verify_once_too_close)
    result = plan_trajectories(scenario, paths, conflicts, sched, TrajectoryConfig())
    assert result.repair_rounds == 1 and result.verification.ok
    (pair,) = result.widened
    assert pair[:2] == (scenario.drone_ids[0], scenario.drone_ids[1]) and pair[2] == pytest.approx(3.0)


def test_a_stretch_stopped_at_the_iteration_limit_is_counted(monkeypatch):
    """Clarabel stopped at its iteration limit on the first full QP: that stretch counts as
    infeasible (the search goes on to a longer one) and the count reaches the trajectory, its
    artifacts and the progress line, never silently."""
    import cvxpy as cp

    from solver.stages.trajectory.stage import summary as trajectory_summary
    from solver.stages.trajectory.stats import trajectory_stats

    real = cp.Problem.solve
    calls = {"n": 0}

    def starved(self, *args, **kwargs):  # the first two solves (working set, then full) get 1 iteration
        calls["n"] += 1
        if calls["n"] <= 2:
            kwargs["max_iter"] = 1
        return real(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", starved)
    data = copy.deepcopy(CORNER)
    scenario = parse_scenario(data)
    paths = make_pathset([[0, 0, 0], [50, 0, 0], [50, 50, 0]])
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    cfg = TrajectoryConfig(method="minsnap", workers=1)
    result = plan_trajectories(scenario, paths, conflicts, sched, cfg)
    assert result.verification.ok and result.drones[0].method == "qp"
    assert result.drones[0].iteration_limits == 1
    assert "1 stretches counted infeasible at Clarabel's iteration limit" in trajectory_summary(result)
    stats = trajectory_stats(result, scenario)
    assert stats["qp_iteration_limits"].tolist() == [1]


def test_a_drone_whose_smooth_flight_fails_its_own_check_flies_its_flight_delayed_like_the_others(monkeypatch):
    # the smooth flight of the first drone is broken on purpose (lifted out of the world): it
    # flies its time-optimal flight instead, delayed by the same H; the others stay smooth
    import solver.stages.trajectory as traj_mod

    real = traj_mod.smooth_flights

    def broken(scenario, trajs, *args):
        out, delay, windows = real(scenario, trajs, *args)
        lifted = out[0].coeffs.copy()
        lifted[:, 0, 2] += 1000.0
        out[0] = dataclasses.replace(out[0], coeffs=lifted)
        return out, delay, windows

    monkeypatch.setattr(traj_mod, "smooth_flights", broken)
    scenario, sched, result = _trajectories("sanity")
    _, _, flight = _trajectories("sanity", method="topp")
    assert result.verification.ok and result.delay > 0
    first = scenario.drones[0].id
    assert first in result.fallback and "bounds" in result.fallback
    assert result.drones[0].method == "topp" and all(tr.method == "smooth" for tr in result.drones[1:])
    np.testing.assert_allclose(result.drones[0].breaks, flight.drones[0].breaks + result.delay)
    assert [w[0] for w in result.windows] == [d.id for d in scenario.drones[1:]]


def _giving_way_with_a_deadline():
    """sanity planned without deadlines, and the scenario with a deadline 0.1 s after the
    arrival of the drone that gives way (it leaves late): ``(scenario, paths, conflicts,
    schedule, index, deadline)``."""
    scenario = load_scenario(DATA / "sanity.yaml")
    paths = plan_paths(scenario, PathsConfig())
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    sched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    k = int(np.argmax(sched.timetable.departures))
    deadline = float(sched.timetable.arrivals[k]) + 0.1
    drones = list(scenario.drones)
    drones[k] = dataclasses.replace(drones[k], latest_arrival=deadline)
    return dataclasses.replace(scenario, drones=tuple(drones)), paths, conflicts, sched, k, deadline


def test_a_deadline_the_smoothing_would_miss_is_met_by_solving_the_schedule_with_room_for_it():
    # B gives way in the plan and lands 0.1 s before its new deadline: its smooth flight would
    # land 0.27 s later; the schedule is solved again with the deadline early by what the
    # smoothing can add, and another drone gives way instead
    tight, paths, conflicts, sched, k, deadline = _giving_way_with_a_deadline()
    result = plan_trajectories(tight, paths, conflicts, sched, TrajectoryConfig())
    assert result.verification.ok and not result.fallback and result.delay > 0
    assert all(tr.method == "smooth" for tr in result.drones)
    assert result.drones[k].breaks[-1] <= deadline
    assert result.repair_rounds == 1


def test_without_rounds_left_for_the_room_the_verified_time_optimal_plan_is_handed_on():
    # the same deadline with no repair round: the schedule cannot be solved again, and the
    # time-optimal plan verified first is the answer, with the reason (never a failure)
    tight, paths, conflicts, sched, _, _ = _giving_way_with_a_deadline()
    result = plan_trajectories(tight, paths, conflicts, sched, TrajectoryConfig(repair_rounds=0))
    assert result.verification.ok and result.delay == 0.0 and "latest_arrival" in result.fallback
    assert all(tr.method == "topp" for tr in result.drones)
