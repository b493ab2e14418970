"""The ``study`` stage's artifacts."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ...errors import ArtifactError
from ...files import read_csv, read_npz, write_csv, write_json, write_npz
from ..base import StageContext
from . import StudyResult


def write_study(result: StudyResult, folder: Path, ctx: StageContext | None = None) -> None:
    """``answers.csv``, ``sweeps.csv``, ``thresholds.csv``, ``plans.npz``, ``info.json`` and
    ``timing.json`` (volatile)."""
    write_csv(result.answers, folder / "answers.csv")
    write_csv(result.sweeps, folder / "sweeps.csv")
    write_csv(result.thresholds, folder / "thresholds.csv")
    arrays = {f"{label}__{k}": p for label, plan in result.plans.items() for k, p in enumerate(plan)}
    write_npz(arrays, folder / "plans.npz")
    write_json({"labels": result.labels, "plans": list(result.plans)}, folder / "info.json")
    write_json({"solve_s": result.solve_s}, folder / "timing.json")


def read_study(folder: Path, ctx: StageContext) -> StudyResult:
    def frame(name: str) -> pd.DataFrame:
        path = folder / name
        if path.exists() and not path.read_text(encoding="utf-8").strip():
            return pd.DataFrame()  # no study: the frame had no columns
        return read_csv(path, na_values=[""])

    try:
        info = json.loads((folder / "info.json").read_text())
        arrays = read_npz(folder / "plans.npz")
        plans = {
            label: tuple(arrays[f"{label}__{k}"] for k in range(len(ctx.scenario.drones)))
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
