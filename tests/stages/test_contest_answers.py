"""The 2023 Shenzhen Cup C answers to the digits a jury checks, against an oracle of the exact
geometry computed here: the shortest routes in closed form (tangents and the arc of the circle),
the line of sight sampled every 0.01 s, the least hold and the thresholds by bisection. The
oracle reproduces the published answers (Q1 466.36 s, Q2 350 sqrt(3) = 606.22 s, Q3 2092.8 m,
Q4 19.01 m/s); the toolkit must match it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from solver.pipeline import stage_configs
from solver.scenario import parse_scenario
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule
from solver.stages.study import StudyConfig, answer_row, run_study
from solver.stages.trajectory import TrajectoryConfig, plan_trajectories
from tests.stages.test_fixed_speed import R, V, contest

XA = -1000.0


def exact_route(x0: float, x1: float, up: bool, step: float = 1e-4) -> np.ndarray:
    """(n, 3) the shortest route from (x0, 0) to (x1, 0) round the circle on the upper (``up``)
    or lower side: the tangent from each station and the arc between the tangent points,
    sampled every ``step`` rad (vertices on the circle)."""
    sign = 1.0 if up else -1.0

    def tangent_angle(x: float) -> float:  # the tangent point's polar angle, upper side
        a = math.acos(R / abs(x))
        return math.pi - a if x < 0 else a

    t0, t1 = tangent_angle(x0), tangent_angle(x1)
    n = max(2, int(math.ceil(abs(t1 - t0) / step)) + 1)
    ang = np.linspace(t0, t1, n)
    ring = np.column_stack([R * np.cos(ang), sign * R * np.sin(ang), np.zeros(n)])
    return np.vstack([[x0, 0.0, 0.0], ring, [x1, 0.0, 0.0]])


def _length(w: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(w, axis=0), axis=1).sum())


def _at(w: np.ndarray, s: np.ndarray) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(w, axis=0), axis=1))])
    return np.stack([np.interp(s, arc, w[:, k]) for k in range(3)], axis=1)


def _blocked(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """The segment meets the closed disk (closed-form distance of the centre to the segment)."""
    d = pb - pa
    t = np.clip(-(pa[:, :2] * d[:, :2]).sum(axis=1) / np.maximum((d[:, :2] ** 2).sum(axis=1), 1e-12), 0, 1)
    return np.linalg.norm(pa[:, :2] + t[:, None] * d[:, :2], axis=1) <= R + 1e-9


def unseen(d_b: float, v_b: float, hold: float, dt: float = 0.01) -> bool:
    """A holds ``hold`` at its start (on the upper route), B flies the lower one at once: the
    line of sight stays blocked at every ``dt`` while both fly."""
    wa, wb = exact_route(XA, d_b, True), exact_route(d_b, XA, False)
    la, lb = _length(wa), _length(wb)
    t = np.arange(0.0, min(hold + la / V, lb / v_b), dt)
    return bool(_blocked(_at(wa, np.clip(V * (t - hold), 0, la)), _at(wb, np.minimum(v_b * t, lb))).all())


def least_hold(d_b: float, v_b: float) -> float:
    if unseen(d_b, v_b, 0.0):
        return 0.0
    lo, hi = 0.0, 400.0
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unseen(d_b, v_b, mid) else (mid, hi)
    return hi


def _threshold(lo: float, hi: float, waits) -> float:
    """The value where A starts or stops having to wait, by bisection (``waits(lo) != waits(hi)``)."""
    first = waits(lo)
    assert waits(hi) != first
    while hi - lo > 1e-4 * max(1.0, abs(lo)):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if waits(mid) == first else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def oracle():
    q1 = _length(exact_route(3500.0, XA, False)) / V
    hold = least_hold(3500.0, 10.0)
    q3 = _threshold(2000.0, 2200.0, lambda d: not unseen(d, 10.0, 0.0))
    q4 = _threshold(18.0, 20.0, lambda v: not unseen(3500.0, v, 0.0))
    return {"q1": q1, "q2": q1 + hold, "q3": q3, "q4": q4}


def test_the_oracle_gives_the_published_answers(oracle):
    assert oracle["q1"] == pytest.approx(466.36, abs=0.005)
    assert oracle["q2"] == pytest.approx(350 * math.sqrt(3), abs=0.01)
    assert oracle["q3"] == pytest.approx(2092.8, abs=0.5)
    assert oracle["q4"] == pytest.approx(19.01, abs=0.005)


def _flown(objective: str, cfg: TrajectoryConfig):
    sc = contest(objective=objective)
    paths = plan_paths(sc, PathsConfig())
    conflicts = find_conflicts(sc, paths, ConflictsConfig())
    sched = plan_schedule(sc, paths, conflicts, ScheduleConfig(objective=objective, compare=False))
    return sc, paths, plan_trajectories(sc, paths, conflicts, sched, cfg)


@pytest.mark.parametrize("objective", ["first_arrival", "makespan"])
def test_the_flown_answers_of_q1_and_q2_on_the_shortest_routes_are_the_exact_ones(oracle, objective):
    # Q1 does not search bent routes (the first to land flies its shortest route unheld); Q2
    # without the search is the published model
    sc, paths, traj = _flown(objective, TrajectoryConfig(bend_evaluations=0 if objective == "makespan" else 100))
    assert traj.verification.ok
    row = answer_row(sc, paths, traj.schedule)
    assert row["first_drone"] == "B" and row["giving_way"] == "A"
    assert row["first_arrival_s"] <= 466.37 and row["first_arrival_s"] == pytest.approx(oracle["q1"], abs=0.01)
    assert row["last_arrival_s"] <= 606.25 and row["last_arrival_s"] == pytest.approx(oracle["q2"], abs=0.02)
    # the answers are the flights: each drone lands when its trajectory ends
    assert [float(tr.breaks[-1]) for tr in traj.drones] == pytest.approx(
        [row["arrival_A"], row["arrival_B"]], abs=1e-9
    )


def test_q2_with_bent_routes_lands_before_the_published_answer_checked_on_the_exact_geometry(oracle):
    """The trajectory stage's search for bent routes (solver.stages.trajectory.bend) lands the later drone about
    5.7 s before 350 sqrt(3); the flown plan is checked here apart from the toolkit's verifier:
    the line of sight in closed form every 0.01 s, the distance to the centre, the speed and the
    curvature on the trajectories sampled every 0.01 s. (No plan lands before 600 s; the
    independent geometry of contest_wider_geometry reaches 600.443 s with drones riding the
    circle itself, which the toolkit's routes keep 1 cm off: docs/contest-2023c.md.)"""
    sc, paths, traj = _flown("makespan", TrajectoryConfig())
    assert traj.verification.ok
    row = answer_row(sc, paths, traj.schedule)
    assert 600.0 < row["last_arrival_s"] <= 600.6 < oracle["q2"] - 5
    assert row["first_arrival_s"] >= oracle["q1"] - 1e-6  # no drone beats its shortest route
    assert row["bent"] == "A B" and row["bend_A"] > 10 and row["bend_B"] > 10
    for d in ("A", "B"):  # arrival = hold + the flown length at speed
        assert row[f"arrival_{d}"] == pytest.approx(row[f"hold_{d}"] + row[f"length_{d}"] / V, abs=1e-6)
    t = np.arange(0.0, min(row["arrival_A"], row["arrival_B"]), 0.01)
    pos = [np.asarray(tr.evaluate(t, 0)) for tr in traj.drones]
    assert _blocked(pos[0], pos[1]).all()
    for tr in traj.drones:
        ts = np.arange(float(tr.breaks[0]), float(tr.breaks[-1]), 0.01)
        p, v, a = (np.asarray(tr.evaluate(ts, r)) for r in (0, 1, 2))
        assert np.linalg.norm(p[:, :2], axis=1).min() >= R - 1e-6
        speed = np.linalg.norm(v, axis=1)
        assert speed == pytest.approx(V, rel=1e-6)
        curvature = np.abs(v[:, 0] * a[:, 1] - v[:, 1] * a[:, 0]) / speed**3
        assert curvature.max() <= 1 / 30.0 * (1 + 1e-6)


def test_the_thresholds_of_q3_and_q4_are_within_a_thousandth_of_the_exact_ones(oracle):
    data = {
        "name": "c",
        "parameters": {"dB": 3500.0, "vB": 10.0},
        "world": {"dimension": 2, "bounds": {"min": [-2000, -2000], "max": [11000, 2000]}, "resolution": 10},
        "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
        "drone_defaults": {"motion": "fixed_speed", "speed": V, "min_turn_radius": 30.0,
                           "earliest_departure": 0.0, "latest_departure": 0.0},
        "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": R}],
        "couplings": [{"type": "line_of_sight_blocked", "drones": ["A", "B"], "obstacle": 0}],
        "objective": "makespan",
        "drones": [
            {"id": "A", "start": [XA, 0], "goal": ["${dB}", 0]},
            {"id": "B", "start": ["${dB}", 0], "goal": [XA, 0], "speed": "${vB}"},
        ],
        "study": {
            "objectives": [{"objective": "makespan", "label": "Q2"}],
            "sweeps": [
                {"label": "Q3", "parameter": "dB", "values": "2000:2200:200", "tolerance": 1},
                {"label": "Q4", "parameter": "vB", "values": "18:20:2", "tolerance": 0.01},
            ],
        },
    }
    configs, _ = stage_configs(["trajectory.bend_evaluations=0"])  # the thresholds only
    th = run_study(parse_scenario(data), configs, StudyConfig(workers=1)).thresholds.set_index("sweep")
    for label, exact in (("Q3", oracle["q3"]), ("Q4", oracle["q4"])):
        lo, hi = float(th.loc[label, "lo"]), float(th.loc[label, "hi"])
        assert abs(0.5 * (lo + hi) - exact) <= 1e-3 * exact, (label, lo, hi, exact)
        assert lo - 1e-3 * exact <= exact <= hi + 1e-3 * exact


def test_outside_the_model_both_drones_bending_land_by_600_44_s_which_the_verifier_accepts():
    """Q2 beyond the published answer: B rides the circle from 14.11 deg below the axis and A
    leaves it 14.12 deg above, each joined to its straight leg by a 30 m fillet, A holding
    118.70 s in 6 loiter loops. The plan (built by the independent geometry of
    ``contest_wider_geometry``) keeps the turning radius and stays hidden: the toolkit's own
    line-of-sight proof accepts it on samples every 0.01 s, and the later arrival is 600.443 s,
    5.8 s before 350 sqrt(3). (No plan lands before 600 s: at T/2 both drones are within 5 T of
    B's station, a ball that misses the disk when T < 600.)"""
    from solver.geometry import Cylinder
    from solver.verify import Motion, sight_check
    from tests.stages import contest_wider_geometry as g

    hold = 118.70074445 + 0.001
    pb = g.route_B(beta=np.radians(-14.11061049))
    pa = g.route_A(beta=np.radians(14.11638093), extra=g.loiter_at_start(g.SA, np.pi / 6, hold))
    assert pa.min_turn_radius() >= 30.0 - 1e-9 and pb.min_turn_radius() >= 30.0 - 1e-9
    assert pa.heading_continuity() < 1e-6 and pb.heading_continuity() < 1e-6
    assert max(pa.T, pb.T) == pytest.approx(600.443, abs=0.002)

    def motion(name, path):
        t = np.append(np.arange(0.0, path.T, 0.01), path.T)
        return Motion(name, t, np.column_stack([path.pos(t), np.zeros(len(t))]))

    a, b = motion("A", pa), motion("B", pb)
    disk = Cylinder((0.0, 0.0), R)
    depth, row = sight_check(a, b, disk)
    assert row is None, row
    for m in (a, b):  # outside the disk (the chords of the ridden arc dip by (0.1 m)^2 / 8R)
        assert disk.segment_distance(m.p[:-1], m.p[1:]).min() >= -1e-5
