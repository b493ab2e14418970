"""The stage registry: a toy stage registered beside the real ones runs, is cached, re-runs on its
own setting and reads its upstream through the runner, like the stages of ``solver/stages``."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from solver.errors import ConfigError
from solver.files import read_csv, write_csv
from solver.pipeline import STAGES, Runner, stage_configs
from solver.pipeline.registry import check_order
from solver.scenario import load_scenario
from solver.stages.base import Stage, StageContext
from solver.stages.paths import PathSet
from tests.conftest import DATA


@dataclass(frozen=True)
class LengthsConfig:
    """Settings of the toy stage."""

    scale: float = 1.0
    """Factor on every length."""


@dataclass(frozen=True)
class Lengths:
    """Output of the toy stage: each drone's path length, scaled."""

    drone_ids: tuple[str, ...]
    metres: np.ndarray
    """(n_drones,) [m]."""


def compute(scenario, cfg: LengthsConfig, *, paths: PathSet, progress=None) -> Lengths:
    return Lengths(paths.drone_ids, cfg.scale * paths.lengths)


def write(result: Lengths, folder: Path, ctx: StageContext) -> None:
    write_csv(pd.DataFrame({"drone": result.drone_ids, "metres": result.metres}), folder / "lengths.csv")


def read(folder: Path, ctx: StageContext) -> Lengths:
    df = read_csv(folder / "lengths.csv", dtype={"drone": str})
    assert list(ctx.upstream) == ["paths"]  # what it required, and nothing else
    return Lengths(tuple(df["drone"]), df["metres"].to_numpy(float))


LENGTHS = Stage(
    name="lengths",
    config=LengthsConfig,
    requires=("paths",),
    compute=compute,
    write=write,
    read=read,
    summary=lambda r: f"{r.metres.sum():.1f} m in all",
)
TOY = (*STAGES[:3], LENGTHS, *STAGES[3:])  # the registry with one line added, after paths
OFF = ["safety.margin=0"]


def polyline_lengths(folder: Path) -> dict[str, float]:
    """The oracle: each path's length from ``paths/waypoints.csv``, summed segment by segment."""
    df = pd.read_csv(folder / "paths" / "waypoints.csv", dtype={"drone": str})
    out = {}
    for drone, rows in df.groupby("drone"):
        p = rows.sort_values("k")[["x", "y", "z"]].to_numpy(float)
        out[drone] = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    return out


def test_a_registered_toy_stage_runs_caches_and_reruns_on_its_own_setting(tmp_path):
    sc = load_scenario(DATA / "sanity.yaml")
    first = Runner(sc, tmp_path, overrides=OFF, log=None, stages=TOY).run(until="lengths")
    assert first.ran == ["scenario", "safety", "paths", "lengths"]
    got = dict(zip(first.results["lengths"].drone_ids, first.results["lengths"].metres))
    oracle = polyline_lengths(tmp_path)
    assert got == pytest.approx(oracle, rel=1e-12)
    assert (tmp_path / "lengths" / "manifest.json").is_file() and (tmp_path / "lengths" / "config.json").is_file()

    again = Runner(sc, tmp_path, overrides=OFF, log=None, stages=TOY).run(until="lengths")
    assert again.ran == [] and again.skipped == ["scenario", "safety", "paths", "lengths"]

    scaled = Runner(sc, tmp_path, overrides=[*OFF, "lengths.scale=2"], log=None, stages=TOY).run(until="lengths")
    assert scaled.ran == ["lengths"]
    assert scaled.results["lengths"].metres == pytest.approx(2 * np.array([oracle[d] for d in sc.drone_ids]))

    only = Runner(sc, tmp_path, overrides=OFF, log=None, stages=TOY).run(only="lengths")
    assert only.ran == ["lengths"]
    # the stages after it run as before, the toy's result beside theirs
    rest = Runner(sc, tmp_path, overrides=OFF, log=None, stages=TOY).run(until="schedule")
    assert rest.ran == ["conflicts", "schedule"] and rest.skipped[-1] == "lengths"


def test_the_toy_stage_has_settings_like_any_stage():
    configs, _ = stage_configs(["lengths.scale=3"], TOY)
    assert configs["lengths"] == LengthsConfig(3.0)
    with pytest.raises(ConfigError, match="lengths"):
        stage_configs(["lengths.sacle=3"], TOY)


def test_a_stage_may_require_only_stages_before_it():
    early = dataclasses.replace(LENGTHS, name="early")
    with pytest.raises(ImportError, match="requires 'paths', which is not a stage before it"):
        check_order((STAGES[0], early, *STAGES[1:]))
    with pytest.raises(ImportError, match="the name is taken"):
        check_order((*TOY, LENGTHS))
    sc = load_scenario(DATA / "sanity.yaml")
    with pytest.raises(ImportError, match="not a stage before it"):
        Runner(sc, Path("unused"), log=None, stages=(STAGES[0], early, *STAGES[1:]))
