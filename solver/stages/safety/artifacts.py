"""The ``safety`` stage's artifacts."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd

from ...errors import ArtifactError
from ...files import finite_or_none, read_csv, write_csv, write_json
from ..base import StageContext
from . import SafetyResult, SafetyRound, SafetyValidation


def write_safety(result: SafetyResult, folder: Path, ctx: StageContext | None = None) -> None:
    """``summary.json`` (the buffers, the mode, the target, the validation runs) and
    ``rounds.csv`` (one row per round of the loop: its buffers, runs, breaches, probability with
    its 95 % interval and the makespan of its plan)."""
    write_json(
        finite_or_none(
            {
                "mode": result.mode,
                "clearance_buffer_m": result.clearance_buffer,
                "separation_buffer_m": result.separation_buffer,
                "smoothing_allowance_m": result.smoothing,
                "target_violation": result.target,
                "met": result.met,
                "runs_for_claim": result.runs_for_claim,
                "note": result.note,
                "validation": None if result.validation is None
                else {**dataclasses.asdict(result.validation), "upper": result.validation.upper},
            }
        ),
        folder / "summary.json",
    )
    columns = [f.name for f in dataclasses.fields(SafetyRound)]
    rows = [dataclasses.asdict(r) for r in result.rounds]
    write_csv(pd.DataFrame(rows, columns=columns), folder / "rounds.csv")
    d = np.asarray(result.deficits, dtype=float).reshape(-1, 4)
    write_csv(
        pd.DataFrame(
            {
                "round": d[:, 0].astype(np.int64),
                "run": d[:, 1].astype(np.int64),
                "clearance_deficit_m": d[:, 2],
                "separation_deficit_m": d[:, 3],
            }
        ),
        folder / "deficits.csv",
    )


def read_safety(folder: Path, ctx: StageContext) -> SafetyResult:
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable safety artifact ({exc})") from None
    table = read_csv(folder / "rounds.csv")
    rounds = tuple(
        SafetyRound(
            **{
                f.name: (int(row[f.name]) if f.type in ("int", int) else float(row[f.name]))
                for f in dataclasses.fields(SafetyRound)
            }
        )
        for _, row in table.iterrows()
    )
    d = read_csv(folder / "deficits.csv")
    deficits = np.column_stack(
        [d[c].to_numpy(dtype=float) for c in ("round", "run", "clearance_deficit_m", "separation_deficit_m")]
    ) if len(d) else np.zeros((0, 4))
    v = summary.get("validation")
    validation = None if v is None else SafetyValidation(**{
        f.name: (int(v[f.name]) if f.type in ("int", int) else _number(v[f.name]))
        for f in dataclasses.fields(SafetyValidation)
    })
    return SafetyResult(
        summary["mode"],
        float(summary["clearance_buffer_m"]),
        float(summary["separation_buffer_m"]),
        float(summary["target_violation"]),
        rounds,
        summary.get("note", ""),
        deficits,
        smoothing=float(summary.get("smoothing_allowance_m", 0.0)),
        validation=validation,
    )


def _number(x) -> float:
    """A float of ``summary.json`` (where :func:`finite_or_none` wrote -inf as null)."""
    return -np.inf if x is None else float(x)


