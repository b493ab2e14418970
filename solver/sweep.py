"""Parameter sweeps: the pipeline over a grid of variants, locally in parallel or on Dask.

A sweep is ``--param PATH=VALUES`` items: ``PATH`` is any parameter of :mod:`solver.scenario.variants`
(a scenario path, a ``parameters:`` name) or any stage setting ``section.key``; ``VALUES`` a
comma list (``5,10,20``, ``x0.8,x1``, ``milp,prioritized``) or a range ``start:stop:step`` (stop
included when the steps land on it). Several parameters make the full grid, or with ``zip``
the values side by side.

Each variant runs the pipeline up to ``until`` in its own folder ``OUT/variants/<key>/``, with
a stage cache shared by all variants (``OUT/cache/``), so a variant reuses every stage its
change does not reach (a fidelity setting does not re-plan the paths). Its row of metrics is
kept beside it (``row.json``): running the same sweep again computes only the variants that
are missing. A variant without a solution is a row with its status and message.

:func:`run_variant` is the unit of work, a plain function of plain data, so the same call
runs in a local process pool or on a Dask worker and gives the same row.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import pandas as pd

from .errors import ConfigError, InfeasibleError, NoPathError, SolverError
from .scenario.values import parse_values

EXECUTORS = ("local", "dask")


@dataclass(frozen=True)
class Parameter:
    """One ``--param``: a path and its values, in order."""

    path: str
    values: tuple[Any, ...]


def parse_param(item: str) -> Parameter:
    """``PATH=VALUES`` -> :class:`Parameter`.

    Raises
    ------
    ConfigError
        For an item without ``=`` or with a malformed path or values.
    """
    if "=" not in item:
        raise ConfigError(f"--param {item!r}: expected PATH=VALUES, e.g. safety.separation=10,15,20")
    path, values = item.split("=", 1)
    path = path.strip()
    if not path or any(not part for part in path.split(".")):
        raise ConfigError(f"--param {item!r}: {path!r} is not a parameter path")
    return Parameter(path, parse_values(values, f"--param {path}"))


def combinations(params: list[Parameter], zipped: bool = False) -> list[tuple[tuple[str, Any], ...]]:
    """The variants: the full grid (first parameter slowest), or the values side by side.

    Raises
    ------
    ConfigError
        For ``zipped`` parameters with different numbers of values, or a repeated path.
    """
    paths = [p.path for p in params]
    if len(set(paths)) != len(paths):
        raise ConfigError(f"--param: a path is given twice ({', '.join(paths)})")
    if zipped:
        lengths = {len(p.values) for p in params}
        if len(lengths) > 1:
            raise ConfigError("--zip needs the same number of values for every --param: "
                              + ", ".join(f"{p.path} has {len(p.values)}" for p in params))
        return [tuple((p.path, p.values[k]) for p in params) for k in range(len(params[0].values))]
    return [tuple(zip(paths, combo)) for combo in itertools.product(*(p.values for p in params))]


@dataclass(frozen=True)
class VariantSpec:
    """Everything a worker needs to run one variant (plain data; picklable)."""

    key: str
    """Short digest of the variant; names its folder."""
    assignments: tuple[tuple[str, Any], ...]
    document: str
    """The base scenario's problem document (JSON)."""
    study: str
    """The base scenario's report/sensitivity blocks (JSON)."""
    overrides: tuple[str, ...]
    """``--set`` items of the run: the sweep's own, then the variant's stage settings."""
    until: str
    folder: str
    cache: str
    scenario_file: str | None = None


def _is_stage_setting(path: str) -> bool:
    from .scenario.variants import Assignment

    return Assignment(path, 0).is_stage_setting


def plan_sweep(
    scenario,
    params: list[Parameter],
    out: Path,
    until: str = "schedule",
    overrides: Iterable[str] = (),
    runs: int | None = None,
    zipped: bool = False,
    scenario_file: Path | None = None,
) -> list[VariantSpec]:
    """The variants of a sweep, each checked before anything runs.

    Raises
    ------
    ConfigError, ScenarioError
        Naming the parameter and value, for a value that makes the scenario or a stage setting
        invalid, or an unknown stage.
    """
    from .pipeline.manifest import CODE_DIGEST
    from .pipeline.registry import STAGE_NAMES, stage_configs
    from .scenario.variants import Assignment, make_variant

    if until not in STAGE_NAMES:
        raise ConfigError(f"--until {until!r}: stages are {', '.join(STAGE_NAMES)}")
    base_overrides = list(overrides)
    if runs is not None:
        if runs < 1:
            raise ConfigError(f"--runs must be at least 1, got {runs}")
        base_overrides.append(f"fidelity.runs={runs}")
    if not any(o.startswith("fidelity.workers=") for o in base_overrides):
        base_overrides.append("fidelity.workers=1")  # the sweep is the parallel level
    for stage in ("paths", "conflicts", "schedule", "trajectory"):
        if not any(o.startswith(f"{stage}.workers=") for o in base_overrides):
            base_overrides.append(f"{stage}.workers=1")
    if not any(o.startswith("sensitivity.enabled=") for o in base_overrides):
        base_overrides.append("sensitivity.enabled=false")  # the sweep is the sensitivity study
    out = Path(out).resolve()  # workers on other machines get the same absolute folder
    stage_configs(base_overrides)  # the sweep's own --set items
    document = json.dumps(scenario.problem_document(), sort_keys=True)
    study = json.dumps(scenario.study_dict(), sort_keys=True)
    specs = []
    for combo in combinations(params, zipped):
        scen = [Assignment(p, v) for p, v in combo if not _is_stage_setting(p)]
        variant, _ = make_variant(scenario, scen) if scen else (scenario, {})
        sets = [f"{p}={v}" for p, v in combo if _is_stage_setting(p)]
        try:
            stage_configs(base_overrides + sets)
        except ConfigError as exc:
            label = ", ".join(f"{p}={v}" for p, v in combo)
            raise ConfigError(f"variant {label}: {exc}") from None
        # the assignments are part of the key: two ways of writing one problem (10 and x1) are
        # two rows, each in its own folder (the stage cache makes the second one cheap)
        key = hashlib.sha256(
            json.dumps(
                {"assignments": [[p, v] for p, v in combo], "problem": variant.digest(),
                 "sets": base_overrides + sets, "until": until, "code": CODE_DIGEST, "study": study},
                sort_keys=True, default=str,
            ).encode()
        ).hexdigest()[:16]
        specs.append(
            VariantSpec(
                key=key,
                assignments=tuple(combo),
                document=document,
                study=study,
                overrides=tuple(base_overrides + sets),
                until=until,
                folder=str(out / "variants" / key),
                cache=str(out / "cache"),
                scenario_file=str(scenario_file) if scenario_file else None,
            )
        )
    return specs


def _finite(x: Any) -> float:
    try:
        x = float(x)
    except (TypeError, ValueError):
        return float("nan")
    return x if math.isfinite(x) else float("nan")


def run_variant(spec: VariantSpec) -> dict[str, Any]:
    """Run one variant (or read its stored row) and return its row of metrics.

    Never raises for a variant without a solution: the row's ``status`` is ``ok``,
    ``no_path``, ``infeasible`` (no timetable, or no trajectory within the limits) or ``error``
    (anything else), with the message.
    """
    from .pipeline import Runner
    from .scenario import parse_scenario
    from .scenario.variants import Assignment, make_variant

    folder = Path(spec.folder)
    stored = _stored(spec)
    if stored is not None:
        return stored
    t0 = time.perf_counter()
    row: dict[str, Any] = {"key": spec.key}
    row.update({p: v for p, v in spec.assignments})
    metrics, timing = _columns()
    row.update({c: float("nan") for c in metrics if c not in ("status", "message")})
    row.update({c: float("nan") for c in timing})
    try:
        base = parse_scenario(json.loads(spec.document) | _study_blocks(spec.study))
        scen = [Assignment(p, v) for p, v in spec.assignments if not _is_stage_setting(p)]
        variant, _ = make_variant(base, scen) if scen else (base, {})
        runner = Runner(variant, folder, overrides=list(spec.overrides), log=None, cache_dir=Path(spec.cache),
                        scenario_file=Path(spec.scenario_file) if spec.scenario_file else None)
        report = runner.run(until=spec.until)
        row.update(_metrics(report.results))
        row["status"], row["message"] = "ok", ""
    except NoPathError as exc:
        row["status"], row["message"] = "no_path", str(exc)
    except InfeasibleError as exc:
        row["status"], row["message"] = "infeasible", str(exc)
    except SolverError as exc:
        row["status"], row["message"] = "error", str(exc)
    except Exception as exc:  # a bug in one variant must not stop the sweep
        row["status"], row["message"] = "error", f"internal error: {type(exc).__name__}: {exc}"
    row["wall_time_s"] = time.perf_counter() - t0
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / ".row.json.tmp"
    tmp.write_text(json.dumps(_jsonable(row), sort_keys=True))
    tmp.replace(folder / "row.json")
    return row | {"cached": False}


def _study_blocks(study: str) -> dict[str, Any]:
    data = json.loads(study)
    out: dict[str, Any] = {}
    rep = data.get("report") or {}
    if rep.get("lang") or rep.get("title"):
        out["report"] = {k: v for k, v in rep.items() if v}
    if data.get("sensitivity"):
        out["sensitivity"] = {p: list(v) for p, v in data["sensitivity"]}
    return out


def _jsonable(row: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


def _metrics(results: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    sched = results.get("schedule")
    if sched is not None:
        tt = sched.timetable
        out.update(
            makespan_s=sched.makespan,
            first_arrival_s=float(tt.arrivals.min()),
            total_time_s=float((tt.arrivals - tt.departures).sum()),
            bound_s=sched.makespan_bound,
            own_path_s=sched.own_makespan,
            delay_s=sched.makespan - sched.makespan_bound,
            milp_gap=_finite(sched.stats.gap),
            milp_time_s=sched.stats.solve_time_s,
            min_separation_m=_finite(sched.verification.min_separation),
            min_clearance_m=_finite(sched.verification.min_clearance),
        )
    conflicts = results.get("conflicts")
    if conflicts is not None:
        out["boxes"] = len(conflicts)
    traj = results.get("trajectory")
    if traj is not None:
        out.update(
            trajectory_makespan_s=max(float(d.breaks[-1]) for d in traj.drones),
            min_separation_m=_finite(traj.verification.min_separation),
            min_clearance_m=_finite(traj.verification.min_clearance),
        )
    fid = results.get("fidelity")
    if fid is not None:
        out["tracking_rmse_m"] = _finite(fid.metrics.get("tracking_rmse_m"))
        out["violation_probability"] = _finite(fid.metrics.get("violation_probability"))
    return out


# ----------------------------------------------------------------------------------------------
# Executors
# ----------------------------------------------------------------------------------------------


@dataclass
class Progress:
    """A text progress bar with an ETA, one line every ``every`` seconds (and at the end)."""

    total: int
    log: TextIO | None = sys.stderr
    every: float = 2.0
    start: float = field(default_factory=time.perf_counter)
    last: float = 0.0
    done: int = 0
    failed: int = 0
    cached: int = 0

    def __call__(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") != "ok"
        self.cached += bool(row.get("cached"))
        now = time.perf_counter()
        if self.log is None or (now - self.last < self.every and self.done < self.total):
            return
        self.last = now
        width = 24
        filled = int(width * self.done / max(self.total, 1))
        computed = self.done - self.cached
        rate = (now - self.start) / computed if computed else 0.0
        eta = rate * (self.total - self.done)
        extra = f", {self.failed} without solution" if self.failed else ""
        extra += f", {self.cached} stored" if self.cached else ""
        tail = f"about {eta:.0f} s left" if self.done < self.total else f"done in {now - self.start:.1f} s"
        print(f"sweep [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} variants{extra}; "
              f"{tail}", file=self.log, flush=True)


def execute(
    specs: list[VariantSpec],
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every variant and return the rows in the order of ``specs``.

    ``local``: a process pool of ``workers`` processes (default: the cores). ``dask``: the
    Dask cluster at ``scheduler`` (``tcp://host:8786``), or a ``LocalCluster`` of ``workers``
    processes when no address is given.

    Raises
    ------
    ConfigError
        For an unknown executor, ``dask`` without the ``distributed`` package, or a scheduler
        that cannot be reached.
    """
    if executor not in EXECUTORS:
        raise ConfigError(f"--executor {executor!r}: one of {', '.join(EXECUTORS)}")
    if scheduler and executor != "dask":
        raise ConfigError("--scheduler needs --executor dask")
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    rows: list[dict[str, Any] | None] = [None] * len(specs)

    def done(k: int, row: dict[str, Any]) -> None:
        rows[k] = row
        if progress is not None:
            progress(row)

    todo = []
    for k, spec in enumerate(specs):  # stored rows need no worker
        row = _stored(spec)
        if row is not None:
            done(k, row)
        else:
            todo.append(k)
    if todo and executor == "local":
        _run_local(specs, todo, workers, done)
    elif todo:
        _run_dask(specs, todo, workers, scheduler, done)
    return [r for r in rows if r is not None]


def _run_local(specs, todo, workers, done) -> None:
    import os
    from concurrent.futures import as_completed

    from .pool import process_pool

    n = min(workers or os.cpu_count() or 1, len(todo))
    if n == 1:
        for k in todo:
            done(k, run_variant(specs[k]))
        return
    # spawn: a fresh interpreter per worker (solvers and numba do not like being forked)
    with process_pool(n, "--workers", "spawn") as pool:
        futures = {pool.submit(run_variant, specs[k]): k for k in todo}
        for fut in as_completed(futures):
            done(futures[fut], _result(fut, specs[futures[fut]]))


def _result(fut, spec: VariantSpec) -> dict[str, Any]:
    """A future's row; a worker that died (killed, out of memory) gives an error row."""
    try:
        return fut.result()
    except Exception as exc:
        row: dict[str, Any] = {"key": spec.key, **dict(spec.assignments), "cached": False}
        metrics, timing = _columns()
        row.update({c: float("nan") for c in metrics + timing if c not in ("status", "message")})
        row["status"], row["message"] = "error", f"the worker failed: {type(exc).__name__}: {exc}"
        return row


def _stored(spec: VariantSpec) -> dict[str, Any] | None:
    path = Path(spec.folder) / "row.json"
    try:
        row = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if row.get("key") != spec.key or row.get("status") == "error":  # errors are tried again
        return None
    return row | {"cached": True}


def _run_dask(specs, todo, workers, scheduler, done) -> None:
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise ConfigError(
            "--executor dask needs Dask distributed: pip install '.[cluster]' (or dask[distributed])"
        ) from None
    cluster = None
    try:
        if scheduler:
            try:
                client = Client(scheduler, timeout="10s")
            except OSError as exc:
                raise ConfigError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        else:
            cluster = LocalCluster(n_workers=workers or 2, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            client = Client(cluster)
        with client:
            chosen = [specs[k] for k in todo]
            futures = client.map(run_variant, chosen, key=[f"variant-{s.key}" for s in chosen], pure=False)
            index = {f.key: k for k, f in zip(todo, futures)}
            for fut in as_completed(futures):
                done(index[fut.key], _result(fut, specs[index[fut.key]]))
    finally:
        if cluster is not None:
            cluster.close()


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------


def _columns() -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The result columns after the parameters, and the wall-time ones, of ``results.csv``
    (:mod:`solver.stages.report.sweep_files`, which writes and reads a sweep's files; imported
    here, not at the top: the report's package loads the plotting and the solvers)."""
    from .stages.report.sweep_files import METRICS, TIMING

    return METRICS, TIMING


def results_frame(params: list[Parameter], rows: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per variant: the parameters, the result columns, then the wall times
    (:func:`_columns`)."""
    metrics, timing = _columns()
    columns = [p.path for p in params] + list(metrics) + list(timing)
    frame = pd.DataFrame([{c: r.get(c) for c in columns} for r in rows], columns=columns)
    for c in metrics + timing:
        if c not in ("status", "message"):
            frame[c] = pd.to_numeric(frame[c], errors="coerce")
    frame["message"] = frame["message"].fillna("")
    return frame


__all__ = [
    "Parameter",
    "Progress",
    "VariantSpec",
    "combinations",
    "execute",
    "parse_param",
    "parse_values",
    "plan_sweep",
    "results_frame",
    "run_variant",
]
