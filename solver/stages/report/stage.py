"""The ``report`` stage as the runner sees it: its record, its summary line."""

from __future__ import annotations

from ...context import RunContext
from ..animations import AnimationSet
from ..base import Stage
from ..figures import FigureSet
from ..sensitivity import SensitivityResult
from ..study import StudyResult
from ..tables import TableSet
from ..trajectory import TrajectorySet
from . import ReportConfig, ReportDoc, SweepData, make_report, templates_digest
from .artifacts import read_report, write_report
from .exports import ExportLink, report_exports
from .sweep_files import report_sweep


def compute(
    scenario,
    cfg: ReportConfig,
    *,
    tables: TableSet,
    figures: FigureSet,
    animations: AnimationSet,
    sensitivity: SensitivityResult,
    run: RunContext,
    sweep: SweepData | None,
    study: StudyResult,
    trajectory: TrajectorySet,
    exports: tuple[ExportLink, ...] = (),
    progress=None,
) -> ReportDoc:
    return make_report(
        scenario, tables, figures, animations, sensitivity, run, cfg, sweep, study, trajectory, exports
    )


def summary(r: ReportDoc) -> str:
    return f"report.md and report.tex ({r.lang}), {len(r.figures)} figures"


STAGE = Stage(
    name="report",
    config=ReportConfig,
    requires=(
        "scenario", "tables", "figures", "animations", "sensitivity", "run", "sweep", "study", "trajectory",
        "exports",
    ),
    compute=compute,
    write=write_report,
    read=read_report,
    summary=summary,
    # the text quotes wall times (solver statistics); the PDF carries a build id
    volatile=(
        "report.md", "report.tex", "report.pdf", "report.docx", "report.log", "figures/solve_times.pdf",
        "figures/solve_times.png",
    ),
    fingerprint=templates_digest,
    outside={"sweep": report_sweep, "exports": report_exports},
    scenario_blocks=("report", "sensitivity", "study"),
)
