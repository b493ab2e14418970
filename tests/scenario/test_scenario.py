"""One test per validation rule of the scenario format."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from solver.errors import ScenarioError
from solver.geometry import Box, Cylinder, Sphere
from solver.scenario import MAX_GRID_CELLS, load_scenario, parse_scenario, parse_scenario_text
from tests.conftest import DATA


def test_valid_scenario_is_frozen_and_resolved(tiny):
    s = parse_scenario(tiny)
    assert s.name == "tiny" and s.dimension == 3
    assert [d.id for d in s.drones] == ["A", "B"]
    assert s.drones[0].v_max == 10.0 and s.drones[1].v_max == 8.0  # a drone's own value wins
    assert s.drones[0].earliest_departure == 0.0
    assert isinstance(s.obstacles[0], Cylinder) and isinstance(s.obstacles[1], Box)
    assert isinstance(s.obstacles[2], Sphere)
    with pytest.raises(ValueError):
        s.drones[0].start[0] = 1.0  # arrays are read-only
    # the canonical form parses back to the same scenario
    assert parse_scenario(s.to_dict()).digest() == s.digest()


@pytest.mark.parametrize("path", sorted(DATA.glob("*.yaml")), ids=lambda p: p.name)
def test_bundled_datasets_are_valid(path):
    s = load_scenario(path)
    assert s.description, "every dataset says what it exercises"


def _bad(tiny, mutate, match):
    data = copy.deepcopy(tiny)
    mutate(data)
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(data)


def test_yaml_syntax_error_names_line():
    with pytest.raises(
        ScenarioError, match=r"f.yaml: YAML syntax error at line 4, column 13: expected .,. or .\]."
    ):
        parse_scenario_text("name: x\nworld:\n  bounds: [1, 2\n  resolution: 5\n", "f.yaml")


def test_empty_file():
    with pytest.raises(ScenarioError, match="f.yaml: the file is empty"):
        parse_scenario_text("\n# only a comment\n", "f.yaml")


def test_top_level_not_a_mapping():
    with pytest.raises(ScenarioError, match="top level must be a mapping"):
        parse_scenario_text("- 1\n- 2\n")


def test_duplicate_yaml_key():
    with pytest.raises(ScenarioError, match="duplicate key 'name'"):
        parse_scenario_text("name: a\nname: b\n")


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario(tmp_path / "nope.yaml")


def test_missing_key(tiny):
    _bad(tiny, lambda d: d.pop("safety"), "missing key safety")
    _bad(tiny, lambda d: d["world"].pop("resolution"), "missing key world.resolution")
    _bad(tiny, lambda d: d["drones"][0].pop("goal"), r"missing key drones\[0\] \(id A\).goal")


def test_missing_drone_limit_names_both_places(tiny):
    def mutate(d):
        d.pop("drone_defaults")

    _bad(tiny, mutate, r"missing key drones\[0\] \(id A\).v_max \(set it here or in drone_defaults\)")


def test_unknown_key_suggests_the_nearest(tiny):
    _bad(
        tiny,
        lambda d: d["safety"].update(seperation=3),
        r"unknown key safety.seperation \(did you mean 'separation'\?\)",
    )
    _bad(tiny, lambda d: d.update(dronez=[]), r"unknown key dronez \(did you mean 'drones'\?\)")
    _bad(
        tiny,
        lambda d: d["drones"][1].update(vmax=3),
        r"unknown key drones\[1\] \(id B\).vmax \(did you mean 'v_max'\?\)",
    )


def test_wrong_types(tiny):
    _bad(
        tiny,
        lambda d: d["world"].update(resolution="fine"),
        "world.resolution must be a number, got text 'fine'",
    )
    _bad(
        tiny,
        lambda d: d["safety"].update(separation=True),
        "safety.separation must be a number, got a boolean",
    )
    _bad(tiny, lambda d: d.update(world=[1, 2]), "world must be a mapping, got a list")
    _bad(tiny, lambda d: d["drones"][0].update(start="here"), r"start must be a list of 3 numbers")
    _bad(tiny, lambda d: d.update(drones={"A": 1}), "drones must be a non-empty list, got a mapping")
    _bad(tiny, lambda d: d["drones"][0].update(id=[1]), r"drones\[0\].id must be text")


def test_nan_and_infinite_numbers(tiny):
    _bad(
        tiny,
        lambda d: d["safety"].update(separation=float("nan")),
        "safety.separation must be a finite number, got nan",
    )
    _bad(
        tiny,
        lambda d: d["drones"][0].update(goal=[1, float("inf"), 2]),
        r"goal\[1\] must be a finite number, got inf",
    )
    with pytest.raises(ScenarioError, match="must be a finite number"):
        parse_scenario_text(
            "name: x\nworld: {bounds: {min: [0,0,0], max: [1,1,1]}, resolution: .nan}\n"
            "safety: {obstacle_clearance: 1, separation: 1}\ndrones: []\n"
        )


def test_absurd_numbers(tiny):
    _bad(tiny, lambda d: d["drones"][0].update(v_max=1e300), r"v_max = 1e\+300 is out of range")


def test_non_positive_limits(tiny):
    _bad(tiny, lambda d: d["drone_defaults"].update(v_max=0), "drone_defaults.v_max must be positive, got 0")
    _bad(
        tiny,
        lambda d: d["drones"][1].update(v_max=-2.0),
        r"drones\[1\] \(id B\).v_max must be positive, got -2.0",
    )
    _bad(tiny, lambda d: d["drones"][0].update(a_max=0.0), r"a_max must be positive")
    _bad(tiny, lambda d: d["world"].update(resolution=0), "world.resolution must be positive, got 0")
    _bad(
        tiny,
        lambda d: d["obstacles"][0].update(radius=-1),
        r"obstacles\[0\] \(cylinder\).radius must be positive",
    )
    _bad(
        tiny,
        lambda d: d["obstacles"][2].update(radius=0),
        r"obstacles\[2\] \(sphere\).radius must be positive",
    )
    _bad(
        tiny,
        lambda d: d["safety"].update(obstacle_clearance=-1),
        "safety.obstacle_clearance must be zero or positive",
    )
    _bad(
        tiny,
        lambda d: d["drones"][0].update(earliest_departure=-5),
        "earliest_departure must be zero or positive",
    )


def test_inverted_bounds(tiny):
    _bad(
        tiny,
        lambda d: d["world"]["bounds"].update(max=[100, -1, 40]),
        r"world.bounds: min.y = 0 is not below max.y = -1",
    )
    _bad(
        tiny,
        lambda d: d["obstacles"][1].update(max=[5, 90, 20]),
        r"obstacles\[1\] \(box\): min.x = 10 is not below max.x = 5",
    )
    _bad(tiny, lambda d: d["obstacles"][0].update(z_min=50), r"z_min = 50 is not below z_max = 40")


def test_unknown_obstacle_type(tiny):
    _bad(
        tiny,
        lambda d: d["obstacles"].append({"type": "cone", "center": [1, 1]}),
        r"obstacles\[3\].type 'cone' is not a known obstacle type",
    )
    _bad(tiny, lambda d: d["obstacles"].append({"type": "cylindre"}), r"did you mean 'cylinder'")
    _bad(tiny, lambda d: d["obstacles"].append({"center": [1, 1]}), r"missing key obstacles\[3\].type")


def test_duplicate_drone_ids(tiny):
    _bad(tiny, lambda d: d["drones"][1].update(id="A"), r"drones\[1\]: id 'A' is already used by drones\[0\]")


def test_station_outside_bounds(tiny):
    _bad(
        tiny,
        lambda d: d["drones"][0].update(start=[-5, 50, 20]),
        r"drones\[0\] \(id A\): start \(-5.0, 50.0, 20.0\) lies outside world.bounds",
    )
    _bad(
        tiny,
        lambda d: d["drones"][1].update(goal=[50, 95, 41]),
        r"drones\[1\] \(id B\): goal .* lies outside world.bounds",
    )


def test_station_inside_obstacle(tiny):
    _bad(
        tiny,
        lambda d: d["drones"][0].update(start=[20, 80, 10]),
        r"drones\[0\] \(id A\): start \(20.0, 80.0, 10.0\) lies inside obstacle 1 \(box\)",
    )


def test_station_too_close_to_obstacle(tiny):
    _bad(
        tiny,
        lambda d: d["drones"][1].update(goal=[62, 50, 20]),
        r"drones\[1\] \(id B\): goal \(62.0, 50.0, 20.0\) is 2.00 m from obstacle 0 \(cylinder\), needs 4 m clearance",
    )


def test_start_equals_goal(tiny):
    _bad(tiny, lambda d: d["drones"][0].update(goal=[5, 50, 20]), "start and goal are the same point")


def test_name_must_be_plain(tiny):
    for name in ["../escape", "a/b", "", ".", "..", "x" * 65, "with space", 12]:
        _bad(tiny, lambda d, n=name: d.update(name=n), "is not a plain name")


def test_point_dimension_mismatch(tiny):
    _bad(
        tiny,
        lambda d: d["drones"][0].update(start=[5, 50]),
        r"start has 2 coordinates, a point in this 3D world .* has 3",
    )
    data = copy.deepcopy(tiny)
    data["world"] = {"dimension": 2, "bounds": {"min": [0, 0], "max": [100, 100]}, "resolution": 5.0}
    data["obstacles"] = []
    with pytest.raises(ScenarioError, match=r"start has 3 coordinates, a point in this 2D world"):
        parse_scenario(data)


def test_bad_dimension(tiny):
    _bad(tiny, lambda d: d["world"].update(dimension=4), "world.dimension must be 2 or 3, got 4")


def test_grid_too_large_is_refused_naming_resolution(tiny):
    _bad(
        tiny,
        lambda d: d["world"].update(resolution=0.001),
        r"world.resolution 0.001 gives a grid of .* cells .* use a resolution of at least",
    )
    # refused before anything is allocated, however absurd
    _bad(tiny, lambda d: d["world"].update(resolution=1e-300), r"world.resolution 1e-300 gives a grid")
    assert MAX_GRID_CELLS >= 200 * 200 * 40


def test_no_drones(tiny):
    _bad(tiny, lambda d: d.update(drones=[]), "drones is empty")


def test_2d_scenario_is_lifted_to_3d():
    s = load_scenario(DATA / "plane.yaml")
    assert s.dimension == 2
    assert all(d.start[2] == 0.0 and d.goal[2] == 0.0 for d in s.drones)
    assert all(math.isinf(o.z_min) for o in s.obstacles if isinstance(o, Cylinder))
    # a 2D "sphere" is a circle: an infinite cylinder
    assert not any(isinstance(o, Sphere) for o in s.obstacles)
    assert np.array_equal(s.bounds_min, [0.0, 0.0, 0.0])


def test_time_windows_and_min_speed(tiny):
    _bad(
        tiny,
        lambda d: d["drones"][0].update(earliest_departure=5, latest_departure=2),
        r"latest_departure 2 s is before earliest_departure 5 s",
    )
    _bad(
        tiny,
        lambda d: d["drones"][0].update(latest_arrival=0),
        r"latest_arrival 0 s is not after earliest_departure 0 s",
    )
    _bad(
        tiny,
        lambda d: d["drones"][1].update(v_min=8.0),
        r"drones\[1\] \(id B\): v_min 8 m/s is not below v_max 8 m/s",
    )
    _bad(tiny, lambda d: d["drones"][0].update(latest_arrival="soon"), r"latest_arrival must be a number")
    s = parse_scenario({**tiny, "drones": [{**tiny["drones"][0], "latest_arrival": 100.0, "v_min": 1.0}]})
    assert s.drones[0].latest_arrival == 100.0 and math.isinf(s.drones[0].latest_departure)
    assert s.drones[0].v_min == 1.0
    assert parse_scenario(s.to_dict()).digest() == s.digest()


def test_objective_forms(tiny):
    assert parse_scenario(tiny).objective == "makespan"
    assert parse_scenario({**tiny, "objective": "total_time"}).objective == "total_time"
    mixed = parse_scenario({**tiny, "objective": {"total_time": 0.5, "makespan": 1}})
    assert mixed.objective == "makespan:1,total_time:0.5"
    _bad(tiny, lambda d: d.update(objective="fastest"), r"objective: 'fastest' is not an objective")
    _bad(
        tiny,
        lambda d: d.update(objective={"makespan": -1}),
        r"objective: the weight of makespan must be a positive number",
    )
    _bad(tiny, lambda d: d.update(objective=3), r"objective must be one of makespan")


def test_an_obstacle_type_that_is_a_list_is_refused_in_one_line(tiny):
    # found by the property test: an unhashable type once raised a TypeError
    tiny["obstacles"][0]["type"] = []
    with pytest.raises(ScenarioError, match=r"obstacles\[0\].type \[\] is not a known obstacle type"):
        parse_scenario(tiny)
