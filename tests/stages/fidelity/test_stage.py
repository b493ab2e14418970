"""The fidelity stage through the runner: artifacts, metrics keys, determinism across worker
counts, 2D scenarios, and the ablation switches."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from solver.errors import ArtifactError, ConfigError
from solver.files import read_npz, write_npz
from solver.pipeline import Runner
from solver.scenario import load_scenario, parse_scenario
from solver.stages.base import StageContext
from solver.stages.fidelity import TIMING_KEYS, FidelityConfig
from solver.stages.fidelity.artifacts import read_fidelity
from solver.stages.fidelity.montecarlo import fly_plan
from tests.conftest import DATA
from tests.stages.fidelity.test_simulate import PLAN, scenario

REQUIRED = (
    "runs", "tracking_rmse_m", "tracking_p95_m", "tracking_max_m", "estimation_rmse_m", "nees_mean",
    "nees_lower_95", "nees_upper_95", "min_separation_m", "min_clearance_m", "separation_violations",
    "clearance_violations", "violation_probability", "mpc_solve_ms_median", "mpc_solve_ms_p95",
    "mpc_solve_ms_max", "mpc_slack_active_steps",
)


def test_stage_writes_its_artifacts_and_they_do_not_depend_on_the_worker_count(tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    outs = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        Runner(sc, out, overrides=["fidelity.runs=2", "safety.runs=2", "safety.validation_runs=1", f"fidelity.workers={workers}"], log=None).run(until="fidelity")
        outs.append(out / "fidelity")
    for name in ("per_drone.csv", "per_run.csv", "histories.npz"):
        assert (outs[0] / name).read_bytes() == (outs[1] / name).read_bytes(), name
    m1, m2 = (json.loads((o / "metrics.json").read_text()) for o in outs)
    assert set(REQUIRED) <= set(m1)
    assert {k: v for k, v in m1.items() if k not in TIMING_KEYS} == {
        k: v for k, v in m2.items() if k not in TIMING_KEYS
    }
    assert m1["runs"] == 2 and m1["nees_dof"] == 12
    # read back as the next stage would
    res = read_fidelity(outs[0], StageContext(sc, {}, {}, tmp_path))
    assert res.config.runs == 2 and list(res.per_drone["drone"]) == list(sc.drone_ids)
    assert res.histories["tracking_err"].shape[:2] == (2, len(sc.drones))
    assert "r0_truth_p" in res.histories and "r1_truth_p" not in res.histories
    # a second run is a cache hit
    again = Runner(sc, tmp_path / "w1", overrides=["fidelity.runs=2", "safety.runs=2", "safety.validation_runs=1", "fidelity.workers=1"], log=None).run(until="fidelity")
    assert "fidelity" in again.skipped


def test_a_2d_scenario_flies_in_the_plane(tmp_path):
    sc = parse_scenario(
        {
            "name": "flat",
            "world": {"dimension": 2, "bounds": {"min": [0, 0], "max": [200, 120]}, "resolution": 5.0},
            "safety": {"obstacle_clearance": 5.0, "separation": 10.0},
            "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
            "obstacles": [{"type": "cylinder", "center": [100, 60], "radius": 15}],
            "drones": [
                {"id": "P", "start": [10, 60], "goal": [190, 60]},
                {"id": "Q", "start": [100, 10], "goal": [100, 110]},
            ],
        }
    )
    report = Runner(sc, tmp_path, overrides=["fidelity.runs=1", "safety.runs=1", "safety.validation_runs=1", "fidelity.workers=1"], log=None).run(until="fidelity")
    res = report.results["fidelity"]
    assert res.metrics["nees_dof"] == 8  # p, v, bias, wind in the plane
    assert res.histories["r0_truth_p"].shape[2] == 2
    assert res.metrics["tracking_rmse_m"] < 1.0 and math.isfinite(res.metrics["min_clearance_m"])


CONSISTENCY = FidelityConfig(runs=40, workers=2, controller="pd")
"""Runs of the consistency tests: the filter does not depend on the controller, and 40 runs
under the PD controller take half the time of 20 under the MPC."""


def test_the_ekf_is_consistent_over_runs():
    # 40 runs on a short plan: the run-averaged NEES sits inside its 95% bounds about 95% of
    # the time when Q, R and P0 match the plant's noise; a wrong noise model fails this
    plan = tuple(replace(tr, breaks=tr.breaks * (30.0 / 70.0)) for tr in PLAN)  # 30 s flights
    sc = scenario()
    m = fly_plan(sc, plan, CONSISTENCY).metrics
    assert m["nees_dof"] == 12
    assert abs(m["nees_mean"] - 12) < 1.0
    assert m["nees_inside_fraction"] > 0.85
    # without wind the wind states are not random: they leave the NEES, which stays consistent
    # (20 runs under the stage's MPC)
    calm = fly_plan(sc, plan, FidelityConfig(runs=20, workers=2, horizon=10, wind_scale=0.0)).metrics
    assert calm["nees_dof"] == 9 and abs(calm["nees_mean"] - 9) < 1.0 and calm["nees_inside_fraction"] > 0.85


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_filter_whose_gps_noise_is_halved_or_doubled_fails_the_consistency_test(monkeypatch, factor):
    """The test above can fail: the same runs with the filter's R (not the sensor's) halved or
    doubled leave the average NEES off its expected value by more than it allows, halved R also
    most per-instant averages outside their bounds."""
    import solver.stages.fidelity.simulate as simulate
    from solver.stages.fidelity.estimator import EKFBank

    class WrongR(EKFBank):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.R = self.R * factor

    monkeypatch.setattr(simulate, "EKFBank", WrongR)  # inherited by the forked workers
    plan = tuple(replace(tr, breaks=tr.breaks * (30.0 / 70.0)) for tr in PLAN)
    m = fly_plan(scenario(), plan, CONSISTENCY).metrics
    assert abs(m["nees_mean"] - 12) >= 1.0  # the check above requires < 1
    if factor < 1:  # overconfident: the errors are larger than the filter believes
        assert m["nees_mean"] > m["nees_upper_95"] and m["nees_inside_fraction"] < 0.5
    else:  # underconfident
        assert m["nees_mean"] < 12 - 1.0


def test_ablations_switch_the_estimator_and_the_controller():
    sc = scenario()
    base = dict(runs=1, workers=1, seed=4)
    ekf = fly_plan(sc, PLAN, FidelityConfig(**base)).metrics
    gps = fly_plan(sc, PLAN, FidelityConfig(**base, estimator="gps")).metrics
    pd = fly_plan(sc, PLAN, FidelityConfig(**base, controller="pd")).metrics
    short = fly_plan(sc, PLAN, FidelityConfig(**base, horizon=6)).metrics
    assert math.isnan(gps["nees_mean"]) and gps["estimation_rmse_m"] > 2 * ekf["estimation_rmse_m"]
    assert pd["mpc_steps"] == 0 and ekf["mpc_steps"] > 0
    assert short["horizon"] == 6 and math.isfinite(short["tracking_rmse_m"])
    calm = fly_plan(sc, PLAN, FidelityConfig(**base, noise_scale=0.5, wind_scale=0.0)).metrics
    assert calm["tracking_rmse_m"] < ekf["tracking_rmse_m"]


@pytest.mark.parametrize(
    "item, message",
    [
        ("fidelity.runs=0", r"fidelity.runs must be in 1..10000, got 0"),
        ("fidelity.control_dt=0.015", r"fidelity.control_dt must be a multiple of fidelity.dt"),
        ("fidelity.controller=lqr", r"fidelity.controller must be one of mpc, pd, got 'lqr'"),
        ("fidelity.noise_scale=-1", r"fidelity.noise_scale must be >= 0, got -1"),
        ("fidelity.record_runs=30", r"fidelity.record_runs must be in 0..fidelity.runs \(20\), got 30"),
    ],
)
def test_bad_settings_name_the_field(item, message, tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    with pytest.raises(ConfigError, match=message):
        Runner(sc, tmp_path, overrides=[item], log=None)
    assert not tmp_path.exists() or not any(tmp_path.iterdir())


def test_histories_npz_is_reproducible_bytes(tmp_path):
    arrays = {"b": np.arange(5.0), "a": np.ones((2, 3), dtype=np.float32)}
    write_npz(arrays, tmp_path / "x.npz")
    first = (tmp_path / "x.npz").read_bytes()
    write_npz(dict(reversed(list(arrays.items()))), tmp_path / "x.npz")
    assert (tmp_path / "x.npz").read_bytes() == first
    back = read_npz(tmp_path / "x.npz")
    assert set(back) == {"a", "b"} and back["a"].dtype == np.float32 and (back["b"] == arrays["b"]).all()


def test_fidelity_artifacts_from_an_older_version_are_refused(tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    Runner(sc, tmp_path, overrides=["fidelity.runs=1", "safety.runs=1", "safety.validation_runs=1", "fidelity.workers=1"], log=None).run(until="fidelity")
    folder = tmp_path / "fidelity"
    arrays = read_npz(folder / "histories.npz")
    del arrays["truth_p"]
    write_npz(arrays, folder / "histories.npz")
    with pytest.raises(ArtifactError, match="without truth_p"):
        read_fidelity(folder, StageContext(sc, {}, {}, tmp_path))
