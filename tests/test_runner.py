"""Runner: caching, --force, --only, --set, manifests, atomic writes."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from solver.errors import ArtifactError, ConfigError
from solver.pipeline import STAGES, Runner
from solver.pipeline.registry import STAGE_NAMES
from solver.scenario import load_scenario, parse_scenario
from tests.conftest import DATA


@pytest.fixture
def sanity():
    return load_scenario(DATA / "sanity.yaml")


# the runner's caching, without the margin loop's flights (tests/stages/safety has those)
OFF = ["safety.margin=0"]


def test_second_run_skips_and_results_round_trip(sanity, tmp_path):
    first = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    assert first.ran == ["scenario", "safety", "paths", "conflicts", "schedule", "trajectory"]
    files = {p: p.read_bytes() for p in tmp_path.rglob("*.csv")}
    second = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    assert second.ran == [] and second.skipped == list(STAGE_NAMES[:6])
    # what is read back is bit for bit what was computed
    a, b = first.results["paths"], second.results["paths"]
    for x, y in zip(a.waypoints + a.grid_paths, b.waypoints + b.grid_paths):
        assert (x == y).all()
    ca, cb = first.results["conflicts"], second.results["conflicts"]
    assert (ca.a == cb.a).all() and (ca.b == cb.b).all() and (ca.location == cb.location).all()
    assert files == {p: p.read_bytes() for p in tmp_path.rglob("*.csv")}


def test_same_input_gives_byte_identical_results(sanity, tmp_path):
    Runner(sanity, tmp_path / "a", overrides=OFF, log=None).run(until="trajectory")
    Runner(sanity, tmp_path / "b", overrides=OFF, log=None).run(until="trajectory")
    files = [
        ("paths", "waypoints.csv"),
        ("paths", "stats.csv"),
        ("conflicts", "conflicts.csv"),
        ("schedule", "schedule.csv"),
        ("trajectory", "samples.csv"),
        ("trajectory", "polynomials.json"),
    ]
    for stage, name in files:
        assert (tmp_path / "a" / stage / name).read_bytes() == (tmp_path / "b" / stage / name).read_bytes()


def test_force_reruns_everything(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    assert Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory", force=True).ran == list(STAGE_NAMES[:6])


def test_until_stops_early(sanity, tmp_path):
    report = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="paths")
    assert report.ran == ["scenario", "safety", "paths"] and not (tmp_path / "conflicts").exists()


def test_set_reruns_that_stage_and_is_recorded(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    report = Runner(sanity, tmp_path, overrides=[*OFF, "conflicts.extra_separation=3"], log=None).run(until="trajectory")
    # bigger boxes, new timetable (the safety stage reads every planning setting: it runs again,
    # and with the margin off its result, hence the paths, stays the same)
    assert report.ran == ["safety", "conflicts", "schedule", "trajectory"]
    manifest = json.loads((tmp_path / "conflicts" / "manifest.json").read_text())
    assert manifest["overrides"] == ["conflicts.extra_separation=3"]
    config = json.loads((tmp_path / "conflicts" / "config.json").read_text())
    assert config["extra_separation"] == 3.0


def test_unchanged_upstream_results_do_not_rerun_downstream(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    # a setting that changes how paths are computed but not what they are
    report = Runner(sanity, tmp_path, overrides=[*OFF, "paths.join_radius_cells=4"], log=None).run(until="trajectory")
    assert report.ran == ["safety", "paths"] and "conflicts" in report.skipped


def test_bad_set_is_refused_before_anything_runs(sanity, tmp_path):
    with pytest.raises(
        ConfigError, match=r"unknown setting paths.climbweight \(did you mean paths.climb_weight\?\)"
    ):
        Runner(sanity, tmp_path, overrides=["paths.climbweight=2"], log=None)
    with pytest.raises(ConfigError, match="unknown stage 'path'"):
        Runner(sanity, tmp_path, overrides=["path.climb_weight=2"], log=None)
    with pytest.raises(ConfigError, match="paths.shorten must be true or false"):
        Runner(sanity, tmp_path, overrides=["paths.shorten=3"], log=None)
    with pytest.raises(ConfigError, match="paths.heuristic_weight must be >= 1"):
        Runner(sanity, tmp_path, overrides=["paths.heuristic_weight=0.5"], log=None)
    with pytest.raises(ConfigError, match="expected section.key=value"):
        Runner(sanity, tmp_path, overrides=["paths.climb_weight"], log=None)
    assert not any(tmp_path.iterdir())


def test_only_reruns_one_stage_from_stored_artifacts(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    report = Runner(sanity, tmp_path, overrides=[*OFF, "conflicts.merge=false"], log=None).run(only="conflicts")
    assert report.ran == ["conflicts"]


def test_only_without_upstream_is_refused(sanity, tmp_path):
    with pytest.raises(ArtifactError, match="--only needs the artifacts of stage 'paths'"):
        Runner(sanity, tmp_path, overrides=OFF, log=None).run(only="conflicts")


def test_corrupted_artifact_is_detected_and_recomputed(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    path = tmp_path / "paths" / "waypoints.csv"
    good = path.read_bytes()
    path.write_text(path.read_text().replace("A,0", "A,0", 1) + "A,9,1,1,1\n")
    with pytest.raises(ArtifactError, match="do not match their manifest"):
        Runner(sanity, tmp_path, overrides=OFF, log=None).run(only="conflicts")
    report = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    assert "paths" in report.ran
    assert path.read_bytes() == good


def test_failed_stage_keeps_the_last_good_artifacts(sanity, tmp_path, monkeypatch):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    before = {p: p.read_bytes() for p in (tmp_path / "conflicts").iterdir()}

    def broken(result, folder, inputs):
        (folder / "conflicts.csv").write_text("half")
        raise KeyboardInterrupt

    stages = tuple(dataclasses.replace(s, write=broken) if s.name == "conflicts" else s for s in STAGES)
    with pytest.raises(KeyboardInterrupt):
        Runner(sanity, tmp_path, overrides=[*OFF, "conflicts.extra_separation=1"], log=None, stages=stages).run(
            until="trajectory"
        )
    after = {p: p.read_bytes() for p in (tmp_path / "conflicts").iterdir()}
    assert before == after
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_interrupted_commit_is_recovered(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    # simulate a crash between the two renames of a commit: only the moved-aside copy remains
    (tmp_path / "conflicts").rename(tmp_path / ".conflicts.old-999")
    (tmp_path / ".paths.tmp-999").mkdir()
    report = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory")
    assert report.ran == [] and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_trajectory_round_trips_through_its_artifacts(sanity, tmp_path):
    first = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory").results["trajectory"]
    again = Runner(sanity, tmp_path, overrides=OFF, log=None).run(until="trajectory").results["trajectory"]
    assert again.stretch == first.stretch and again.time_gap == first.time_gap
    for a, b in zip(first.drones, again.drones):
        assert (a.breaks == b.breaks).all() and (a.coeffs == b.coeffs).all()
    for a, b in zip(first.schedule.timetable.t, again.schedule.timetable.t):
        assert np.allclose(a, b, rtol=1e-15, atol=1e-12)
    assert again.verification.violations == first.verification.violations


def test_one_language_choice_reaches_every_stage_with_a_language(tiny):
    tiny["report"] = {"lang": "zh"}
    sc = parse_scenario(tiny)
    runner = Runner(sc, Path("unused"), log=None)
    assert {runner.configs[s].lang for s in ("tables", "figures", "animations", "report")} == {"zh"}
    # --set report.lang wins over the scenario, and a stage's own setting wins for that stage
    runner = Runner(sc, Path("unused"), overrides=["report.lang=en", "figures.lang=zh"], log=None)
    assert runner.configs["report"].lang == "en" and runner.configs["tables"].lang == "en"
    assert runner.configs["figures"].lang == "zh"
    with pytest.raises(ConfigError, match=r"report.lang must be one of en, zh, got 'fr'"):
        Runner(sc, Path("unused"), overrides=["report.lang=fr"], log=None)


def test_editing_the_study_blocks_replans_nothing(sanity, tmp_path):
    Runner(sanity, tmp_path, overrides=["fidelity.runs=1", "safety.runs=1", "safety.validation_runs=1"], log=None).run(until="tables")
    data = sanity.problem_document()
    data["sensitivity"] = {"safety.separation": [8, 10]}
    changed = parse_scenario(data)
    report = Runner(changed, tmp_path, overrides=["fidelity.runs=1", "safety.runs=1", "safety.validation_runs=1"], log=None).run(until="tables")
    assert report.ran == ["sensitivity", "tables"]
    assert list(report.results["sensitivity"].table["value"]) == ["8", "10"]


TAMPERED = [  # every stage up to the tables, and every kind of damage
    ("scenario", "edited"), ("paths", "truncated"), ("conflicts", "deleted"), ("schedule", "manifest"),
    ("trajectory", "edited"), ("fidelity", "deleted"), ("sensitivity", "truncated"), ("tables", "manifest"),
]
FAST = ["fidelity.runs=2", "safety.runs=2", "safety.validation_runs=1", "fidelity.workers=1"]


@pytest.fixture(scope="module")
def tables_run(sanity_shared):
    """The shared sanity run (its stages up to the tables are those of ``FAST``); each test
    tampers with a copy."""
    return sanity_shared[1]


def _tamper(folder: Path, how: str) -> str:
    manifest = json.loads((folder / "manifest.json").read_text())
    volatile = {"config.json", "timing.csv", "timing.npz", "metrics.json", "solver.json", "strategies.csv"}
    name = next(n for n in sorted(manifest["outputs"]) if n not in volatile and not n.startswith("solver."))
    path = folder / name
    if how == "edited":
        data = path.read_bytes()
        mid = len(data) // 2
        path.write_bytes(data[:mid] + (b"1" if data[mid] != ord("1") else b"2") + data[mid + 1 :])
    elif how == "truncated":
        path.write_bytes(path.read_bytes()[:7])
    elif how == "deleted":
        path.unlink()
    else:  # the manifest itself, half written
        (folder / "manifest.json").write_text('{"stage": "' + folder.name)
    return name


@pytest.mark.parametrize("stage,how", TAMPERED)
def test_tampered_artifacts_are_recomputed_not_trusted(tables_run, tmp_path, stage, how):
    import shutil

    out = tmp_path / "run"
    shutil.copytree(tables_run, out)
    name = _tamper(out / stage, how)
    original = (tables_run / stage / name).read_bytes()
    report = Runner(load_scenario(DATA / "sanity.yaml"), out, overrides=FAST, log=None).run(until="tables")
    assert stage in report.ran
    assert (out / stage / name).read_bytes() == original  # recomputed, the same bytes
    # the same result: nothing downstream runs again
    assert report.ran == [stage]


def test_same_input_gives_byte_identical_tables(tables_run, tmp_path):
    Runner(load_scenario(DATA / "sanity.yaml"), tmp_path, overrides=FAST, log=None).run(until="tables")
    volatile = {"solver", "strategies"}  # the solvers' wall times
    names = sorted(p.name for p in (tables_run / "tables").iterdir() if p.stem not in volatile)
    assert len(names) >= 30
    for name in names:
        if name != "manifest.json":
            assert (tmp_path / "tables" / name).read_bytes() == (tables_run / "tables" / name).read_bytes(), name
