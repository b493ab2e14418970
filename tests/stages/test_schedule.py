"""Stage schedule: exact waits, serial swaps, optimality against enumeration, infeasibility.

Most tests fly straight lines without the controller's reserves (``EXACT``), where the
time-optimal flight is the textbook trapezoid: the oracle is written here in closed form."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from solver.errors import ConfigError, InfeasibleError, RunFailure
from solver.scenario import parse_scenario
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule
from solver.verify import rest_to_rest_time
from tests.conftest import bundled
from tests.oracles import make_pathset


def _scenario(paths, separation=10.0, v_max=10.0, a_max=5.0, extra=None, objective="makespan"):
    drones = []
    for k, w in enumerate(paths):
        d = {"id": f"D{k}", "start": list(map(float, w[0])), "goal": list(map(float, w[-1]))}
        d.update((extra or {}).get(k, {}))
        drones.append(d)
    return parse_scenario(
        {
            "name": "s",
            "world": {"bounds": {"min": [-200, -200, -200], "max": [200, 200, 200]}, "resolution": 10.0},
            "safety": {"obstacle_clearance": 0.0, "separation": separation},
            "drone_defaults": {"v_max": v_max, "a_max": a_max},
            "drones": drones,
            "objective": objective,
        }
    )


EXACT = {"speed_reserve": 0.0, "accel_reserve": 0.0}
"""No reserve: the plan flies at the drones' limits (the textbook answers)."""
ROOM = 1e-3
"""[s] the boxes are a few millimetres wider than the separation (room for the verifier's
samples, :func:`solver.stages.conflicts.model.sampling_room`): a wait is that much longer."""


def _cfg(**kw) -> ScheduleConfig:
    return ScheduleConfig(**{**EXACT, **kw})


def trapezoid_time(s, length, v, a):
    """Time at arc length ``s`` of the rest-to-rest trapezoid (or triangle) over ``length``."""
    s = np.asarray(s, dtype=float)
    if length >= v * v / a:
        total = length / v + v / a
        knee = v * v / (2 * a)
        mid = s / v + v / (2 * a)
        return np.where(s <= knee, np.sqrt(2 * s / a), np.where(s <= length - knee, mid, total - np.sqrt(2 * np.maximum(length - s, 0) / a)))
    total = 2 * math.sqrt(length / a)
    return np.where(s <= length / 2, np.sqrt(2 * s / a), total - np.sqrt(2 * np.maximum(length - s, 0) / a))


def _solve(polylines, cfg=None, **kw):
    cfg = cfg or _cfg()
    scenario = _scenario(polylines, **kw)
    paths = make_pathset(*polylines)
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    return scenario, conflicts, plan_schedule(scenario, paths, conflicts, cfg)


CROSS = ([[-50, 0, 0], [50, 0, 0]], [[0, -50, 0], [0, 50, 0]])


def test_crossing_drones_the_later_waits_exactly_the_computed_time():
    # box [40, 60]^2; the first reaches s = 60 at tau(60) = 60/10 + 10/(2*5) = 7 s; the other
    # may enter at s = 40 no earlier, then needs tau(60) = 7 s more to stop: arrival 14 s,
    # against its own least flight time T(100) = 100/10 + 10/5 = 12 s: a wait of exactly 2 s.
    _, _, r = _solve(CROSS)
    arrivals = sorted(r.timetable.arrivals)
    assert arrivals[0] == pytest.approx(12.0, abs=ROOM)
    assert arrivals[1] == pytest.approx(14.0, abs=ROOM)
    assert r.makespan_bound == pytest.approx(12.0)
    assert r.stats.status == "optimal" and r.verification.ok
    assert r.verification.min_separation >= 10.0 - 1e-6


def test_the_time_gap_adds_to_the_wait():
    _, _, r = _solve(CROSS, _cfg(time_gap=1.5))
    assert r.makespan == pytest.approx(15.5, abs=ROOM)


def test_head_on_swap_in_a_corridor_is_serial():
    _, c, r = _solve(([[0, 0, 0], [100, 0, 0]], [[100, 0, 0], [0, 0, 0]]))
    assert len(c) == 1 and c.a[0] == pytest.approx([0, 100]) and c.b[0] == pytest.approx([0, 100])
    T = rest_to_rest_time(100.0, 10.0, 5.0)
    assert r.makespan == pytest.approx(2 * T, abs=1e-5)
    first, second = np.argsort(r.timetable.arrivals)
    assert r.timetable.departures[second] == pytest.approx(r.timetable.arrivals[first], abs=1e-5)
    assert r.verification.ok


def test_strategy_none_shows_the_conflict_and_prioritized_resolves_it():
    _, _, r = _solve(CROSS, _cfg(strategy="none"))
    assert r.verification.count("separation") == 1 and r.makespan == pytest.approx(12.0)
    _, _, p = _solve(CROSS, _cfg(strategy="prioritized"))
    assert p.verification.ok and p.makespan == pytest.approx(14.0, abs=ROOM)
    rows = {row.strategy: row for row in p.comparison}
    assert set(rows) == {"milp", "prioritized", "baseline", "none"}
    assert rows["none"].separation_violations == 1 and rows["milp"].separation_violations == 0
    assert rows["baseline"].separation_violations == 0


def test_infeasible_deadlines_name_the_drones():
    with pytest.raises(
        InfeasibleError, match=r"deadlines of D0 \(latest_departure inf s, latest_arrival 13 s\), D1"
    ):
        _solve(CROSS, extra={0: {"latest_arrival": 13.0}, 1: {"latest_arrival": 13.0}})
    with pytest.raises(
        InfeasibleError, match=r"drone D1: even flying alone at full speed it cannot meet its window"
    ):
        _solve(CROSS, extra={1: {"latest_arrival": 11.0}})


def test_latest_departure_forces_the_order():
    # D0 must leave by t = 0 and D1 may not leave before t = 1: D0 passes first
    _, _, r = _solve(CROSS, extra={0: {"latest_departure": 0.0}, 1: {"earliest_departure": 1.0}})
    assert r.timetable.departures[0] == 0.0 and r.box_first[0] == 1
    assert r.timetable.departures[1] >= 1.0 - 1e-9 and r.verification.ok


def test_min_speed_keeps_a_drone_moving():
    # a least airborne speed: no dip or hover; the later one gives way by leaving later
    _, _, r = _solve(CROSS, extra={0: {"v_min": 8.0}, 1: {"v_min": 8.0}})
    assert all(not plan.holds for plan in r.plans)
    assert sorted(r.timetable.arrivals)[1] == pytest.approx(14.0, abs=ROOM)
    assert r.verification.ok


def _lp_for_order(scenario, conflicts, order, objective):
    """Independent LP for a fixed passing order on straight lines with departures only (each
    drone flies the trapezoid from its departure ``t_i``), solved with scipy's linprog: box
    ``(i, j)`` with i first needs ``t_i + T_i(a2) <= t_j + T_j(b1)``."""
    n = len(scenario.drones)
    lengths = [float(np.linalg.norm(np.array(d.goal) - np.array(d.start))) for d in scenario.drones]

    def tau(i, s):
        d = scenario.drones[i]
        return float(trapezoid_time(s, lengths[i], d.v_max, d.a_max))

    flight = [tau(i, lengths[i]) for i in range(n)]
    A, b = [], []
    for bx, first in enumerate(order):
        i, j = (int(x) for x in conflicts.pairs[bx])
        (a1, a2), (b1, b2) = conflicts.a[bx], conflicts.b[bx]
        row = np.zeros(n + 1)
        if first:  # t_i + tau_i(a2) <= t_j + tau_j(b1)
            row[i], row[j] = 1, -1
            A.append(row)
            b.append(tau(j, b1) - tau(i, a2))
        else:
            row[j], row[i] = 1, -1
            A.append(row)
            b.append(tau(i, a1) - tau(j, b2))
    bounds = [(d.earliest_departure, None) for d in scenario.drones] + [(None, None)]
    for i in range(n):  # makespan variable above every arrival
        row = np.zeros(n + 1)
        row[i], row[n] = 1, -1
        A.append(row)
        b.append(-flight[i])
    costs = []
    if objective == "makespan":
        c = np.zeros(n + 1)
        c[n] = 1.0
        costs, offset = [c], 0.0
    elif objective == "total_time":  # flight times are fixed: departures do not change them
        costs, offset = [np.zeros(n + 1)], float(sum(flight))
    else:  # first arrival: the least over drones of the earliest each can land
        for i in range(n):
            c = np.zeros(n + 1)
            c[i] = 1.0
            costs.append((c, flight[i]))
    best = math.inf
    for item in costs:
        c, off = item if isinstance(item, tuple) else (item, offset)
        res = linprog(c, A_ub=np.array(A), b_ub=np.array(b), bounds=bounds, method="highs")
        if res.status == 0:
            best = min(best, res.fun + off)
    return best


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("objective", ["makespan", "total_time", "first_arrival"])
def test_milp_is_optimal_against_enumerating_every_order(seed, objective):
    rng = np.random.default_rng(seed)
    for _ in range(100):
        polylines = []
        for _k in range(3):
            a = rng.uniform(-80, 80, size=2)
            b = -a + rng.uniform(-30, 30, size=2)
            polylines.append([[a[0], a[1], 0.0], [b[0], b[1], 0.0]])
        scenario = _scenario(
            polylines,
            separation=15.0,
            objective=objective,
            extra={
                k: {"v_max": float(rng.uniform(6, 14)), "earliest_departure": float(rng.uniform(0, 5))}
                for k in range(3)
            },
        )
        conflicts = find_conflicts(scenario, make_pathset(*polylines), ConflictsConfig())
        if 1 <= len(conflicts) <= 5:
            break
    cfg = _cfg(mip_gap=0.0, holds=False, key_snap=0.0)
    result = plan_schedule(scenario, make_pathset(*polylines), conflicts, cfg)
    best = min(
        _lp_for_order(scenario, conflicts, order, objective)
        for order in itertools.product([True, False], repeat=len(conflicts))
    )
    assert result.stats.objective == pytest.approx(best, rel=1e-6, abs=1e-5)
    assert result.verification.ok


def test_cbc_and_highs_agree():
    _, _, h = _solve(CROSS)
    _, _, c = _solve(CROSS, _cfg(solver="cbc"))
    # CBC's model keeps 1e-5 s of margin per constraint against its six-decimal output
    assert h.stats.objective == pytest.approx(c.stats.objective, abs=1e-3)
    assert c.stats.solver == "cbc" and math.isnan(c.stats.best_bound)


def test_bad_objective_setting_is_refused():
    with pytest.raises(ConfigError, match=r"'makespam' is not an objective \(did you mean 'makespan'\?\)"):
        ScheduleConfig(objective="makespam")
    assert ScheduleConfig(objective="total_time:1,makespan:2").objective == "makespan:2,total_time:1"


@pytest.mark.parametrize("name", ["sanity", "city", "swap", "plane"])
@pytest.mark.parametrize("strategy", ["milp", "prioritized"])
def test_bundled_datasets_get_a_verified_timetable(name, strategy):
    scenario, paths, conflicts = bundled(name)
    r = plan_schedule(scenario, paths, conflicts, ScheduleConfig(strategy=strategy, compare=False))
    assert r.verification.count("separation") == 0 and r.verification.count("clearance") == 0
    assert r.verification.ok
    assert r.makespan >= r.makespan_bound - 1e-9
    again = plan_schedule(scenario, paths, conflicts, ScheduleConfig(strategy=strategy, compare=False))
    for a, b in zip(r.timetable.t, again.timetable.t):
        assert np.array_equal(a, b)


def test_a_search_stopped_at_its_limit_uses_its_incumbent_and_says_so():
    # a node limit stops HiGHS at the same point on any machine, where a time limit would not
    from solver.scenario.generate import generate
    from solver.stages.schedule.stage import summary

    scenario = parse_scenario(generate("swap", 10, None, 1))
    paths = plan_paths(scenario, PathsConfig(flight_levels=False))  # (one level: a harder search)
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    full = plan_schedule(scenario, paths, conflicts, ScheduleConfig(compare=False))
    assert full.stats.status == "optimal" and full.stats.gap <= ScheduleConfig().mip_gap
    stopped = plan_schedule(scenario, paths, conflicts, ScheduleConfig(node_limit=1, compare=False))
    st = stopped.stats
    assert st.status == "node_limit"
    assert st.best_bound <= full.makespan + 1e-6 <= st.objective + 2e-6  # HiGHS's bound holds
    assert st.objective > full.makespan + 0.1  # one node does not find the optimum here
    assert st.gap == pytest.approx((st.objective - st.best_bound) / st.objective) and st.gap > 0.01
    assert stopped.makespan == pytest.approx(st.objective)
    assert stopped.verification.ok  # whatever the solver's state, the plan is verified
    assert "milp (highs) node limit reached: the best timetable found is used" in summary(stopped)
    again = plan_schedule(scenario, paths, conflicts, ScheduleConfig(node_limit=1, compare=False))
    for a, b in zip(stopped.timetable.t, again.timetable.t):
        np.testing.assert_array_equal(a, b)


def test_first_arrival_lands_one_drone_as_early_as_it_can_alone():
    scenario, paths, conflicts = bundled("swap")  # every path crosses every other
    first = plan_schedule(scenario, paths, conflicts, _cfg(objective="first_arrival", compare=False))
    alone = float(np.min(first.earliest + first.own_times))
    assert first.timetable.arrivals.min() == pytest.approx(alone, abs=1e-6)
    assert first.stats.objective == pytest.approx(alone, abs=1e-6) and first.verification.ok
    makespan = plan_schedule(scenario, paths, conflicts, _cfg(compare=False))
    # (within two quanta of the model's grid of 2^-20 s, on which each model rounds outward)
    assert makespan.timetable.arrivals.min() >= first.timetable.arrivals.min() - 2e-6
    assert first.makespan >= makespan.makespan - 1e-9


def test_ctrl_c_stops_a_highs_solve_at_once():
    """Not a speed test: a plain ``run()`` holds SIGINT until HiGHS returns (here its 60 s
    limit); the solver thread lets it through, and the solve is cancelled."""
    import os
    import random
    import signal
    import threading
    import time

    import pulp

    from solver.stages.schedule import HiGHS

    rng = random.Random(1)
    n = 300
    model = pulp.LpProblem("knapsacks", pulp.LpMaximize)
    x = [model.add_variable(f"x{i}", cat=pulp.LpBinary) for i in range(n)]
    model += pulp.lpSum(rng.randint(1000, 2005) * v for v in x)
    for k in range(20):
        model += pulp.lpSum(rng.randint(1000, 2000) * v for v in x) <= 150000 + k
    # a test run started in the background of a script inherits SIGINT ignored
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            model.solve(HiGHS({}, msg=False, timeLimit=60, threads=1))
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert time.perf_counter() - t0 < 30  # cancelled, not run to its 60 s limit


def test_a_hold_before_the_second_conflict_lets_the_first_pass_on_time():
    # X flies west to east; P crosses its path early (at x = -60) just after X passes, Q late
    # (at x = 60) just before X gets there. Leaving 1 s later lets Q pass, but then P has to
    # wait too; a dip of 1 s between the two (the cruise at 10 m/s down to
    # 10 - sqrt(1 * 5 * 10) m/s and back, which loses (v - v')^2 / (a v) = 1 s) delays X only
    # where it must. Oracle: the sum of arrivals by hand, 23 + 13 + 22 s against 23 + 14 + 22 s.
    lines = ([[-100, 0, 0], [100, 0, 0]], [[-60, -50, 0], [-60, 50, 0]], [[60, 50, 0], [60, -50, 0]])
    extra = {1: {"earliest_departure": 1.0}, 2: {"earliest_departure": 10.0}}
    results = {}
    for holds in (True, False):
        cfg = _cfg(holds=holds, objective="sum_of_arrivals", compare=False)
        _, _, results[holds] = _solve(lines, cfg, extra=extra)
        assert results[holds].verification.ok
    assert results[True].stats.objective == pytest.approx(58.0, abs=3 * ROOM)
    assert results[False].stats.objective == pytest.approx(59.0, abs=3 * ROOM)
    (dip,) = results[True].plans[0].holds
    assert dip.hover == 0.0 and dip.loss == pytest.approx(1.0, abs=ROOM)
    assert math.sqrt(dip.cap) == pytest.approx(10 - math.sqrt(50.0 * dip.loss), abs=1e-6)
    assert results[True].timetable.departures[0] == 0.0  # it left on time


def test_a_follower_trails_at_the_separation_where_one_box_makes_it_wait_out_the_stretch():
    # A and B fly the same line the same way, B starting 5 m behind A, separation 10 m. By hand:
    # with the same profile, B keeps 10 m from A when A has gained 5 m by B's departure, and the
    # binding moments are A's take-off and landing, where it covers 1/2 a delta^2 in delta: so
    # B leaves delta = sqrt(2 * 5 / a) after A. The staircase's strips of width w allow a gap of
    # up to 10 + w, delta <= sqrt(2 (5 + w) / a); one box makes B wait until A has left the line.
    lines = ([[-150, 0, 0], [150, 0, 0]], [[-155, 0, 0], [145, 0, 0]])
    a = 5.0
    exact = math.sqrt(2 * 5.0 / a)
    for strip in (2.5, 0.5):
        scenario = _scenario(lines)
        paths = make_pathset(*lines)
        conflicts = find_conflicts(scenario, paths, ConflictsConfig(strip=strip))
        r = plan_schedule(scenario, paths, conflicts, _cfg(compare=False, key_snap=0.0))
        delta = float(np.ptp(r.timetable.departures))
        room = 2 * a * 0.05**2 / 8 + 1e-4  # the boxes' room for the verifier's samples
        assert exact - 1e-6 <= delta <= math.sqrt(2 * (5.0 + strip + room) / a) + 1e-5
        assert r.verification.ok and r.verification.min_separation >= 10.0 - 1e-6
    scenario = _scenario(lines)
    box = find_conflicts(scenario, make_pathset(*lines), ConflictsConfig(cover="box"))
    one = plan_schedule(scenario, make_pathset(*lines), box, _cfg(compare=False))
    assert float(np.ptp(one.timetable.departures)) > 25.0  # it waits for A to clear the stretch


def test_a_least_speed_the_corners_cannot_keep_is_said_not_called_infeasible():
    # an L-shaped polyline stops at its corner: a drone with a least speed cannot fly it as the
    # toolkit models it, and the run says so (status 4), without claiming there is no solution

    lines = ([[-50, 0, 0], [0, 0, 0], [0, 50, 0]],)
    scenario = _scenario(lines, extra={0: {"v_min": 3.0}})
    paths = make_pathset(*lines)
    with pytest.raises(RunFailure, match=r"drone D0 \(route 0\): its path has a corner no arc fits"):
        plan_schedule(scenario, paths, find_conflicts(scenario, paths, ConflictsConfig()), _cfg())


def test_a_baseline_that_misses_a_deadline_is_a_row_without_a_plan():
    # the head-on swap in a corridor: the baseline sends D0 first (the same flight time, so by id)
    # and D1 after it, which misses D1's latest arrival; the MILP sends D1 first. The baseline
    # only gave up (its row says not_found), it proved nothing.
    lines = ([[0, 0, 0], [100, 0, 0]], [[100, 0, 0], [0, 0, 0]])
    T = rest_to_rest_time(100.0, 10.0, 5.0)
    _, _, r = _solve(lines, _cfg(), extra={1: {"latest_arrival": T + 1.0}})
    rows = {row.strategy: row for row in r.comparison}
    assert r.verification.ok and r.timetable.arrivals[1] <= T + 1.0
    assert rows["baseline"].status == "not_found" and math.isnan(rows["baseline"].makespan)


# ----------------------------------------------------------------------------------------------
# Same plan on any processor: the MILP's data on a grid (solver.stages.schedule.problem.QUANTUM)
# ----------------------------------------------------------------------------------------------


def _ulps(x, seed: int):
    """``x`` moved by -4 to 4 ulps, as another processor's arithmetic moves it: the same value
    always by the same amount (a number computed once and used twice stays one number)."""
    x = np.asarray(x, dtype=float)
    return x * (1.0 + ((x.view(np.int64) * (seed + 7919)) % 9 - 4) * 2.0**-52)


def _plan_with_noise(scenario, paths, conflicts, seed):
    import dataclasses

    from solver.stages.schedule import make_problem
    from solver.stages.schedule.strategies import run_strategy

    if seed is not None:
        conflicts = dataclasses.replace(conflicts, a=_ulps(conflicts.a, seed), b=_ulps(conflicts.b, seed))
    prob = make_problem(scenario, paths, conflicts, ScheduleConfig(compare=False))
    if seed is not None:
        for k, tm in prob.timings.items():
            prob.timings[k] = dataclasses.replace(tm, tau=_ulps(tm.tau, seed))
    chosen, first, _ = run_strategy(prob, "milp")
    n = len(scenario.drones)
    return [chosen[i].route for i in range(n)], first, np.array([chosen[i].departure for i in range(n)])


@pytest.mark.parametrize("name", ["city", "plane-separation-x0.75"])
def test_the_timetable_does_not_move_with_the_last_bits_of_its_data(name):
    # Another processor computes the flights a few ulps away (BLAS kernels, SIMD, FMA). Without
    # the grid, such noise moved these plans to other, equally good ones in 7 and 8 draws of 8
    # (routes and passing orders; the plane variant is the one that differed between two
    # machines, issue 31); on the grid, the MILP gets the same numbers.
    if name == "city":
        scenario, paths, conflicts = bundled("city")
    else:
        from solver.scenario.variants import Assignment, make_variant

        base, _, _ = bundled("plane")
        scenario, _ = make_variant(base, [Assignment("safety.separation", "x0.75")])
        scenario = scenario.buffered(0.75, 0.0)  # the clearance buffer the safety stage sizes
        paths = plan_paths(scenario, PathsConfig())
        conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    routes, first, departures = _plan_with_noise(scenario, paths, conflicts, None)
    for seed in range(4):
        r, f, d = _plan_with_noise(scenario, paths, conflicts, seed)
        assert r == routes, f"draw {seed}: routes {r}, without noise {routes}"
        assert np.array_equal(f, first), f"draw {seed}: {np.count_nonzero(f != first)} passing orders moved"
        assert np.allclose(d, departures, rtol=0.0, atol=1e-9)


def test_the_grid_rounds_outward_and_leaves_grid_numbers_alone():
    from solver.stages.schedule.problem import QUANTUM, on_grid

    x = np.array([0.0, 5.0, 82.93420699454346, 1e4 / 3.0])
    assert np.array_equal(on_grid(x[:2]), x[:2])  # user times like 5 s stay exact
    up, down = on_grid(x, 1), on_grid(x, -1)
    assert np.all(up > x) and np.all(down < x)
    assert np.all(up - x <= 1.5 * QUANTUM) and np.all(x - down <= 1.5 * QUANTUM)
    assert np.all(np.abs(on_grid(x) - x) <= 0.5 * QUANTUM)
    q = on_grid(x) / QUANTUM
    assert np.array_equal(q, np.round(q))  # multiples of the grid, exactly
    assert isinstance(on_grid(1.0), float)


def test_a_deadline_at_the_least_flight_time_still_gets_its_timetable():
    # The grid makes the model later by a microsecond or two; a drone whose deadline is its least
    # flight time exactly must still be planned (the exact model), not called infeasible.
    from solver.stages.schedule import make_problem

    def scenario(latest=None, **extra):
        d = {"id": "A", "start": [-100.0, 0.0, 0.0], "goal": [100.0, 0.0, 0.0], "earliest_departure": 0.7}
        if latest is not None:
            d["latest_arrival"] = latest
        d.update(extra)
        return parse_scenario({
            "name": "s",
            "world": {"bounds": {"min": [-200, -200, -200], "max": [200, 200, 200]}, "resolution": 10.0},
            "safety": {"obstacle_clearance": 0.0, "separation": 10.0},
            "drone_defaults": {"v_max": 10.0, "a_max": 5.0},
            "drones": [d],
        })

    free = scenario()
    paths = plan_paths(free, PathsConfig())
    conflicts = find_conflicts(free, paths, ConflictsConfig())
    least = make_problem(free, paths, conflicts, ScheduleConfig(compare=False)).durations[0]
    for slack in (0.0, 1e-6):
        tight = scenario(0.7 + least + slack)
        result = plan_schedule(tight, paths, conflicts, ScheduleConfig(compare=False))
        assert result.timetable.t[0][0] >= 0.7
        assert result.timetable.t[0][-1] <= 0.7 + least + slack + 1e-9
    with pytest.raises(InfeasibleError, match="latest_arrival"):
        plan_schedule(scenario(0.7 + least - 1e-4), paths, conflicts, ScheduleConfig(compare=False))


def test_later_prioritized_passes_place_first_who_waited_and_never_do_worse_than_the_first(monkeypatch):
    from solver.scenario.generate import generate
    from solver.stages.schedule import strategies

    # the passes alone: keeping one sense round the pillar gives this swap's optimum at once
    # (tests/stages/test_senses.py)
    monkeypatch.setattr(strategies, "one_sense_routes", lambda prob, allowed: [])
    sc = parse_scenario(generate("swap", 8, None, 1))
    paths = plan_paths(sc, PathsConfig(workers=1, flight_levels=False))  # (one level: passes differ)
    conflicts = find_conflicts(sc, paths, ConflictsConfig())
    one, three = (
        plan_schedule(sc, paths, conflicts, ScheduleConfig(strategy="prioritized", priority_passes=k, compare=False))
        for k in (1, 3)
    )
    best = plan_schedule(sc, paths, conflicts, ScheduleConfig(compare=False))
    assert one.verification.ok and three.verification.ok
    # every pass's plan is a solution of the whole MILP, so never below its optimum; on this
    # swap the first pass (longest flight first) makes a drone wait 1.7 s that the second avoids
    assert best.stats.status == "optimal"
    assert best.makespan - 1e-6 <= three.makespan < one.makespan - 1.0
    assert three.stats.solves > one.stats.solves


def _off_polyline(points, polyline) -> float:
    """Largest distance [m] of ``points`` (k, 3) from the polyline (m, 3), by dense sampling."""
    t = np.linspace(0.0, 1.0, 2001)[:, None, None]
    dense = (polyline[:-1][None] + t * np.diff(polyline, axis=0)[None]).reshape(-1, 3)
    return max(float(np.min(np.linalg.norm(dense - p, axis=1))) for p in points)


def test_the_baseline_is_flown_and_verified_on_its_shortened_grid_path_also_when_resumed(tmp_path):
    from solver.pipeline.runner import Runner
    from solver.scenario import load_scenario
    from solver.stages.paths.shorten import shorten
    from tests.conftest import DATA

    sc = load_scenario(DATA / "swap.yaml")
    settings = ["schedule.strategy=baseline", "safety.margin=0"]
    first = Runner(sc, tmp_path, settings, log=None).run(until="trajectory").results
    paths, sched, traj = first["paths"], first["schedule"], first["trajectory"]
    assert sched.verification.ok and traj.verification.ok
    rows = {row.strategy: row for row in sched.comparison}
    assert rows["baseline"].clearance_violations == 0 and rows["baseline"].separation_violations == 0
    moved = 0
    for i in range(len(sc.drones)):
        pulled = shorten(paths.grid_paths[i], sc.obstacles, sc.obstacle_clearance)
        moved += _off_polyline(pulled, paths.routes(i)[0]) > 1.0  # the route is not the baseline's path
        d = sc.drones[i]
        a, sigma = d.a_max, 2 * d.a_max / d.j_max  # the smoothing's widest window
        _, p, _, _ = traj.samples(i)
        assert _off_polyline(p[::10], pulled) <= a * sigma**2 / 2  # the moving average's bound
    assert moved
    import shutil

    shutil.rmtree(tmp_path / "trajectory")  # flown again from the schedule's artifacts
    again = Runner(sc, tmp_path, settings, log=None).run(until="trajectory").results["trajectory"]
    for a, b in zip(traj.drones, again.drones):
        np.testing.assert_array_equal(a.breaks, b.breaks)
        np.testing.assert_array_equal(a.coeffs, b.coeffs)


@pytest.mark.parametrize("case", ["prioritized start", "route rounds"])
def test_the_solves_share_one_time_budget_even_when_each_runs_to_its_limit(monkeypatch, case):
    # a clock that moves only when a MILP is solved: by that solve's whole limit for a MILP of
    # several drones (the worst case, whatever this machine's speed), by a second for a placement
    # of one drone (the prioritized passes; the longest on the 100-drone forest took 1.9 s). The
    # stage's solves then end within the first 90 % of its time_limit, counted from the stage's
    # start (plus the least limit of those begun after it ran out).
    from solver.scenario.generate import generate
    from solver.stages.schedule import highs, milp, place, problem, reinsert, strategies

    class Clock:
        now = 0.0

        @classmethod
        def perf_counter(cls) -> float:
            return cls.now

    solve = milp._build_and_solve
    limits = []

    def solve_to_the_limit(prob, free, fixed, who, orders, start, budget, allowed, rnd):
        out = solve(prob, free, fixed, who, orders, start, budget, allowed, rnd)
        since, limit = budget
        limit -= Clock.now - since
        limits.append((Clock.now, limit))
        Clock.now += limit if len(free) > 1 else min(limit, 1.0)
        return out

    monkeypatch.setattr(problem, "time", Clock)
    monkeypatch.setattr(strategies, "time", Clock)
    monkeypatch.setattr(milp, "time", Clock)
    monkeypatch.setattr(highs, "time", Clock)
    monkeypatch.setattr(milp, "_build_and_solve", solve_to_the_limit)
    # every placement by the MILP (the sweep places a multirotor in milliseconds, off this clock)
    monkeypatch.setattr(place, "applies", lambda prob, i: False)
    monkeypatch.setattr(reinsert, "time", Clock)
    monkeypatch.setattr(reinsert, "SURE_ROUNDS", 0)  # (those are made past the budget)
    if case == "prioritized start":  # over warm_start passing orders: one model from the prioritized plan
        scenario = parse_scenario(generate("swap", 12, 1, 3))
        paths = plan_paths(scenario, PathsConfig())
        conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    else:  # two routes a drone: round 1 on route 0, round 2 on every route
        scenario, paths, conflicts = bundled("swap")
    budget, before = 20.0, 3.0  # the stage began 3 s before (its bound)
    cfg = ScheduleConfig(time_limit=budget, compare=False)
    r = plan_schedule(scenario, paths, conflicts, cfg, started=-before)
    assert r.verification.ok
    end = (1 - problem.AFTER_SHARE) * budget - before  # the rest is for what follows the solves
    late = [limit for began, limit in limits if began >= end - 1e-9]
    assert Clock.now <= end + problem.LEAST_LIMIT * len(late) + 1e-9
    assert len(late) <= 2 and len(limits) >= 2  # the budget was shared among several solves


def test_the_baseline_computed_aside_gives_the_row_computed_here(monkeypatch):
    from solver.scenario.generate import generate
    from solver.stages.schedule import plan

    scenario = parse_scenario(generate("swap", plan.ASIDE_DRONES, None, 2))
    paths = plan_paths(scenario, PathsConfig())
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    pools = []
    pool = plan.process_pool
    monkeypatch.setattr(plan, "process_pool", lambda *a, **k: pools.append(a) or pool(*a, **k))
    aside = plan_schedule(scenario, paths, conflicts, ScheduleConfig())
    assert pools == [(1, "schedule.workers", "fork")]  # it was computed aside
    here = plan_schedule(scenario, paths, conflicts, ScheduleConfig(workers=1))
    rows = [{r.strategy: r for r in result.comparison}["baseline"] for result in (aside, here)]
    assert rows[0].status == "feasible" and rows[0].separation_violations == 0
    assert dataclasses.replace(rows[0], solve_time_s=0.0) == dataclasses.replace(rows[1], solve_time_s=0.0)


def test_every_placement_of_the_first_prioritized_pass_gets_a_whole_time_limit(monkeypatch):
    # the first pass makes the plan: its placements are never cut to what is left of a spent
    # budget (the stage began long ago here), the later passes' are (an even share, at least
    # the least limit), and they are dropped where that stops one short
    import time

    from solver.stages.schedule import make_problem, milp, place, strategies

    solve = milp._build_and_solve
    given = []

    def record(prob, free, fixed, who, orders, start, budget, allowed, rnd):
        given.append(budget[1])
        return solve(prob, free, fixed, who, orders, start, budget, allowed, rnd)

    monkeypatch.setattr(milp, "_build_and_solve", record)
    monkeypatch.setattr(place, "applies", lambda prob, i: False)  # the MILP places them
    scenario = _scenario(CROSS)
    paths = make_pathset(*CROSS)
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    prob = make_problem(scenario, paths, conflicts, _cfg(strategy="prioritized", time_limit=30.0),
                        started=time.perf_counter() - 1000.0)
    plans, _, _ = strategies._prioritized_pass(prob, strategies.priority(prob), None, None)
    assert given == [30.0, 30.0]  # both placements, a whole limit each
    assert max(p.arrival for p in plans.values()) == pytest.approx(14.0, abs=ROOM)
    given.clear()
    strategies._prioritized_pass(prob, strategies.priority(prob), None, time.perf_counter())
    assert given and all(limit < 30.0 for limit in given)  # a later pass: what is left


def test_the_neighbourhood_search_lowers_a_stopped_milp_s_makespan_and_keeps_its_bound():
    # a node limit of 1 stops the MILP short (76.30 s against an optimum of 72.60 s); the last
    # drone and those it waits for, solved again with the others fixed, land it earlier
    from solver.scenario.generate import generate

    scenario = parse_scenario(generate("swap", 10, None, 1))
    paths = plan_paths(scenario, PathsConfig(flight_levels=False))  # (one level: a harder search)
    conflicts = find_conflicts(scenario, paths, ConflictsConfig())
    stopped = plan_schedule(scenario, paths, conflicts, ScheduleConfig(node_limit=1, compare=False))
    searched = plan_schedule(scenario, paths, conflicts, ScheduleConfig(node_limit=1, lns_size=4, compare=False))
    assert searched.verification.ok and searched.stats.status == "node_limit"
    assert searched.makespan < stopped.makespan - 0.5
    assert searched.stats.best_bound == stopped.stats.best_bound <= searched.makespan  # the MILP's bound
    assert searched.stats.gap == pytest.approx((searched.makespan - searched.stats.best_bound) / searched.makespan)


def test_highs_gets_what_is_left_of_its_deadline_as_it_starts():
    # the time limit HiGHS runs with is the deadline less the moment it starts (PuLP's passing
    # the model over counts), and at least the least limit once the deadline has passed
    import time

    import pulp

    from solver.stages.schedule.highs import make_solver

    def limit_run(deadline):
        model = pulp.LpProblem("t", pulp.LpMinimize)
        x = pulp.LpVariable("x", 0, 10, cat=pulp.LpInteger)
        model += x
        model += x >= 2
        model.solve(make_solver(ScheduleConfig(), 100.0, {}, deadline))
        got = model.solverModel.getOptionValue("time_limit")  # (status, value) in highspy 1.x
        return (got[1] if isinstance(got, tuple) else got), pulp.value(x)

    now = time.perf_counter()
    late, x = limit_run((now - 5.0, 0.25))
    assert late == 0.25 and x == 2
    soon, _ = limit_run((time.perf_counter() + 7.0, 0.25))
    assert 6.0 < soon <= 7.0
    assert limit_run(None)[0] == 100.0


def _random_model(seed: int):
    """A small MILP with every kind of term the schedule's rows have: continuous times with
    bounds and without, binaries, a maximised objective, an equality and a zero coefficient."""
    import pulp

    rng = np.random.default_rng(seed)
    model = pulp.LpProblem("t", pulp.LpMaximize if seed % 2 else pulp.LpMinimize)
    x = [model.add_variable(f"x{i}", lowBound=float(rng.uniform(-5, 0)), upBound=float(rng.uniform(1, 9)))
         for i in range(6)]
    free = model.add_variable("free")
    y = [model.add_variable(f"y{i}", cat=pulp.LpBinary) for i in range(3)]
    model += pulp.lpSum(float(c) * v for c, v in zip(rng.normal(size=6), x)) + 0.5 * y[0] - 0.1 * free
    for k in range(8):
        terms = {v: float(rng.normal()) for v in rng.choice([*x, *y], size=4, replace=False)}
        terms[x[k % 6]] = 0.0 if k == 3 else terms.get(x[k % 6], 1.0)
        e = pulp.LpAffineExpression(terms, constant=float(rng.normal()))
        model += (e <= 3.0) if k % 3 == 0 else (e >= -3.0) if k % 3 == 1 else (e == free), f"c{k}"
    return model


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_highs_is_handed_the_model_pulp_hands_it(seed):
    # oracle: PuLP's own buildSolverModel (one addCol and addRow per column and row), against
    # the toolkit's bulk one; the same LP, column for column and row for row
    import pulp

    from solver.stages.schedule.highs import HiGHS

    def handed(build):
        model = _random_model(seed)
        solver = HiGHS({}, msg=False)
        solver.createAndConfigureSolver(model)
        build(solver, model)
        lp = model.solverModel.getLp()
        a = lp.a_matrix_
        return (lp.col_cost_, lp.col_lower_, lp.col_upper_, lp.row_lower_, lp.row_upper_, a.start_, a.index_,
                a.value_, lp.integrality_, [v.name for v in model.variables()])

    ours, pulps = handed(HiGHS.buildSolverModel), handed(pulp.HiGHS.buildSolverModel)
    for got, want in zip(ours, pulps):
        assert list(got) == list(want)
    assert sum(int(i) for i in ours[-2]) == 3  # the binaries are handed over as integers


@pytest.mark.parametrize("seed", range(6))
def test_box_rows_are_the_rows_pulps_arithmetic_makes(seed):
    # oracle: the disjunction written with PuLP's expression arithmetic, as the model had it
    # (M1 (1 - y) + M1 (2 - x_i - x_j) on the right), against milp._add_row: the same terms in
    # the same order, the same coefficients and constant, bit for bit; zero big-Ms, fixed
    # times (constants) and single routes (x = 1) included
    import pulp

    from solver.stages.schedule.milp import _add_row

    rng = np.random.default_rng(seed)
    model = pulp.LpProblem("t", pulp.LpMinimize)
    dep_i, dep_j = model.add_variable("dep_i"), model.add_variable("dep_j")
    holds = [model.add_variable(f"w{k}") for k in range(3)]
    y = model.add_variable("y", cat=pulp.LpBinary)
    xi, xj = model.add_variable("xi", cat=pulp.LpBinary), model.add_variable("xj", cat=pulp.LpBinary)
    for case in range(40):
        late = ((dep_i, *holds[: case % 3]), float(rng.uniform(0, 90))) if case % 5 else ((), float(rng.uniform(0, 90)))
        early = ((dep_j, holds[2]), float(rng.uniform(0, 90))) if case % 7 else ((), float(rng.uniform(0, 90)))
        if not late[0] and not early[0]:
            continue
        tau = float(rng.uniform(0, 1))
        m1 = 0.0 if case % 4 == 0 else float(rng.uniform(1, 300))
        picks = [(xi, xj), (xi, 1), (1, xj), (1, 1)][case % 4 if case % 8 else 2]
        off = tuple(x for x in picks if not isinstance(x, int))

        def expr(side):
            variables, constant = side
            return constant + pulp.lpSum(variables) if variables else constant

        for first in (True, False):
            if first:
                want = expr(late) + tau - expr(early) <= m1 * (1 - y) + m1 * (2 - picks[0] - picks[1])
                _add_row(model, late, early, tau, (y, m1), (off, m1), m1 + m1 * len(off), f"r{case}_{first}")
            else:
                want = expr(late) + tau - expr(early) <= m1 * y + m1 * (2 - picks[0] - picks[1])
                _add_row(model, late, early, tau, (y, -m1), (off, m1), m1 * len(off), f"r{case}_{first}")
            got = model.get_constraint_by_name(f"r{case}_{first}")
            assert [(v.name, c) for v, c in got.items()] == [(v.name, c) for v, c in want.items()]
            assert got.constant == want.constant and got.sense == want.sense


def test_a_tie_lp_infeasible_by_a_hair_keeps_the_searchs_timetable(monkeypatch):
    # at 200 drones HiGHS's binaries came within 4e-12 of 0 and 1, and with them rounded the
    # tie LP and the re-timing were infeasible by 9e-8 s (a big-M of 21,000 s times that): the
    # search's own timetable, within the GUARD of every box, stands, verified, instead of a
    # RunFailure. Forced here: the tie solves report infeasible
    from solver.stages.schedule import milp

    _, _, want = _solve(CROSS)
    real = milp.solve_status
    calls = []

    def status(model, solver):
        calls.append(1)
        got = real(model, solver)
        return ("infeasible", math.nan) if len(calls) > 1 else got  # the search's solve is real

    monkeypatch.setattr(milp, "solve_status", status)
    excess = []
    real_excess = milp._rounded_excess
    monkeypatch.setattr(milp, "_rounded_excess", lambda *a: excess.append(real_excess(*a)) or excess[-1])
    _, _, res = _solve(CROSS)
    assert len(calls) >= 3  # the search, the tie LP, the re-timing
    assert excess and max(excess) <= 1e-9  # HiGHS's own solution, its orders rounded
    assert res.verification.ok
    assert res.makespan == pytest.approx(want.makespan, abs=1e-6)
    # a miss beyond the GUARD is not waved through
    calls.clear()
    monkeypatch.setattr(milp, "_rounded_excess", lambda *a: 1e-3)
    with pytest.raises(RunFailure, match="misses a row by 0.001 s"):
        _solve(CROSS)
