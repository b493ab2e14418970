"""Stage ``report``: the contest paper, rendered from Jinja2 templates into Markdown and LaTeX.

The templates (``templates/`` inside this package, or a user's copy given by
``report.templates``) are ``<lang>/report.md.j2`` and ``<lang>/report.tex.j2``. Both include
the shared body ``<lang>/body.j2``, which is written once against the format macros of
``partials/md.j2`` or ``partials/tex.j2`` (sections, equations, figures, tables, lists), so the
two formats say the same thing.

The context of a template (see :func:`report_context`): ``tables`` (name ->
:class:`~solver.stages.tables.Table`),
``facts`` (key -> formatted number, each equal to a cell of a table: no number is typed into a
template), ``codes`` (untranslated words to branch on, such as ``codes.schedule_status``),
``figures`` (name -> caption, only those drawn), ``settings`` (stage -> resolved settings),
``scenario``, ``sensitivity`` (per parameter: the range of the makespan, from the table's
cells), ``run`` (command, file hash, versions, the resolved configuration as YAML), ``lang``,
``title``, and the helpers ``esc`` (escape text for the format), ``number`` and
``render_table``.

Rendering is a pure function of the results; the stage's :mod:`.artifacts` writes the files,
copies the figures and builds ``report.pdf`` with latexmk (see :func:`build_pdf`).
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jinja2
import pandas as pd
import yaml

from ...context import RunContext
from ...errors import ConfigError, ReportError
from ...scenario import Scenario
from ...scenario.study_design import label_key, sweep_name
from ..animations import AnimationSet
from ..figures import FigureSet
from ..schedule import SOLVED
from ..sensitivity import SensitivityResult
from ..study import StudyResult
from ..tables import (
    OBJECTIVE_WORDS,
    TableSet,
    Words,
    answer_text,
    short_number,
    sweep_table,
    to_latex,
    to_markdown,
)
from ..trajectory import TrajectorySet
from .config import ReportConfig
from .exports import ExportLink
from .review import review_page

BUNDLED_TEMPLATES = Path(__file__).resolve().parent / "templates"
"""The default templates, shipped inside the package."""

TEMPLATE_NAMES = ("report.md.j2", "report.tex.j2")
TEX_PACKAGES = "texlive-xetex texlive-latex-recommended texlive-latex-extra texlive-lang-chinese latexmk"
TEX_HINT = (
    "report.pdf not built: latexmk and xelatex were not found; install TeX to get it, on Debian "
    f"or Ubuntu: sudo apt-get install {TEX_PACKAGES} fonts-noto-cjk (report.tex and report.md are written)"
)


@dataclass(frozen=True)
class SweepData:
    """A sweep's results as the report reads them."""

    frame: pd.DataFrame
    """``results.csv``."""
    parameters: tuple[str, ...]
    figures: tuple[str, ...]
    """Plot names in the folder (``metrics``, ``heatmap``)."""
    folder: Path


@dataclass(frozen=True)
class ReportDoc:
    """Output of the ``report`` stage."""

    markdown: str
    """``report.md``."""
    latex: str
    """``report.tex``."""
    lang: str
    figures: tuple[str, ...]
    """Figure names the report shows (their PNG and PDF are copied into ``report/figures/``)."""
    animation: bool
    """Whether the Markdown shows ``figures/flight.gif``."""
    pdf: str
    """The ``report.pdf`` setting."""
    sweep_figures: tuple[str, ...] = ()
    """Paths of the sweep's plots (without extension), copied as ``figures/sweep_<name>``."""
    review: str = ""
    """The run's review page (``outputs/<name>/index.html``, :mod:`.review`); empty without one."""
    docx: bool = True
    """The ``report.docx`` setting."""


def template_folders(cfg: ReportConfig) -> list[Path]:
    """The user's folder (if any) first, then the bundled one."""
    folders = [Path(cfg.templates)] if cfg.templates else []
    return folders + [BUNDLED_TEMPLATES]


def templates_digest(cfg: ReportConfig) -> str:
    """SHA-256 over the template files in use (their names and bytes)."""
    h = hashlib.sha256()
    for folder in template_folders(cfg):
        for path in sorted(folder.rglob("*.j2")):
            h.update(str(path.relative_to(folder)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def export_templates(folder: Path) -> list[Path]:
    """Copy the bundled templates into ``folder`` (a new or empty folder) to start a custom set.

    Raises
    ------
    ConfigError
        When ``folder`` exists and is not empty (nothing is overwritten).
    """
    folder = Path(folder)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise ConfigError(f"templates export {folder}: the folder exists and is not empty; give a new one")
    written = []
    for path in sorted(BUNDLED_TEMPLATES.rglob("*.j2")):
        dest = folder / path.relative_to(BUNDLED_TEMPLATES)
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(path, dest)
        written.append(dest)
    return written


# ----------------------------------------------------------------------------------------------
# Escaping and format helpers
# ----------------------------------------------------------------------------------------------

_TEX_SPECIAL = {
    "\\": r"\textbackslash{}",
    "&": r"\&",
    "%": r"\%",
    "$": r"\$",
    "#": r"\#",
    "_": r"\_",
    "{": r"\{",
    "}": r"\}",
    "~": r"\textasciitilde{}",
    "^": r"\textasciicircum{}",
}


def latex_escape(text: Any) -> str:
    """Text safe inside LaTeX: the ten special characters replaced."""
    return "".join(_TEX_SPECIAL.get(ch, ch) for ch in str(text))


def markdown_escape(text: Any) -> str:
    """Text safe in Markdown prose: emphasis, code, link and HTML characters escaped, and a
    ``#``, ``>``, ``-`` or ``+`` that would start a heading, quote or list at a line's start."""
    text = re.sub(r"([\\*_`\[\]<>|])", r"\\\1", str(text))
    return re.sub(r"(?m)^(\s*)([#>+-])", r"\1\\\2", text)


class _Numbers:
    """Figure and table numbers in the order the floats appear, as LaTeX numbers them.

    ``number(key, place=True)`` in a float macro places the float; ``number(key)`` in a reference
    returns its number. The first rendering pass records the placements (and returns 0), the
    second returns the numbers, so a reference before its float gets the right one; a float that
    is never placed is ``??`` (the tests look for it, as LaTeX would print it).
    """

    def __init__(self, placed: dict[str, int] | None = None) -> None:
        self.placed = placed
        self.order: dict[str, list[str]] = {}

    def __call__(self, key: str, place: bool = False) -> int | str:
        if place:
            seen = self.order.setdefault(key.split(":", 1)[0], [])
            if key not in seen:
                seen.append(key)
        if self.placed is None:
            return 0
        return self.placed.get(key, "??")

    def numbers(self) -> dict[str, int]:
        return {key: k + 1 for keys in self.order.values() for k, key in enumerate(keys)}


def _environment(cfg: ReportConfig) -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader([str(f) for f in template_folders(cfg)]),
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        autoescape=False,
        # LaTeX writes {#1}; keep Jinja's comments out of its way
        comment_start_string="((#",
        comment_end_string="#))",
    )


# ----------------------------------------------------------------------------------------------
# The context
# ----------------------------------------------------------------------------------------------


def _sensitivity_facts(tables: TableSet, sens: SensitivityResult) -> list[dict[str, Any]]:
    """Per parameter, the cells of the sensitivity table that the text quotes."""
    if not sens.parameters:
        return []
    t = tables["sensitivity"]
    out = []
    for param in sens.parameters:
        rows = [r for r in t.rows if r[0] == param]
        solved = [r for r in rows if r[3] != "-"]
        failed = [r[1] for r in rows if r[3] == "-"]
        item: dict[str, Any] = {"parameter": param, "values": [r[1] for r in rows], "failed": failed}
        if solved:
            lo = min(solved, key=lambda r: float(r[3]))
            hi = max(solved, key=lambda r: float(r[3]))
            delays = [r[5] for r in solved if r[5] != "-"]
            item.update(
                min_value=lo[1],
                min_makespan=lo[3],
                max_value=hi[1],
                max_makespan=hi[3],
                min_delay=min(delays, key=float, default="-"),
                max_delay=max(delays, key=float, default="-"),
                flat=lo[3] == hi[3],
            )
        out.append(item)
    return out


def report_context(
    scenario: Scenario,
    tables: TableSet,
    figures: FigureSet,
    animations: AnimationSet | None,
    sens: SensitivityResult,
    run: RunContext,
    cfg: ReportConfig,
    sweep: SweepData | None = None,
    study: StudyResult | None = None,
) -> dict[str, Any]:
    """The variables every template sees (see the module docstring)."""
    configs = run.configs
    figure_captions = dict(figures.captions)
    sweep_context = None
    if sweep is not None:
        table = sweep_table(sweep.frame, list(sweep.parameters), cfg.lang)
        k = len(sweep.parameters)  # the status column; the makespan follows it
        solved = [r for r, status in zip(table.rows, sweep.frame["status"]) if status == "ok"]
        makespans = [r[k + 1] for r in solved if r[k + 1] != "-"]
        sweep_context = {
            "parameters": list(sweep.parameters),
            "table": table,
            "variants": str(len(table.rows)),
            "solved": str(len(solved)),
            "makespan_min": min(makespans, key=float, default="-"),
            "makespan_max": max(makespans, key=float, default="-"),
            "figures": [f"sweep_{name}" for name in sweep.figures],
        }
        for name in sweep.figures:
            figure_captions[f"sweep_{name}"] = SWEEP_CAPTIONS[cfg.lang][name]
    return {
        "lang": cfg.lang,
        "title": scenario.report_title,
        "scenario": {
            "name": scenario.name,
            "description": scenario.description,
            "dimension": scenario.dimension,
            "drones": len(scenario.drones),
            "obstacles": len(scenario.obstacles),
        },
        "tables": {t.name: t for t in tables.tables},
        "facts": tables.facts,
        "codes": tables.codes,
        "figures": figure_captions,
        "sweep": sweep_context,
        "study": _study_context(scenario, study, tables, figure_captions, cfg.lang),
        "animation": animations is not None,
        "settings": configs,
        "sensitivity": {
            "source": sens.source,
            "parameters": _sensitivity_facts(tables, sens),
        },
        "run": {
            "command": run.command,
            "scenario_file": run.scenario_file or "-",
            "scenario_sha256": run.scenario_sha256 or "-",
            "scenario_digest": run.scenario_digest,
            "versions": run.versions,
            "config_yaml": yaml.safe_dump(
                {k: v for k, v in configs.items() if v}, sort_keys=False, allow_unicode=True, width=90
            ),
        },
        "max_table_rows": cfg.max_table_rows,
    }


SWEEP_CAPTIONS = {
    "en": {
        "metrics": "Parameter sweep: each metric against each parameter, one line per value of the others.",
        "heatmap": "Parameter sweep: makespan over the two parameters.",
    },
    "zh": {
        "metrics": "参数扫描：各指标随各参数的变化，每条曲线对应其余参数的一组取值。",
        "heatmap": "参数扫描：完工时间随两个参数的变化。",
    },
}


def _render(env: jinja2.Environment, name: str, context: dict[str, Any], fmt: str, cfg: ReportConfig) -> str:
    helpers = {
        "esc": latex_escape if fmt == "tex" else markdown_escape,
        "render_table": (to_latex if fmt == "tex" else to_markdown),
    }
    try:
        template = env.get_template(f"{context['lang']}/{name}")
        first = _Numbers()
        template.render(**context, **helpers, number=first)  # where the floats are
        text = template.render(**context, **helpers, number=_Numbers(first.numbers()))
    except jinja2.TemplateNotFound as exc:
        searched = ", ".join(str(f) for f in template_folders(cfg))
        raise ConfigError(f"report template {exc.name} not found in {searched}") from None
    except jinja2.TemplateSyntaxError as exc:
        where = exc.filename or exc.name
        raise ConfigError(f"report template {where}, line {exc.lineno}: {exc.message}") from None
    except jinja2.UndefinedError as exc:
        raise ConfigError(f"report template {context['lang']}/{name}: {exc.message}") from None
    if fmt == "tex":  # the sentence goes on after a display: no new paragraph
        text = re.sub(r"(\\end\{equation\})\n\s*\n(?=[^\\\s])", r"\1\n", text)
    return re.sub(r"\n{3,}", "\n\n", text)


def _study_context(
    scenario: Scenario, study: StudyResult | None, tables: TableSet, figures: dict[str, str], lang: str
) -> dict[str, Any] | None:
    """What the templates say about the ``study`` stage: its objectives (keys into ``facts``) and
    its sweeps (value ranges, figure and table names, thresholds in words); None without one."""
    if study is None or study.empty or scenario.study is None:
        return None
    w = Words(lang)
    names = set(tables.names)
    objectives = []
    for row in study.answers.to_dict("records"):
        key = label_key(str(row["label"]))
        objectives.append(
            {
                "label": str(row["label"]),
                "key": "study_summary." + key,
                "objective": w(OBJECTIVE_WORDS.get(str(row["objective"]), str(row["objective"]))),
                "solved": row.get("status") in SOLVED,
                "waits": str(row.get("giving_way", "none")) not in ("none", "", "nan"),
                "bent": len(str(row.get("bent") or "").replace("nan", "").split()),
            }
        )
    cols = ["first_arrival_s", "last_arrival_s", "hold_s", "answer"]
    same = len(study.answers) > 1 and all(c in study.answers for c in cols) and all(
        study.answers[c].nunique() == 1 for c in cols
    )
    sweeps = []
    for sw in scenario.study.sweeps:
        name = sweep_name(sw.label)
        th = study.thresholds
        th = th[th["sweep"] == sw.label] if len(th) else th
        sweeps.append(
            {
                "label": sw.label,
                "parameters": list(sw.parameters),
                "ranges": [f"{short_number(min(v))}-{short_number(max(v))}" for v in sw.values],
                "count": str(math.prod(len(v) for v in sw.values)),
                "tolerance": (
                    short_number(sw.tolerance) if sw.tolerance > 0 and len(sw.parameters) == 1 else ""
                ),
                "objectives": [
                    w(OBJECTIVE_WORDS.get(o, o)) + f" ({study.labels.get(o, o)})" for o in sw.objectives
                ],
                "figure": name if name in figures else "",
                "table": name if name in names else "",
                "thresholds": [
                    {
                        "objective": study.labels.get(str(t["objective"]), str(t["objective"])),
                        "parameter": str(t["parameter"]),
                        "lo": short_number(t["lo"]),
                        "hi": short_number(t["hi"]),
                        "mid": short_number(0.5 * (float(t["lo"]) + float(t["hi"]))),
                        "before": answer_text(str(t["before"]), w),
                        "after": answer_text(str(t["after"]), w),
                    }
                    for t in th.to_dict("records")
                ],
            }
        )
    return {"objectives": objectives, "same": same, "sweeps": sweeps, "plans": "study_plans" in figures}


def make_report(
    scenario: Scenario,
    tables: TableSet,
    figures: FigureSet,
    animations: AnimationSet | None,
    sens: SensitivityResult,
    run: RunContext,
    cfg: ReportConfig,
    sweep: SweepData | None = None,
    study: StudyResult | None = None,
    trajectory: TrajectorySet | None = None,
    exports: tuple[ExportLink, ...] = (),
) -> ReportDoc:
    """Render ``report.md``, ``report.tex`` and, given the trajectories, the review page.

    Raises
    ------
    ConfigError
        For a template that is missing, does not parse, or uses a variable the context lacks
        (named with the file and line).
    """
    env = _environment(cfg)
    context = report_context(scenario, tables, figures, animations, sens, run, cfg, sweep, study)
    context["exports"] = [  # the flight-stack files of this plan (`solver export`), from report/
        {"format": e.format, "index": f"../{e.folder}/index.csv", "folder": e.folder, "files": e.files,
         "summary": e.summary}
        for e in exports
    ]
    markdown = _render(env, "report.md.j2", context, "md", cfg)
    latex = _render(env, "report.tex.j2", context, "tex", cfg)
    extra = tuple(str(sweep.folder / name) for name in sweep.figures) if sweep is not None else ()
    page = ""
    if trajectory is not None:
        shown = [(name, figures.captions.get(name, name)) for name in figures.names]
        page = review_page(
            env, scenario, tables, shown, animations is not None, trajectory, cfg.lang, run.command,
            context["run"]["config_yaml"], exports,
        )
    return ReportDoc(
        markdown, latex, cfg.lang, tuple(figures.names), animations is not None, cfg.pdf, extra, page,
        cfg.docx,
    )


# ----------------------------------------------------------------------------------------------
# PDF
# ----------------------------------------------------------------------------------------------


def tex_available() -> bool:
    """True when latexmk and xelatex are on the PATH."""
    return shutil.which("latexmk") is not None and shutil.which("xelatex") is not None


def build_pdf(folder: Path, name: str = "report") -> Path:
    """Compile ``folder/<name>.tex`` with latexmk (XeLaTeX) into ``folder/<name>.pdf``.

    The auxiliary files go to a temporary subfolder that is removed afterwards. The PDF's dates
    are fixed (``SOURCE_DATE_EPOCH``), so a rebuild differs at most in its document id.

    Raises
    ------
    ReportError
        With the first LaTeX error (file, line, message) when the document does not compile,
        or the labels of undefined references (which would print as ``??``); the log is left
        as ``folder/<name>.log``.
    """
    build = folder / "_build"
    build.mkdir(exist_ok=True)
    env = dict(os.environ, SOURCE_DATE_EPOCH="0", FORCE_SOURCE_DATE="1")
    cmd = [
        "latexmk",
        "-xelatex",
        "-interaction=nonstopmode",
        "-halt-on-error",
        "-file-line-error",
        f"-outdir={build.name}",
        f"{name}.tex",
    ]
    try:
        proc = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired:
        shutil.rmtree(build, ignore_errors=True)
        raise ReportError(f"{folder / (name + '.tex')}: LaTeX did not finish within 10 minutes") from None
    log = build / f"{name}.log"
    pdf = build / f"{name}.pdf"
    if proc.returncode != 0 or not pdf.is_file():
        text = log.read_text(errors="replace") if log.is_file() else proc.stdout + proc.stderr
        (folder / f"{name}.log").write_text(text)
        shutil.rmtree(build, ignore_errors=True)
        first = next(
            (ln for ln in text.splitlines() if re.match(r"^(\./)?[^:]+:\d+: ", ln) or ln.startswith("! ")),
            "see the log",
        )
        raise ReportError(f"{name}.tex does not compile: {first.strip()}")
    text = log.read_text(errors="replace") if log.is_file() else ""
    undefined = sorted(set(re.findall(r"Reference `([^']+)' on page \d+ undefined", text)))
    if undefined or "There were undefined references" in text:
        (folder / f"{name}.log").write_text(text)
        shutil.rmtree(build, ignore_errors=True)
        raise ReportError(f"{name}.tex has undefined references ({', '.join(undefined) or 'see the log'})")
    os.replace(pdf, folder / f"{name}.pdf")
    shutil.rmtree(build, ignore_errors=True)
    return folder / f"{name}.pdf"


__all__ = [
    "ReportConfig",
    "ReportDoc",
    "SweepData",
    "build_pdf",
    "export_templates",
    "latex_escape",
    "make_report",
    "tex_available",
    "templates_digest",
]
