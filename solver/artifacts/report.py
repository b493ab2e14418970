"""The ``sensitivity``, ``study``, ``tables`` and ``report`` stages' artifacts."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import ArtifactError, ReportError
from ..scenario import Scenario
from ..stages.report import (
    TEX_HINT,
    ReportDoc,
    Table,
    TableSet,
    build_pdf,
    tex_available,
    to_csv,
    to_latex,
    to_markdown,
)
from ..stages.report.docx import build_docx
from ..stages.report.review import DOCX_LINK, PLOTLY_JS, plotly_script, without_pdf
from ..stages.sensitivity import COLUMNS as SENSITIVITY_COLUMNS
from ..stages.sensitivity import SensitivityResult
from .common import read_csv, write_csv, write_json

# ----------------------------------------------------------------------------------------------
# sensitivity, tables, report
# ----------------------------------------------------------------------------------------------


def write_sensitivity(result: SensitivityResult, folder: Path, inputs: dict | None = None) -> None:
    """``sensitivity.csv`` (one row per variant), ``info.json`` and ``timing.csv`` (volatile)."""
    write_csv(result.table, folder / "sensitivity.csv")
    write_json({"parameters": list(result.parameters), "source": result.source}, folder / "info.json")
    timing = result.table[["parameter", "value"]].copy()
    timing["wall_time_s"] = list(result.solve_s) if len(result.solve_s) == len(timing) else np.nan
    write_csv(timing, folder / "timing.csv")


def read_sensitivity(folder: Path, scenario: Scenario) -> SensitivityResult:
    try:
        info = json.loads((folder / "info.json").read_text())
        table = read_csv(
            folder / "sensitivity.csv",
            dtype={"parameter": str, "value": str, "status": str, "message": str},
            na_values={c: [""] for c in SENSITIVITY_COLUMNS[3:-1]},
        )
        table["message"] = table["message"].fillna("")
        return SensitivityResult(table, tuple(info["parameters"]), str(info["source"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable sensitivity artifact ({exc})") from None


def write_tables(result: TableSet, folder: Path, inputs: dict | None = None) -> None:
    """``<name>.csv``, ``<name>.tex`` (booktabs) and ``<name>.md`` per table, and ``index.json``
    (titles, alignment, row keys)."""
    index = []
    for t in result.tables:
        (folder / f"{t.name}.csv").write_text(to_csv(t), encoding="utf-8")
        (folder / f"{t.name}.tex").write_text(to_latex(t), encoding="utf-8")
        (folder / f"{t.name}.md").write_text(to_markdown(t), encoding="utf-8")
        index.append({"name": t.name, "title": t.title, "align": t.align, "volatile": t.volatile,
                      "keys": list(t.keys)})
    write_json({"lang": result.lang, "codes": result.codes, "tables": index}, folder / "index.json")


def read_tables(folder: Path, scenario: Scenario) -> TableSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        tables = []
        for item in data["tables"]:
            frame = pd.read_csv(folder / f"{item['name']}.csv", dtype=str, keep_default_na=False)
            tables.append(
                Table(
                    name=item["name"],
                    title=item["title"],
                    header=tuple(frame.columns),
                    rows=tuple(tuple(r) for r in frame.itertuples(index=False, name=None)),
                    align=item["align"],
                    volatile=bool(item["volatile"]),
                    keys=tuple(item["keys"]),
                )
            )
        return TableSet(tuple(tables), str(data["lang"]), dict(data["codes"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ArtifactError(f"{folder}: unreadable tables artifact ({exc})") from None


def write_report(result: ReportDoc, folder: Path, inputs: dict) -> str | None:
    """``report.md``, ``report.tex``, ``figures/`` (PNG and PDF of every figure, and the GIF),
    ``report.docx`` (unless ``report.docx=false``) and, with TeX, ``report.pdf``. Returns a line
    for the user (whether the PDF was built, the review page's size)."""
    out_dir: Path = inputs["run"].out_dir
    figs = folder / "figures"
    figs.mkdir()
    for name in result.figures:
        for ext in ("png", "pdf"):
            src = out_dir / "figures" / f"{name}.{ext}"
            if src.is_file():
                shutil.copyfile(src, figs / src.name)
    for stem in result.sweep_figures:
        for ext in ("png", "pdf"):
            src = Path(f"{stem}.{ext}")
            if src.is_file():
                shutil.copyfile(src, figs / f"sweep_{src.name}")
    if result.animation and (out_dir / "animations" / "flight.gif").is_file():
        shutil.copyfile(out_dir / "animations" / "flight.gif", figs / "flight.gif")
    (folder / "report.md").write_text(result.markdown, encoding="utf-8")
    (folder / "report.tex").write_text(result.latex, encoding="utf-8")
    line, built = _write_pdf(result, folder)
    if result.docx:
        try:  # the paper stands without its Word copy: a failed conversion is a line, as for the PDF
            docx = build_docx(folder, result.lang)
            note = f"report.docx ({docx.stat().st_size // 1024} kB)"
        except (ReportError, OSError) as exc:
            note = f"report.docx not built: {exc}"
            result = dataclasses.replace(result, docx=False)
        line = (f"{line}; " if line else "") + note
    if result.review:
        shutil.copyfile(plotly_script(), folder / PLOTLY_JS)
        page = result.review if built else without_pdf(result.review, result.lang)
        page = page if result.docx else page.replace(DOCX_LINK, "", 1)
        (out_dir / "index.html").write_text(page, encoding="utf-8")
        size = sum(f.stat().st_size for f in _page_files(out_dir, folder, page)) // 1024
        line = (f"{line}; " if line else "") + f"review page index.html ({size} kB with what it loads)"
    return line


def _page_files(out_dir: Path, folder: Path, page: str) -> list[Path]:
    """The files the review page loads (its ``src`` references: the figures, the video and
    plotly's script; not the paper it links to) that exist, the page included (``report/...`` in
    this stage's own folder, which the runner moves into place after the write)."""
    refs = sorted(set(re.findall(r'src="([^"#:]+)"', page)))
    files = [out_dir / "index.html"]
    for r in refs:
        f = folder / r[len("report/"):] if r.startswith("report/") else out_dir / r
        if f.is_file():
            files.append(f)
    return files


def _write_pdf(result: ReportDoc, folder: Path) -> tuple[str | None, bool]:
    """Build ``report.pdf`` as the setting says: a line for the user and whether it was built."""
    if result.pdf == "off":
        return None, False
    if not tex_available():
        if result.pdf == "on":
            raise ReportError(TEX_HINT.replace("report.pdf not built", "report.pdf=on"))
        return TEX_HINT, False
    try:
        pdf = build_pdf(folder)
    except ReportError as exc:
        if result.pdf == "on":
            raise
        return f"report.pdf not built: {exc} (report.log in the report folder has the details)", False
    return f"report.pdf built ({pdf.stat().st_size // 1024} kB)", True


def read_report(folder: Path, scenario: Scenario) -> ReportDoc:
    try:
        md = (folder / "report.md").read_text(encoding="utf-8")
        tex = (folder / "report.tex").read_text(encoding="utf-8")
        cfg = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable report artifact ({exc})") from None
    names = tuple(sorted(p.stem for p in (folder / "figures").glob("*.png")))
    gif = (folder / "figures" / "flight.gif").is_file()
    page = folder.parent / "index.html"
    review = page.read_text(encoding="utf-8") if page.is_file() else ""
    return ReportDoc(
        md, tex, cfg.get("lang", "en"), names, gif, cfg.get("pdf", "auto"), (), review, cfg.get("docx", True)
    )


