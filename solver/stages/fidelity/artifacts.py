"""The ``fidelity`` stage's artifacts."""

from __future__ import annotations

import json
import math
from pathlib import Path

from ...config import build_config
from ...errors import ArtifactError
from ...files import finite_or_none, read_csv, read_npz, write_csv, write_json, write_npz
from ..base import StageContext
from . import FidelityConfig, FidelityResult


def write_fidelity(result: FidelityResult, folder: Path, ctx: StageContext | None = None) -> None:
    """``metrics.json`` (its ``mpc_*_ms_*`` keys are wall times), ``per_drone.csv``,
    ``per_run.csv``, ``histories.npz`` and ``timing.npz`` (every MPC solve time)."""
    write_json(finite_or_none(result.metrics), folder / "metrics.json")
    write_csv(result.per_drone, folder / "per_drone.csv")
    write_csv(result.per_run, folder / "per_run.csv")
    write_npz(result.histories, folder / "histories.npz")
    write_npz({"mpc_solve_ms": result.solve_ms}, folder / "timing.npz")


def read_fidelity(folder: Path, ctx: StageContext) -> FidelityResult:
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
        config = build_config(FidelityConfig, json.loads((folder / "config.json").read_text()), "fidelity")
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable fidelity artifact ({exc})") from None
    metrics = {k: (math.nan if v is None else v) for k, v in metrics.items()}
    per_drone = read_csv(folder / "per_drone.csv", dtype={"drone": str})
    per_run = read_csv(folder / "per_run.csv", dtype={"seed": str, "min_separation_pair": str,
                                                       "min_clearance_drone": str})
    if not (folder / "timing.npz").is_file():
        raise ArtifactError(
            f"{folder / 'timing.npz'}: missing artifact (made by an older version: rerun the stage)"
        )
    solve_ms = read_npz(folder / "timing.npz").get("mpc_solve_ms")
    histories = read_npz(folder / "histories.npz")
    needed = ("t", "reference_p", "tracking_err", "estimation_err", "nees", "nees_avg", "truth_p")
    missing = [k for k in needed if k not in histories]
    if missing or solve_ms is None:
        raise ArtifactError(
            f"{folder}: fidelity artifacts without {', '.join(missing) or 'mpc_solve_ms'} "
            f"(made by an older version: rerun the stage)"
        )
    return FidelityResult(metrics, per_drone, per_run, histories, config, solve_ms)


