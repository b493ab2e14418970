"""Property-based tests of the whole pipeline and of the scenario loader (hypothesis).

* Any scenario from ``solver generate``, and small hand-made ones drawn at random, goes through
  ``trajectory`` to trajectories that an independent dense-sampling check accepts, or stops
  with status 3 and a reason: never an unverified plan, never another exception.
* Random YAML documents, random text and random damage to a valid scenario give a scenario or
  one :class:`~solver.errors.ScenarioError` line: never another exception.
* (The same input and seed give byte-identical result tables: ``tests/test_runner.py``.)

The number of examples is bounded for CI (``derandomize``: the same examples every run);
``PROPERTY_EXAMPLES=50 make test`` draws more.
"""

from __future__ import annotations

import copy
import math
import os
from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from solver.errors import InfeasibleError, NoPathError, ScenarioError
from solver.pipeline import Runner
from solver.scenario import parse_scenario, parse_scenario_text
from solver.scenario.generate import generate
from solver.stages.schedule.bound import certified_bounds
from solver.stages.trajectory.model import sample_trajectory
from tests.conftest import BASE
from tests.oracles import min_clearance

SCALE = max(1, int(os.environ.get("PROPERTY_EXAMPLES", "1")))
GENERATED = settings(  # a generated world is 1-1.5 km wide: 10-20 s an example
    max_examples=2 * SCALE, deadline=None, derandomize=SCALE == 1, suppress_health_check=list(HealthCheck)
)
SMALL = settings(
    max_examples=4 * SCALE, deadline=None, derandomize=SCALE == 1, suppress_health_check=list(HealthCheck)
)
LOADER = settings(max_examples=150 * SCALE, deadline=None, derandomize=SCALE == 1,
                  suppress_health_check=[HealthCheck.too_slow])
DT = 0.01  # [s] the oracle's sampling step
TOL = 1e-6


def _check_plan(scenario, result) -> None:
    """Clearance, separation, bounds, speed and acceleration of every trajectory, sampled every
    ``DT`` (a sampled minimum is never below the true one, so this cannot fail a good plan)."""
    assert result.verification.ok, result.verification.violations[:3]
    motions = []
    lengths, times = certified_bounds(scenario)  # the bound for any path: below every plan
    for k, (drone, tr) in enumerate(zip(scenario.drones, result.drones)):
        t, p, v, a = sample_trajectory(tr, DT)
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).sum() >= lengths[k] - TOL, drone.id
        assert t[-1] - drone.earliest_departure >= times[k], drone.id
        assert np.all(p >= scenario.bounds_min - TOL) and np.all(p <= scenario.bounds_max + TOL)
        assert min_clearance(scenario.obstacles, p) >= scenario.obstacle_clearance - TOL, drone.id
        speed = np.linalg.norm(v, axis=1)
        assert speed.max() <= drone.v_max * (1 + 1e-4), drone.id
        if not drone.fixed_speed:
            assert np.linalg.norm(a, axis=1).max() <= drone.a_max * (1 + 1e-4), drone.id
        assert np.allclose(p[0], drone.start, atol=1e-6) and np.allclose(p[-1], drone.goal, atol=1e-6)
        motions.append(tr)
    for i in range(len(motions)):
        for j in range(i + 1, len(motions)):
            lo = max(motions[i].breaks[0], motions[j].breaks[0])
            hi = min(motions[i].breaks[-1], motions[j].breaks[-1])
            if hi <= lo:
                continue
            t = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / DT)) + 1))
            d = np.linalg.norm(motions[i].evaluate(t, 0) - motions[j].evaluate(t, 0), axis=1)
            assert d.min() >= scenario.separation - TOL, (scenario.drones[i].id, scenario.drones[j].id)


def _plan_or_reason(scenario, folder: Path) -> str:
    """``plan`` (checked) or ``reason`` (status 3 in one line)."""
    try:
        # the planning stages on any scenario (the margin loop and its flights: tests/stages/safety)
        report = Runner(scenario, folder, overrides=["safety.margin=0"], log=None).run(until="trajectory")
    except (NoPathError, InfeasibleError) as exc:  # status 3: a reason, in one line
        text = str(exc)
        assert text and "\n" not in text
        return "reason"
    _check_plan(scenario, report.results["trajectory"])
    return "plan"


def test_generated_scenarios_end_verified_or_with_a_reason(tmp_path_factory):
    outcomes: list[str] = []

    @GENERATED
    @given(
        kind=st.sampled_from(["forest", "city", "swap"]),
        drones=st.integers(2, 3),
        obstacles=st.integers(0, 5),
        seed=st.integers(0, 2**31 - 1),
    )
    def each(kind, drones, obstacles, seed):
        scenario = parse_scenario(generate(kind, drones, obstacles, seed))
        outcomes.append(_plan_or_reason(scenario, tmp_path_factory.mktemp("gen")))

    each()
    assert "plan" in outcomes, outcomes  # a test that only ever sees refusals checks no plan


@st.composite
def small_scenarios(draw):
    """A 100 m x 100 m (x 40 m) world with up to three obstacles and two or three drones whose
    stations sit near the edges; time windows now and then."""
    dim = draw(st.sampled_from([2, 3]))
    coord = st.floats(15, 85).map(lambda x: round(x, 1))
    obstacles = []
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["cylinder", "box", "sphere"] if dim == 3 else ["cylinder", "box"]))
        c = [draw(coord), draw(coord), draw(st.floats(5, 35).map(lambda x: round(x, 1)))]
        r = draw(st.floats(3, 12).map(lambda x: round(x, 1)))
        if kind == "cylinder":
            obstacles.append({"type": kind, "center": c[:2], "radius": r})
        elif kind == "sphere":
            obstacles.append({"type": kind, "center": c, "radius": r})
        else:
            lo = [c[0] - r, c[1] - r] + ([0.0] if dim == 3 else [])
            hi = [c[0] + r, c[1] + r] + ([min(40.0, c[2] + r)] if dim == 3 else [])
            obstacles.append({"type": kind, "min": lo, "max": hi})
    edge = st.sampled_from([2.0, 98.0])
    side = st.floats(2, 98).map(lambda x: round(x, 1))
    height = st.floats(2, 38).map(lambda x: round(x, 1))

    def station():
        a, b = draw(edge), draw(side)
        xy = [a, b] if draw(st.booleans()) else [b, a]
        return xy + ([draw(height)] if dim == 3 else [])

    drones = []
    for k in range(draw(st.integers(2, 3))):
        d = {"id": f"D{k}", "start": station(), "goal": station(),
             "v_max": draw(st.sampled_from([4.0, 8.0, 12.0])), "a_max": draw(st.sampled_from([1.0, 3.0, 6.0]))}
        if draw(st.integers(0, 4)) == 0:
            d["latest_arrival"] = draw(st.sampled_from([5.0, 30.0, 120.0]))
        drones.append(d)
    world = {"bounds": {"min": [0.0, 0.0, 0.0][:dim], "max": [100.0, 100.0, 40.0][:dim]}, "resolution": 5.0}
    if dim == 2:
        world["dimension"] = 2
    return {
        "name": "drawn",
        "world": world,
        "safety": {"obstacle_clearance": draw(st.sampled_from([0.0, 1.0, 2.0])),
                   "separation": draw(st.sampled_from([3.0, 6.0]))},
        "obstacles": obstacles,
        "drones": drones,
    }


def test_small_scenarios_end_verified_or_with_a_reason(tmp_path_factory):
    outcomes: list[str] = []

    @SMALL
    @given(data=small_scenarios())
    def each(data):
        try:
            scenario = parse_scenario(data)
        except ScenarioError:
            assume(False)  # a station inside an obstacle, start == goal: refused, tested elsewhere
            return
        outcomes.append(_plan_or_reason(scenario, tmp_path_factory.mktemp("small")))

    each()
    assert "plan" in outcomes, outcomes


# --- the loader ---------------------------------------------------------------------------------

SCALARS = (
    st.none() | st.booleans() | st.integers(-(10**12), 10**12) | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=12)
)
KEYS = st.sampled_from(
    ["name", "world", "bounds", "min", "max", "resolution", "dimension", "safety", "separation",
     "obstacle_clearance", "drones", "id", "start", "goal", "v_max", "a_max", "obstacles", "type",
     "center", "radius", "couplings", "parameters", "settings", "study", "sensitivity", "report",
     "objective", "motion", "speed", "min_turn_radius"]
) | st.text(max_size=8)
DOCUMENTS = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(KEYS, inner, max_size=5),
                         max_leaves=25)


def _loads_or_refuses(text: str) -> None:
    try:
        parse_scenario_text(text, "fuzz.yaml")
    except ScenarioError as exc:
        assert str(exc).startswith("fuzz.yaml: ") and "\n" not in str(exc)


@LOADER
@given(doc=DOCUMENTS)
def test_random_documents_load_or_are_refused_in_one_line(doc):
    _loads_or_refuses(yaml.safe_dump(doc))


@LOADER
@given(text=st.text(alphabet=st.sampled_from(list("abc:-[]{},&*!|>'\"#% \n\t0123456789.e+") + ["\x00", "é"]),
                    max_size=80))
def test_random_text_loads_or_is_refused_in_one_line(text):
    _loads_or_refuses(text)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _paths(v, (*prefix, k))


PLACES = [p for p in _paths(BASE) if p]


@LOADER
@given(place=st.sampled_from(PLACES), value=DOCUMENTS, action=st.sampled_from(["replace", "delete", "add"]))
def test_damaged_scenarios_load_or_are_refused_in_one_line(place, value, action):
    doc = copy.deepcopy(BASE)
    parent = doc
    for key in place[:-1]:
        parent = parent[key]
    last = place[-1]
    if action == "replace":
        parent[last] = value
    elif action == "delete":
        del parent[last]
    elif isinstance(parent, dict):
        parent[f"{last}_extra"] = value
    else:
        parent.append(value)
    _loads_or_refuses(yaml.safe_dump(doc))
