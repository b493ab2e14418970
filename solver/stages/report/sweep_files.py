"""A ``solver sweep``'s files: written by the sweep (:func:`write_sweep`), read by the report
(:func:`report_sweep`, the ``sweep`` input of the report stage)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ...errors import ArtifactError
from ...files import read_csv, write_csv, write_json
from . import SweepData

METRICS = (
    "status",
    "makespan_s",
    "first_arrival_s",
    "total_time_s",
    "bound_s",
    "own_path_s",
    "delay_s",
    "boxes",
    "milp_gap",
    "min_separation_m",
    "min_clearance_m",
    "trajectory_makespan_s",
    "tracking_rmse_m",
    "violation_probability",
    "message",
)
"""The columns of ``results.csv`` after the sweep's parameters (deterministic)."""
TIMING = ("milp_time_s", "wall_time_s")
"""Result columns that are wall times (they differ from run to run)."""


def write_sweep(
    frame: pd.DataFrame, params: list[str], out: Path, until: str, lang: str = "en", scenario_digest: str = ""
) -> None:
    """``results.csv``, ``index.json`` (parameters, last stage, the figures) and the plots
    ``metrics.pdf|png`` and ``heatmap.pdf|png`` (two parameters), beside ``variants/`` and
    ``cache/``; written through temporary files, so an interrupted write keeps the last ones.
    ``scenario_digest`` is the base problem's (the report shows only a sweep of its own problem)."""
    from ..drawing.style import Labels, paper_style
    from ..figures.sweep_plot import plot_sweep

    out.mkdir(parents=True, exist_ok=True)
    figs = plot_sweep(frame, params, lang)
    names = []
    with paper_style(Labels(lang)):
        for name, fig in figs.items():
            for fmt in ("pdf", "png"):
                tmp = out / f".{name}.{fmt}.tmp"
                fig.savefig(tmp, format=fmt, dpi=200, metadata={"CreationDate": None} if fmt == "pdf" else {})
                os.replace(tmp, out / f"{name}.{fmt}")
            names.append(name)
    tmp = out / ".results.csv.tmp"
    write_csv(frame, tmp)
    os.replace(tmp, out / "results.csv")
    index = {"parameters": params, "until": until, "figures": names, "scenario": scenario_digest}
    write_json(index, out / "index.json")


def read_sweep(folder: Path) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The results and index of a sweep folder.

    Raises
    ------
    ArtifactError
        When the folder holds no readable sweep.
    """
    try:
        index = json.loads((folder / "index.json").read_text())
        frame = read_csv(folder / "results.csv", dtype={"status": str, "message": str})
    except (OSError, ValueError, ArtifactError) as exc:
        raise ArtifactError(f"{folder}: not a readable sweep ({exc})") from None
    for c in METRICS + TIMING:
        if c in frame and c not in ("status", "message"):
            frame[c] = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce")
    frame["message"] = frame["message"].fillna("")
    return frame, index


def report_sweep(cfg, out_dir: Path, scenario) -> tuple[SweepData | None, str, str]:
    """The sweep the report shows: ``report.sweep`` ("" looks in ``<out>/sweep``, ``off`` shows
    none), read and hashed by its files; and a line for the user when a sweep is left out (the
    report stage's outside input ``sweep``).

    Raises
    ------
    ArtifactError
        When ``setting`` names a folder that holds no sweep.
    """
    setting, scenario_digest = cfg.sweep, scenario.digest()
    if setting == "off":
        return None, "off", ""
    folder = Path(setting) if setting else out_dir / "sweep"
    if not (folder / "index.json").is_file():
        if setting:
            raise ArtifactError(
                f"report.sweep {setting!r}: no sweep there (run `solver sweep ... --out {setting}`)"
            )
        return None, "none", ""
    frame, index = read_sweep(folder)
    if index.get("scenario") != scenario_digest:
        return None, "other", f"the sweep in {folder} is of another version of the scenario: not shown"
    h = hashlib.sha256()
    plots = [f"{f}.{e}" for f in index["figures"] for e in ("pdf", "png")]
    for name in ["results.csv", "index.json", *plots]:
        if (folder / name).is_file():
            h.update(name.encode())
            h.update((folder / name).read_bytes())
    return SweepData(frame, tuple(index["parameters"]), tuple(index["figures"]), folder), h.hexdigest(), ""
