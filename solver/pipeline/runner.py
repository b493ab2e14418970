"""The runner: order, ``--until``/``--only``/``--force``, manifests, the shared cache, progress
lines.

Stages are pure functions of typed data (:class:`~solver.stages.base.Stage`); the runner is the
one place that decides what is stale and calls each stage's ``write`` and ``read``. Each stage
writes ``DIR/<stage>/``: its artifacts, ``config.json`` (the resolved settings) and
``manifest.json`` (see :mod:`.manifest`). The input hash of a stage covers the result hash of
each stage it requires, so changing a setting of one stage re-runs it and only those after it
whose inputs actually change.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from .. import __version__, interrupt
from ..config import config_to_dict
from ..context import RunContext, package_versions
from ..errors import ArtifactError, ConfigError, ScenarioError
from ..files import AtomicDir, recover, sha256_file, write_json
from ..scenario import Scenario
from ..stages.base import PSEUDO_INPUTS, Console, Stage, StageContext
from . import cache
from .manifest import CODE_DIGEST, digest, outputs_intact, read_manifest
from .registry import check_order, lang_overrides, load_stages, stage_configs


class _Lazy(Mapping):
    """Upstream results read from their folders when first asked for (``--only``)."""

    def __init__(self, names: tuple[str, ...], load: Callable[[str], Any]) -> None:
        self._names, self._load, self._got = names, load, {}

    def __getitem__(self, name: str) -> Any:
        if name not in self._names:
            raise KeyError(name)
        if name not in self._got:
            self._got[name] = self._load(name)
        return self._got[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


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
    stages
        The stages, in order (default: those of :data:`~solver.pipeline.registry.REGISTRY`);
        each requires only stages before it.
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
        stages: tuple[Stage, ...] | None = None,
    ) -> None:
        stages = load_stages() if stages is None else stages
        check_order(stages)
        self.stages = stages
        self.by_name = {s.name: s for s in stages}
        self.scenario = scenario
        self.out_dir = Path(out_dir)
        if scenario.settings:
            try:
                stage_configs(list(scenario.settings), stages)
            except ConfigError as exc:
                raise ScenarioError("settings: " + str(exc).replace("--set ", "")) from None
        self.overrides = lang_overrides(scenario, list(scenario.settings) + list(overrides or []), stages)
        self.configs, self.parsed_overrides = stage_configs(self.overrides, stages)
        self.scenario_file = scenario_file
        self.log = log
        self.cache_dir = Path(cache_dir) if cache_dir is not None else None
        self._handover: tuple[str, dict[str, Any]] = ("", {})
        """The stage that handed results over in this run, and those results by stage name."""
        self._loaded: dict[str, Any] = {}
        """Results ``--only`` read back in this run, by stage name."""
        if command is None:
            parts = ["python -m solver run", str(scenario_file or "SCENARIO.yaml")]
            parts += [f"--set {o}" for o in overrides or []]
            command = " ".join(parts)
        given = scenario_file is not None and Path(scenario_file).is_file()
        file_sha = sha256_file(Path(scenario_file)) if given else None
        self.context = RunContext(
            command=command,
            scenario_file=str(scenario_file) if scenario_file is not None else None,
            scenario_sha256=file_sha,
            scenario_digest=scenario.digest(),
            configs={name: config_to_dict(cfg) for name, cfg in self.configs.items()},
            versions=package_versions(),
            out_dir=self.out_dir,
        )

    @staticmethod
    def _made(name: str, stage: Stage) -> bool:
        """Whether input ``name`` of ``stage`` is made here (a pseudo-input or one of the stage's
        outside inputs) rather than another stage's result."""
        return name in PSEUDO_INPUTS or name in stage.outside

    def _pseudo(self, name: str, stage: Stage) -> tuple[Any, str]:
        """Value and hash of an input of ``stage`` made here: ``configs`` holds the settings of the
        stages before it (so a later stage's setting does not re-run it), ``run`` the context, an
        outside input what its loader read."""
        if name in stage.outside:
            value, digest_, note = stage.outside[name](self.configs[stage.name], self.out_dir, self.scenario)
            if note:
                self._say(f"{stage.name:<10} {note}")
            return value, digest_
        if name == "run":
            return self.context, digest(self.context.hashable())
        if name == "console":  # (what the stage computes with it is hashed by ``configs`` and the code)
            return Console(
                lambda line: self._say(f"{stage.name:<10} {line}"),
                lambda of: self._progress(stage.name, self.by_name[of].unit, self.by_name[of].estimate),
            ), ""
        before = list(self.stages[: self.stages.index(stage)])
        before += [self.by_name[n] for n in stage.settings_of]
        configs = {s.name: self.configs[s.name] for s in before}
        hashed = {
            s.name: {
                k: v
                for k, v in config_to_dict(self.configs[s.name]).items()
                if k not in getattr(s.config, "unhashed", ()) and k not in stage.overridden.get(s.name, ())
            }
            for s in before
        }
        return configs, digest(hashed)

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
            if name is not None and name not in self.by_name:
                names = ", ".join(s.name for s in self.stages)
                raise ConfigError(f"unknown stage {name!r}; stages: {names}")
        recover(self.out_dir)
        report = RunReport(out_dir=self.out_dir)
        if only is not None:
            stage = self.by_name[only]
            self._refuse_stand_ins(stage)
            self._loaded = {}
            inputs = {req: self._load_upstream(req, stage) for req in stage.requires}
            self._execute(stage, inputs, report)
            return report
        last = self.stages.index(self.by_name[until]) if until else len(self.stages) - 1
        self._handover = ("", {})
        results: dict[str, Any] = {}
        hashes: dict[str, str] = {}
        for stage in self.stages[: last + 1]:
            inputs: dict[str, Any] = {}
            upstream: dict[str, str] = {}
            for req in stage.requires:
                if self._made(req, stage):
                    inputs[req], upstream[req] = self._pseudo(req, stage)
                else:
                    inputs[req], upstream[req] = results[req], hashes[req]
            key = self._inputs_hash(stage, upstream)
            manifest = None if force else self._fresh_manifest(stage, key)
            stand_in = None
            if self._deferred(stage, last):
                found = self._stored_or_stand_in(stage, inputs, key, manifest, force, report)
                manifest, key, stand_in = found
            if manifest is None and not force and self.cache_dir is not None:
                manifest = self._from_cache(stage, key)
                if manifest is not None:
                    report.reused.append(stage.name)
            if manifest is not None:
                results[stage.name] = stage.read(self.out_dir / stage.name, self._context(stage, inputs))
                hashes[stage.name] = manifest["result_hash"]
                report.skipped.append(stage.name)
                self._say(f"{stage.name:<10} up to date  {stage.summary(results[stage.name])}")
            else:
                results[stage.name], hashes[stage.name] = self._execute(
                    stage, inputs, report, upstream, key, computed=stand_in
                )
                if self.cache_dir is not None:
                    cache.store(self.cache_dir, stage.name, self.out_dir / stage.name)
            report.results[stage.name] = results[stage.name]
        return report

    def _stored_or_stand_in(self, stage: Stage, inputs, key: str, manifest, force: bool, report: RunReport):
        """``(manifest, key, stand-in)`` of a deferred stage in a run that stops before the stage
        its full result is for: a full result stored for the same inputs serves, also under
        ``--force`` (a cheap run neither computes it again nor throws it away), from the folder
        or the shared cache; else the stage's stand-in, under an input hash of its own (and its
        stored copy when that is fresh)."""
        assert stage.provisional is not None
        given = {r: inputs[r] for r in stage.requires if r not in ("scenario", "console")}
        stand_in = stage.provisional(self.scenario, self.configs[stage.name], **given)
        if stand_in is None:  # the full result is as cheap: as any stage
            return manifest, key, None
        manifest = manifest or self._fresh_manifest(stage, key)
        if manifest is None and self.cache_dir is not None:
            manifest = self._from_cache(stage, key)
            if manifest is not None:
                report.reused.append(stage.name)
        if manifest is not None:
            return manifest, key, None
        key = digest({"provisional": key})
        return (None if force else self._fresh_manifest(stage, key)), key, stand_in

    def _refuse_stand_ins(self, stage: Stage) -> None:
        """``--only stage``: refuse a folder whose deferred stage holds a stand-in that ``stage``
        (at or after the stage the full result is for) would build on."""
        at = self.stages.index(stage)
        for s in self.stages:
            later = self.by_name.get(s.deferred_until or "")
            if later is None or at < self.stages.index(later):
                continue
            manifest = read_manifest(self.out_dir / s.name)
            if manifest is not None and manifest.get("provisional"):
                raise ArtifactError(
                    f"stage {s.name!r} in {self.out_dir / s.name} holds a stand-in (its run stopped before "
                    f"{later.name}), which {stage.name} cannot build on: run without --only"
                )

    def _deferred(self, stage: Stage, last: int) -> bool:
        """Whether ``stage`` has a provisional result and the run stops (at index ``last``)
        before the stage its full result is for."""
        later = self.by_name.get(stage.deferred_until or "")
        return stage.provisional is not None and later is not None and self.stages.index(later) > last

    def _hash_upstream(self, name: str, stage: Stage) -> str:
        if self._made(name, stage):
            return self._pseudo(name, stage)[1]
        m = read_manifest(self.out_dir / name)
        return m["result_hash"] if m else ""

    # -- internals -----------------------------------------------------------------------------

    def _context(self, stage: Stage, upstream: Mapping[str, Any]) -> StageContext:
        folders = {r: self.out_dir / r for r in stage.requires if not self._made(r, stage)}
        return StageContext(self.scenario, upstream, folders, self.out_dir)

    def _compute(
        self, stage: Stage, inputs: Mapping[str, Any], progress: Callable | None, cfg: Any = None
    ) -> Any:
        """``stage.compute`` with the upstream results by keyword (the scenario stage's result is
        the first argument), at the run's settings or ``cfg``."""
        upstream = {r: inputs[r] for r in stage.requires if r != "scenario"}
        cfg = self.configs[stage.name] if cfg is None else cfg
        return stage.compute(self.scenario, cfg, progress=progress, **upstream)

    def _inputs_hash(self, stage: Stage, upstream: dict[str, str]) -> str:
        blocks = self.scenario.study_dict() if stage.scenario_blocks else {}
        return digest(
            {
                "stage": stage.name,
                "version": __version__,
                "code": CODE_DIGEST,
                "scenario": self.scenario.digest(),
                "config": {
                    k: v
                    for k, v in config_to_dict(self.configs[stage.name]).items()
                    if k not in getattr(stage.config, "unhashed", ())
                },
                "study": {b: blocks.get(b) for b in stage.scenario_blocks} if stage.scenario_blocks else None,
                "files": stage.fingerprint(self.configs[stage.name]) if stage.fingerprint else None,
                "upstream": upstream,
            }
        )

    def _from_cache(self, stage: Stage, key: str) -> dict[str, Any] | None:
        """Copy the stage from the shared cache when it holds its inputs hash ``key`` intact."""
        manifest = cache.fetch(self.cache_dir, stage.name, key, self.out_dir / stage.name)
        if manifest is not None:
            self._say(f"{stage.name:<10} from the shared cache")
        return manifest

    def _fresh_manifest(self, stage: Stage, key: str) -> dict[str, Any] | None:
        manifest = read_manifest(self.out_dir / stage.name)
        if manifest is None or manifest.get("inputs_hash") != key:
            return None
        if not outputs_intact(self.out_dir / stage.name, manifest):
            return None
        return manifest

    def _load_upstream(self, name: str, consumer: Stage) -> Any:
        """The stored result of stage ``name`` for ``--only``, checked against its manifest (the
        stages it reads in turn are read when its ``read`` asks for them)."""
        if self._made(name, consumer):
            return self._pseudo(name, consumer)[0]
        if name in self._loaded:
            return self._loaded[name]
        stage = self.by_name[name]
        folder = self.out_dir / name
        manifest = read_manifest(folder)
        if manifest is None:
            raise ArtifactError(
                f"--only needs the artifacts of stage {name!r} in {folder}, and there are none: "
                f"run without --only first"
            )
        if not outputs_intact(folder, manifest):
            raise ArtifactError(
                f"the artifacts of stage {name!r} in {folder} do not match their manifest "
                f"(edited or corrupted): run without --only to recompute them"
            )
        if manifest.get("scenario", {}).get("digest") != self.scenario.digest():
            raise ArtifactError(
                f"the artifacts of stage {name!r} in {folder} were made for another version of "
                f"the scenario: run without --only to bring them up to date"
            )

        lazy = _Lazy(stage.requires, lambda req: self._load_upstream(req, stage))
        self._loaded[name] = stage.read(folder, self._context(stage, lazy))
        return self._loaded[name]

    def _execute(
        self,
        stage: Stage,
        inputs: dict[str, Any],
        report: RunReport,
        upstream: dict[str, str] | None = None,
        key: str | None = None,
        computed: Any = None,
    ) -> tuple[Any, str]:
        if upstream is None:
            upstream = {req: self._hash_upstream(req, stage) for req in stage.requires}
        if key is None:
            key = self._inputs_hash(stage, upstream)
        cfg = self.configs[stage.name]
        t0 = time.perf_counter()
        progress = self._progress(stage.name, stage.unit, stage.estimate)
        result = computed if computed is not None else self._handed_over(stage, inputs)
        if result is None:
            result = self._compute(stage, inputs, progress)
        if getattr(result, "handover", None):
            self._handover = (stage.name, result.handover)
        final = self.out_dir / stage.name
        with AtomicDir(final) as tmp:
            note = stage.write(result, tmp, self._context(stage, inputs))
            wall = time.perf_counter() - t0  # what the stage took, its files included
            write_json(config_to_dict(cfg), tmp / "config.json")
            files = sorted(f for f in tmp.rglob("*") if f.is_file())
            outputs = {f.relative_to(tmp).as_posix(): sha256_file(f) for f in files}
            # The result hash covers what the stage computed, not how it was asked to.
            skip = set(stage.volatile) | {"config.json"}
            deterministic = {k: v for k, v in outputs.items() if k not in skip}
            manifest = {
                "stage": stage.name,
                "solver_version": __version__,
                "inputs_hash": key,
                "result_hash": digest(deterministic),
                "upstream": upstream,
                "scenario": {
                    "name": self.scenario.name,
                    "digest": self.scenario.digest(),
                    "file": str(self.scenario_file) if self.scenario_file else None,
                    "file_sha256": sha256_file(self.scenario_file)
                    if self.scenario_file and self.scenario_file.is_file()
                    else None,
                },
                "overrides": [o for o in self.overrides if o.split(".", 1)[0] == stage.name],
                "provisional": computed is not None,  # a deferred stage's stand-in
                "outputs": outputs,
                "wall_time_s": round(wall, 6),
                "python": sys.version.split()[0],
            }
            write_json(manifest, tmp / "manifest.json")
            interrupt.check()  # a signal whose exception was swallowed: the stage is dropped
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
            if self._made(req, stage) or req in ("scenario", origin):
                continue
            if req not in handed or inputs.get(req) is not handed[req]:
                return None
        return handed[stage.name]

    def _progress(
        self, name: str, unit: str = "drones", estimate: bool = True
    ) -> Callable[[int, int], None] | None:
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
                left = f", about {eta:.0f} s left" if estimate else ""
                print(f"{name:<10} {done}/{total} {unit}{left}", file=log, flush=True)

        return progress

    def _say(self, line: str) -> None:
        if self.log is not None:
            print(line, file=self.log, flush=True)
