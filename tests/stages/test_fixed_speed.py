"""Fixed-speed drones with a line-of-sight coupling: routes, schedule and trajectories, on the
2023 Shenzhen Cup geometry, against oracles computed here by dense sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.pipeline import Runner
from solver.scenario import load_scenario, parse_scenario
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, PathSet, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule
from solver.stages.trajectory import TrajectoryConfig, plan_trajectories
from solver.verify import Motion, sight_check

R, V, RMIN = 500.0, 10.0, 30.0


def contest(d_b: float = 3500.0, v_b: float = 10.0, objective: str = "first_arrival"):
    return parse_scenario(
        {
            "name": "c",
            "world": {"dimension": 2, "bounds": {"min": [-2000, -2000], "max": [11000, 2000]}, "resolution": 10},
            "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
            "drone_defaults": {"motion": "fixed_speed", "speed": V, "min_turn_radius": RMIN,
                               "earliest_departure": 0.0, "latest_departure": 0.0},
            "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": R}],
            "couplings": [{"type": "line_of_sight_blocked", "drones": ["A", "B"], "obstacle": 0}],
            "objective": objective,
            "drones": [
                {"id": "A", "start": [-1000, 0], "goal": [d_b, 0]},
                {"id": "B", "start": [d_b, 0], "goal": [-1000, 0], "speed": v_b},
            ],
        }
    )


def _at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    return np.stack([np.interp(s, arc, points[:, k]) for k in range(3)], axis=1)


def _sees(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Oracle: the segment p-q misses the open disk (closed-form point-segment distance)."""
    d = q - p
    t = np.clip(-(p[:, :2] * d[:, :2]).sum(axis=1) / np.maximum((d[:, :2] ** 2).sum(axis=1), 1e-12), 0, 1)
    closest = p[:, :2] + t[:, None] * d[:, :2]
    return np.linalg.norm(closest, axis=1) > R


def least_hold(wa: np.ndarray, wb: np.ndarray, va: float, vb: float, hi: float) -> float:
    """Oracle: the least hold of A at its start (B flying at once at full speed) that keeps the
    line of sight blocked at every 0.05 s, by bisection on the hold between 0 and a hold ``hi``
    that does (holding too long fails again: B would reach A's start while A is there)."""
    la = np.linalg.norm(np.diff(wa, axis=0), axis=1).sum()
    lb = np.linalg.norm(np.diff(wb, axis=0), axis=1).sum()

    def ok(w: float) -> bool:
        t = np.arange(0.0, min(w + la / va, lb / vb), 0.05)
        pa = _at(wa, np.clip(va * (t - w), 0, la))
        pb = _at(wb, np.minimum(vb * t, lb))
        return not _sees(pa, pb).any()

    lo = 0.0
    if ok(0.0):
        return 0.0
    assert ok(hi)
    while hi - lo > 0.01:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


@pytest.fixture(scope="module")
def solved():
    sc = contest()
    paths = plan_paths(sc, PathsConfig())
    conflicts = find_conflicts(sc, paths, ConflictsConfig())
    sched = plan_schedule(sc, paths, conflicts, ScheduleConfig())
    return sc, paths, conflicts, sched


def test_each_drone_gets_a_route_round_either_side_of_the_circle(solved):
    _, paths, _, _ = solved
    exact = math.sqrt(1000**2 - R**2) + math.sqrt(3500**2 - R**2) + R * (
        math.pi - math.acos(R / 1000) - math.acos(R / 3500)
    )
    for i in range(2):
        routes = paths.routes(i)
        assert len(routes) == 2
        ys = sorted(float(r[:, 1].max() + r[:, 1].min()) for r in routes)
        assert ys[0] < -400 and ys[1] > 400  # one below, one above
        for r in routes:  # the polylines of the arcs are a hair longer than the arcs
            length = np.linalg.norm(np.diff(r, axis=0), axis=1).sum()
            assert exact <= length <= exact * 1.0005


def test_the_schedule_puts_them_on_opposite_sides_and_a_gives_way_as_the_oracle_says(solved):
    sc, paths, _, sched = solved
    wa = paths.routes(0)[int(sched.routes[0])]
    wb = paths.routes(1)[int(sched.routes[1])]
    assert np.sign(wa[:, 1].sum()) != np.sign(wb[:, 1].sum())  # opposite sides of the circle
    tt = sched.timetable
    la, lb = tt.s[0][-1], tt.s[1][-1]
    assert tt.t[1][-1] == pytest.approx(lb / V, rel=1e-9)  # B flies straight through, lands first
    hold = tt.t[0][-1] - la / V
    oracle = least_hold(wa, wb, V, V, hold + 1.0)
    assert oracle > 100
    # conservative (the cover only grows the region) and within 0.5 % of the exact makespan
    assert hold >= oracle - 0.05
    assert tt.t[0][-1] <= (la / V + oracle) * 1.005
    # a fixed-speed drone flies at its speed after the hold: every later leg takes ds / v
    dt, ds = np.diff(tt.t[0])[1:], np.diff(tt.s[0])[1:]
    np.testing.assert_allclose(dt, ds / V, rtol=1e-9, atol=1e-9)


def test_the_same_side_only_is_infeasible():
    sc = contest()
    paths = plan_paths(sc, PathsConfig())
    # keep for B only the route on A's side of the circle
    a0 = paths.routes(0)[0]
    same = [r for r in paths.routes(1) if np.sign(r[:, 1].sum()) == np.sign(a0[:, 1].sum())]
    one = PathSet(paths.drone_ids, (a0, same[0]), (a0, same[0]), paths.expansions, paths.astar_cost, paths.time_s)
    conflicts = find_conflicts(sc, one, ConflictsConfig())
    from solver.errors import InfeasibleError

    with pytest.raises(InfeasibleError, match="line-of-sight"):
        plan_schedule(sc, one, conflicts, ScheduleConfig(compare=False))


def test_route_choice_equals_the_best_of_every_fixed_choice(solved):
    # oracle: solve each of the four route pairs alone and take the best
    sc, paths, _, sched = solved
    best = math.inf
    for ra in range(2):
        for rb in range(2):
            ways = (paths.routes(0)[ra], paths.routes(1)[rb])
            one = PathSet(paths.drone_ids, ways, ways, paths.expansions, paths.astar_cost, paths.time_s)
            try:
                r = plan_schedule(sc, one, find_conflicts(sc, one, ConflictsConfig()), ScheduleConfig(compare=False))
            except Exception:  # noqa: BLE001 - an infeasible pair is simply not a candidate
                continue
            best = min(best, r.stats.objective)
    assert sched.stats.objective == pytest.approx(best, rel=1e-9)


def test_the_trajectories_keep_speed_curvature_and_sight_and_pass_the_verifier(solved):
    sc, paths, conflicts, sched = solved
    traj = plan_trajectories(sc, paths, conflicts, sched, TrajectoryConfig())
    assert traj.verification.ok
    motions = []
    for i, d in enumerate(sc.drones):
        t, p, v, a = traj.samples(i)
        speed = np.linalg.norm(v, axis=1)
        np.testing.assert_allclose(speed, V, rtol=1e-6)
        kappa = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / speed**3
        assert kappa.max() <= (1 / RMIN) * (1 + 1e-4)
        np.testing.assert_allclose(p[0], d.start, atol=1e-9)
        np.testing.assert_allclose(p[-1], d.goal, atol=1e-9)
        # velocity against central differences of the positions (dt = 0.05 s)
        fd = (p[2:] - p[:-2]) / (t[2:] - t[:-2])[:, None]
        assert np.max(np.linalg.norm(fd - v[1:-1], axis=1)) < 0.05
        motions.append(Motion(d.id, t, p, v, a))
    # sight, by the oracle's own distance on the common samples
    t0, t1 = 0.0, min(m.t[-1] for m in motions)
    ts = np.arange(t0, t1, 0.05)
    assert not _sees(motions[0].position(ts), motions[1].position(ts)).any()
    # A holds at its start: loiter circles within 2 * 2 R_min of it
    hold = sched.timetable.t[0][1] - sched.timetable.t[0][0] - sched.timetable.s[0][1] / V
    early = motions[0].position(np.arange(0, hold, 0.5))
    assert np.linalg.norm(early - sc.drones[0].start, axis=1).max() <= 4 * RMIN + 1e-6


def test_the_sight_check_finds_a_pair_in_view():
    a = Motion("a", np.array([0.0, 1.0]), np.array([[-1000.0, 600, 0], [1000, 600, 0]]))
    b = Motion("b", np.array([0.0, 1.0]), np.array([[-1000.0, -600, 0], [1000, -600, 0]]))
    cyl = contest().obstacles[0]
    depth, row = sight_check(a, b, cyl)
    # the vertical segment at x passes the disk for |x| < 500 only: visible at the ends
    assert row is not None and row[0] == "line_of_sight" and depth == pytest.approx(-500.0, abs=1e-6)
    near = Motion("b", np.array([0.0, 1.0]), np.array([[-400.0, -600, 0], [400, -600, 0]]))
    close = Motion("a", np.array([0.0, 1.0]), np.array([[-400.0, 600, 0], [400, 600, 0]]))
    depth, row = sight_check(close, near, cyl)
    assert row is None and depth == pytest.approx(R - 400 * math.sqrt(1.0), abs=1e-6)


def test_a_short_hold_is_flown_as_a_bump_and_verifies():
    # B slightly faster: A must hold a few seconds only, less than one loiter circle
    sc = contest(v_b=19.0, objective="makespan")
    paths = plan_paths(sc, PathsConfig())
    conflicts = find_conflicts(sc, paths, ConflictsConfig())
    sched = plan_schedule(sc, paths, conflicts, ScheduleConfig(compare=False))
    hold = sched.timetable.t[0][1] - sched.timetable.t[0][0] - sched.timetable.s[0][1] / V
    assert 0 < hold < 2 * math.pi * RMIN / V
    # the bump itself, on the shortest routes (bent routes are test_contest_answers.py's)
    traj = plan_trajectories(sc, paths, conflicts, sched, TrajectoryConfig(bend_evaluations=0))
    assert traj.verification.ok and traj.drones[0].method == "dubins+bump"


def test_the_bundled_dataset_runs_to_the_trajectory(tmp_path):
    sc = load_scenario("data/shenzhen2023c.yaml")
    report = Runner(sc, tmp_path, log=None).run(until="trajectory")
    traj = report.results["trajectory"]
    assert traj.verification.ok
    samples = (tmp_path / "trajectory" / "samples.csv").read_text().splitlines()
    header = samples[0].split(",")
    rows = np.array([[float(x) for x in line.split(",")[1:]] for line in samples[1:]])
    v = rows[:, [header.index(c) - 1 for c in ("vx", "vy", "vz")]]
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 10.0, rtol=1e-6)


def test_a_shortest_route_outside_the_bounds_falls_back_without_a_crash():
    sc = contest()
    doc = sc.problem_document()
    doc["world"]["bounds"]["max"] = [11000, 500.2]  # the northern route leaves the world
    tight = parse_scenario(doc)
    paths = plan_paths(tight, PathsConfig())
    for i in range(2):
        for r in paths.routes(i):
            assert r[:, 1].max() <= 500.2 + 1e-9


def test_seeing_each_other_at_the_starts_is_refused_only_when_both_must_take_off_at_once():
    from solver.errors import InfeasibleError

    def pair(**window):
        return parse_scenario(
            {
                "name": "p",
                "world": {"dimension": 2, "bounds": {"min": [-1500, -800], "max": [1500, 800]}, "resolution": 10},
                "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
                "drone_defaults": {"motion": "fixed_speed", "speed": V, "min_turn_radius": RMIN, **window},
                "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": R}],
                "couplings": [{"type": "line_of_sight_blocked", "drones": ["A", "B"], "obstacle": 0}],
                "drones": [
                    {"id": "A", "start": [-1000, 0], "goal": [1000, 0]},
                    {"id": "B", "start": [-1000, 100], "goal": [1000, 100]},
                ],
            }
        )

    fixed = pair(earliest_departure=0.0, latest_departure=0.0)
    with pytest.raises(InfeasibleError, match="see each other at their starts"):
        find_conflicts(fixed, plan_paths(fixed, PathsConfig()), ConflictsConfig())
    free = pair()  # one may wait on the ground until the other is out of sight
    paths = plan_paths(free, PathsConfig())
    sched = plan_schedule(free, paths, find_conflicts(free, paths, ConflictsConfig()), ScheduleConfig(compare=False))
    assert sched.verification.ok and max(sched.timetable.departures) > 0


def test_a_pillar_smaller_than_the_turning_radius_is_rounded_at_the_radius():
    sc = parse_scenario(
        {
            "name": "p",
            "world": {"dimension": 2, "bounds": {"min": [-300, -300], "max": [300, 300]}, "resolution": 5},
            "safety": {"obstacle_clearance": 2.0, "separation": 0.0},
            "drone_defaults": {"motion": "fixed_speed", "speed": V, "min_turn_radius": RMIN},
            "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": 10}],
            "drones": [{"id": "A", "start": [-200, 0], "goal": [200, 0]}],
        }
    )
    paths = plan_paths(sc, PathsConfig())
    sched = plan_schedule(sc, paths, find_conflicts(sc, paths, ConflictsConfig()), ScheduleConfig(compare=False))
    traj = plan_trajectories(sc, paths, find_conflicts(sc, paths, ConflictsConfig()), sched, TrajectoryConfig())
    assert traj.verification.ok
    assert traj.verification.min_clearance >= RMIN - 10 - 1e-6  # it keeps the radius, not just the clearance


def test_the_sight_check_is_continuous_between_samples():
    # blocked at both samples, open mid-interval: the segment sweeps past the disk's edge
    cyl = contest().obstacles[0]
    pa = np.array([[422.0, -327, 0], [-799, -705, 0]])
    pb = np.array([[-516.0, -748, 0], [685, -294, 0]])
    assert _sees(pa[:1], pb[:1]).sum() == 0 and _sees(pa[1:], pb[1:]).sum() == 0  # blocked at both ends
    mid = 0.5 * (pa[:1] + pa[1:]), 0.5 * (pb[:1] + pb[1:])
    assert _sees(*mid).all()  # open half-way (by 19 m)
    a = Motion("a", np.array([0.0, 1.0, 2.0]), np.vstack([pa, pa[-1:]]))
    b = Motion("b", np.array([0.0, 1.0, 2.0]), np.vstack([pb, pb[-1:]]))
    depth, row = sight_check(a, b, cyl, dt=10.0)  # samples at 0 and 1 only
    assert depth == pytest.approx(-19.0, abs=1.0) and row is not None and row[0] == "line_of_sight"  # open by 19 m


@pytest.mark.parametrize("gap", [0.05, -0.01])
def test_the_sight_check_is_exact_where_the_segment_grazes_the_disk(gap):
    """One 1 s step (a segment sweeping past a disk) against dense sampling of the same motion:
    a disk 5 cm wider than the segment's farthest pass is proven blocked (a bound from the two
    samples alone cannot: each end moves some 1,300 m), and one 1 cm narrower is found open by 1 cm."""
    from solver.geometry import Cylinder

    pa = np.array([[422.0, -327, 0], [-799, -705, 0]])
    pb = np.array([[-516.0, -748, 0], [685, -294, 0]])
    s = np.linspace(0.0, 1.0, 400001)[:, None]
    seg_a, seg_b = pa[0] + s * (pa[1] - pa[0]), pb[0] + s * (pb[1] - pb[0])
    # the oracle: the largest distance of the segment from the centre over the step
    farthest = float((Cylinder((0.0, 0.0), 1.0).segment_distance(seg_a, seg_b) + 1.0).max())
    disk = Cylinder((0.0, 0.0), farthest + gap)
    a = Motion("a", np.array([0.0, 1.0]), pa)
    b = Motion("b", np.array([0.0, 1.0]), pb)
    depth, row = sight_check(a, b, disk, dt=10.0)
    if gap > 0:
        assert row is None and depth == pytest.approx(gap, abs=1e-3)
    else:
        assert row is not None and depth == pytest.approx(gap, abs=1e-3)


def test_the_flown_timetable_and_its_bounds_round_trip_through_the_artifacts(tmp_path):
    sc = contest(objective="makespan")
    few = ["trajectory.bend_evaluations=10"]  # enough tries for a bent plan, which is what is read back
    first = Runner(sc, tmp_path, few, log=None).run(until="trajectory").results["trajectory"]
    again = Runner(sc, tmp_path, few, log=None).run(until="trajectory").results["trajectory"]
    assert first.schedule.makespan < 606.0
    np.testing.assert_array_equal(again.schedule.own_times, first.schedule.own_times)
    for a, b in zip(first.schedule.timetable.t, again.schedule.timetable.t):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=1e-12)
    for a, b in zip(first.schedule.timetable.s, again.schedule.timetable.s):
        np.testing.assert_allclose(a, b, rtol=1e-15, atol=1e-9)
    # the bounds are the shortest flown curves' (the exact route: 4663.60 m plus the 1 cm disks' margin),
    # also when the routes flown are bent
    assert first.schedule.own_times == pytest.approx([466.3607, 466.3607], abs=1e-3)
