"""The study stage: objectives and sweeps of a problem statement, with bisected thresholds; and
the scenario's settings block."""

from __future__ import annotations

import dataclasses

import pytest

from solver.errors import ScenarioError
from solver.pipeline import Runner, stage_configs
from solver.scenario import parse_scenario
from solver.scenario.variants import Assignment, make_variant
from solver.stages.conflicts import ConflictsConfig, find_conflicts
from solver.stages.paths import PathsConfig, plan_paths
from solver.stages.schedule import ScheduleConfig, plan_schedule
from solver.stages.study import StudyConfig, answer_row, parse_study, run_study, side_of
from solver.stages.trajectory import TrajectoryConfig, plan_trajectories
from tests.stages.test_fixed_speed import contest


def _with_parameters():
    doc = {
        "name": "c",
        "parameters": {"vB": 10.0},
        "world": {"dimension": 2, "bounds": {"min": [-2000, -2000], "max": [4500, 2000]}, "resolution": 10},
        "safety": {"obstacle_clearance": 0.0, "separation": 0.0},
        "drone_defaults": {"motion": "fixed_speed", "speed": 10.0, "min_turn_radius": 30.0,
                           "earliest_departure": 0.0, "latest_departure": 0.0},
        "obstacles": [{"type": "cylinder", "center": [0, 0], "radius": 500}],
        "couplings": [{"type": "line_of_sight_blocked", "drones": ["A", "B"], "obstacle": 0}],
        "drones": [
            {"id": "A", "start": [-1000, 0], "goal": [3500, 0]},
            {"id": "B", "start": [3500, 0], "goal": [-1000, 0], "speed": "${vB}"},
        ],
    }
    return doc


@pytest.mark.parametrize(
    "block, message",
    [
        ({"objectivs": []}, "unknown key 'objectivs'"),
        ({"objectives": ["fastest"]}, "study.objectives\\[0\\].objective"),
        ({"objectives": ["makespan", "makespan"]}, "listed twice"),
        ({"sweeps": [{"parameter": "vB"}]}, "needs parameter and values"),
        ({"sweeps": [{"parameter": "nope", "values": "1:2:1"}]}, "study.sweeps\\[0\\].*nope"),
        ({"sweeps": [{"parameter": "vB", "values": "1:2:0"}]}, "never reaches its stop"),
        ({"sweeps": [{"parameter": "vB", "values": [10], "objectives": ["Q9"]}]}, "must name objectives"),
        ({"sweeps": [{"parameter": "schedule.time_gap", "values": [1]}]}, "stage setting"),
        ({"sweeps": [{"parameter": "vB", "values": [-3]}]}, "speed"),
    ],
)
def test_a_bad_study_block_is_refused_naming_the_item(block, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario({**_with_parameters(), "study": block})


def test_the_block_is_kept_out_of_the_problem_digest():
    plain = parse_scenario(_with_parameters())
    studied = parse_scenario({**_with_parameters(), "study": {"objectives": ["makespan"]}})
    assert plain.digest() == studied.digest()
    assert studied.study.objectives[0].objective == "makespan"


def test_sides_and_the_answer_of_a_solved_plan():
    sc = contest()
    paths = plan_paths(sc, PathsConfig())
    sched = plan_schedule(sc, paths, find_conflicts(sc, paths, ConflictsConfig()), ScheduleConfig(compare=False))
    row = answer_row(sc, paths, sched)
    assert row["giving_way"] == "A" and row["first_drone"] == "B"
    assert row["answer"] == "A gives way, A-B opposite sides"
    assert row["added_m"] == pytest.approx(10.0 * row["hold_s"])
    import numpy as np

    above = np.array([[0.0, 0, 0], [5, 3, 0], [10, 0, 0]])
    assert side_of(above) == "left" and side_of(above[::-1]) == "right"


def test_a_threshold_is_bracketed_within_the_tolerance_and_both_sides_check_out():
    sc = parse_scenario(
        {**_with_parameters(), "study": {
            "objectives": [{"objective": "makespan", "label": "Q2"}],
            "sweeps": [{"label": "Q4", "parameter": "vB", "values": "17:21:2", "tolerance": 0.05}],
        }}
    )
    configs, _ = stage_configs(["trajectory.bend_evaluations=0"])  # sweeps keep the shortest routes
    result = run_study(sc, configs, StudyConfig(workers=1))
    th = result.thresholds
    assert len(th) == 1
    lo, hi = float(th["lo"].iloc[0]), float(th["hi"].iloc[0])
    assert 17 < lo < hi < 21 and hi - lo <= 0.05
    assert th["before"].iloc[0].startswith("A gives way") and th["after"].iloc[0].startswith("none")

    def answer(v):  # solved again, directly, at full line-of-sight resolution, and flown
        variant, _ = make_variant(sc, [Assignment("vB", v)])
        paths = plan_paths(variant, PathsConfig())
        conflicts = find_conflicts(variant, paths, ConflictsConfig())
        sched = plan_schedule(variant, paths, conflicts, ScheduleConfig(objective="makespan", compare=False))
        flown = plan_trajectories(variant, paths, conflicts, sched, TrajectoryConfig(bend_evaluations=0)).schedule
        return answer_row(variant, paths, flown)["giving_way"]

    assert answer(lo - 0.05) == "A" and answer(hi + 0.05) == "none"
    assert result.answers["label"].tolist() == ["Q2"]
    assert set(result.plans) == {"Q2"}


def test_the_settings_block_gives_defaults_that_the_command_line_overrides(tmp_path):
    sc = parse_scenario({**_with_parameters(), "settings": {"fidelity": {"runs": 3}, "schedule": {"time_gap": 0.5}}})
    assert sc.settings == ("fidelity.runs=3", "schedule.time_gap=0.5")
    runner = Runner(sc, tmp_path, overrides=["fidelity.runs=5"], log=None)
    assert runner.configs["fidelity"].runs == 5 and runner.configs["schedule"].time_gap == 0.5
    assert parse_scenario(_with_parameters()).digest() == sc.digest()
    bad = parse_scenario({**_with_parameters(), "settings": {"fidelity": {"runz": 3}}})
    with pytest.raises(ScenarioError, match="settings: .*fidelity.runz"):
        Runner(bad, tmp_path, log=None)
    with pytest.raises(ScenarioError, match="settings.fidelity.runs must be a plain value"):
        parse_scenario({**_with_parameters(), "settings": {"fidelity": {"runs": [1, 2]}}})


def test_an_empty_study_when_the_scenario_has_none():
    configs, _ = stage_configs([])
    assert run_study(contest(), configs, StudyConfig()).empty
    sc = dataclasses.replace(contest(), study=parse_study({"objectives": ["makespan"]}, contest()))
    assert run_study(sc, configs, StudyConfig(enabled=False)).empty


def test_every_value_of_a_sweep_is_checked_at_load():
    with pytest.raises(ScenarioError, match="study.sweeps\\[0\\]"):
        parse_scenario({**_with_parameters(), "study": {"sweeps": [{"parameter": "vB", "values": [10, 12, -1]}]}})


def test_a_text_setting_reaches_its_stage_as_written(tmp_path):
    sc = parse_scenario({**_with_parameters(), "settings": {"schedule": {"objective": "makespan: 1, total_time: 0.1"}}})
    runner = Runner(sc, tmp_path, log=None)
    assert runner.configs["schedule"].objective == "makespan:1,total_time:0.1"


def test_the_study_plans_with_the_plan_s_buffers():
    """Two multirotors cross: with the safety stage's separation buffer the one that gives way
    waits longer, so the study's answer moves (it planned the problem's own distances before)."""
    from solver.stages.safety import SafetyResult

    sc = parse_scenario({
        "name": "cross",
        "world": {"dimension": 2, "bounds": {"min": [0, 0], "max": [200, 200]}, "resolution": 5},
        "safety": {"obstacle_clearance": 5.0, "separation": 10.0},
        "drone_defaults": {"v_max": 10.0, "a_max": 4.0},
        "obstacles": [],
        "drones": [{"id": "A", "start": [10, 100], "goal": [190, 100]},
                   {"id": "B", "start": [100, 10], "goal": [100, 190]}],
        "study": {"objectives": ["makespan"]},
    })
    configs, _ = stage_configs(["trajectory.workers=1", "paths.workers=1", "schedule.workers=1"])
    own = run_study(sc, configs, StudyConfig()).answers.iloc[0]
    wide = SafetyResult("fixed", 0.0, 20.0, 0.05).distances
    buffered = run_study(sc, configs, StudyConfig(), distances=wide).answers.iloc[0]
    assert own["status"] == buffered["status"] == "optimal"
    assert buffered["last_arrival_s"] > own["last_arrival_s"] + 1.0
