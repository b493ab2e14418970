"""The ``study``, ``figures`` and ``animations`` stages' artifacts."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..errors import ArtifactError
from ..scenario import Scenario
from ..stages.figures import AnimationSet, FigureSet
from ..stages.figures.animation import render as render_animation
from ..stages.figures.style import Labels, paper_style
from ..stages.study import StudyResult
from .common import read_csv, read_npz, write_csv, write_json, write_npz

# ----------------------------------------------------------------------------------------------
# figures and animations
# ----------------------------------------------------------------------------------------------


def write_study(result: StudyResult, folder: Path, inputs: dict | None = None) -> None:
    """``answers.csv``, ``sweeps.csv``, ``thresholds.csv``, ``plans.npz``, ``info.json`` and
    ``timing.json`` (volatile)."""
    write_csv(result.answers, folder / "answers.csv")
    write_csv(result.sweeps, folder / "sweeps.csv")
    write_csv(result.thresholds, folder / "thresholds.csv")
    arrays = {f"{label}__{k}": p for label, plan in result.plans.items() for k, p in enumerate(plan)}
    write_npz(arrays, folder / "plans.npz")
    write_json({"labels": result.labels, "plans": list(result.plans)}, folder / "info.json")
    write_json({"solve_s": result.solve_s}, folder / "timing.json")


def read_study(folder: Path, scenario: Scenario) -> StudyResult:
    def frame(name: str) -> pd.DataFrame:
        path = folder / name
        if path.exists() and not path.read_text(encoding="utf-8").strip():
            return pd.DataFrame()  # no study: the frame had no columns
        return read_csv(path, na_values=[""])

    try:
        info = json.loads((folder / "info.json").read_text())
        arrays = read_npz(folder / "plans.npz")
        plans = {
            label: tuple(arrays[f"{label}__{k}"] for k in range(len(scenario.drones)))
            for label in info["plans"]
        }
        answers, sweeps, thresholds = frame("answers.csv"), frame("sweeps.csv"), frame("thresholds.csv")
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable study artifact ({exc})") from None
    text = {
        "label", "sweep", "objective", "status", "answer", "message", "giving_way", "first_drone", "sides",
        "parameter", "before", "after", "p1", "p2",
    }
    for df in (answers, sweeps, thresholds):
        for col in df.columns:
            if col in text or col.startswith("side_"):  # labels such as "3" stay text
                df[col] = df[col].astype(object).where(df[col].notna(), "").astype(str)
    return StudyResult(answers, plans, sweeps, thresholds, dict(info["labels"]))


def write_figures(result: FigureSet, folder: Path, inputs: dict | None = None) -> None:
    """``<name>.pdf`` and ``<name>.png`` per figure, and ``index.json`` (names, files, captions)."""
    index = []
    with paper_style(Labels(result.lang)):
        for name in result.names:
            fig = result.figures[name]
            files = []
            for fmt in result.formats:
                path = folder / f"{name}.{fmt}"
                meta = {"CreationDate": None} if fmt == "pdf" else {}
                fig.savefig(path, format=fmt, dpi=result.dpi, metadata=meta)
                files.append(path.name)
            index.append({"name": name, "files": files, "caption": result.captions[name]})
    write_json({"lang": result.lang, "figures": index}, folder / "index.json")


def read_figures(folder: Path, scenario: Scenario) -> FigureSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        names = tuple(item["name"] for item in data["figures"])
        captions = {item["name"]: item["caption"] for item in data["figures"]}
        formats = tuple(Path(f).suffix[1:] for f in data["figures"][0]["files"]) if names else ()
    except (OSError, ValueError, KeyError, IndexError) as exc:
        raise ArtifactError(f"{folder / 'index.json'}: unreadable artifact ({exc})") from None
    return FigureSet(names, captions, data["lang"], formats=formats)


def write_animations(result: AnimationSet, folder: Path, inputs: dict) -> None:
    """``flight.mp4`` and ``flight.gif``, and ``index.json``."""
    scenario: Scenario = inputs["scenario"]
    labels = Labels(result.lang)
    with paper_style(labels):
        frames = render_animation(
            scenario, result.animation, labels, folder / "flight.mp4", folder / "flight.gif", result.gif_width
        )
    index = {"lang": result.lang, "frames": frames, "files": ["flight.mp4", "flight.gif"]}
    write_json(index, folder / "index.json")


def read_animations(folder: Path, scenario: Scenario) -> AnimationSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        return AnimationSet(None, int(data["frames"]), str(data["lang"]), 0)
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder / 'index.json'}: unreadable artifact ({exc})") from None


