"""Fixed-speed drones (``motion: fixed_speed``) and ``couplings`` in the scenario format: the
derived limits against their definitions, one ``pytest.raises`` per validation branch, and the
canonical form."""

from __future__ import annotations

import copy
import math

import pytest

from solver.errors import ScenarioError
from solver.scenario import Coupling, load_scenario, parse_scenario
from tests.conftest import DATA

PLANE = {
    "name": "plane",
    "world": {"dimension": 2, "bounds": {"min": [-2000, -2000], "max": [4000, 2000]}, "resolution": 10},
    "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
    "drone_defaults": {"motion": "fixed_speed", "speed": 10.0, "min_turn_radius": 30.0},
    "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": 500}],
    "drones": [
        {"id": "alpha", "start": [-1000, 0], "goal": [3500, 0]},
        {"id": "beta", "start": [3500, 0], "goal": [-1000, 0], "speed": 25.0},
        {
            "id": "gamma",
            "start": [0, 1000],
            "goal": [0, -1000],
            "motion": "multirotor",
            "v_max": 8.0,
            "a_max": 2.0,
        },
    ],
    "couplings": [{"type": "line_of_sight_blocked", "drones": ["alpha", "beta"], "obstacle": 0}],
}


@pytest.fixture
def plane() -> dict:
    """A valid 2D scenario with two fixed-speed drones, a multirotor and one coupling."""
    return copy.deepcopy(PLANE)


def _bad(data: dict, mutate, match: str) -> None:
    data = copy.deepcopy(data)
    mutate(data)
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(data)


# ---------------------------------------------------------------------------------------------
# Fixed-speed drones
# ---------------------------------------------------------------------------------------------


def test_fixed_speed_limits_follow_from_speed_and_turning_radius(plane):
    s = parse_scenario(plane)
    alpha, beta, gamma = s.drones
    # from drone_defaults
    assert alpha.fixed_speed and alpha.motion == "fixed_speed"
    assert alpha.v_max == 10.0 and alpha.min_turn_radius == 30.0
    assert alpha.a_max == pytest.approx(10.0**2 / 30.0, rel=1e-15)  # centripetal v^2 / R
    # the drone's own speed wins over the default, the radius still comes from the defaults
    assert beta.fixed_speed and beta.v_max == 25.0 and beta.min_turn_radius == 30.0
    assert beta.a_max == pytest.approx(25.0**2 / 30.0, rel=1e-15)
    # a drone may say it is a multirotor when the defaults are fixed-speed
    assert not gamma.fixed_speed and gamma.motion == "multirotor"
    assert (gamma.v_max, gamma.a_max, gamma.min_turn_radius) == (8.0, 2.0, 0.0)


def test_motion_on_the_drone_itself(plane):
    plane["drone_defaults"] = {"v_max": 7.0, "a_max": 3.0}
    plane["drones"][0].update(motion="fixed_speed", speed=12.0, min_turn_radius=40.0)
    plane["drones"][1].update(motion="fixed_speed", min_turn_radius=20.0)
    del plane["drones"][2]["motion"]
    s = parse_scenario(plane)
    alpha, beta, gamma = s.drones
    assert alpha.fixed_speed and alpha.v_max == 12.0 and alpha.a_max == pytest.approx(144.0 / 40.0)
    assert beta.fixed_speed and beta.v_max == 25.0 and beta.a_max == pytest.approx(625.0 / 20.0)
    assert not gamma.fixed_speed and gamma.motion == "multirotor"  # the default motion
    assert gamma.v_max == 8.0 and gamma.min_turn_radius == 0.0


def test_defaults_may_hold_the_limits_of_both_kinds(plane):
    # a multirotor takes v_max / a_max from the defaults, a fixed-speed drone speed / radius
    plane["drone_defaults"].update(v_max=6.0, a_max=1.5)
    del plane["drones"][2]["v_max"], plane["drones"][2]["a_max"]
    s = parse_scenario(plane)
    assert (s.drones[0].v_max, s.drones[0].min_turn_radius) == (10.0, 30.0)
    assert (s.drones[2].v_max, s.drones[2].a_max, s.drones[2].min_turn_radius) == (6.0, 1.5, 0.0)


def test_departure_windows_still_apply_to_fixed_speed_drones(plane):
    plane["drone_defaults"].update(earliest_departure=5.0, latest_departure=5.0)
    plane["drones"][1]["latest_arrival"] = 900.0
    s = parse_scenario(plane)
    assert (s.drones[0].earliest_departure, s.drones[0].latest_departure) == (5.0, 5.0)
    assert s.drones[1].latest_arrival == 900.0 and math.isinf(s.drones[0].latest_arrival)


@pytest.mark.parametrize("key", ["v_max", "a_max", "v_min"])
def test_multirotor_limit_on_a_fixed_speed_drone_is_refused(plane, key):
    _bad(
        plane,
        lambda d: d["drones"][0].update({key: 5.0}),
        rf"drones\[0\] \(id alpha\)\.{key} has no meaning for a fixed_speed drone.*give speed and min_turn_radius",
    )


@pytest.mark.parametrize("key", ["speed", "min_turn_radius"])
def test_fixed_speed_field_on_a_multirotor_is_refused(plane, key):
    _bad(
        plane,
        lambda d: d["drones"][2].update({key: 5.0}),
        rf"drones\[2\] \(id gamma\)\.{key} has no meaning for a multirotor drone.*motion: fixed_speed",
    )


@pytest.mark.parametrize("key", ["speed", "min_turn_radius"])
def test_missing_fixed_speed_limit_names_both_places(plane, key):
    _bad(
        plane,
        lambda d: d["drone_defaults"].pop(key),
        rf"missing key drones\[0\] \(id alpha\)\.{key} \(set it here or in drone_defaults\)",
    )


def test_fixed_speed_limits_must_be_positive(plane):
    _bad(
        plane,
        lambda d: d["drones"][1].update(speed=0),
        r"drones\[1\] \(id beta\)\.speed must be positive, got 0",
    )
    _bad(
        plane,
        lambda d: d["drones"][1].update(min_turn_radius=-3.0),
        r"drones\[1\] \(id beta\)\.min_turn_radius must be positive, got -3.0",
    )
    _bad(
        plane,
        lambda d: d["drone_defaults"].update(speed=-1),
        r"drone_defaults\.speed must be positive, got -1",
    )
    _bad(
        plane,
        lambda d: d["drone_defaults"].update(min_turn_radius="wide"),
        r"drone_defaults\.min_turn_radius must be a number, got text 'wide'",
    )
    _bad(
        plane,
        lambda d: d["drones"][0].update(speed=True),
        r"drones\[0\] \(id alpha\)\.speed must be a number",
    )


def test_unknown_motion_suggests_the_nearest(plane):
    _bad(
        plane,
        lambda d: d["drones"][0].update(motion="fixed-speed"),
        r"drones\[0\] \(id alpha\)\.motion 'fixed-speed' is not a known motion \(did you mean 'fixed_speed'\?\); "
        r"known: multirotor, fixed_speed",
    )
    _bad(
        plane,
        lambda d: d["drone_defaults"].update(motion="multirotr"),
        r"drone_defaults\.motion 'multirotr' is not a known motion \(did you mean 'multirotor'\?\)",
    )
    _bad(plane, lambda d: d["drones"][0].update(motion="glider"), r"'glider' is not a known motion; known:")


def test_unknown_default_key_suggests_fixed_speed_fields(plane):
    _bad(
        plane,
        lambda d: d["drone_defaults"].update(sped=3),
        r"unknown key drone_defaults\.sped \(did you mean 'speed'\?\)",
    )
    _bad(
        plane,
        lambda d: d["drones"][0].update(min_turn_radiu=3),
        r"unknown key drones\[0\] \(id alpha\)\.min_turn_radiu \(did you mean 'min_turn_radius'\?\)",
    )


# ---------------------------------------------------------------------------------------------
# Couplings
# ---------------------------------------------------------------------------------------------


def test_couplings_are_parsed_with_sorted_drone_indices(plane):
    plane["obstacles"].append({"type": "cylinder", "center": [2000, 1500], "radius": 100})
    plane["couplings"].append({"type": "line_of_sight_blocked", "drones": ["gamma", "alpha"], "obstacle": 1})
    s = parse_scenario(plane)
    assert s.couplings == (
        Coupling("line_of_sight_blocked", (0, 1), 0),
        Coupling("line_of_sight_blocked", (0, 2), 1),  # gamma (2), alpha (0) -> (0, 2)
    )
    assert all(isinstance(i, int) for c in s.couplings for i in c.drones)


@pytest.mark.parametrize("value", [None, []])
def test_no_couplings(plane, value):
    plane["couplings"] = value
    assert parse_scenario(plane).couplings == ()
    del plane["couplings"]
    assert parse_scenario(plane).couplings == ()


def test_coupling_type_is_checked_with_a_suggestion(plane):
    _bad(
        plane,
        lambda d: d["couplings"][0].update(type="line_of_sight_blockd"),
        r"couplings\[0\]\.type 'line_of_sight_blockd' is not a known coupling "
        r"\(did you mean 'line_of_sight_blocked'\?\); known: line_of_sight_blocked",
    )
    _bad(
        plane,
        lambda d: d["couplings"][0].update(type="tether"),
        r"couplings\[0\]\.type 'tether' is not a known coupling;",
    )


def test_coupling_drone_ids_are_checked(plane):
    _bad(
        plane,
        lambda d: d["couplings"][0].update(drones=["alpha", "bata"]),
        r"couplings\[0\]\.drones: 'bata' is not a drone id \(did you mean 'beta'\?\)",
    )
    _bad(
        plane,
        lambda d: d["couplings"][0].update(drones=["zzz", "beta"]),
        r"couplings\[0\]\.drones: 'zzz' is not a drone id$",
    )
    _bad(
        plane,
        lambda d: d["couplings"][0].update(drones=["beta", "beta"]),
        r"couplings\[0\]\.drones names drone 'beta' twice; a coupling joins two drones",
    )


@pytest.mark.parametrize("pair", [["alpha"], ["alpha", "beta", "gamma"], "alpha", {"alpha": "beta"}, None])
def test_coupling_drones_must_be_a_pair(plane, pair):
    _bad(
        plane,
        lambda d: d["couplings"][0].update(drones=pair),
        r"couplings\[0\]\.drones must be a list of two drone ids, got ",
    )


@pytest.mark.parametrize("obstacle", [1, -1, True, "0", 0.0, None])
def test_coupling_obstacle_must_be_an_index(plane, obstacle):
    _bad(
        plane,
        lambda d: d["couplings"][0].update(obstacle=obstacle),
        rf"couplings\[0\]\.obstacle must be the index of an obstacle \(0\.\.0\), got {obstacle!r}",
    )


def test_coupling_obstacle_without_obstacles(plane):
    _bad(
        plane,
        lambda d: d.update(obstacles=[]),
        r"couplings\[0\]\.obstacle 0: the scenario has no obstacles",
    )


def test_coupling_shapes(plane):
    _bad(plane, lambda d: d.update(couplings={"type": "x"}), r"couplings must be a list, got a mapping")
    _bad(plane, lambda d: d["couplings"].append("alpha-beta"), r"couplings\[1\] must be a mapping, got text")
    _bad(plane, lambda d: d["couplings"][0].pop("obstacle"), r"missing key couplings\[0\]\.obstacle")
    _bad(plane, lambda d: d["couplings"][0].pop("drones"), r"missing key couplings\[0\]\.drones")
    _bad(
        plane,
        lambda d: d["couplings"][0].update(obstacel=0),
        r"unknown key couplings\[0\]\.obstacel \(did you mean 'obstacle'\?\)",
    )


def test_coupling_values_may_come_from_parameters(plane):
    plane["parameters"] = {"who": "beta", "which": 0}
    plane["couplings"][0].update(drones=["alpha", "${who}"], obstacle="${which}")
    assert parse_scenario(plane).couplings == (Coupling("line_of_sight_blocked", (0, 1), 0),)


# ---------------------------------------------------------------------------------------------
# Canonical form
# ---------------------------------------------------------------------------------------------


def test_to_dict_writes_fixed_speed_drones_and_couplings(plane):
    s = parse_scenario(plane)
    out = s.to_dict()
    alpha, beta, gamma = out["drones"]
    assert alpha["motion"] == "fixed_speed" and alpha["speed"] == 10.0 and alpha["min_turn_radius"] == 30.0
    assert beta["speed"] == 25.0
    for d in (alpha, beta):
        assert "v_max" not in d and "a_max" not in d and "v_min" not in d
    assert gamma["v_max"] == 8.0 and gamma["a_max"] == 2.0
    assert "speed" not in gamma and "min_turn_radius" not in gamma
    assert out["couplings"] == [{"type": "line_of_sight_blocked", "drones": ["alpha", "beta"], "obstacle": 0}]
    # the canonical form is a valid scenario meaning the same problem
    back = parse_scenario(out)
    assert back.digest() == s.digest()
    assert back.couplings == s.couplings
    for d0, d1 in zip(s.drones, back.drones):
        assert (d1.motion, d1.v_max, d1.a_max, d1.min_turn_radius) == (
            d0.motion,
            d0.v_max,
            d0.a_max,
            d0.min_turn_radius,
        )


def test_to_dict_leaves_couplings_out_when_there_are_none(plane):
    with_coupling = parse_scenario(plane)
    del plane["couplings"]
    s = parse_scenario(plane)
    assert "couplings" not in s.to_dict()
    assert s.digest() != with_coupling.digest()  # a coupling changes the problem
    plane["couplings"] = []
    assert parse_scenario(plane).digest() == s.digest()


def test_coupling_order_of_ids_does_not_change_the_problem(plane):
    s = parse_scenario(plane)
    plane["couplings"][0]["drones"] = ["beta", "alpha"]
    assert parse_scenario(plane).digest() == s.digest()


def test_motion_changes_the_digest(plane):
    # same v_max and a_max written two ways: a fixed-speed drone is a different problem
    s = parse_scenario(plane)
    plane["drones"][0] = {
        "id": "alpha",
        "start": [-1000, 0],
        "goal": [3500, 0],
        "motion": "multirotor",
        "v_max": 10.0,
        "a_max": 10.0**2 / 30.0,
    }
    other = parse_scenario(plane)
    assert other.drones[0].v_max == s.drones[0].v_max and other.drones[0].a_max == pytest.approx(
        s.drones[0].a_max
    )
    assert other.digest() != s.digest()


# ---------------------------------------------------------------------------------------------
# The bundled contest problem
# ---------------------------------------------------------------------------------------------


def test_shenzhen_2023c_loads():
    s = load_scenario(DATA / "shenzhen2023c.yaml")
    assert s.dimension == 2
    assert s.drone_ids == ("A", "B")
    for d in s.drones:
        assert d.fixed_speed and d.v_max == 10.0 and d.min_turn_radius == 30.0
        assert d.a_max == pytest.approx(10.0**2 / 30.0)
        assert d.earliest_departure == 0.0 and d.latest_departure == 0.0  # both leave at once
    a, b = s.drones
    assert tuple(a.start) == (-1000.0, 0.0, 0.0) and tuple(a.goal) == (3500.0, 0.0, 0.0)
    assert tuple(b.start) == (3500.0, 0.0, 0.0) and tuple(b.goal) == (-1000.0, 0.0, 0.0)
    assert (
        len(s.obstacles) == 1
        and s.obstacles[0].radius == 500.0
        and tuple(s.obstacles[0].center) == (0.0, 0.0)
    )
    assert s.couplings == (Coupling("line_of_sight_blocked", (0, 1), 0),)
    assert s.objective == "first_arrival"
    assert parse_scenario(s.to_dict()).digest() == s.digest()
