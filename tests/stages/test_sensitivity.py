"""The sensitivity stage: one-at-a-time variants through paths, conflicts and schedule."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from solver.errors import ConfigError, ScenarioError
from solver.pipeline import stage_configs
from solver.scenario import load_scenario, parse_scenario
from solver.stages.conflicts import find_conflicts
from solver.stages.paths import plan_paths
from solver.stages.schedule import plan_schedule
from solver.stages.sensitivity import SensitivityConfig, analyse_sensitivity
from tests.conftest import DATA


@pytest.fixture(scope="module")
def sanity():
    return load_scenario(DATA / "sanity.yaml")


@pytest.fixture(scope="module")
def base(sanity):
    configs, _ = stage_configs([])
    paths = plan_paths(sanity, configs["paths"])
    return configs, paths


def _direct(scenario, configs):
    """The oracle: the stages called one by one on the variant, nothing reused."""
    paths = plan_paths(scenario, configs["paths"])
    conflicts = find_conflicts(scenario, paths, configs["conflicts"])
    sched = plan_schedule(scenario, paths, conflicts, dataclasses.replace(configs["schedule"], compare=False))
    return paths, conflicts, sched


def test_default_sweep_rows_equal_the_stages_run_directly(sanity, base):
    configs, paths = base
    res = analyse_sensitivity(sanity, paths, configs, SensitivityConfig(separation_factors="0.5,1",
                                                                      v_max_factors="0.8,1"))
    t = res.table
    assert res.source == "default" and res.parameters == ("safety.separation", "drones.*.v_max")
    assert list(t["value"]) == ["×0.5", "×1", "×0.8", "×1"]
    for k, (sep, vf) in enumerate([(0.5, 1), (1, 1), (1, 0.8), (1, 1)]):
        sc = dataclasses.replace(
            sanity,
            separation=sanity.separation * sep,
            drones=tuple(dataclasses.replace(d, v_max=d.v_max * vf) for d in sanity.drones),
        )
        p, c, s = _direct(sc, configs)
        row = t.iloc[k]
        assert row["status"] == "optimal"
        assert row["makespan_s"] == pytest.approx(s.makespan, abs=1e-9)
        assert row["bound_s"] == pytest.approx(s.makespan_bound, abs=1e-9)
        assert row["boxes"] == len(c) and row["path_m"] == pytest.approx(p.lengths.sum())
        assert row["makespan_s"] >= row["bound_s"] - 1e-9
    # slower drones cannot finish earlier
    assert t.iloc[2]["makespan_s"] >= t.iloc[3]["makespan_s"] - 1e-9


def test_a_variant_without_solution_is_a_row_and_the_analysis_goes_on(base):
    configs, paths = base
    data = load_scenario(DATA / "sanity.yaml").problem_document()
    data["sensitivity"] = {"drones.A.latest_arrival": [2, 500], "safety.obstacle_clearance": [5, 6]}
    sc = parse_scenario(data)
    res = analyse_sensitivity(sc, paths, configs, SensitivityConfig())
    t = res.table
    assert res.source == "scenario" and len(t) == 4
    assert t.iloc[0]["status"] == "infeasible" and "latest_arrival 2 s" in t.iloc[0]["message"]
    assert np.isnan(t.iloc[0]["makespan_s"]) and t.iloc[1]["status"] == "optimal"
    # a larger clearance re-plans the paths (they get longer); equal clearance reuses them
    assert t.iloc[2]["path_m"] == pytest.approx(paths.lengths.sum())
    assert t.iloc[3]["path_m"] > t.iloc[2]["path_m"]


def test_stage_settings_can_move_and_others_are_refused(base):
    configs, paths = base
    data = load_scenario(DATA / "sanity.yaml").problem_document()
    data["sensitivity"] = {"schedule.strategy": ["milp", "prioritized"]}
    res = analyse_sensitivity(parse_scenario(data), paths, configs, SensitivityConfig())
    assert list(res.table["status"]) == ["optimal", "feasible"]  # a prioritized plan is proven nothing
    assert res.table.iloc[0]["makespan_s"] <= res.table.iloc[1]["makespan_s"] + 1e-9
    data["sensitivity"] = {"trajectory.degree": [5, 7]}
    with pytest.raises(ScenarioError, match=r"sensitivity.trajectory.degree: 'trajectory' is neither a part of the scenario nor a stage the analysis runs"):
        parse_scenario(data)
    data["sensitivity"] = {"safty.separation": [5, 7]}  # found when the file is loaded
    with pytest.raises(ScenarioError, match=r"did you mean safety\?"):
        parse_scenario(data)
    data["sensitivity"] = {"schedule.strategy": ["fastest"]}
    with pytest.raises(ConfigError, match=r"schedule.strategy must be one of"):
        analyse_sensitivity(parse_scenario(data), paths, configs, SensitivityConfig())


def test_switched_off_and_bad_factors():
    assert SensitivityConfig(enabled=False).enabled is False
    with pytest.raises(ConfigError, match=r"sensitivity.v_max_factors must be"):
        SensitivityConfig(v_max_factors="fast")
    with pytest.raises(ConfigError, match=r"positive factors"):
        SensitivityConfig(separation_factors="0,1")
