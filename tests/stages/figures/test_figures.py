"""Figures and animations: every file is written and valid, each figure draws every drone
(counted by artist, not by pixel), the animations have the frames asked for, Chinese labels
with a CJK font (and English, with a warning, without one), reproducible bytes."""

from __future__ import annotations

import json
import re
import shutil
from dataclasses import replace

import imageio_ffmpeg
import numpy as np
import pytest
from matplotlib import font_manager
from PIL import Image

from solver.pipeline import Runner
from solver.scenario import parse_scenario
from solver.stages.drawing import style
from solver.stages.figures import FiguresConfig, make_figures
from solver.stages.figures.artifacts import write_figures
from tests.conftest import DATA, SHARED

FAST = ["fidelity.runs=2", "safety.runs=2", "safety.validation_runs=1", "fidelity.workers=1", "animations.max_frames=30"]
ALL_DRONES = ("top_view", "view_3d", "space_time", "distances", "profiles", "nees", "tracking_error", "spread")


@pytest.fixture(scope="module")
def sanity_run(sanity_shared):
    return sanity_shared


def _drones_drawn(fig) -> set[str]:
    found = set()
    for ax in fig.axes:
        for artist in ax.get_children():
            gid = artist.get_gid()
            if gid and gid.startswith("drone:"):
                found.add(gid[len("drone:") :])
    return found


def test_every_figure_is_written_as_pdf_and_png(sanity_run):
    sc, out, _ = sanity_run
    index = json.loads((out / "figures" / "index.json").read_text())
    names = [f["name"] for f in index["figures"]]
    expected = {"top_view", "view_3d", "space_time", "distances", "profiles", "strategies", "estimation_error",
                "nees", "tracking_error", "solve_times", "spread"}
    assert expected <= set(names)
    assert any(n.startswith("coordination_") for n in names)
    for item in index["figures"]:
        assert item["caption"]
        for name in item["files"]:
            data = (out / "figures" / name).read_bytes()
            if name.endswith(".png"):
                assert data[:8] == b"\x89PNG\r\n\x1a\n"
                with Image.open(out / "figures" / name) as im:
                    assert im.width > 300 and im.height > 200
            else:
                assert data[:5] == b"%PDF-" and len(data) > 2000


def test_each_figure_draws_every_drone(sanity_run):
    sc, _, report = sanity_run
    r = report.results
    figs = make_figures(sc, r["paths"], r["conflicts"], r["schedule"], r["trajectory"], r["fidelity"],
                        FiguresConfig()).figures
    ids = set(sc.drone_ids)
    for name in ALL_DRONES:
        assert _drones_drawn(figs[name]) == ids, name
    assert _drones_drawn(figs["estimation_error"]) == {sc.drone_ids[0]}
    # the space-time diagram has one curve per drone, and the coordination diagram one schedule
    coord = [f for n, f in figs.items() if n.startswith("coordination_")][0]
    assert sum(1 for line in coord.axes[0].get_lines() if line.get_gid() == "schedule") == 1


def test_animations_have_the_frames_asked_for(sanity_run):
    _, out, _ = sanity_run
    with Image.open(out / "animations" / "flight.gif") as gif:
        assert gif.n_frames == 30 and gif.width == 480
    reader = imageio_ffmpeg.read_frames(str(out / "animations" / "flight.mp4"))
    meta = next(reader)
    assert tuple(meta["size"]) == (720, 540)
    assert sum(1 for _ in reader) == 30
    assert json.loads((out / "animations" / "index.json").read_text())["frames"] == 30


def test_figures_are_reproducible_bytes(sanity_run, tmp_path):
    # drawn again from the same stored results (that the stages before give the same bytes again
    # is tests/test_runner.py's)
    sc, out, _ = sanity_run
    again = tmp_path / "again"
    shutil.copytree(out, again)
    for stage in ("animations", "figures"):
        Runner(sc, again, overrides=SHARED, log=None).run(only=stage)
    for name in ("top_view.pdf", "top_view.png", "space_time.pdf", "nees.png"):
        assert (out / "figures" / name).read_bytes() == (again / "figures" / name).read_bytes(), name
    assert (out / "animations" / "flight.gif").read_bytes() == (again / "animations" / "flight.gif").read_bytes()


def test_chinese_labels_need_a_cjk_font(sanity_run, monkeypatch, tmp_path):
    sc, _, report = sanity_run
    r = report.results
    args = (sc, r["paths"], r["conflicts"], r["schedule"], r["trajectory"], r["fidelity"])
    font = style.find_cjk_font()
    if font is not None:
        figs = make_figures(*args, FiguresConfig(lang="zh"))
        assert figs.lang == "zh"
        assert figs.figures["top_view"].axes[0].get_title() == "俯视图"
        assert figs.figures["profiles"].axes[0].get_ylabel() == "速度 [米/秒]"
        # the PDF embeds the CJK font (as a TrueType subset, which paper submissions accept)
        write_figures(replace(figs, names=("top_view",), formats=("pdf",)), tmp_path)
        pdf = (tmp_path / "top_view.pdf").read_bytes()
        name = font_manager.get_font(font_manager.findfont(font_manager.FontProperties(family=font))).postscript_name
        assert re.search(rb"/BaseFont /[A-Z]{6}\+" + re.escape(name.encode()), pdf)
        assert b"/FontFile2" in pdf and b"/Type3" not in pdf
    monkeypatch.setattr(style, "find_cjk_font", lambda: None)
    with pytest.warns(UserWarning, match="no font with Chinese glyphs"):
        figs = make_figures(*args, FiguresConfig(lang="zh"))
    assert figs.lang == "en" and figs.figures["top_view"].axes[0].get_title() == "Top view"


def test_a_2d_scenario_has_no_3d_view(tmp_path):
    sc = parse_scenario(
        {
            "name": "flat",
            "world": {"dimension": 2, "bounds": {"min": [0, 0], "max": [200, 120]}, "resolution": 5.0},
            "safety": {"obstacle_clearance": 5.0, "separation": 10.0},
            "drone_defaults": {"v_max": 10.0, "a_max": 3.0},
            "obstacles": [{"type": "box", "min": [90, 40], "max": [110, 80]}],
            "drones": [{"id": "P", "start": [10, 60], "goal": [190, 60]}, {"id": "Q", "start": [100, 10], "goal": [100, 110]}],
        }
    )
    cheap = [*FAST, "safety.margin=0", "figures.formats=png", "figures.dpi=50"]  # what is drawn, not the files
    report = Runner(sc, tmp_path, overrides=cheap, log=None).run(until="figures")
    names = report.results["figures"].names
    assert "view_3d" not in names and "top_view" in names and "spread" in names
    with Image.open(tmp_path / "animations" / "flight.gif") as gif:
        assert gif.n_frames == 30


def test_colours_are_stable_per_drone():
    assert style.color(0) == style.PALETTE[0] and style.color(len(style.PALETTE)) == style.PALETTE[0]
    assert len(set(style.PALETTE)) == len(style.PALETTE)
    assert np.all([c.startswith("#") and len(c) == 7 for c in style.PALETTE])


def test_cli_lang_sets_the_language_of_figures_and_animations(tmp_path):
    from solver.cli import main

    out = tmp_path / "o"
    args = ["run", str(DATA / "sanity.yaml"), "--out", str(out), "--quiet", "--until", "animations", "--lang", "zh",
            "--set", "fidelity.runs=1", "--set", "safety.runs=1", "--set", "safety.validation_runs=1", "--set", "animations.max_frames=5"]
    assert main(args) == 0
    assert json.loads((out / "animations" / "config.json").read_text())["lang"] == "zh"
    assert not (out / "figures").exists()
