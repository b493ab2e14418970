"""Scale machinery: free variables, working sets, parallel work identical to serial, widened
boxes, kept orders, MILP components and warm starts, generated forests."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from solver.scenario import load_scenario, parse_scenario
from solver.scenario.generate import generate
from solver.stages import trajectory as T
from solver.stages.conflicts import ConflictsConfig, find_conflicts, widen_pairs
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, components, make_problem, milp, plan_schedule
from tests.conftest import DATA, bundled
from tests.oracles import make_pathset


def _knots(seed: int, n: int = 7):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-20, 20, size=(n + 1, 3)), axis=0)
    pts[3] = pts[2]  # a hover piece between knots 2 and 3
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 4.0, size=n))])
    fixed = np.ones(n + 1, dtype=bool)
    fixed[5] = False  # a free joint
    return pts, times, fixed


@pytest.mark.parametrize("degree", [7, 9])
@pytest.mark.parametrize("seed", range(3))
def test_free_map_meets_every_equality_for_any_free_values(seed, degree):
    # oracle: the equality rows of the KKT formulation (polynomials.layout)
    pts, times, fixed = _knots(seed)
    lay = T.polynomials.layout(pts, times, 4, degree, fixed)
    g, g0 = T.free_map(lay)
    rng = np.random.default_rng(100 + seed)
    for _ in range(3):
        z = rng.normal(scale=10.0, size=(g.shape[1], 3))
        c = g @ z + g0
        residual = lay.a_eq @ c - lay.b_eq
        assert np.abs(residual).max() <= 1e-8 * max(1.0, np.abs(c).max())
    # and it spans them: the KKT optimum is G z + g0 for the least-squares z
    c_kkt, _ = T.polynomials.solve_layout(lay)
    z, *_ = np.linalg.lstsq(g.toarray(), c_kkt.reshape(-1, 3) - g0, rcond=None)
    assert np.abs(g @ z + g0 - c_kkt.reshape(-1, 3)).max() <= 1e-6 * np.abs(c_kkt).max()


def _tight_problem():
    # a zig-zag flown fast: the speed limit, the tube and the world bounds all bind somewhere
    pts = np.array([[0, 0, 10], [40, 0, 10], [40, 30, 12], [80, 30, 10], [80, 0, 14], [120, 0, 10]], float)
    times = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1) / 9.0)])
    sc = parse_scenario(
        {
            "name": "z",
            "world": {"bounds": {"min": [-20, -20, 0], "max": [140, 50, 16]}, "resolution": 10.0},
            "safety": {"obstacle_clearance": 1.0, "separation": 5.0},
            "drone_defaults": {"v_max": 10.0, "a_max": 4.0},
            "drones": [{"id": "A", "start": pts[0].tolist(), "goal": pts[-1].tolist()}],
        }
    )
    return sc, pts, times


def _full_problem_in_coefficients(sc, prob, v_lim, a_lim):
    """Oracle: the whole sampled problem in the polynomial coefficients with the equalities as
    constraints (a formulation independent of the free variables and the working set)."""
    import cvxpy as cp

    lay, smp = prob.lay, prob.smp
    C = cp.Variable((lay.n * lay.N, 3))
    norms = np.abs(lay.a_eq).max(axis=1)
    P = smp.sp @ C
    D = P - smp.start
    along = cp.sum(cp.multiply(D, smp.axis), axis=1)
    perp = D - cp.multiply(cp.reshape(along, (P.shape[0], 1), order="C"), smp.axis)
    cons = [
        (lay.a_eq / norms[:, None]) @ C == lay.b_eq / norms[:, None],
        cp.norm(smp.sv @ C, 2, axis=1) <= v_lim,
        cp.norm(smp.sa @ C, 2, axis=1) <= a_lim,
        cp.norm(perp, 2, axis=1) <= smp.radius,
        along >= -smp.radius,
        along <= smp.length + smp.radius,
        P >= sc.bounds_min,
        P <= sc.bounds_max,
    ]
    problem = cp.Problem(cp.Minimize(cp.sum_squares(T.corridor.cost_factor(lay) @ C)), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # cvxpy picks its SciPy backend here
        problem.solve(solver=cp.CLARABEL)
    return np.asarray(C.value)


@pytest.mark.parametrize("radius, alpha", [(1000.0, 1.5), (3.0, 2.0)])
def test_the_working_set_gives_the_full_problems_optimum(radius, alpha):
    sc, pts, times = _tight_problem()
    cfg = T.TrajectoryConfig()
    n = len(pts) - 1
    planes = T.corridor_halfspaces(sc, pts, 10.0)
    prob = T.corridor.DroneProblem(sc, 0, pts, times, cfg, np.full(n, 12), np.full(n, radius), planes)
    tr = prob.solve(alpha)
    assert tr is not None and tr.method == "qp"
    assert prob.qp.rounds >= 2  # it had to grow
    rows = sum(int(a.sum()) for a in prob.qp.active.values())
    assert rows < prob.smp.sp.shape[0]  # a fraction of one family's rows
    keep = 1.0 - cfg.limit_margin
    v_lim, a_lim = keep * 10.0 * alpha, keep * 4.0 * alpha**2
    c = tr.coeffs.reshape(-1, 3)
    worst = {f: float(e.max(initial=-1.0)) for f, e in T.corridor.corridor_excess(sc, prob.smp, c, v_lim, a_lim).items()}
    assert max(worst.values()) <= 1e-6
    oracle = _full_problem_in_coefficients(sc, prob, v_lim, a_lim)
    assert max(float(e.max(initial=-1.0)) for e in T.corridor.corridor_excess(sc, prob.smp, oracle, v_lim, a_lim).values()) <= 1e-5
    cost = lambda x: float(np.sum(x * (prob.lay.hess @ x)))  # noqa: E731
    assert cost(c) == pytest.approx(cost(oracle), rel=1e-4)


def test_an_infeasible_working_set_means_an_infeasible_problem():
    sc, pts, times = _tight_problem()
    cfg = T.TrajectoryConfig()
    n = len(pts) - 1
    prob = T.corridor.DroneProblem(
        sc, 0, pts, times, cfg, np.full(n, 12), np.full(n, 1.0), T.corridor_halfspaces(sc, pts, 10.0)
    )
    assert prob.solve(0.5) is None  # twice as fast as the limits allow
    prob.qp.MAX_ROUNDS = 0
    assert prob.solve(0.5) is None  # the full problem agrees


def test_parallel_trajectories_are_identical_to_serial():
    sc = load_scenario(DATA / "sanity.yaml")
    paths = plan_paths(sc, PathsConfig())
    conflicts = find_conflicts(sc, paths, ConflictsConfig())
    sched = plan_schedule(sc, paths, conflicts, ScheduleConfig(compare=False))
    one = T.plan_trajectories(sc, paths, conflicts, sched, T.TrajectoryConfig(workers=1))
    two = T.plan_trajectories(sc, paths, conflicts, sched, T.TrajectoryConfig(workers=2))
    assert one.stretch == two.stretch
    for a, b in zip(one.drones, two.drones):
        assert np.array_equal(a.breaks, b.breaks) and np.array_equal(a.coeffs, b.coeffs)


def test_parallel_paths_are_identical_to_serial():
    sc = parse_scenario(generate("swap", 8, None, 3))  # every drone searches the grid
    one = plan_paths(sc, PathsConfig(workers=1))
    two = plan_paths(sc, PathsConfig(workers=2))
    assert min(one.expansions) > 0 and all(len(one.routes(i)) >= 2 for i in range(len(sc.drones)))
    for a, b in zip(one.waypoints + one.grid_paths, two.waypoints + two.grid_paths):
        assert np.array_equal(a, b)
    for a, b in zip(one.alternatives, two.alternatives):
        assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert np.array_equal(one.expansions, two.expansions)


CROSS = ([[-50, 0, 0], [50, 0, 0]], [[0, -50, 0], [0, 50, 0]])
PARALLEL = ([[-50, 0, 0], [50, 0, 0]], [[-50, 30, 0], [50, 30, 0]], [[-50, 60, 0], [50, 60, 0]])


def _scenario(polylines, separation=10.0):
    drones = [
        {"id": f"D{k}", "start": list(map(float, w[0])), "goal": list(map(float, w[-1]))}
        for k, w in enumerate(polylines)
    ]
    return parse_scenario(
        {
            "name": "s",
            "world": {"bounds": {"min": [-200, -200, -200], "max": [200, 200, 200]}, "resolution": 10.0},
            "safety": {"obstacle_clearance": 0.0, "separation": separation},
            "drone_defaults": {"v_max": 10.0, "a_max": 5.0},
            "drones": drones,
        }
    )


def test_widened_pairs_get_the_boxes_of_the_larger_separation():
    # oracle: find_conflicts with the separation raised, for that pair; the others unchanged
    lines = PARALLEL
    paths = make_pathset(*lines)
    base = find_conflicts(_scenario(lines, 25.0), paths, ConflictsConfig())
    assert len(base) == 0  # 30 m apart
    wide = widen_pairs(_scenario(lines, 25.0), paths, base, {(0, 1): 10.0})
    oracle = find_conflicts(_scenario(lines, 35.0), paths, ConflictsConfig())
    mine = [(tuple(p), tuple(a), tuple(b)) for p, a, b in zip(wide.pairs, wide.a, wide.b)]
    want = [(tuple(p), tuple(a), tuple(b)) for p, a, b in zip(oracle.pairs, oracle.a, oracle.b) if tuple(p) == (0, 1)]
    assert mine == want and len(mine) >= 1


def test_kept_orders_fix_every_box_but_the_changed_pairs():
    lines = (*CROSS, [[-50, 5, 0], [50, 5, 0]])
    sc = _scenario(lines)
    paths = make_pathset(*lines)
    boxes = find_conflicts(sc, paths, ConflictsConfig())
    sched = plan_schedule(sc, paths, boxes, ScheduleConfig(compare=False))
    wide = widen_pairs(sc, paths, boxes, {(0, 1): 4.0})
    orders = T.kept_orders(boxes, sched.box_first, wide, {(0, 1)})
    for b in range(len(wide)):
        pair = tuple(int(x) for x in wide.pairs[b])
        assert (orders[b] == 0) == (pair == (0, 1))
    # with the orders fixed against the solver's choice, the schedule follows them
    flipped = -orders
    again = plan_schedule(sc, paths, wide, ScheduleConfig(compare=False), flipped)
    kept = flipped != 0
    assert np.array_equal(again.box_first[kept], flipped[kept])
    assert again.verification.ok


def test_components_split_the_milp_without_changing_its_optimum():
    # two crossings far apart: two components; oracle: the single MILP
    far = [[[p[0] + 120, p[1], p[2]] for p in w] for w in CROSS]
    lines = (*CROSS, *far)
    sc = _scenario(lines)
    paths = make_pathset(*lines)
    boxes = find_conflicts(sc, paths, ConflictsConfig())
    parts = components(make_problem(sc, paths, boxes, ScheduleConfig()))
    assert parts == [[0, 1], [2, 3]]
    for objective in ("makespan", "total_time"):
        split = plan_schedule(sc, paths, boxes, ScheduleConfig(objective=objective, compare=False))
        whole = plan_schedule(sc, paths, boxes, ScheduleConfig(objective=objective, compare=False, split=False))
        assert split.stats.solves == 2 and whole.stats.solves == 1
        assert split.stats.objective == pytest.approx(whole.stats.objective, abs=1e-6)
        assert split.verification.ok


@pytest.mark.parametrize("lone_first", [True, False])
def test_a_component_without_binaries_gives_the_split_milp_a_finite_bound_in_any_order(lone_first):
    # a crossing and a drone alone far off (no box: an LP, whose solver reports no MIP bound);
    # its optimum is its bound, so the split problem's bound and gap are finite, whatever the
    # order of the components
    lone = [[100.0, 150.0, 0.0], [160.0, 150.0, 0.0]]
    lines = (lone, *CROSS) if lone_first else (*CROSS, lone)
    sc = _scenario(lines)
    paths = make_pathset(*lines)
    boxes = find_conflicts(sc, paths, ConflictsConfig())
    split = plan_schedule(sc, paths, boxes, ScheduleConfig(compare=False))
    assert split.stats.solves == 2
    st = split.stats
    assert math.isfinite(st.best_bound) and st.best_bound <= st.objective + 1e-6
    assert math.isfinite(st.gap) and 0.0 <= st.gap <= 1e-6


def test_a_warm_start_is_never_worse_than_prioritized_planning(monkeypatch):
    sc, paths, boxes = bundled("city")  # eight drones, two routes or more each for the schedule to pick
    assert len(boxes) > 0 and all(len(paths.routes(i)) >= 2 for i in range(len(sc.drones)))
    pri = plan_schedule(sc, paths, boxes, ScheduleConfig(strategy="prioritized", compare=False))
    # the search started from the prioritized plan stopped almost at once (the drone-by-drone
    # solves of that plan keep their limit, so the start is the same plan as above, whatever the
    # machine's load): whatever HiGHS has by then, the start is the floor
    real = milp.make_solver
    monkeypatch.setattr(
        milp, "make_solver",
        lambda cfg, limit, start, deadline=None: real(cfg, 1e-3, start) if start else real(cfg, limit, start, deadline),
    )
    warm = plan_schedule(sc, paths, boxes, ScheduleConfig(compare=False, warm_start=1))
    assert warm.verification.ok
    assert warm.makespan <= pri.makespan + 1e-6


@pytest.mark.parametrize("n", [100, 200])
def test_generated_forests_place_a_swarm(n):
    data = generate("forest", n, None, 1)
    sc = parse_scenario(data)
    assert len(sc.drones) == n
    for side in (40.0, 1460.0):
        pts = np.array([d.start for d in sc.drones if d.start[0] == side] + [d.goal for d in sc.drones if d.goal[0] == side])
        gaps = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=2) + np.eye(len(pts)) * 1e9
        assert gaps.min() >= sc.separation - 1e-6
        assert math.isclose(len(pts), n)


class _Threshold:
    """A stand-in drone problem, feasible exactly from stretch ``need`` on."""

    need = 1.0
    tried: list = []
    qp = None  # no QP, so no iteration limits to count

    def __init__(self, *args, **kwargs) -> None:
        """Takes the real problem's arguments and needs none of them."""

    def solve(self, alpha):
        type(self).tried.append(alpha)
        return object() if alpha >= type(self).need else None


@pytest.mark.parametrize("need", [1.0, 1.37, 2.9, 3.999, 4.5])
@pytest.mark.parametrize("start", [0, 3, 40, 500])
def test_the_stretch_search_finds_the_least_grid_point_within_max_stretch(monkeypatch, need, start):
    # oracle: the least grid point s0 1.05^(j/8) >= need by enumeration, or an error past max_stretch
    from solver.errors import InfeasibleError

    monkeypatch.setattr(T.drones, "DroneProblem", _Threshold)  # where the stretch search looks it up
    monkeypatch.setattr(T.drones, "corridor_halfspaces", lambda *a, **k: [])
    _Threshold.need = need
    cfg = T.TrajectoryConfig()
    grid = [j for j in range(2000) if 1.05 ** (j / 8) <= cfg.max_stretch + 1e-9]
    want = next((j for j in grid if 1.05 ** (j / 8) >= need), None)
    sc, pts, times = _tight_problem()
    job = T.drones.DroneJob(sc, 0, pts, times, np.full(5, 12), np.full(5, 3.0), cfg, 1.0, start=start)
    if want is None:
        with pytest.raises(InfeasibleError, match="max_stretch"):
            T.drones.run_drone_job(job)
        assert max(_Threshold.tried) <= cfg.max_stretch + 1e-9
    else:
        j, tr = T.drones.run_drone_job(job)
        assert j == want and tr is not None


def test_widening_one_pair_keeps_the_staircase_of_another_under_one_order():
    # drones 2 and 3 fly the same way 20 m apart, inside the 25 m separation (one staircase, one
    # binary); widening pair (0, 1) must leave that staircase's boxes sharing their one order
    lines = (*PARALLEL, [[-100, 80, 0], [100, 80, 0]])
    paths = make_pathset(*lines)
    sc = _scenario(lines, 25.0)
    base = find_conflicts(sc, paths, ConflictsConfig())
    mine = (base.pairs[:, 0] == 2) & (base.pairs[:, 1] == 3)
    assert mine.sum() > 1 and len(set(base.group[mine].tolist())) == 1
    wide = widen_pairs(sc, paths, base, {(0, 1): 10.0})
    kept = (wide.pairs[:, 0] == 2) & (wide.pairs[:, 1] == 3)
    assert kept.sum() == mine.sum() and len(set(wide.group[kept].tolist())) == 1


@pytest.mark.parametrize("name", ["city", "plane"])
def test_a_fixed_drone_is_seen_at_the_times_its_free_variables_give_its_plan(name):
    # oracle: the free track's expressions (its terms, Track.up / lo) evaluated at the plan's
    # start values, against tracks.model_times, through which a fixed drone is data; departures
    # and losses off the grid (as the tie LP's chains leave them at 200 drones), where rounding
    # the sums onto the grid as a whole, as before, differs by up to a quantum
    # (the multirotors are the independent check: a fixed-speed track's offsets are one
    # function, _fixed_speed_offsets, on both sides)
    import pulp

    from solver.stages.schedule.tracks import Track, model_times, realize

    sc, paths, boxes = bundled(name)
    prob = make_problem(sc, paths, boxes, ScheduleConfig())
    rng = np.random.default_rng(4)
    checked = 0
    for k in range(len(prob.keys.tracks)):
        model = pulp.LpProblem("t", pulp.LpMinimize)
        tr = Track(model, prob, k, 0.0, milp.on_grid)
        if tr.tm is None:
            t0 = float(rng.uniform(0, 3))
            times = np.r_[t0, t0 + tr.first_leg + float(rng.uniform(0, 2)) + tr.after[1:]]
            from solver.stages.schedule.model import TrackPlan

            plan = TrackPlan(prob.keys.tracks[k][1], prob.keys.s[k], prob.keys.points[k], times, times.copy())
        else:
            losses = rng.uniform(0, 2, len(tr.tm.holds)) * (rng.uniform(size=len(tr.tm.holds)) < 0.5)
            plan = realize(prob, k, prob.keys.tracks[k][1], float(rng.uniform(0, 3)), losses)
        start = tr.start_values(plan)
        up, lo = model_times(prob, k, plan)
        for q in range(len(prob.keys.s[k])):
            for (terms, constant), want in ((tr.up(q), up[q]), (tr.lo(q), lo[q])):
                assert sum(start[v.name] for v in terms) + constant == pytest.approx(want, abs=1e-12)
        checked += 1
    assert checked == len(prob.keys.tracks) > 0


@pytest.mark.parametrize("name", ["city", "plane"])
def test_a_prioritized_plan_is_a_solution_of_the_whole_milp_to_the_last_bits(name):
    # the MILP starts from it (and the neighbourhood search keeps it as its floor): HiGHS takes
    # a start only if every row holds to its tolerance (1e-9), so the plan made with drones fixed
    # as data must meet every row of the model with them all free. Oracle: each row of the whole
    # MILP evaluated by hand at the start's values. (With a fixed drone's times rounded onto the
    # grid as sums, a wedged drone came a quantum, 1e-6 s, short.)
    import pulp

    from solver.stages.schedule import strategies
    from solver.stages.schedule.milp import _add_boxes, _add_objective, _add_routes, _Milp, _start_values

    sc, paths, boxes = bundled(name)
    prob = make_problem(sc, paths, boxes, ScheduleConfig())
    n = len(sc.drones)
    plans, first, _ = strategies._prioritized_pass(prob, strategies.priority(prob), None, None)
    model = pulp.LpProblem("schedule", pulp.LpMinimize)
    m = _Milp(model, *_add_routes(model, prob, list(range(n)), None, 0.0, milp.on_grid))
    _add_boxes(m, prob, {}, None, 0.0, milp.on_grid)
    _add_objective(m, prob, list(range(n)), milp.on_grid)
    start = _start_values(m, prob, list(range(n)), list(range(n)), (plans, first))
    assert {v.name for v in model.variables()} <= set(start)  # a whole solution
    worst = 0.0
    for row in model.constraints():
        lhs = sum(c * start[v.name] for v, c in row.items()) + row.constant
        worst = max(worst, lhs if row.sense == pulp.LpConstraintLE else -lhs if row.sense == pulp.LpConstraintGE
                    else abs(lhs))
    for v in model.variables():
        low = -math.inf if v.lowBound is None else v.lowBound
        high = math.inf if v.upBound is None else v.upBound
        worst = max(worst, low - start[v.name], start[v.name] - high)
    assert worst <= 1e-9


def test_with_the_search_the_prioritized_start_takes_its_share_of_the_whole_budget(monkeypatch):
    # the MILP and the neighbourhood search share what the start leaves, not the start's share
    # halved (on the 100-drone forest that cut its third, best pass: 157.61 s instead of 139.35)
    from solver.stages.schedule import strategies

    sc, paths, boxes = bundled("city")
    prob = make_problem(sc, paths, boxes, ScheduleConfig(lns_size=4, warm_start=1))
    seen = []
    real = strategies._prioritized_start
    monkeypatch.setattr(
        strategies, "_prioritized_start", lambda p, a, until, *share: seen.append(until) or real(p, a, until, *share)
    )
    strategies.milp_then_lns(prob, None)
    assert seen and seen[0] == prob.deadline


def test_a_milp_whose_budget_its_start_spent_keeps_the_start_unsearched(monkeypatch):
    # the budget spent before the search could begin (the stage started long ago): the search
    # would get the least limit after its model's building, so it is not built; the start's
    # plan stands as the result, with status time_limit and no bound. Under a node limit (the
    # same on any machine) the search runs as ever
    import time

    from solver.stages.schedule import strategies

    sc, paths, boxes = bundled("city")
    calls = []
    real = strategies.solve_milp
    monkeypatch.setattr(strategies, "solve_milp", lambda p, free, *a, **k: calls.append(len(free)) or real(p, free, *a, **k))
    # (city's start lands by its latest earliest arrival, which alone proves it optimal: that
    # shortcut is off here, for the budget's path)
    monkeypatch.setattr(strategies, "_at_least_makespan", lambda prob, plans: None)
    for node_limit in (0, 5):
        calls.clear()
        cfg = ScheduleConfig(warm_start=1, compare=False, node_limit=node_limit)
        prob = make_problem(sc, paths, boxes, cfg, started=time.perf_counter() - 1000.0)
        pri = strategies.prioritized(prob)
        plans, first, st = strategies.milp_by_components(prob, None)
        searched = any(c > 1 for c in calls)
        assert searched == bool(node_limit)
        if not node_limit:
            assert st.status == "time_limit" and math.isnan(st.best_bound) and st.solves == 0
            assert {i: p.arrival for i, p in plans.items()} == {i: p.arrival for i, p in pri[0].items()}
    from solver.stages.schedule.stage import summary

    res = plan_schedule(sc, paths, boxes, ScheduleConfig(warm_start=1, compare=False), started=time.perf_counter() - 1000.0)
    assert res.verification.ok
    assert "milp (highs) time limit reached before the search: the prioritized start is used" in summary(res)


def test_a_milp_the_time_left_would_not_build_is_not_built_and_its_start_has_all_the_time(monkeypatch):
    # every model looks too large for what is left (one box a thousand seconds): the start is
    # given the whole budget instead of START_SHARE of it, and the MILP is not built; with the
    # usual rate city's MILP is built and searched
    from solver.stages.schedule import strategies

    sc, paths, boxes = bundled("city")
    monkeypatch.setattr(strategies, "_at_least_makespan", lambda prob, plans: None)
    calls, shares = [], []
    real_solve, real_start = strategies.solve_milp, strategies._prioritized_start
    monkeypatch.setattr(strategies, "solve_milp", lambda p, free, *a, **k: calls.append(len(free)) or real_solve(p, free, *a, **k))
    monkeypatch.setattr(
        strategies, "_prioritized_start",
        lambda p, a, until, share=strategies.START_SHARE: shares.append(share) or real_start(p, a, until, share),
    )
    for rate, searched, share in ((1e-3, False, 1.0), (strategies.BOXES_PER_SECOND, True, strategies.START_SHARE)):
        monkeypatch.setattr(strategies, "BOXES_PER_SECOND", rate)
        calls.clear()
        shares.clear()
        prob = make_problem(sc, paths, boxes, ScheduleConfig(warm_start=1, compare=False))
        plans, _, st = strategies.milp_by_components(prob, None)
        assert any(c > 1 for c in calls) == searched and shares == [share]
        if not searched:
            assert st.status == "time_limit" and st.solves == 0 and math.isnan(st.best_bound)


def test_the_tie_breaking_lp_has_no_more_than_the_stage_has_left():
    import time

    sc, paths, boxes = bundled("city")
    prob = make_problem(sc, paths, boxes, ScheduleConfig(time_limit=60))
    assert 0 < milp._tie_limit(prob, 5.0) <= 60.0  # the whole limit from the start, at most
    prob.finish = math.inf
    assert milp._tie_limit(prob, 5.0) == milp.TIE_LIMIT and milp._tie_limit(prob, 80.0) == 80.0
    prob.finish = time.perf_counter() + 2.0
    assert 1.9 < milp._tie_limit(prob, 5.0) <= 2.0
    prob.finish = time.perf_counter() - 10.0
    assert milp._tie_limit(prob, 5.0) == 0.5  # past it: the least limit


@pytest.mark.parametrize("seed", range(4))
def test_the_baselines_look_for_near_drones_misses_none_that_come_within_the_separation(seed):
    # oracle: the straight chords between samples, compared every millisecond; a drone that
    # comes within the separation of the candidate at some common time must be among those
    # _Placer.near hands to the sample-by-sample check (which it only spares work)
    from types import SimpleNamespace

    from solver.stages.schedule.baseline import CHECK_DT, _Placer, _window_boxes

    rng = np.random.default_rng(seed)
    sep = 5.0

    def track(t0):
        ts = np.append(np.arange(t0, t0 + 30.0, CHECK_DT), t0 + 30.0)
        bends = np.cumsum(rng.normal(0, 3.0, (8, 3)), axis=0) + rng.uniform(-12, 12, 3)
        ps = np.stack([np.interp(ts, np.linspace(t0, t0 + 30, 8), bends[:, c]) for c in range(3)], axis=1)
        return ts, ps

    placer = object.__new__(_Placer)
    placer.prob = SimpleNamespace(scenario=SimpleNamespace(separation=sep))
    placer.placed, placer.boxes = {}, {}
    for j in range(30):
        placer.placed[j] = track(float(rng.uniform(0, 20)))
        placer.boxes[j] = _window_boxes(*placer.placed[j])
    ts, ps = track(float(rng.uniform(0, 20)))
    near = placer.near(ts, ps)
    close = 0
    for j, (tj, pj) in placer.placed.items():
        grid = np.arange(max(ts[0], tj[0]), min(ts[-1], tj[-1]), 1e-3)
        if not len(grid):
            continue
        a = np.stack([np.interp(grid, ts, ps[:, c]) for c in range(3)], axis=1)
        b = np.stack([np.interp(grid, tj, pj[:, c]) for c in range(3)], axis=1)
        if np.linalg.norm(a - b, axis=1).min() < sep:
            close += 1
            assert j in near
    assert close > 0 and len(near) < len(placer.placed)  # (some to check, some spared)


@pytest.mark.parametrize("seed", range(3))
def test_a_boundarys_key_is_the_nearest_key_the_lower_on_a_tie(seed):
    # oracle: argmin |keys - value| over the whole track (what the boxes' keys were found by),
    # against keys._nearest's bisection; values on keys, between, outside, and at midpoints
    from solver.stages.schedule.keys import _nearest

    rng = np.random.default_rng(seed)
    keys = np.unique(np.round(rng.uniform(0, 100, 40), 1))
    values = np.r_[keys, rng.uniform(-5, 105, 200), 0.5 * (keys[1:] + keys[:-1]), -1.0, 101.0]
    want = [int(np.argmin(np.abs(keys - v))) for v in values]
    assert _nearest(keys, values).tolist() == want
    assert _nearest(keys[:1], values[:3]).tolist() == [0, 0, 0]


def test_the_stage_tells_its_progress_line_the_seconds_used_of_its_budget(monkeypatch, tmp_path):
    # a clock 25 s on from the stage's start: the line is told 25 of 60 (never 0, never all)
    import io
    import time

    from solver.pipeline.runner import Runner

    sc, paths, boxes = bundled("city")
    seen = []
    prob = make_problem(sc, paths, boxes, ScheduleConfig(time_limit=60), progress=lambda d, t: seen.append((d, t)))
    began = prob.finish - 60
    monkeypatch.setattr(time, "perf_counter", lambda: began + 25.4)
    prob.tick()
    monkeypatch.setattr(time, "perf_counter", lambda: began + 600.0)
    prob.tick()
    assert seen == [(25, 60), (59, 60)]
    # the runner prints such a line without an estimate of the time left (the stage may end first)
    monkeypatch.undo()
    log = io.StringIO()
    line = Runner(sc, tmp_path, log=log)._progress("schedule", "s of its time budget used", estimate=False)
    line(0, 60)
    state_clock = time.perf_counter()
    monkeypatch.setattr(time, "perf_counter", lambda: state_clock + 3.0)
    line(25, 60)
    assert log.getvalue().strip() == "schedule   25/60 s of its time budget used"
