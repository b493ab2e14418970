"""``solver export RUN --format crazyswarm|setpoints|qgc``: the verified plan in the files flight
stacks read, one per drone (and upload), with an index.

It reads only the run's artifacts (a finished ``trajectory`` stage, :mod:`.source`) and writes a
folder (default ``RUN/export/<format>/``, replaced whole, through a temporary one):

* ``crazyswarm`` (:mod:`.crazyswarm`): Crazyswarm2's ``uav_trajectory`` CSV, exact;
* ``setpoints`` (:mod:`.setpoints`): offboard setpoints at a fixed rate, NED (PX4) or ENU;
* ``qgc`` (:mod:`.qgc`): a QGroundControl mission about a geodetic origin (``--origin``);

and beside them ``index.csv`` (per file: the drone, the upload, the file, the drone's departure,
the file's start and duration in plan time, its size) and ``export.json`` (the format, the
options, the plan it is of, the line printed). The plan's time is common to every drone: each
file starts at its ``start_s``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..errors import ConfigError
from ..files import AtomicDir, write_csv, write_json
from ..stages.report.exports import EXPORT_INDEX, EXPORTS_FOLDER
from .crazyswarm import MEMORY_PIECES, crazyswarm_rows, format_csv, format_rows, uploads
from .qgc import NOTE, mission
from .refit import refit_plan
from .setpoints import FRAMES, columns, setpoints
from .source import RunPlan, read_run

FORMATS = ("crazyswarm", "setpoints", "qgc")
YAWS = ("zero", "heading")


@dataclass(frozen=True)
class ExportOptions:
    """How to export; each option belongs to the formats named."""

    yaw: str = "zero"
    """``zero`` or ``heading`` (the direction of flight): crazyswarm, setpoints."""
    max_pieces: int = MEMORY_PIECES
    """Pieces per upload: crazyswarm."""
    rate: float = 50.0
    """[Hz] setpoints."""
    frame: str = "ned"
    """``ned`` (PX4) or ``enu``: setpoints."""
    origin: tuple[float, float, float] | None = None
    """Geodetic ``(lat deg, lon deg, alt m)`` of the scenario's (0, 0, 0): qgc, required."""
    tolerance: float = 0.1
    """[m] How far the mission may leave the timed key points it thins: qgc."""
    refit: float = 0.0
    """[m] Refit the flights longer than ``max_pieces`` into fewer pieces, at most this far from
    them, and verify again (:mod:`.refit`); 0: exact pieces, split into uploads: crazyswarm."""

    def __post_init__(self) -> None:
        if self.yaw not in YAWS:
            raise ConfigError(f"--yaw must be one of {', '.join(YAWS)}, got {self.yaw!r}")
        if self.frame not in FRAMES:
            raise ConfigError(f"--frame must be one of {', '.join(FRAMES)}, got {self.frame!r}")
        if not 1 <= self.max_pieces <= 10_000:
            raise ConfigError(f"--max-pieces must be in 1..10000, got {self.max_pieces}")
        if not (math.isfinite(self.rate) and 0 < self.rate <= 1000):
            raise ConfigError(f"--rate must be in (0, 1000] Hz, got {self.rate:g}")
        if not (math.isfinite(self.tolerance) and 0 <= self.tolerance <= 100):
            raise ConfigError(f"--tolerance must be in [0, 100] m, got {self.tolerance:g}")
        if not (math.isfinite(self.refit) and 0 <= self.refit <= 10):
            raise ConfigError(f"--refit must be in [0, 10] m, got {self.refit:g}")
        if self.origin is not None:
            lat, lon, alt = self.origin
            if not (math.isfinite(lat) and -90 < lat < 90):
                raise ConfigError(f"--origin latitude must be in (-90, 90) degrees, got {lat:g}")
            if not (math.isfinite(lon) and -180 <= lon <= 180):
                raise ConfigError(f"--origin longitude must be in [-180, 180] degrees, got {lon:g}")
            if not (math.isfinite(alt) and -1000 <= alt <= 10_000):
                raise ConfigError(f"--origin altitude must be in [-1000, 10000] m, got {alt:g}")


@dataclass(frozen=True)
class Export:
    """What an export wrote."""

    folder: Path
    files: tuple[str, ...]
    """File names in ``folder`` (one per drone and upload)."""
    line: str
    """What the export did, in one line (``crazyswarm: 50 drones, ...``)."""


def export_run(run: Path, fmt: str, out: Path | None, options: ExportOptions) -> Export:
    """Export the flown plan of ``run`` as ``fmt`` into ``out`` (default ``run/export/<fmt>``).

    Raises
    ------
    ConfigError
        For an unknown format, a qgc export without an origin, a folder to write that is not an
        export's, or a run without a finished trajectory stage (before anything is written).
    ArtifactError
        When the run's trajectory files do not match their manifest.
    """
    if fmt not in FORMATS:
        raise ConfigError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    if fmt == "qgc" and options.origin is None:
        raise ConfigError(
            "export --format qgc needs --origin LAT,LON,ALT (where the scenario's (0, 0, 0) is on "
            "Earth; ALT the ground's altitude); nothing written"
        )
    plan = read_run(run)
    out = Path(out) if out is not None else Path(run) / EXPORTS_FOLDER / fmt
    if out.exists() and not out.is_dir():
        raise ConfigError(f"export {out}: is a file, not a folder; nothing written")
    if out.exists() and any(out.iterdir()):
        try:
            made = json.loads((out / EXPORT_INDEX).read_text(encoding="utf-8")).get("format")
        except (OSError, ValueError, AttributeError):
            made = None
        if made != fmt:
            what = f"an export of another format ({made})" if made else "other files than an export"
            raise ConfigError(f"export {out}: a folder that holds {what}; nothing written")
    rows, files, line, extra = _FORMATS[fmt](plan, options)
    if plan.unsized:
        line += (
            "; the plan keeps no safety buffers: its run stopped before fidelity, which sizes them "
            f"(`solver run SCENARIO.yaml --out {run} --until fidelity`, then export again)"
        )
    with AtomicDir(out) as tmp:
        for name, text in files.items():
            (tmp / name).write_text(text, encoding="utf-8")
        write_csv(pd.DataFrame(rows), tmp / "index.csv")
        write_json(
            {
                "format": fmt,
                "run": str(Path(run).resolve()),
                "trajectory_hash": plan.trajectory_hash,
                "options": {k: v for k, v in options.__dict__.items()},
                "drones": len(plan.drones),
                "files": list(files),
                "summary": line,
                **extra,
            },
            tmp / EXPORT_INDEX,
        )
    return Export(out, tuple(files), f"{fmt}: {line}")


def _crazyswarm(plan: RunPlan, options: ExportOptions):
    rows, files, split, worst = [], {}, 0, 0.0
    flights, refitted, reverted, check = plan.drones, 0, (), None
    if options.refit > 0:
        long = {tr.drone for tr in plan.drones if len(tr.breaks) - 1 > options.max_pieces}
        flights, reverted, check = refit_plan(plan.planning, plan.drones, options.refit, long, plan.sample_dt)
        refitted = sum(a is not b for a, b in zip(flights, plan.drones))
    for tr in flights:
        table, error = crazyswarm_rows(tr, options.yaw)
        worst = max(worst, error)
        parts = uploads(len(table), options.max_pieces)
        split += len(parts) > 1
        for n, (a, b) in enumerate(parts, start=1):
            # ids hold no dot: "D1.2.csv" (upload 2 of D1) is no other drone's file
            name = f"{tr.drone}.csv" if len(parts) == 1 else f"{tr.drone}.{n:0{len(str(len(parts)))}d}.csv"
            files[name] = format_rows(table[a:b])
            rows.append(
                {"drone": tr.drone, "upload": n, "file": name, "departure_s": float(tr.breaks[0]),
                 "start_s": float(tr.breaks[a]),
                 "duration_s": float(tr.breaks[b] - tr.breaks[a]), "pieces": b - a}
            )
    pieces = sum(r["pieces"] for r in rows)
    line = f"{len(plan.drones)} drones, {pieces} pieces, exact"
    if refitted:
        line = (
            f"{len(plan.drones)} drones, {pieces} pieces: {refitted} flights refitted to within "
            f"{options.refit:g} m and verified again (least separation {check.min_separation:.2f} m, "
            f"clearance {check.min_clearance:.2f} m)"
            + (", the others exact" if refitted < len(flights) else "")
        )
    if reverted:
        line += f"; kept exact, their refit failing the verification: {', '.join(reverted)}"
    fixed = [d.id for d in plan.scenario.drones if d.fixed_speed]
    if options.refit > 0 and fixed:
        line += f"; fixed-speed flights ({', '.join(fixed)}) are not refitted"
    if split:
        most = max(r["upload"] for r in rows)
        line += (
            f"; {split} flight{'s' * (split != 1)} with more than {options.max_pieces} pieces (a Crazyflie's "
            "memory holds "
            f"{MEMORY_PIECES}): split into up to {most} uploads each, started at the times index.csv lists"
        )
        if options.refit == 0:
            line += " (--refit 0.01 refits them into fewer pieces within 1 cm, verified again)"
    if options.yaw == "heading":
        line += f"; yaw along the flight to {math.degrees(worst):.2g} deg"
    extra = {
        "split_flights": split, "yaw_error_rad": worst, "refitted_flights": refitted,
        "kept_exact": list(reverted),
    }
    return rows, files, line, extra


def _setpoints(plan: RunPlan, options: ExportOptions):
    rows, files = [], {}
    header = columns(options.frame)
    for tr in plan.drones:
        table = setpoints(tr, options.rate, options.frame, options.yaw)
        name = f"{tr.drone}.csv"
        files[name] = format_csv(header, table)
        rows.append(
            {"drone": tr.drone, "upload": 1, "file": name, "departure_s": float(tr.breaks[0]),
             "start_s": float(tr.breaks[0]),
             "duration_s": float(tr.breaks[-1] - tr.breaks[0]), "setpoints": len(table)}
        )
    count = sum(r["setpoints"] for r in rows)
    line = f"{len(plan.drones)} drones, {count} setpoints at {options.rate:g} Hz, {options.frame.upper()}"
    return rows, files, line, {"frame": options.frame}


def _qgc(plan: RunPlan, options: ExportOptions):
    rows, files = [], {}
    assert options.origin is not None
    fixed = [d.id for d in plan.scenario.drones if d.fixed_speed]
    if fixed:
        raise ConfigError(
            f"export --format qgc: drone {fixed[0]} flies at a fixed speed (a fixed-wing); its holds would "
            "need loiters, which the missions do not write yet; nothing written"
        )
    for tr, keys in zip(plan.drones, plan.keys):
        doc = mission(keys, options.origin, options.tolerance, tr.drone)
        name = f"{tr.drone}.plan"
        files[name] = json.dumps(doc, indent=2) + "\n"
        rows.append(
            # every mission starts at plan time 0 and holds at its start until its departure
            {"drone": tr.drone, "upload": 1, "file": name, "departure_s": float(keys.t[0]), "start_s": 0.0,
             "duration_s": float(keys.t[-1]), "waypoints": doc["solver_note"]["waypoints"]}
        )
    count = sum(r["waypoints"] for r in rows)
    line = f"{len(plan.drones)} missions, {count} waypoints. {NOTE}"
    return rows, files, line, {"note": NOTE}


_FORMATS = {"crazyswarm": _crazyswarm, "setpoints": _setpoints, "qgc": _qgc}

__all__ = ["FORMATS", "Export", "ExportOptions", "export_run", "read_run"]
