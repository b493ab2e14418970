"""The stage record: all the runner knows of a stage.

Each stage package declares one :class:`Stage` (its ``STAGE``) and :mod:`solver.pipeline.registry`
lists them in order. The runner hashes a stage's inputs, decides whether it is up to date, calls
``compute`` with the upstream results by keyword, and hands ``write`` and ``read`` a
:class:`StageContext`; it never looks inside a result.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..scenario import Scenario

PSEUDO_INPUTS = ("configs", "run", "console")
"""Inputs a stage may require besides other stages, which the runner makes: ``configs`` (stage ->
resolved settings of the stages before it and of its ``settings_of``), ``run``
(:class:`~solver.context.RunContext`) and ``console`` (:class:`Console`: the progress lines of
a stage that plans and flies on the way, the ``safety`` loop). A stage's own inputs from
outside the pipeline are its ``outside``."""


@dataclass(frozen=True)
class Console:
    """The ``console`` pseudo-input: ``say(line)`` prints a line under the stage's name;
    ``progress(of)`` is a progress callback ``(done, total)`` for the work of stage ``of`` (its
    unit), printed under the stage's name, or None where the run is silent."""

    say: Callable[[str], None]
    progress: Callable[[str], Callable[[int, int], None] | None]


SILENT = Console(lambda line: None, lambda of: None)
"""A console that prints nothing."""

Outside = Callable[[Any, Path, Scenario], tuple[Any, str, str]]
"""``load(cfg, out_dir, scenario) -> (value, digest, note)``: an input from outside the pipeline,
a digest of what it read (part of the input hash), and a line for the user ("" for none)."""

@dataclass(frozen=True)
class StageContext:
    """What ``write`` and ``read`` get from the runner besides the stage's own folder."""

    scenario: Scenario
    """The validated scenario of the run."""
    upstream: Mapping[str, Any]
    """The results of the stages (and pseudo-inputs) in ``requires``, by name. When ``--only``
    reads a stage's result back, its own upstream is read from the checked folders only when its
    ``read`` asks for it."""
    folders: Mapping[str, Path]
    """The artifact folder of each stage in ``requires``, checked against its manifest."""
    out_dir: Path
    """The run's output folder (the report writes the review page ``index.html`` at its root)."""


@dataclass(frozen=True)
class Stage:
    """One pipeline stage as the runner sees it."""

    name: str
    config: type
    """The settings dataclass (``--set <name>.<field>=...``); ``unhashed`` lists fields that do
    not change the result (worker counts)."""
    requires: tuple[str, ...]
    """The stages before it whose results it reads, pseudo-inputs (:data:`PSEUDO_INPUTS`) and the
    names of its ``outside`` inputs: the keyword names of ``compute``. ``"scenario"`` orders it
    after the scenario stage, whose result is the first argument of ``compute``."""
    compute: Callable[..., Any]
    """``compute(scenario, cfg, *, progress, **upstream) -> result``; pure: no files.
    ``progress(done, total)``, or None, is how the runner prints a line now and then."""
    write: Callable[[Any, Path, StageContext], str | None]
    """``write(result, folder, ctx)``: the artifacts of a result; may return one line for the
    user (a part it could not make, and why)."""
    read: Callable[[Path, StageContext], Any]
    """``read(folder, ctx)``: the result ``write`` stored, bit for bit."""
    summary: Callable[[Any], str]
    """The one line the runner prints after the stage."""
    volatile: tuple[str, ...] = ()
    """Outputs that are not deterministic (timings); excluded from the result hash."""
    unit: str = "drones"
    """What the progress lines count."""
    estimate: bool = True
    """Whether the progress lines estimate the time left from the rate so far (not where they
    count the seconds of a budget the stage may not use up)."""
    fingerprint: Callable[[Any], str] | None = None
    """``fingerprint(cfg)``: a digest of files outside the package that the stage reads (the
    report's templates), part of its input hash."""
    settings_of: tuple[str, ...] = ()
    """Later stages whose settings the stage's ``configs`` input holds too (the ``safety`` loop
    plans and flies with them, :func:`~solver.stages.planning.plan`)."""
    overridden: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Fields of the ``settings_of`` stages that the stage sets itself when it computes them
    (the ``safety`` loop: ``fidelity``'s runs, stream and recorded runs): left out of its
    ``configs`` hash, so that changing them does not run the stage again."""
    outside: Mapping[str, Outside] = field(default_factory=dict)
    """Inputs from outside the pipeline, by keyword name (the report's ``sweep``: the results of a
    ``solver sweep``, see ``report.sweep``)."""
    scenario_blocks: tuple[str, ...] = ()
    """Blocks of :meth:`~solver.scenario.Scenario.study_dict` (``report``, ``sensitivity``,
    ``study``) the stage reads: only its input hash covers them, so editing them re-plans
    nothing."""
    deferred_until: str | None = None
    """A later stage that only a run reaching it needs this stage's full result for (the
    ``safety`` loop flies the closed loop of ``fidelity``). A run that stops before it uses a
    full result stored for the same inputs, and otherwise ``provisional``'s, which it stores under
    an input hash of its own (so a later run that goes on computes the full one) and says so."""
    provisional: Callable[..., Any] | None = None
    """``provisional(scenario, cfg, **upstream) -> result | None``: the cheap stand-in of
    ``deferred_until`` (the ``console`` pseudo-input is not passed); None where the full result
    is as cheap (then it is computed and stored as usual)."""


def shown_clearance(clearance: float) -> float:
    """A clearance of -1e-12 m (touching, within round-off) is shown as 0.00, not -0.00."""
    return max(clearance, 0.0) if clearance > -1e-6 else clearance
