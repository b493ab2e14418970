"""Sweeps: values and grids, variants checked up front, rows equal to direct runs, failures as
rows, stored rows, the shared stage cache, and the Dask executor against the local one."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from solver import sweep as sw
from solver.cli import main
from solver.errors import ConfigError, ScenarioError
from solver.pipeline import Runner
from solver.scenario import load_scenario
from solver.scenario.variants import Assignment, make_variant
from solver.stages.report.sweep_files import TIMING
from tests.conftest import DATA

NO_LOOP = ["safety.margin=0"]
"""The sweeps tested here plan without the margin loop (its flights per variant: tests/stages/safety)."""


def test_values_lists_ranges_and_words():
    assert sw.parse_values("5,10,20", "p") == (5, 10, 20)
    assert sw.parse_values("1e1,2.5,on,12:30", "p") == (10.0, 2.5, "on", "12:30")
    assert sw.parse_values("10:30:10", "p") == (10, 20, 30)
    assert sw.parse_values("0.1:0.5:0.1", "p") == (0.1, 0.2, 0.3, 0.4, 0.5)
    assert sw.parse_values("x0.8,x1", "p") == ("x0.8", "x1")
    assert sw.parse_values("milp, prioritized", "p") == ("milp", "prioritized")
    with pytest.raises(ConfigError, match="never reaches its stop"):
        sw.parse_values("10:0:5", "p")
    with pytest.raises(ConfigError, match="an empty value"):
        sw.parse_values("1,,2", "p")
    with pytest.raises(ConfigError, match="expected PATH=VALUES"):
        sw.parse_param("safety.separation")


def test_grid_and_zip():
    a, b = sw.Parameter("a.x", (1, 2)), sw.Parameter("b.y", ("u", "v", "w"))
    grid = sw.combinations([a, b])
    assert len(grid) == 6 and grid[0] == (("a.x", 1), ("b.y", "u")) and grid[3] == (("a.x", 2), ("b.y", "u"))
    with pytest.raises(ConfigError, match="--zip needs the same number of values"):
        sw.combinations([a, b], zipped=True)
    assert sw.combinations([a, sw.Parameter("c.z", (7, 8))], zipped=True) == [
        (("a.x", 1), ("c.z", 7)), (("a.x", 2), ("c.z", 8))
    ]


def test_two_ways_of_writing_one_value_are_two_rows(tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    specs = sw.plan_sweep(sc, [sw.parse_param("safety.separation=10,x1,5")], tmp_path, overrides=NO_LOOP)
    assert len({s.key for s in specs}) == 3
    rows = sw.execute(specs, "local", workers=2)
    assert [r["safety.separation"] for r in rows] == [10, "x1", 5]
    assert rows[0]["makespan_s"] == rows[1]["makespan_s"]


def test_bad_values_are_refused_before_anything_runs(tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    with pytest.raises(ScenarioError, match=r"safety.separation = -5"):
        sw.plan_sweep(sc, [sw.parse_param("safety.separation=5,-5")], tmp_path)
    with pytest.raises(ConfigError, match=r"variant schedule.strategy=fast: .*must be one of"):
        sw.plan_sweep(sc, [sw.parse_param("schedule.strategy=milp,fast")], tmp_path)
    with pytest.raises(ConfigError, match=r"unknown stage 'sheduleX'|sheduleX"):
        sw.plan_sweep(sc, [sw.parse_param("sheduleX.strategy=milp")], tmp_path)
    assert not any(tmp_path.iterdir())


def _deterministic(rows):
    frame = pd.DataFrame(rows).drop(columns=list(TIMING) + ["cached"])
    return frame[sorted(frame.columns)].to_json(orient="records", double_precision=15)


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    """Six variants of sanity through the schedule, one of them infeasible (a 2 s deadline)."""
    sc = load_scenario(DATA / "sanity.yaml")
    params = [sw.parse_param("safety.separation=5,10,15"), sw.parse_param("drones.A.latest_arrival=2,500")]
    out = tmp_path_factory.mktemp("sweep1")
    specs = sw.plan_sweep(sc, params, out, overrides=NO_LOOP)
    rows = sw.execute(specs, "local", workers=1)
    return sc, params, specs, rows, out


def test_rows_equal_the_pipeline_run_directly_and_failures_are_rows(small_sweep, tmp_path):
    sc, params, specs, rows, _ = small_sweep
    assert [r["status"] for r in rows] == ["infeasible", "ok"] * 3
    assert "latest_arrival 2 s" in rows[0]["message"]
    for spec, row in zip(specs, rows):
        if row["status"] != "ok":
            continue
        variant, _ = make_variant(sc, [Assignment(p, v) for p, v in spec.assignments])
        direct = Runner(variant, tmp_path / spec.key, overrides=NO_LOOP, log=None).run(until="schedule").results
        assert row["makespan_s"] == direct["schedule"].makespan
        assert row["boxes"] == len(direct["conflicts"])
        assert row["delay_s"] == pytest.approx(direct["schedule"].makespan - direct["schedule"].makespan_bound)
    frame = sw.results_frame(params, rows)
    assert list(frame.columns[:2]) == ["safety.separation", "drones.A.latest_arrival"]
    assert frame["makespan_s"].isna().sum() == 3


def test_two_workers_give_the_same_rows_and_a_second_run_computes_nothing(small_sweep, tmp_path):
    sc, params, specs, rows, out = small_sweep
    again = sw.execute(specs, "local", workers=2)
    assert all(r["cached"] for r in again) and _deterministic(again) == _deterministic(rows)
    fresh = sw.plan_sweep(sc, params, tmp_path, overrides=NO_LOOP)
    parallel = sw.execute(fresh, "local", workers=2)
    assert not any(r["cached"] for r in parallel) and _deterministic(parallel) == _deterministic(rows)


def test_the_shared_cache_reuses_the_stages_a_variant_does_not_change(tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    params = [sw.parse_param("fidelity.noise_scale=0.5,1")]
    # without the margin loop, which sizes each variant's buffers from its own flights
    specs = sw.plan_sweep(sc, params, tmp_path, until="fidelity", runs=1, overrides=NO_LOOP)
    rows = sw.execute(specs, "local", workers=1)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert rows[0]["tracking_rmse_m"] != rows[1]["tracking_rmse_m"]
    # one paths, conflicts, schedule and trajectory for both variants; two fidelity runs
    for stage, n in (("paths", 1), ("schedule", 1), ("trajectory", 1), ("fidelity", 2)):
        assert len(list((tmp_path / "cache" / stage).iterdir())) == n, stage
    # the second variant copied its trajectory: the same manifest, wall time to the microsecond
    # included (a stage computed twice would differ there); its fidelity it computed itself
    folders = [tmp_path / "variants" / spec.key for spec in specs]
    for stage, same in (("paths", True), ("trajectory", True), ("fidelity", False)):
        a, b = (json.loads((f / stage / "manifest.json").read_text()) for f in folders)
        assert (a["wall_time_s"] == b["wall_time_s"]) is same, stage


def test_dask_executor_on_an_in_process_cluster_gives_the_local_rows(small_sweep, tmp_path):
    distributed = pytest.importorskip("distributed")
    sc, params, _, rows, _ = small_sweep
    specs = sw.plan_sweep(sc, params, tmp_path, overrides=NO_LOOP)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        dask_rows = sw.execute(specs, "dask", scheduler=cluster.scheduler_address)
    assert _deterministic(dask_rows) == _deterministic(rows)


def test_sweep_command_writes_results_and_plots(tmp_path, capsys):
    out = tmp_path / "sw"
    code = main(["sweep", str(DATA / "sanity.yaml"), "--param", "safety.separation=5,10",
                 "--param", "drones.*.v_max=x0.9,x1", "--out", str(out), "--workers", "1",
                 "--set", "safety.margin=0"])
    assert code == 0
    frame = pd.read_csv(out / "results.csv")
    assert len(frame) == 4 and set(frame["status"]) == {"ok"}
    for name in ("metrics.png", "metrics.pdf", "heatmap.png", "heatmap.pdf", "index.json"):
        assert (out / name).is_file(), name
    assert "4/4 variants solved" in capsys.readouterr().err
    assert main(["sweep", str(DATA / "sanity.yaml"), "--param", "safety.separation=-1", "--out", str(tmp_path / "x")]) == 2
    assert not (tmp_path / "x").exists()
    assert main(["sweep", str(DATA / "sanity.yaml"), "--param", "safety.separation=5", "--scheduler", "tcp://x:1",
                 "--out", str(tmp_path / "y")]) == 2
