"""A ``solver sweep``'s artifacts."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import ArtifactError
from .common import read_csv, write_csv, write_json

# ----------------------------------------------------------------------------------------------
# sweeps
# ----------------------------------------------------------------------------------------------


def write_sweep(
    frame: pd.DataFrame, params: list[str], out: Path, until: str, lang: str = "en", scenario_digest: str = ""
) -> None:
    """``results.csv``, ``index.json`` (parameters, last stage, the figures) and the plots
    ``metrics.pdf|png`` and ``heatmap.pdf|png`` (two parameters), beside ``variants/`` and
    ``cache/``; written through temporary files, so an interrupted write keeps the last ones.
    ``scenario_digest`` is the base problem's (the report shows only a sweep of its own problem)."""
    from ..stages.figures.style import Labels, paper_style
    from ..stages.figures.sweep_plot import plot_sweep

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
    from ..sweep_columns import METRICS, TIMING

    for c in METRICS + TIMING:
        if c in frame and c not in ("status", "message"):
            frame[c] = pd.to_numeric(frame[c].replace("", np.nan), errors="coerce")
    frame["message"] = frame["message"].fillna("")
    return frame, index
