"""Scenario variants: parameter paths, factors, and the sensitivity block's validation."""

from __future__ import annotations

import pytest

from solver.errors import ScenarioError
from solver.scenario import parse_scenario
from solver.scenario.variants import Assignment, factor_of, make_variant


def test_factor_text():
    assert factor_of("x0.8") == 0.8 and factor_of("×1.25") == 1.25 and factor_of(" x 2 ") == 2.0
    assert factor_of(0.8) is None and factor_of("fast") is None


def test_scenario_paths_and_factors(tiny):
    sc = parse_scenario(tiny)
    v, settings = make_variant(sc, [Assignment("safety.separation", "x1.5")])
    assert v.separation == pytest.approx(15.0) and settings == {}
    # every drone's own limit is scaled, whether it came from the defaults or the drone
    v, _ = make_variant(sc, [Assignment("drones.*.v_max", "x0.5")])
    assert [d.v_max for d in v.drones] == [5.0, 4.0]
    # drone_defaults keep their meaning: a drone with its own v_max keeps it
    v, _ = make_variant(sc, [Assignment("drone_defaults.v_max", 6)])
    assert [d.v_max for d in v.drones] == [6.0, 8.0]
    v, _ = make_variant(sc, [Assignment("drones.B.a_max", 1.5), Assignment("obstacles.0.radius", 12)])
    assert v.drones[1].a_max == 1.5 and v.drones[0].a_max == 3.0 and v.obstacles[0].radius == 12
    # the base is untouched
    assert sc.separation == 10.0 and sc.drones[1].v_max == 8.0


def test_stage_settings_are_passed_through(tiny):
    sc = parse_scenario(tiny)
    v, settings = make_variant(sc, [Assignment("schedule.objective", "total_time")])
    assert settings == {"schedule": {"objective": "total_time"}} and v.digest() == sc.digest()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("safety.separation", -1, r"safety.separation = -1: safety.separation must be zero or positive"),
        ("drones.Q.v_max", 3, r"no drone has the id 'Q'"),
        ("obstacles.7.radius", 3, r"obstacles has items 0..2, not '7'"),
        ("safety.separaton", 3, r"did you mean 'separation'"),
        ("drones.*.start", "x2", r"a factor needs a number there"),
    ],
)
def test_bad_variants_name_the_parameter_and_value(tiny, path, value, message):
    with pytest.raises(ScenarioError, match=message):
        make_variant(parse_scenario(tiny), [Assignment(path, value)])


def test_the_sensitivity_block_is_checked_when_the_file_is_loaded(tiny):
    tiny["sensitivity"] = {"safety.separation": [5, 10, "x2"], "drones.B.v_max": [6, 8]}
    sc = parse_scenario(tiny)
    assert sc.sensitivity == (("safety.separation", (5, 10, "x2")), ("drones.B.v_max", (6, 8)))
    tiny["sensitivity"] = {"safety.separation": [5, -3]}
    with pytest.raises(ScenarioError, match=r"safety.separation = -3"):
        parse_scenario(tiny)
    tiny["sensitivity"] = {"safety.separation": []}
    with pytest.raises(ScenarioError, match=r"sensitivity.safety.separation must be a non-empty list"):
        parse_scenario(tiny)
    tiny["sensitivity"] = {"separation": [1]}
    with pytest.raises(ScenarioError, match=r"'separation' is not declared in parameters \(declared: none\)"):
        parse_scenario(tiny)
    tiny["sensitivity"] = {"safety..separation": [1]}
    with pytest.raises(ScenarioError, match=r"not a dotted parameter path"):
        parse_scenario(tiny)


def test_parameters_block_moves_one_value_everywhere_it_is_used(tiny):
    tiny["parameters"] = {"dA": 95, "speed": 9.5, "tag": "A"}
    tiny["drones"][0]["goal"] = ["${dA}", 50, 20]
    tiny["drones"][0]["v_max"] = "${speed}"
    tiny["drones"][0]["id"] = "D${tag}"
    sc = parse_scenario(tiny)
    assert sc.drones[0].goal[0] == 95 and sc.drones[0].v_max == 9.5 and sc.drones[0].id == "DA"
    v, _ = make_variant(sc, [Assignment("dA", 80), Assignment("speed", "x2")])
    assert v.drones[0].goal[0] == 80 and v.drones[0].v_max == 19.0
    # a factor and a drone id work on what the ${...} stands for
    tiny["parameters"]["sep"] = 12
    tiny["safety"]["separation"] = "${sep}"
    sc = parse_scenario(tiny)
    v, _ = make_variant(sc, [Assignment("safety.separation", "x0.5"), Assignment("drones.DA.a_max", 2)])
    assert v.separation == 6 and v.drones[0].a_max == 2
    v, _ = make_variant(sc, [Assignment("drones.*.v_max", "x0.5")])
    assert [d.v_max for d in v.drones] == [4.75, 4.0]
    # mixed text stays text; without a parameters block ${...} is plain text
    tiny["description"] = "Separation ${sep}: tight #1"
    assert parse_scenario(tiny).description == "Separation 12: tight #1"
    plain = dict(tiny, description="costs ${x}")
    del plain["parameters"]
    plain["safety"] = {"obstacle_clearance": 4.0, "separation": 10.0}
    plain["drones"] = [dict(d, id="A", goal=[95, 50, 20], v_max=9.5) if d["id"] == "D${tag}" else d for d in plain["drones"]]
    assert parse_scenario(plain).description == "costs ${x}"
    # a one-word path that is a top-level key is the scenario's, not a parameter
    v, _ = make_variant(sc, [Assignment("objective", "total_time")])
    assert v.objective == "total_time"
    tiny["drones"][1]["goal"] = ["${dB}", 95, 20]
    with pytest.raises(ScenarioError, match=r"drones\[1\].goal\[0\]: \$\{dB\} is not declared in parameters \(declared: dA, speed, tag, sep\)"):
        parse_scenario(tiny)


def test_study_blocks_do_not_change_the_problem(tiny):
    base = parse_scenario(tiny)
    tiny["sensitivity"] = {"safety.separation": [5, 10]}
    tiny["report"] = {"lang": "zh", "title": "Our paper"}
    other = parse_scenario(tiny)
    assert other.digest() == base.digest() and other.to_dict() == base.to_dict()
    assert other.report_lang == "zh" and other.report_title == "Our paper"
    tiny["report"] = {"lang": "fr"}
    with pytest.raises(ScenarioError, match=r"report.lang must be one of en, zh, got 'fr'"):
        parse_scenario(tiny)
    tiny["report"] = {"lang": "en", "colour": "red"}
    with pytest.raises(ScenarioError, match=r"report: unknown key|unknown key report.colour"):
        parse_scenario(tiny)
