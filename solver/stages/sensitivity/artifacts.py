"""The ``sensitivity`` stage's artifacts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...errors import ArtifactError
from ...files import read_csv, write_csv, write_json
from ..base import StageContext
from . import COLUMNS as SENSITIVITY_COLUMNS
from . import SensitivityResult


def write_sensitivity(result: SensitivityResult, folder: Path, ctx: StageContext | None = None) -> None:
    """``sensitivity.csv`` (one row per variant), ``info.json`` and ``timing.csv`` (volatile)."""
    write_csv(result.table, folder / "sensitivity.csv")
    write_json({"parameters": list(result.parameters), "source": result.source}, folder / "info.json")
    timing = result.table[["parameter", "value"]].copy()
    timing["wall_time_s"] = list(result.solve_s) if len(result.solve_s) == len(timing) else np.nan
    write_csv(timing, folder / "timing.csv")


def read_sensitivity(folder: Path, ctx: StageContext) -> SensitivityResult:
    try:
        info = json.loads((folder / "info.json").read_text())
        table = read_csv(
            folder / "sensitivity.csv",
            dtype={"parameter": str, "value": str, "status": str, "message": str},
            na_values={c: [""] for c in SENSITIVITY_COLUMNS[3:-1]},
        )
        table["message"] = table["message"].fillna("")
        return SensitivityResult(table, tuple(info["parameters"]), str(info["source"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable sensitivity artifact ({exc})") from None
