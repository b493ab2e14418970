"""The margin loop: two drones side by side that the unbuffered plan breaches in flight and
the buffered one keeps; fixed margins; the limits of the loop."""

from __future__ import annotations

import copy

import pytest

from solver.errors import InfeasibleError
from solver.pipeline import Runner
from solver.scenario import parse_scenario
from solver.stages.planning.margins import plan_margins
from solver.stages.safety import SafetyConfig, station_room

# two lanes exactly one separation apart, flown the same way: the unbuffered plan flies one
# 1.5 s after the other, 10.48 m apart at the closest
CROSSING = {
    "name": "lanes",
    "world": {"bounds": {"min": [0, 0, 0], "max": [120, 120, 20]}, "resolution": 4.0},
    "safety": {"obstacle_clearance": 3.0, "separation": 10.0},
    "drone_defaults": {"v_max": 8.0, "a_max": 3.0},
    "obstacles": [],
    "drones": [
        {"id": "A", "start": [5, 55, 10], "goal": [115, 55, 10]},
        {"id": "B", "start": [5, 65, 10], "goal": [115, 65, 10]},
    ],
}
FLY = ["fidelity.runs=12", "safety.runs=12", "safety.validation_runs=4", "fidelity.workers=1", "fidelity.seed=7"]


def _run(tmp_path, *overrides):
    sc = parse_scenario(copy.deepcopy(CROSSING))
    return Runner(sc, tmp_path, overrides=[*FLY, *overrides], log=None).run(until="fidelity").results


@pytest.fixture(scope="module")
def safe_run(tmp_path_factory):
    """``(folder, results)`` of the margin loop at its defaults on the two lanes (the tests only
    read it)."""
    folder = tmp_path_factory.mktemp("safe")
    return folder, _run(folder)


def test_the_buffered_pair_keeps_the_separation_in_every_run(tmp_path, safe_run):
    # oracle: the closed loop's own measure of each run (the least distance of the flown pair)
    bare = _run(tmp_path / "bare", "safety.margin=0")
    assert bare["safety"].mode == "off" and bare["safety"].separation_buffer == 0.0
    breached = (bare["fidelity"].per_run["min_separation_m"] < 10.0).sum()
    assert breached >= 3  # the plan flies them 10.48 m apart: the flight comes closer (4 of 12)
    safe = safe_run[1]
    result = safe["safety"]
    assert result.mode == "auto" and result.met
    # round 1 is the unbuffered plan, flown on draws of its own (stream 1): it breaches too (1 of
    # 12 with seed 7, above the 5 % target)
    assert result.rounds[0].makespan == pytest.approx(max(float(t.breaks[-1]) for t in bare["trajectory"].drones))
    assert result.rounds[0].violating_runs / 12 > 0.05
    assert len(result.rounds) >= 2 and result.separation_buffer > 0.0
    flown = safe["fidelity"].per_run["min_separation_m"]
    assert (flown >= 10.0).all()  # every run of this seed keeps the problem's separation
    # the plan keeps the buffered separation; the checks report against the problem's 10 m
    assert safe["trajectory"].verification.min_separation >= 10.0 + result.separation_buffer - 1e-6
    assert safe["fidelity"].metrics["separation_required_m"] == 10.0
    # the buffers cost time, stated in the rounds
    assert result.rounds[-1].makespan >= result.rounds[0].makespan - 1e-9


def test_the_fidelity_stage_flies_the_loops_last_plan_on_draws_of_its_own(safe_run):
    folder, safe = safe_run
    result = safe["safety"]
    last = result.rounds[-1]
    assert max(float(tr.breaks[-1]) for tr in safe["trajectory"].drones) == pytest.approx(last.makespan)
    # the stage's runs are not the last round's: fresh draws, none of which sized the buffers
    rounds = result.deficits[:, 0]
    sized = result.separation_buffer + 10.0 - result.deficits[rounds == last.round, 3]  # least separations
    flown = safe["fidelity"].per_run["min_separation_m"].to_numpy()
    assert len(flown) == len(sized) == 12 and not (abs(flown - sized) < 1e-9).any()
    # read back from the artifacts, the rounds are the same
    again = Runner(parse_scenario(copy.deepcopy(CROSSING)), folder, overrides=FLY, log=None).run(
        until="fidelity"
    )
    assert again.ran == [] and again.results["safety"].rounds == safe["safety"].rounds


def test_the_accepted_plan_is_validated_on_draws_that_sized_nothing(tmp_path, safe_run):
    import dataclasses
    import math

    from scipy import stats

    from solver.stages.fidelity import FidelityConfig
    from solver.stages.fidelity.montecarlo import fly_plan
    from solver.stages.safety.config import VALIDATION_STREAM

    folder, safe = safe_run
    result = safe["safety"]
    v = result.validation
    assert v is not None and v.runs == 4
    # oracle: the accepted plan flown on the validation stream, each run's least distances
    # against the problem's (3 m, 10 m)
    cfg = dataclasses.replace(FidelityConfig(), runs=4, workers=1, seed=7, stream=VALIDATION_STREAM, record_runs=0)
    runs = fly_plan(safe["scenario"], safe["trajectory"].drones, cfg).per_run
    breach_s = runs["min_separation_m"].to_numpy() < 10.0
    breach_c = runs["min_clearance_m"].to_numpy() < 3.0
    k = int((breach_s | breach_c).sum())
    assert (v.violating_runs, v.separation_runs, v.clearance_runs) == (k, int(breach_s.sum()), int(breach_c.sum()))
    # the exact one-sided 95 % bound (scipy's beta law; 1 - 0.05^(1/n) with no breach)
    assert v.upper == pytest.approx(1 - 0.05 ** (1 / 4) if k == 0 else stats.beta.ppf(0.95, k + 1, 4 - k))
    assert v.claims(result.target) == (v.upper <= result.target)  # 4 runs cannot show 5 %
    assert not v.claims(0.05) and math.isfinite(v.separation_deficit_max)
    # fresh draws: not the rounds' (their least separations) nor the fidelity stage's
    sized = result.separation_buffer + 10.0 - result.deficits[:, 3]
    own = safe["fidelity"].per_run["min_separation_m"].to_numpy()
    validated = runs["min_separation_m"].to_numpy()
    assert not any((abs(validated - x) < 1e-9).any() for x in (*sized, *own))
    # stated by the stage's artifacts, the tables and read back the same
    again = Runner(parse_scenario(copy.deepcopy(CROSSING)), folder, overrides=FLY, log=None).run(until="fidelity")
    assert again.ran == [] and again.results["safety"].validation == v
    from solver.stages.tables.flight import fidelity_table, safety_table
    from solver.stages.tables.words import Words

    facts = fidelity_table(safe["fidelity"], Words("en"), result)
    said = dict(zip(facts.keys, (row[1] for row in facts.rows)))
    assert said["validation_runs"] == "4" and said["validation_breaches"] == str(k)
    assert float(said["validation_upper"]) == pytest.approx(100 * v.upper, abs=0.05)
    rows = safety_table(result, Words("en")).rows
    assert len(rows) == len(result.rounds) + 1 and rows[-1][0] == "validation" and rows[-1][3] == f"{k}/4"


def test_fixed_margins_are_planned_without_flying():
    sc = parse_scenario(copy.deepcopy(CROSSING))
    r = plan_margins(sc, SafetyConfig(margin="0.5,1.5"), None)
    assert (r.mode, r.clearance_buffer, r.separation_buffer, r.rounds) == ("fixed", 0.5, 1.5, ())
    planning = r.planning(sc)
    assert (planning.obstacle_clearance, planning.separation) == (3.5, 11.5)
    assert (planning.clearance_buffer, planning.separation_buffer) == (0.5, 1.5)
    assert planning.digest() != sc.digest() and r.planning(sc).drones == sc.drones
    assert plan_margins(sc, SafetyConfig(margin="0"), None).planning(sc) is sc


@pytest.mark.parametrize("text", ["-1", "a", "1,2,3", "nan"])
def test_a_bad_margin_names_the_setting(text):
    from solver.errors import ConfigError

    with pytest.raises(ConfigError, match="safety.margin must be auto"):
        SafetyConfig(margin=text)


def test_a_target_out_of_reach_ends_in_status_3_naming_the_probability(tmp_path):
    # sensors ten times noisier and one round of four runs: the loop cannot reach 5 %
    with pytest.raises(InfeasibleError, match=r"not met after 1 rounds: \d+ of 4 closed-loop runs breach") as exc:
        _run(tmp_path, "fidelity.noise_scale=10", "safety.rounds=1", "safety.runs=4")
    assert exc.value.exit_status == 3 and exc.value.status == "unsafe"
    assert not (tmp_path / "paths").exists()  # nothing planned is handed out


def test_the_clearance_buffer_is_held_by_the_stations():
    data = copy.deepcopy(CROSSING)
    data["obstacles"] = [{"type": "sphere", "center": [5, 45, 10], "radius": 6.5}]
    sc = parse_scenario(data)
    assert station_room(sc) == pytest.approx(10.0 - 6.5 - 3.0)


def test_the_smooth_plan_keeps_the_smoothing_allowance_beyond_the_distances(tmp_path):
    # the conflicts and the schedule of a smooth plan are made for the separation plus twice
    # the allowance (the time-optimal plan's for the separation); the smooth flights, checked
    # against the problem's 10 m, keep it without a repair
    sc = parse_scenario(copy.deepcopy(CROSSING))
    bare = Runner(sc, tmp_path / "topp", overrides=["safety.margin=0", "trajectory.method=topp"], log=None)
    topp = bare.run(until="trajectory").results
    assert topp["safety"].smoothing == 0.0 and topp["safety"].timing(sc) is sc
    margin = topp["conflicts"].distance - 10.0
    runner = Runner(sc, tmp_path / "smooth", overrides=["safety.margin=0"], log=None)
    smooth = runner.run(until="trajectory").results
    e = smooth["safety"].smoothing
    # a sigma^2 / 2 at the widest window tau1 = tau2 = 2 a / j, a = 0.9 a_max, j = 0.8 j_max
    a, j = 0.9 * 3.0, 0.8 * sc.drones[0].j_max
    assert e == pytest.approx(a * 2 * (2 * a / j) ** 2 / 24, rel=1e-12) and e > 0.005
    timing = smooth["safety"].timing(sc)
    assert (timing.obstacle_clearance, timing.separation) == pytest.approx((3.0 + e, 10.0 + 2 * e))
    assert smooth["conflicts"].distance == pytest.approx(10.0 + 2 * e + margin)
    assert smooth["schedule"].verification.min_separation >= 10.0 + 2 * e - 1e-9
    traj = smooth["trajectory"]
    assert traj.repair_rounds == 0 and traj.verification.ok and traj.fallback == ""
    assert traj.verification.min_separation >= 10.0
    # the allowance is part of the safety stage's artifacts
    again = Runner(sc, tmp_path / "smooth", overrides=["safety.margin=0"], log=None).run(until="trajectory")
    assert again.ran == [] and again.results["safety"].smoothing == e


def test_a_run_that_stops_before_the_closed_loop_does_not_fly_it(tmp_path, safe_run, monkeypatch):
    from solver.stages.planning import margins as margins_module

    def no_flight(*args, **kwargs):
        raise AssertionError("the closed loop was flown for a run that stops before fidelity")

    monkeypatch.setattr(margins_module, "fly_plan", no_flight)
    monkeypatch.setattr(margins_module, "plan", no_flight)
    sc = parse_scenario(copy.deepcopy(CROSSING))
    # a fresh folder: the problem's own distances, said so
    fresh = Runner(sc, tmp_path / "fresh", overrides=FLY, log=None).run(until="paths")
    cheap = fresh.results["safety"]
    assert cheap.mode == "unsized" and (cheap.clearance_buffer, cheap.separation_buffer) == (0.0, 0.0)
    assert "fidelity" in cheap.note
    # after a run through fidelity (stored), the stage runs reuse its sized buffers
    folder, safe = safe_run
    import shutil

    shutil.copytree(folder, tmp_path / "sized")
    again = Runner(sc, tmp_path / "sized", overrides=FLY, log=None).run(until="schedule")
    assert again.ran == [] and again.results["safety"].mode == "auto"
    assert again.results["safety"].separation_buffer == safe["safety"].separation_buffer > 0
    # and a run that goes on from the unsized plan sizes the buffers (the loop flies: allowed here)
    monkeypatch.undo()
    # (with the report's run count changed, and without validation runs: neither changes the
    # rounds, fidelity.runs being the fidelity stage's and the validation measuring the plan only)
    few = ["fidelity.runs=2", "safety.validation_runs=0"]
    full = Runner(sc, tmp_path / "fresh", overrides=[*FLY, *few], log=None).run(until="fidelity")
    assert "safety" in full.ran and "paths" in full.ran and full.results["safety"].mode == "auto"
    assert full.results["safety"].separation_buffer == safe["safety"].separation_buffer
    result = full.results["safety"]
    assert result.rounds == safe["safety"].rounds and result.validation is None
    assert len(full.results["fidelity"].per_run) == 2 and all(r.runs == 12 for r in result.rounds)


def test_stage_runs_keep_sized_buffers_and_only_refuses_a_stand_in(tmp_path, safe_run, monkeypatch):
    import shutil

    from solver.errors import ArtifactError

    folder, safe = safe_run
    sc = parse_scenario(copy.deepcopy(CROSSING))
    shutil.copytree(folder, tmp_path / "sized")
    # --force in a run that stops before fidelity keeps the sized buffers (no loop, none thrown away)
    forced = Runner(sc, tmp_path / "sized", overrides=FLY, log=None).run(until="paths", force=True)
    assert forced.results["safety"].rounds == safe["safety"].rounds and "safety" in forced.skipped
    # the report's run count is not the loop's: changing it leaves the loop's result up to date
    again = Runner(sc, tmp_path / "sized", overrides=[*FLY, "fidelity.runs=3"], log=None).run(until="fidelity")
    assert "safety" in again.skipped and "fidelity" in again.ran and len(again.results["fidelity"].per_run) == 3
    # a stand-in cannot feed the closed loop through --only
    Runner(sc, tmp_path / "cheap", overrides=FLY, log=None).run(until="trajectory")
    with pytest.raises(ArtifactError, match="holds a stand-in"):
        Runner(sc, tmp_path / "cheap", overrides=FLY, log=None).run(only="fidelity")
    # and the stream of draws is the pipeline's, not a setting
    from solver.errors import ConfigError

    with pytest.raises(ConfigError, match="fidelity.stream is set by the pipeline"):
        Runner(sc, tmp_path / "x", overrides=[*FLY, "fidelity.stream=2"], log=None)
