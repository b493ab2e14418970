"""Line-of-sight boxes (``sight_boxes``) against dense sampling of the coordination space: the
staircase covers every pair of positions from which the two drones see each other past the
obstacle, and not much more."""

from __future__ import annotations

import copy
from functools import cache

import numpy as np
import pytest

from solver.errors import InfeasibleError
from solver.geometry import Cylinder
from solver.geometry.tangent import route_candidates
from solver.scenario import load_scenario, parse_scenario
from solver.stages.conflicts import ConflictsConfig, find_conflicts, sight_boxes
from tests.conftest import DATA
from tests.oracles import make_pathset

RADIUS = 500.0
OBSTACLE = Cylinder((0.0, 0.0), RADIUS)
A_START, B_START = np.array([-1000.0, 0.0]), np.array([3500.0, 0.0])


@cache
def _route(start: tuple, goal: tuple, side: str) -> np.ndarray:
    """The shortest route round the circle passing ``side`` ("above": y > 0), with z = 0."""
    routes = route_candidates(np.array(start), np.array(goal), np.zeros((1, 2)), np.array([RADIUS]), 2)
    pick = next(r for r in routes if (r.polyline[:, 1].max() > 0) == (side == "above"))
    out = np.column_stack([pick.polyline, np.zeros(len(pick.polyline))])
    out.setflags(write=False)
    return out


def _a(side: str) -> np.ndarray:
    return _route(tuple(A_START), tuple(B_START), side)


def _b(side: str) -> np.ndarray:
    return _route(tuple(B_START), tuple(A_START), side)


def _arcs(points: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(points[:, :2], axis=0).T))])


def _at(points: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Positions (n, 2) at arc lengths s (n,) along a planar polyline."""
    arcs = _arcs(points)
    return np.column_stack([np.interp(s, arcs, points[:, 0]), np.interp(s, arcs, points[:, 1])])


def _sight_clearance(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Least signed distance to the circle over each segment p-q (n, 2): the distance from the
    centre to its closest point of the segment, less the radius (written without the code's
    helpers: projection clamped to the segment)."""
    d = q - p
    dd = np.einsum("ij,ij->i", d, d)
    t = np.where(dd > 0, np.clip(-np.einsum("ij,ij->i", p, d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0), 0.0)
    closest = p + t[:, None] * d
    return np.hypot(closest[:, 0], closest[:, 1]) - RADIUS


def _g(wi: np.ndarray, wj: np.ndarray, s: np.ndarray, r: np.ndarray) -> np.ndarray:
    return _sight_clearance(_at(wi, s), _at(wj, r))


def _inside(boxes: np.ndarray, s: np.ndarray, r: np.ndarray) -> np.ndarray:
    """(n,) true where (s, r) lies in some closed box (m, 4) ``a1, a2, b1, b2``."""
    out = np.zeros(len(s), dtype=bool)
    for k in range(0, len(s), 20_000):
        ss, rr = s[k : k + 20_000, None], r[k : k + 20_000, None]
        hit = (ss >= boxes[:, 0]) & (ss <= boxes[:, 1]) & (rr >= boxes[:, 2]) & (rr <= boxes[:, 3])
        out[k : k + 20_000] = hit.any(axis=1)
    return out


@cache
def _visible_fraction(side_a: str, side_b: str, margin: float, n: int = 1200) -> float:
    """Share of the rectangle where the drones see each other, on an n x n grid of cell centres."""
    wi, wj = _a(side_a), _b(side_b)
    li, lj = _arcs(wi)[-1], _arcs(wj)[-1]
    s = (np.arange(n) + 0.5) * li / n
    r = (np.arange(n) + 0.5) * lj / n
    ss, rr = np.meshgrid(s, r, indexing="ij")
    g = _g(wi, wj, ss.ravel(), rr.ravel())
    return float(np.mean(g > -margin))


def _as_array(found) -> np.ndarray:
    return np.array([b[:4] for b in found], dtype=float).reshape(-1, 4)


SIDES = [("above", "below"), ("below", "above"), ("above", "above"), ("below", "below")]
CONFIGS = [
    ConflictsConfig(),
    ConflictsConfig(sight_margin=25.0),
    ConflictsConfig(sight_step=10.0),
    ConflictsConfig(sight_strip=1),
    ConflictsConfig(sight_strip=6, sight_margin=0.0),
]


def test_oracle_agrees_with_the_obstacle_segment_distance():
    rng = np.random.default_rng(0)
    p = rng.uniform(-3000, 3000, size=(5000, 2))
    q = rng.uniform(-3000, 3000, size=(5000, 2))
    z = np.zeros((5000, 1))
    got = OBSTACLE.segment_distance(np.hstack([p, z]), np.hstack([q, z]))
    np.testing.assert_allclose(got, _sight_clearance(p, q), atol=1e-9)


@pytest.mark.parametrize(
    "cfg", CONFIGS, ids=lambda c: f"m{c.sight_margin:g}-h{c.sight_step:g}-k{c.sight_strip}"
)
@pytest.mark.parametrize(("side_a", "side_b"), SIDES, ids=lambda s: s)
def test_boxes_cover_every_visible_pair_and_little_more(side_a, side_b, cfg):
    wi, wj = _a(side_a), _b(side_b)
    li, lj = _arcs(wi)[-1], _arcs(wj)[-1]
    found, cells = sight_boxes(wi, wj, OBSTACLE, cfg)
    boxes = _as_array(found)
    assert cells > 0
    # boxes lie in the rectangle and are not empty
    assert np.all(boxes[:, 0] >= 0) and np.all(boxes[:, 1] <= li * (1 + 1e-12))
    assert np.all(boxes[:, 2] >= 0) and np.all(boxes[:, 3] <= lj * (1 + 1e-12))
    assert np.all(boxes[:, 1] > boxes[:, 0]) and np.all(boxes[:, 3] > boxes[:, 2])

    # conservative: every sampled visible pair is in some box
    rng = np.random.default_rng(1)
    s = rng.uniform(0, li, 200_000)
    r = rng.uniform(0, lj, 200_000)
    # and pairs at the corners and edges of the rectangle (departures and arrivals)
    edge = np.linspace(0, 1, 2001)
    s = np.concatenate([s, edge * li, edge * li, np.zeros_like(edge), np.full_like(edge, li)])
    r = np.concatenate([r, np.zeros_like(edge), np.full_like(edge, lj), edge * lj, edge * lj])
    g = _g(wi, wj, s, r)
    visible = g > -cfg.sight_margin
    assert visible.any() and not visible.all()
    missed = visible & ~_inside(boxes, s, r)
    assert not missed.any(), (
        f"{missed.sum()} visible pairs outside every box, e.g. s = {s[missed][0]:.2f}, r = {r[missed][0]:.2f}, "
        f"g = {g[missed][0]:.3f}"
    )

    # tight: the boxes' total area exceeds the visible area by under 3% of the rectangle
    rect = li * lj
    total = float(np.sum((boxes[:, 1] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 2])))
    exact = _visible_fraction(side_a, side_b, cfg.sight_margin) * rect
    assert total >= exact * (1 - 1e-3)
    assert (total - exact) / rect < 0.03


def test_box_clearance_and_components():
    cfg = ConflictsConfig()
    wi, wj = _a("above"), _b("below")
    li, lj = _arcs(wi)[-1], _arcs(wj)[-1]
    found, _ = sight_boxes(wi, wj, OBSTACLE, cfg)
    step = max(0.25, min(li, lj) / 1000.0)  # the documented automatic cell edge
    rng = np.random.default_rng(2)
    comps = sorted({b[6] for b in found})
    assert comps == list(range(len(comps)))  # numbered from 0 without gaps
    # A above, B below: they see each other once near A's start and B's goal (both west of the
    # circle, B still below it) and once near A's goal and B's start (east): two components
    assert len(comps) == 2
    for a1, a2, b1, b2, clear, location, _comp in found:
        assert np.shape(location) == (3,) and np.all(np.isfinite(location))
        # the largest g in the box, at a cell centre: that cell is forbidden, and no point of the
        # box sees past the obstacle by more than half a cell beyond it (g is 1-Lipschitz in
        # each end)
        assert clear > -cfg.sight_margin - step / 2
        s = rng.uniform(a1, a2, 400)
        r = rng.uniform(b1, b2, 400)
        assert _g(wi, wj, s, r).max() <= clear + step / 2 + 1e-9
        # the location is the midpoint of the two drones at some pair of the box
        n = 100
        ss, rr = np.meshgrid(np.linspace(a1, a2, n), np.linspace(b1, b2, n), indexing="ij")
        mids = 0.5 * (_at(wi, ss.ravel()) + _at(wj, rr.ravel()))
        gap = np.hypot(*(mids - location[:2]).T).min()
        assert gap <= 0.5 * ((a2 - a1) + (b2 - b1)) / (n - 1) + 1e-6
        assert location[2] == 0.0


def test_drones_that_never_see_each_other_get_no_boxes():
    # two short legs on opposite sides of the circle, the joining segment always through it
    wi = np.array([[-1000.0, -100.0, 0.0], [-1000.0, 100.0, 0.0]])
    wj = np.array([[1000.0, 100.0, 0.0], [1000.0, -100.0, 0.0]])
    assert _sight_clearance(wi[[0, 1], :2], wj[[1, 0], :2]).max() < -300.0
    found, cells = sight_boxes(wi, wj, OBSTACLE, ConflictsConfig())
    assert found == [] and cells > 0


def test_drones_that_always_see_each_other_get_one_box_of_the_rectangle():
    wi = np.array([[-1000.0, 900.0, 0.0], [1000.0, 900.0, 0.0]])
    wj = np.array([[1000.0, 1500.0, 0.0], [-1000.0, 1500.0, 0.0], [-1000.0, 2000.0, 0.0]])
    found, _ = sight_boxes(wi, wj, OBSTACLE, ConflictsConfig())
    boxes = _as_array(found)
    assert {b[6] for b in found} == {0}
    li, lj = 2000.0, 2500.0
    assert _inside(boxes, np.array([0.0, li, 0.0, li, 777.0]), np.array([0.0, 0.0, lj, lj, 1234.0])).all()
    total = float(np.sum((boxes[:, 1] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 2])))
    assert total == pytest.approx(li * lj, rel=1e-9)


# ---------------------------------------------------------------------------------------------
# Through the stage
# ---------------------------------------------------------------------------------------------


def test_stage_adds_the_sight_boxes_of_a_coupling():
    scenario = load_scenario(DATA / "shenzhen2023c.yaml")
    wi, wj = _a("above"), _b("below")
    conflicts = find_conflicts(scenario, make_pathset(wi, wj), ConflictsConfig())
    sight = np.array([r == "line_of_sight" for r in conflicts.reason])
    assert sight.all()  # separation 0: no separation boxes
    found, _ = sight_boxes(wi, wj, OBSTACLE, ConflictsConfig())
    assert len(conflicts) == len(found)
    np.testing.assert_array_equal(conflicts.pairs, np.tile([0, 1], (len(found), 1)))
    want = sorted(tuple(b[:4]) for b in found)
    got = sorted(tuple(row) for row in np.hstack([conflicts.a, conflicts.b]))
    np.testing.assert_allclose(got, want)
    # one passing order per connected component
    assert len(set(conflicts.group.tolist())) == len({b[6] for b in found})


def test_stage_refuses_coupled_drones_that_see_each_other_at_their_starts():
    data = copy.deepcopy(load_scenario(DATA / "shenzhen2023c.yaml").to_dict())
    # from (-1000, 800) to (3500, 0) the sight line passes 612 m from the centre
    data["drones"][0]["start"] = [-1000.0, 800.0]
    scenario = parse_scenario(data)
    p, q = np.array([[-1000.0, 800.0]]), np.array([[3500.0, 0.0]])
    assert _sight_clearance(p, q)[0] > 100.0
    wi = _route((-1000.0, 800.0), tuple(B_START), "above")
    with pytest.raises(InfeasibleError, match="drones A and B see each other at their starts"):
        find_conflicts(scenario, make_pathset(wi, _b("below")), ConflictsConfig())
