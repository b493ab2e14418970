"""What an export reads of a run folder: the verified trajectories and the key points they pass,
from the ``trajectory`` stage's artifacts only (``solver export`` never plans)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ..errors import ArtifactError, ConfigError
from ..files import read_csv
from ..pipeline.manifest import outputs_intact, read_manifest
from ..scenario import Scenario, load_scenario
from ..stages.trajectory.model import DroneTrajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class KeyPoints:
    """The timetable one drone's flight passes: its key points and the times it passes them."""

    t: FloatArray
    """(m,) [s] plan time, non-decreasing (equal times: none; a hover: two points at one place)."""
    p: FloatArray
    """(m, 3) [m] positions."""

    def __post_init__(self) -> None:
        if self.t.ndim != 1 or self.p.shape != (len(self.t), 3) or len(self.t) < 2:
            raise ValueError("KeyPoints: t must be (m,) and p (m, 3), m >= 2")


@dataclass(frozen=True)
class RunPlan:
    """A finished run's flown plan, as a flight stack is given it."""

    folder: Path
    """The run folder."""
    scenario: Scenario
    """The run's scenario (``scenario/scenario.yaml``)."""
    drones: tuple[DroneTrajectory, ...]
    """The verified trajectories, in scenario order (plan time, common to every drone)."""
    keys: tuple[KeyPoints, ...]
    """Each drone's key points (``trajectory/timetable.csv``), in scenario order."""
    trajectory_hash: str
    """The ``trajectory`` stage's result hash (its manifest): which plan an export is of."""
    planning: Scenario
    """The scenario with the safety stage's buffers on its distances: what the trajectory stage
    verified the flights against."""
    unsized: bool
    """Whether the safety buffers were not sized (the run stopped before ``fidelity``)."""
    sample_dt: float
    """[s] The trajectory stage's sampling step for the distances."""


def read_run(folder: Path) -> RunPlan:
    """The flown plan of a run folder with a finished ``trajectory`` stage.

    Raises
    ------
    ConfigError
        When ``folder`` is not a run folder, or its ``trajectory`` stage has not finished.
    ArtifactError
        When the stage's files are not the ones its manifest recorded, or do not parse.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError(f"export {folder}: no such folder")
    stage = folder / "trajectory"
    manifest = read_manifest(stage)
    if manifest is None:
        raise ConfigError(
            f"export {folder}: no finished trajectory stage (trajectory/manifest.json); run "
            f"`solver run SCENARIO.yaml --out {folder} --until trajectory` first"
        )
    if not outputs_intact(stage, manifest):
        raise ArtifactError(
            f"export {stage}: its files differ from the ones its manifest recorded; `solver run "
            f"SCENARIO.yaml --out {folder} --until trajectory` computes them again"
        )
    scenario = load_scenario(folder / "scenario" / "scenario.yaml")
    try:
        poly = json.loads((stage / "polynomials.json").read_text(encoding="utf-8"))
        by_id = {d["drone"]: d for d in poly["drones"]}
        drones = tuple(
            DroneTrajectory(
                drone=d.id,
                breaks=np.array(by_id[d.id]["breaks"], dtype=float),
                coeffs=np.array(by_id[d.id]["coefficients"], dtype=float),
                cost=float(by_id[d.id]["cost"]),
                method=str(by_id[d.id]["method"]),
                solve_time_s=0.0,
            )
            for d in scenario.drones
        )
    except (OSError, ValueError, KeyError, TypeError) as exc:
        name = stage / "polynomials.json"
        raise ArtifactError(f"export {name}: unreadable ({type(exc).__name__}: {exc})") from None
    table = read_csv(stage / "timetable.csv", dtype={"drone": str})
    keys = []
    for d in scenario.drones:
        rows = table[table["drone"] == d.id].sort_values("k")
        if len(rows) < 2:
            raise ArtifactError(f"export {stage / 'timetable.csv'}: no key points for drone {d.id}")
        points = rows[["x", "y", "z"]].to_numpy(dtype=float).reshape(-1, 3)
        times = rows["t"].to_numpy(dtype=float)
        dt, step = np.diff(times), np.linalg.norm(np.diff(points, axis=0), axis=1)
        if not (np.isfinite(times).all() and np.isfinite(points).all()) or (dt < 0).any() or (
            (dt <= 0) & (step > 1e-3)
        ).any():
            raise ArtifactError(
                f"export {stage / 'timetable.csv'}: the key times of drone {d.id} go back, or jump "
                "between places"
            )
        keys.append(KeyPoints(times, points))
    try:
        safety = json.loads((folder / "safety" / "summary.json").read_text(encoding="utf-8"))
        buffers = float(safety["clearance_buffer_m"]), float(safety["separation_buffer_m"])
        unsized = safety.get("mode") == "unsized"
        sample_dt = float(json.loads((stage / "summary.json").read_text(encoding="utf-8"))["sample_dt_s"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise ArtifactError(f"export {folder}: unreadable safety or trajectory summary ({exc})") from None
    return RunPlan(
        folder, scenario, drones, tuple(keys), str(manifest.get("result_hash", "")),
        planning=scenario.buffered(*buffers), sample_dt=sample_dt, unsized=unsized,
    )
