"""The runner: the stage registry, the artifact store, manifests and caching.

Stages are pure functions of typed data; the runner is the one place that reads and writes
files. Each stage writes ``DIR/<stage>/``: its artifacts, ``config.json`` (the resolved
settings) and ``manifest.json`` (hash of inputs and settings, package version, wall time,
output hashes). A stage is skipped when its manifest's input hash equals the current one and
every output still has the hash the manifest recorded; otherwise it runs again.

The input hash of a stage covers the canonical scenario, the stage's resolved settings, the
package version and source code, and the *result hash* of each stage it requires (a hash of that stage's
deterministic outputs), so changing a setting of one stage re-runs it and only those after it
whose inputs actually change.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import sys
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from . import __version__
from . import artifacts as art
from .config import build_config, config_to_dict, parse_overrides
from .context import RunContext, package_versions
from .errors import ArtifactError, ConfigError, ScenarioError
from .scenario import Scenario
from .stage_names import LANG_SECTIONS, STAGE_NAMES
from .stages.conflicts import ConflictsConfig, ConflictSet, find_conflicts
from .stages.fidelity import FidelityConfig, FidelityResult, check_fidelity
from .stages.figures import (
    AnimationsConfig,
    AnimationSet,
    FiguresConfig,
    FigureSet,
    make_animation,
    make_figures,
)
from .stages.paths import PathsConfig, PathSet, plan_paths
from .stages.report import (
    ReportConfig,
    ReportDoc,
    SweepData,
    TablesConfig,
    TableSet,
    make_report,
    make_tables,
    templates_digest,
)
from .stages.safety import SafetyConfig, SafetyResult, plan_margins
from .stages.schedule import ScheduleConfig, ScheduleResult, plan_schedule
from .stages.sensitivity import SensitivityConfig, SensitivityResult, analyse_sensitivity
from .stages.study import StudyConfig, StudyResult, run_study
from .stages.trajectory import TrajectoryConfig, TrajectorySet, plan_trajectories


class _Pipeline:
    """The stages of ``stage.settings_of``, computed in memory (nothing written) for a trial
    result of ``stage`` (see :class:`~solver.stages.safety.Pipeline`)."""

    def __init__(self, runner: Runner, stage: Stage) -> None:
        self.runner, self.stage = runner, stage

    def fly(self, trial: Any, round_: int) -> dict[str, Any]:
        runner = self.runner
        results: dict[str, Any] = {"scenario": runner.scenario, self.stage.name: trial}
        for s in STAGES:
            if s.name not in self.stage.settings_of:
                continue
            inputs = {r: results[r] if r in results else runner._pseudo(r, s)[0] for r in s.requires}
            progress = runner._progress(self.stage.name, s.unit)
            results[s.name] = s.compute(runner.scenario, runner.configs[s.name], inputs, progress)
        return results

    def say(self, line: str) -> None:
        self.runner._say(f"{self.stage.name:<10} {line}")


@dataclass(frozen=True)
class ScenarioConfig:
    """The ``scenario`` stage has no settings: it stores the validated, resolved scenario."""


@dataclass(frozen=True)
class Stage:
    """One pipeline stage as the runner sees it."""

    name: str
    config_type: type
    requires: tuple[str, ...]
    compute: Callable[..., Any]
    """``compute(scenario, cfg, inputs, progress) -> result``; pure."""
    write: Callable[[Any, Path, dict[str, Any]], str | None]
    """``write(result, folder, inputs)``: the artifacts of a result (inputs: upstream results);
    may return one line for the user (a part it could not make, and why)."""
    read: Callable[[Path, Scenario], Any]
    summary: Callable[[Any], str]
    volatile: tuple[str, ...] = ()
    """Outputs that are not deterministic (timings); excluded from the result hash."""
    unit: str = "drones"
    """What the progress lines count."""
    fingerprint: Callable[[Any], str] | None = None
    """``fingerprint(cfg)``: a digest of files outside the package that the stage reads (the
    report's templates), part of its input hash."""
    settings_of: tuple[str, ...] = ()
    """Later stages whose settings the stage's ``configs`` input holds too, and that its
    ``pipeline`` input computes (the ``safety`` stage plans and flies with them)."""


PSEUDO_INPUTS = ("configs", "run", "sweep", "pipeline")
"""Inputs a stage may require besides other stages: ``configs`` (stage -> resolved settings, the
config objects), ``run`` (:class:`~solver.context.RunContext`), ``sweep`` (the results of a
``solver sweep`` for the report, or None; see ``report.sweep``) and ``pipeline`` (the stages of
``settings_of``, computed in memory for a trial result of this stage: see :class:`_Pipeline`)."""


def _summary_scenario(s: Scenario) -> str:
    return f"{len(s.drones)} drones, {len(s.obstacles)} obstacles, {s.dimension}D"


def _summary_paths(p: PathSet) -> str:
    lengths = p.lengths
    raw = p.raw_lengths
    return (
        f"{len(p.drone_ids)} paths, {lengths.sum():.0f} m in all (grid {raw.sum():.0f} m), "
        f"{int(sum(len(w) for w in p.waypoints))} waypoints, {int(p.expansions.sum())} expansions"
    )


def _summary_conflicts(c: ConflictSet) -> str:
    pairs = len({(int(i), int(j)) for i, j in c.pairs})
    closest = f", closest {c.min_distance.min():.1f} m" if len(c) else ""
    return (
        f"{len(c)} boxes in {pairs} pairs{closest} ({c.pairs_checked} pairs and "
        f"{c.segment_pairs_checked} segment pairs measured)"
    )


def _rounded(clearance: float) -> float:
    """A clearance of -1e-12 m (touching, within round-off) is shown as 0.00, not -0.00."""
    return max(clearance, 0.0) if clearance > -1e-6 else clearance


def _summary_schedule(r: ScheduleResult) -> str:
    st = r.stats
    ver = r.verification
    head = f"{st.strategy}"
    if st.solver != "-":
        head += f" ({st.solver}) {st.status.replace('_', ' ')}"
        if st.status == "time_limit":
            head += " reached: the best timetable found is used"
        if st.binaries:
            gap = f", gap {st.gap:.1e}" if st.gap == st.gap else ""
            head += f", {st.binaries} binaries{gap}"
    clearance = _rounded(ver.min_clearance)
    checks = (
        f"min separation {ver.min_separation:.2f} m, min clearance {clearance:.2f} m"
        if ver.min_separation < float("inf")
        else f"min clearance {clearance:.2f} m"
    )
    if ver.min_sight_depth < float("inf"):
        checks += f", line of sight blocked by >= {ver.min_sight_depth:.2f} m"
    verdict = "verified" if ver.ok else f"{len(ver.violations)} VIOLATIONS"
    return (
        f"{head}; makespan {r.makespan:.2f} s (bound {r.makespan_bound:.2f} s, "
        f"x{r.makespan / r.makespan_bound:.3f}); {verdict}: {checks}"
    )


def _summary_safety(r: SafetyResult) -> str:
    buffers = (
        f"buffers {r.clearance_buffer:.2f} m on the clearance, {r.separation_buffer:.2f} m on the "
        "separation"
    )
    if r.mode == "auto":
        last = r.rounds[-1]
        return (
            f"{len(r.rounds)} round{'s' if len(r.rounds) > 1 else ''}, {buffers}: "
            f"{last.violating_runs} of {last.runs} closed-loop runs breach (probability "
            f"{last.probability:.2f}, 95 % interval {last.ci_low:.2f}-{last.ci_high:.2f}; target "
            f"{r.target:g})"
        )
    if r.mode == "fixed-speed":
        return f"no buffers ({r.note})"
    return f"{buffers} ({'safety.margin=0' if r.mode == 'off' else 'safety.margin'}, not flown here)"


def _summary_trajectory(r: TrajectorySet) -> str:
    ver = r.verification
    qp = sum(1 for d in r.drones if d.method == "qp")
    makespan = max(d.breaks[-1] for d in r.drones)
    extra = []
    if r.stretch > 1:
        extra.append(f"times stretched x{r.stretch:.3f}")
    if r.repair_rounds:
        extra.append(f"{r.repair_rounds} repair rounds")
    if r.buffer > r.schedule.config.buffer - 1e-12 and r.buffer > 0:
        extra.append(f"schedule buffer {r.buffer:g} s")
    limits = sum(d.iteration_limits for d in r.drones)
    if limits:
        extra.append(f"{limits} stretches counted infeasible at Clarabel's iteration limit")
    note = f" ({', '.join(extra)})" if extra else ""
    arcs = sum(1 for d in r.drones if d.method.startswith("dubins"))
    flown = sum(1 for d in r.drones if d.method in ("topp", "corners"))
    kinds = []
    if flown:
        kinds.append(f"{flown} time-optimal along their paths")
    if qp or len(r.drones) - qp - arcs - flown:
        kinds += [f"{qp} QP", f"{len(r.drones) - qp - arcs - flown} closed form"]
    if arcs:
        kinds.append(f"{arcs} line-and-arc")
    checks = [
        f"min separation {ver.min_separation:.2f} m",
        f"min clearance {_rounded(ver.min_clearance):.2f} m",
        f"max |v|/v_max {ver.max_speed_ratio:.3f}",
    ]
    if ver.max_accel_ratio == ver.max_accel_ratio:
        checks.append(f"max |a|/a_max {ver.max_accel_ratio:.3f}")
    if ver.max_curvature_ratio == ver.max_curvature_ratio:
        checks.append(f"max curvature x R_min {ver.max_curvature_ratio:.3f}")
    if ver.min_sight_depth < float("inf"):
        checks.append(f"line of sight blocked by >= {ver.min_sight_depth:.2f} m")
    return (
        f"{len(r.drones)} trajectories ({', '.join(kinds)}), makespan "
        f"{makespan:.2f} s{note}; verified: {', '.join(checks)}"
    )


def _summary_fidelity(r: FidelityResult) -> str:
    m = r.metrics
    solve = (
        f"; MPC solve median {m['mpc_solve_ms_median']:.2f} ms, max {m['mpc_solve_ms_max']:.1f} ms"
        if m["mpc_steps"]
        else ""
    )
    if m.get("mpc_failures"):
        solve += f"; {m['mpc_failures']} MPC solves failed and were flown with the PD law"
    return (
        f"{m['runs']} runs ({m['controller']}, {m['estimator']}): tracking RMSE {m['tracking_rmse_m']:.3f} m "
        f"(max {m['tracking_max_m']:.2f} m), estimation RMSE {m['estimation_rmse_m']:.3f} m, NEES "
        f"{m['nees_mean']:.2f}; min separation {m['min_separation_m']:.2f} m, min clearance "
        f"{m['min_clearance_m']:.2f} m, violations in {m['violation_probability']:.0%} of runs{solve}"
    )


def _study_blocks(scenario: Scenario, stage: str) -> dict | None:
    """The study blocks a stage's input hash covers: the ``study`` stage reads only its own."""
    if stage not in STUDY_STAGES:
        return None
    blocks = scenario.study_dict()
    return {"study": blocks.get("study")} if stage == "study" else blocks


def _summary_study(r: StudyResult) -> str:
    if r.empty:
        return "no study block (or study.enabled=false)"
    parts = []
    for row in r.answers.to_dict("records"):
        if row.get("status") in ("optimal", "feasible", "time_limit"):
            parts.append(
                f"{row['label']}: first {row['first_arrival_s']:.2f} s, last {row['last_arrival_s']:.2f} s, "
                f"{row['giving_way']} gives way"
            )
        else:
            parts.append(f"{row['label']}: no solution ({row.get('status')})")
    sweeps = r.sweeps["sweep"].nunique() if len(r.sweeps) else 0
    return f"{'; '.join(parts)}; {sweeps} sweeps, {len(r.sweeps)} rows, {len(r.thresholds)} thresholds"


def _summary_sensitivity(r: SensitivityResult) -> str:
    if r.source == "off":
        return "off (sensitivity.enabled=false)"
    t = r.table
    solved = t["makespan_s"].notna()
    parts = []
    for p in r.parameters:
        rows = t[(t["parameter"] == p) & solved]
        m = rows["makespan_s"]
        span = f"{m.min():.1f}-{m.max():.1f} s" if len(rows) else "no solution"
        parts.append(f"{p}: makespan {span}")
    failed = int((~solved).sum())
    note = f", {failed} without solution" if failed else ""
    return f"{len(t)} variants ({r.source}){note}; " + "; ".join(parts)


def _summary_tables(r: TableSet) -> str:
    return f"{len(r.tables)} tables (csv, tex, md; {r.lang})"


def _summary_report(r: ReportDoc) -> str:
    return f"report.md and report.tex ({r.lang}), {len(r.figures)} figures"


def _summary_animations(r: AnimationSet) -> str:
    return f"flight.mp4 and flight.gif, {r.frames} frames ({r.lang})"


def _summary_figures(r: FigureSet) -> str:
    return f"{len(r.names)} figures ({', '.join(r.formats)}; {r.lang})"


STAGES: tuple[Stage, ...] = (
    Stage(
        name="scenario",
        config_type=ScenarioConfig,
        requires=(),
        compute=lambda scenario, cfg, inputs, progress: scenario,
        write=art.write_scenario,
        read=art.read_scenario_stage,
        summary=_summary_scenario,
    ),
    Stage(
        name="safety",
        config_type=SafetyConfig,
        requires=("scenario", "configs", "pipeline"),
        compute=lambda scenario, cfg, inputs, progress: plan_margins(
            scenario, cfg, inputs["pipeline"], inputs["configs"]
        ),
        write=art.write_safety,
        read=art.read_safety,
        summary=_summary_safety,
        unit="runs",
        settings_of=("paths", "conflicts", "schedule", "trajectory", "fidelity"),
    ),
    Stage(
        name="paths",
        config_type=PathsConfig,
        requires=("scenario", "safety"),
        compute=lambda scenario, cfg, inputs, progress: plan_paths(
            inputs["safety"].planning(scenario), cfg, progress
        ),
        write=art.write_paths,
        read=art.read_paths,
        summary=_summary_paths,
        volatile=("timing.csv",),
    ),
    Stage(
        name="conflicts",
        config_type=ConflictsConfig,
        requires=("paths", "safety"),
        compute=lambda scenario, cfg, inputs, progress: find_conflicts(
            inputs["safety"].planning(scenario), inputs["paths"], cfg
        ),
        write=art.write_conflicts,
        read=art.read_conflicts,
        summary=_summary_conflicts,
    ),
    Stage(
        name="schedule",
        config_type=ScheduleConfig,
        requires=("paths", "conflicts", "safety"),
        compute=lambda scenario, cfg, inputs, progress: plan_schedule(
            inputs["safety"].planning(scenario), inputs["paths"], inputs["conflicts"], cfg
        ),
        write=art.write_schedule,
        read=art.read_schedule,
        summary=_summary_schedule,
        volatile=("solver.json", "strategies.csv"),
    ),
    Stage(
        name="trajectory",
        config_type=TrajectoryConfig,
        requires=("scenario", "paths", "conflicts", "schedule", "safety"),
        compute=lambda scenario, cfg, inputs, progress: plan_trajectories(
            inputs["safety"].planning(scenario), inputs["paths"], inputs["conflicts"], inputs["schedule"],
            cfg, progress,
        ),
        write=art.write_trajectory,
        read=art.read_trajectory,
        summary=_summary_trajectory,
        volatile=("timing.csv",),
    ),
    Stage(
        name="fidelity",
        config_type=FidelityConfig,
        requires=("scenario", "trajectory"),
        compute=lambda scenario, cfg, inputs, progress: check_fidelity(
            scenario, inputs["trajectory"], cfg, progress
        ),
        write=art.write_fidelity,
        read=art.read_fidelity,
        summary=_summary_fidelity,
        volatile=("metrics.json", "timing.npz"),
        unit="runs",
    ),
    Stage(
        name="sensitivity",
        config_type=SensitivityConfig,
        requires=("scenario", "paths", "configs", "safety"),
        compute=lambda scenario, cfg, inputs, progress: analyse_sensitivity(
            scenario, inputs["paths"], inputs["configs"], cfg, progress,
            (inputs["safety"].clearance_buffer, inputs["safety"].separation_buffer),
        ),
        write=art.write_sensitivity,
        read=art.read_sensitivity,
        summary=_summary_sensitivity,
        volatile=("timing.csv",),
        unit="variants",
    ),
    Stage(
        name="study",
        config_type=StudyConfig,
        requires=("scenario", "configs"),
        compute=lambda scenario, cfg, inputs, progress: run_study(scenario, inputs["configs"], cfg, progress),
        write=art.write_study,
        read=art.read_study,
        summary=_summary_study,
        volatile=("timing.json",),
        unit="variants",
    ),
    Stage(
        name="tables",
        config_type=TablesConfig,
        requires=(
            "scenario", "paths", "conflicts", "schedule", "trajectory", "fidelity", "sensitivity", "study",
            "safety",
        ),
        compute=lambda scenario, cfg, inputs, progress: make_tables(
            scenario, inputs["paths"], inputs["conflicts"], inputs["schedule"], inputs["trajectory"],
            inputs["fidelity"], inputs["sensitivity"], cfg,
            art.trajectory_stats(inputs["trajectory"], scenario, distances=False), inputs["study"],
            inputs["safety"],
        ),
        write=art.write_tables,
        read=art.read_tables,
        summary=_summary_tables,
        volatile=tuple(f"{name}.{ext}" for name in ("solver", "strategies") for ext in ("csv", "tex", "md")),
    ),
    Stage(
        name="animations",
        config_type=AnimationsConfig,
        requires=("scenario", "trajectory"),
        compute=lambda scenario, cfg, inputs, progress: make_animation(scenario, inputs["trajectory"], cfg),
        write=art.write_animations,
        read=art.read_animations,
        summary=_summary_animations,
    ),
    Stage(
        name="figures",
        config_type=FiguresConfig,
        requires=(
            "scenario", "paths", "conflicts", "schedule", "trajectory", "fidelity", "sensitivity", "study",
            "safety",
        ),
        compute=lambda scenario, cfg, inputs, progress: make_figures(
            scenario, inputs["paths"], inputs["conflicts"], inputs["schedule"], inputs["trajectory"],
            inputs["fidelity"], cfg, inputs["sensitivity"], inputs["study"], inputs["safety"],
        ),
        write=art.write_figures,
        read=art.read_figures,
        summary=_summary_figures,
        volatile=("solve_times.pdf", "solve_times.png"),
    ),
    Stage(
        name="report",
        config_type=ReportConfig,
        requires=(
            "scenario", "tables", "figures", "animations", "sensitivity", "run", "sweep", "study",
            "trajectory",
        ),
        compute=lambda scenario, cfg, inputs, progress: make_report(
            scenario, inputs["tables"], inputs["figures"], inputs["animations"], inputs["sensitivity"],
            inputs["run"], cfg, inputs["sweep"], inputs["study"], inputs["trajectory"],
        ),
        write=art.write_report,
        read=art.read_report,
        summary=_summary_report,
        # the text quotes wall times (solver statistics); the PDF carries a build id
        volatile=(
            "report.md", "report.tex", "report.pdf", "report.docx", "report.log", "figures/solve_times.pdf",
            "figures/solve_times.png",
        ),
        fingerprint=templates_digest,
    ),
)
if tuple(s.name for s in STAGES) != STAGE_NAMES:  # the command line's list, loaded without the stages
    raise ImportError("solver.stage_names.STAGE_NAMES is not the order of solver.runner.STAGES")
STUDY_STAGES = ("sensitivity", "study", "tables", "report")
"""Stages that read the scenario's ``report`` and ``sensitivity`` blocks (only their input hash
covers those blocks, so editing them re-plans nothing)."""


def lang_overrides(scenario: Scenario, overrides: list[str]) -> list[str]:
    """``overrides`` with the report language carried to every stage that has a ``lang``.

    The language is the last of: the scenario's ``report.lang``, then any ``<stage>.lang=``
    override given for ``report`` (``--lang`` gives all of them). A stage's own ``lang``
    override still wins for that stage.
    """
    lang = scenario.report_lang
    for item in overrides:
        if item.split("=", 1)[0].strip() == "report.lang":
            lang = item.split("=", 1)[1].strip()
    if lang not in ("en", "zh"):  # unset, or a bad value that the report's own setting refuses
        return overrides
    explicit = {item.split("=", 1)[0].strip() for item in overrides}
    carried = [f"{s}.lang={lang}" for s in LANG_SECTIONS if f"{s}.lang" not in explicit]
    return carried + overrides
_BY_NAME = {s.name: s for s in STAGES}


def stage_configs(overrides: list[str]) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """Resolved config of every stage from ``--set`` items; and the parsed overrides.

    Raises
    ------
    ConfigError
        For unknown stages or settings and values of the wrong type or range.
    """
    sections = {s.name: s.config_type for s in STAGES if dataclasses.fields(s.config_type)}
    parsed = parse_overrides(overrides, sections)
    configs = {s.name: build_config(s.config_type, parsed.get(s.name, {}), s.name) for s in STAGES}
    return configs, parsed


def _code_digest() -> str:
    """SHA-256 of the package's own source: results made by other code are not reused."""
    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


CODE_DIGEST = _code_digest()


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


@dataclass
class RunReport:
    """What a run did, stage by stage."""

    out_dir: Path
    ran: list[str] = dataclasses.field(default_factory=list)
    skipped: list[str] = dataclasses.field(default_factory=list)
    reused: list[str] = dataclasses.field(default_factory=list)
    """Stages copied from the shared cache (a subset of ``skipped``)."""
    results: dict[str, Any] = dataclasses.field(default_factory=dict)


class Runner:
    """Runs stages of one scenario into one output folder.

    Parameters
    ----------
    scenario
        The validated scenario.
    out_dir
        Output folder; created at the first write.
    overrides
        ``--set`` items, ``section.key=value``.
    scenario_file
        Where the scenario came from (recorded in manifests).
    log
        Stream for progress lines (stderr by default); None for silence.
    command
        The command line the report's appendix quotes (default: rebuilt from the arguments).
    cache_dir
        A stage cache shared by several output folders (a sweep's variants): a stage whose
        input hash is found there is copied instead of computed, and every computed stage is
        added to it.
    """

    def __init__(
        self,
        scenario: Scenario,
        out_dir: Path,
        overrides: list[str] | None = None,
        scenario_file: Path | None = None,
        log: TextIO | None = sys.stderr,
        command: str | None = None,
        cache_dir: Path | None = None,
    ) -> None:
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        if scenario.settings:
            try:
                stage_configs(list(scenario.settings))
            except ConfigError as exc:
                raise ScenarioError("settings: " + str(exc).replace("--set ", "")) from None
        self.overrides = lang_overrides(scenario, list(scenario.settings) + list(overrides or []))
        self.configs, self.parsed_overrides = stage_configs(self.overrides)
        self.scenario_file = scenario_file
        self.log = log
        self.cache_dir = Path(cache_dir) if cache_dir is not None else None
        self._handover: tuple[str, dict[str, Any]] = ("", {})
        """The stage that handed results over in this run, and those results by stage name."""
        if command is None:
            parts = ["python -m solver run", str(scenario_file or "SCENARIO.yaml")]
            parts += [f"--set {o}" for o in overrides or []]
            command = " ".join(parts)
        given = scenario_file is not None and Path(scenario_file).is_file()
        file_sha = art.sha256_file(Path(scenario_file)) if given else None
        self.context = RunContext(
            command=command,
            scenario_file=str(scenario_file) if scenario_file is not None else None,
            scenario_sha256=file_sha,
            scenario_digest=scenario.digest(),
            configs={name: config_to_dict(cfg) for name, cfg in self.configs.items()},
            versions=package_versions(),
            out_dir=self.out_dir,
        )

    def _pseudo(self, name: str, stage: Stage) -> tuple[Any, str]:
        """Value and hash of a pseudo-input of ``stage``: ``configs`` holds the settings of the
        stages before it (so a later stage's setting does not re-run it), ``run`` the context."""
        if name == "run":
            return self.context, _digest(self.context.hashable())
        if name == "sweep":
            return self._sweep()
        if name == "pipeline":
            return _Pipeline(self, stage), ""  # what it computes is hashed by ``configs`` and the code
        before = list(STAGES[: STAGE_NAMES.index(stage.name)])
        before += [_BY_NAME[n] for n in stage.settings_of]
        configs = {s.name: self.configs[s.name] for s in before}
        hashed = {
            s.name: {
                k: v
                for k, v in config_to_dict(self.configs[s.name]).items()
                if k not in getattr(s.config_type, "unhashed", ())
            }
            for s in before
        }
        return configs, _digest(hashed)

    # -- public --------------------------------------------------------------------------------

    def run(self, until: str | None = None, only: str | None = None, force: bool = False) -> RunReport:
        """Run the pipeline up to ``until`` (inclusive), or only the stage ``only``.

        Raises
        ------
        ConfigError
            For an unknown stage name.
        ArtifactError
            With ``only``, when an upstream stage's artifacts are missing, corrupted or were
            made for other inputs.
        """
        for name in (until, only):
            if name is not None and name not in _BY_NAME:
                raise ConfigError(f"unknown stage {name!r}; stages: {', '.join(STAGE_NAMES)}")
        art.recover(self.out_dir)
        report = RunReport(out_dir=self.out_dir)
        if only is not None:
            stage = _BY_NAME[only]
            inputs = {req: self._load_upstream(req, stage) for req in stage.requires}
            self._execute(stage, inputs, report)
            return report
        last = STAGE_NAMES.index(until) if until else len(STAGES) - 1
        self._handover = ("", {})
        results: dict[str, Any] = {}
        hashes: dict[str, str] = {}
        for stage in STAGES[: last + 1]:
            inputs: dict[str, Any] = {}
            upstream: dict[str, str] = {}
            for req in stage.requires:
                if req in PSEUDO_INPUTS:
                    inputs[req], upstream[req] = self._pseudo(req, stage)
                else:
                    inputs[req], upstream[req] = results[req], hashes[req]
            manifest = None if force else self._fresh_manifest(stage, upstream)
            if manifest is None and not force and self.cache_dir is not None:
                manifest = self._from_cache(stage, upstream)
                if manifest is not None:
                    report.reused.append(stage.name)
            if manifest is not None:
                results[stage.name] = stage.read(self.out_dir / stage.name, self.scenario)
                hashes[stage.name] = manifest["result_hash"]
                report.skipped.append(stage.name)
                self._say(f"{stage.name:<10} up to date  {stage.summary(results[stage.name])}")
            else:
                results[stage.name], hashes[stage.name] = self._execute(stage, inputs, report, upstream)
                self._to_cache(stage)
            report.results[stage.name] = results[stage.name]
        return report

    def _hash_upstream(self, name: str, stage: Stage) -> str:
        if name in PSEUDO_INPUTS:
            return self._pseudo(name, stage)[1]
        m = self._read_manifest(name)
        return m["result_hash"] if m else ""

    # -- internals -----------------------------------------------------------------------------

    def _inputs_hash(self, stage: Stage, upstream: dict[str, str]) -> str:
        return _digest(
            {
                "stage": stage.name,
                "version": __version__,
                "code": CODE_DIGEST,
                "scenario": self.scenario.digest(),
                "config": {
                    k: v
                    for k, v in config_to_dict(self.configs[stage.name]).items()
                    if k not in getattr(stage.config_type, "unhashed", ())
                },
                "study": _study_blocks(self.scenario, stage.name),
                "files": stage.fingerprint(self.configs[stage.name]) if stage.fingerprint else None,
                "upstream": upstream,
            }
        )

    def _read_manifest(self, stage_name: str) -> dict[str, Any] | None:
        path = self.out_dir / stage_name / "manifest.json"
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def _outputs_intact(self, stage_name: str, manifest: dict[str, Any]) -> bool:
        folder = self.out_dir / stage_name
        outputs = manifest.get("outputs")
        if not isinstance(outputs, dict) or not outputs:
            return False
        for name, digest in outputs.items():
            path = folder / name
            if not path.is_file() or art.sha256_file(path) != digest:
                return False
        return True

    def _sweep(self) -> tuple[Any, str]:
        """The sweep the report shows: ``report.sweep`` ("" looks in ``<out>/sweep``, ``off``
        shows none), read, and hashed by its files."""
        setting = self.configs["report"].sweep
        if setting == "off":
            return None, "off"
        folder = Path(setting) if setting else self.out_dir / "sweep"
        if not (folder / "index.json").is_file():
            if setting:
                raise ArtifactError(
                f"report.sweep {setting!r}: no sweep there (run `solver sweep ... --out {setting}`)"
            )
            return None, "none"
        frame, index = art.read_sweep(folder)
        if index.get("scenario") != self.scenario.digest():
            self._say(f"report     the sweep in {folder} is of another version of the scenario: not shown")
            return None, "other"
        h = hashlib.sha256()
        plots = [f"{f}.{e}" for f in index["figures"] for e in ("pdf", "png")]
        for name in ["results.csv", "index.json", *plots]:
            if (folder / name).is_file():
                h.update(name.encode())
                h.update((folder / name).read_bytes())
        return SweepData(frame, tuple(index["parameters"]), tuple(index["figures"]), folder), h.hexdigest()

    def _from_cache(self, stage: Stage, upstream: dict[str, str]) -> dict[str, Any] | None:
        """Copy the stage from the shared cache when it holds these inputs intact."""
        key = self._inputs_hash(stage, upstream)
        source = self.cache_dir / stage.name / key
        try:
            manifest = json.loads((source / "manifest.json").read_text())
        except (OSError, ValueError):
            return None
        if manifest.get("inputs_hash") != key:
            return None
        files = manifest.get("outputs") or {}
        if not files or any(
            not (source / n).is_file() or art.sha256_file(source / n) != d for n, d in files.items()
        ):
            return None
        with art.AtomicDir(self.out_dir / stage.name) as tmp:
            for name in [*files, "manifest.json"]:
                (tmp / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(source / name, tmp / name)
        self._say(f"{stage.name:<10} from the shared cache")
        return manifest

    def _to_cache(self, stage: Stage) -> None:
        """Add the stage just computed to the shared cache (first writer wins)."""
        if self.cache_dir is None:
            return
        manifest = self._read_manifest(stage.name)
        if manifest is None:
            return
        dest = self.cache_dir / stage.name / manifest["inputs_hash"]
        if dest.exists():
            return
        tmp = dest.parent / f".{dest.name}.tmp-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        try:
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copytree(self.out_dir / stage.name, tmp)
            os.rename(tmp, dest)
        except OSError:  # another worker was first, or the disk is full: the cache is optional
            shutil.rmtree(tmp, ignore_errors=True)
        except BaseException:  # interrupted mid-copy: no half copy left in the cache
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def _fresh_manifest(self, stage: Stage, upstream: dict[str, str]) -> dict[str, Any] | None:
        manifest = self._read_manifest(stage.name)
        if manifest is None or manifest.get("inputs_hash") != self._inputs_hash(stage, upstream):
            return None
        if not self._outputs_intact(stage.name, manifest):
            return None
        return manifest

    def _load_upstream(self, name: str, consumer: Stage) -> Any:
        if name in PSEUDO_INPUTS:
            return self._pseudo(name, consumer)[0]
        stage = _BY_NAME[name]
        manifest = self._read_manifest(name)
        folder = self.out_dir / name
        if manifest is None:
            raise ArtifactError(
                f"--only needs the artifacts of stage {name!r} in {folder}, and there are none: "
                f"run without --only first"
            )
        if not self._outputs_intact(name, manifest):
            raise ArtifactError(
                f"the artifacts of stage {name!r} in {folder} do not match their manifest "
                f"(edited or corrupted): run without --only to recompute them"
            )
        if manifest.get("scenario", {}).get("digest") != self.scenario.digest():
            raise ArtifactError(
                f"the artifacts of stage {name!r} in {folder} were made for another version of "
                f"the scenario: run without --only to bring them up to date"
            )
        return stage.read(folder, self.scenario)

    def _execute(
        self,
        stage: Stage,
        inputs: dict[str, Any],
        report: RunReport,
        upstream: dict[str, str] | None = None,
    ) -> tuple[Any, str]:
        if upstream is None:
            upstream = {req: self._hash_upstream(req, stage) for req in stage.requires}
        cfg = self.configs[stage.name]
        t0 = time.perf_counter()
        progress = self._progress(stage.name, stage.unit)
        result = self._handed_over(stage, inputs)
        if result is None:
            result = stage.compute(self.scenario, cfg, inputs, progress)
        if getattr(result, "handover", None):
            self._handover = (stage.name, result.handover)
        final = self.out_dir / stage.name
        with art.AtomicDir(final) as tmp:
            note = stage.write(result, tmp, inputs)
            wall = time.perf_counter() - t0  # what the stage took, its files included
            art.write_json(config_to_dict(cfg), tmp / "config.json")
            files = sorted(f for f in tmp.rglob("*") if f.is_file())
            outputs = {f.relative_to(tmp).as_posix(): art.sha256_file(f) for f in files}
            # The result hash covers what the stage computed, not how it was asked to.
            skip = set(stage.volatile) | {"config.json"}
            deterministic = {k: v for k, v in outputs.items() if k not in skip}
            manifest = {
                "stage": stage.name,
                "solver_version": __version__,
                "inputs_hash": self._inputs_hash(stage, upstream),
                "result_hash": _digest(deterministic),
                "upstream": upstream,
                "scenario": {
                    "name": self.scenario.name,
                    "digest": self.scenario.digest(),
                    "file": str(self.scenario_file) if self.scenario_file else None,
                    "file_sha256": art.sha256_file(self.scenario_file)
                    if self.scenario_file and self.scenario_file.is_file()
                    else None,
                },
                "overrides": [o for o in self.overrides if o.split(".", 1)[0] == stage.name],
                "outputs": outputs,
                "wall_time_s": round(wall, 6),
                "python": sys.version.split()[0],
            }
            art.write_json(manifest, tmp / "manifest.json")
        report.ran.append(stage.name)
        self._say(f"{stage.name:<10} {wall:7.2f} s  {stage.summary(result)}")
        if note:
            self._say(f"{'':<10} note: {note}")
        return result, manifest["result_hash"]

    def _handed_over(self, stage: Stage, inputs: dict[str, Any]) -> Any:
        """The result of ``stage`` that an earlier stage computed on the way with the same
        inputs (the ``safety`` loop's last round), or None. Same inputs: every upstream result
        is the very object handed over with it (the handing stage's own result aside)."""
        origin, handed = self._handover
        if stage.name not in handed:
            return None
        for req in stage.requires:
            if req in PSEUDO_INPUTS or req in ("scenario", origin):
                continue
            if req not in handed or inputs.get(req) is not handed[req]:
                return None
        return handed[stage.name]

    def _progress(self, name: str, unit: str = "drones") -> Callable[[int, int], None] | None:
        if self.log is None:
            return None
        log = self.log
        state = {"last": time.perf_counter(), "start": time.perf_counter(), "done": 0}

        def progress(done: int, total: int) -> None:
            now = time.perf_counter()
            if done < state["done"]:  # a new pass (a repair round): time it afresh
                state["start"] = now
            state["done"] = done
            if now - state["last"] >= 2.0 and 0 < done < total:
                state["last"] = now
                eta = (now - state["start"]) / done * (total - done)
                print(f"{name:<10} {done}/{total} {unit}, about {eta:.0f} s left", file=log, flush=True)

        return progress

    def _say(self, line: str) -> None:
        if self.log is not None:
            print(line, file=self.log, flush=True)
