"""The ``report`` stage's artifacts."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
from pathlib import Path

from ...errors import ArtifactError, ReportError
from ..base import StageContext
from . import TEX_HINT, ReportDoc, build_pdf, tex_available
from .docx import build_docx
from .review import DOCX_LINK, PLOTLY_JS, plotly_script, without_pdf


def write_report(result: ReportDoc, folder: Path, ctx: StageContext) -> str | None:
    """``report.md``, ``report.tex``, ``figures/`` (PNG and PDF of every figure, and the GIF),
    ``report.docx`` (unless ``report.docx=false``) and, with TeX, ``report.pdf``. Returns a line
    for the user (whether the PDF was built, the review page's size)."""
    out_dir = ctx.out_dir
    figures, animations = ctx.folders["figures"], ctx.folders["animations"]
    figs = folder / "figures"
    figs.mkdir()
    for name in result.figures:
        for ext in ("png", "pdf"):
            src = figures / f"{name}.{ext}"
            if src.is_file():
                shutil.copyfile(src, figs / src.name)
    for stem in result.sweep_figures:
        for ext in ("png", "pdf"):
            src = Path(f"{stem}.{ext}")
            if src.is_file():
                shutil.copyfile(src, figs / f"sweep_{src.name}")
    if result.animation and (animations / "flight.gif").is_file():
        shutil.copyfile(animations / "flight.gif", figs / "flight.gif")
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


def read_report(folder: Path, ctx: StageContext) -> ReportDoc:
    try:
        md = (folder / "report.md").read_text(encoding="utf-8")
        tex = (folder / "report.tex").read_text(encoding="utf-8")
        cfg = json.loads((folder / "config.json").read_text())
    except (OSError, ValueError) as exc:
        raise ArtifactError(f"{folder}: unreadable report artifact ({exc})") from None
    names = tuple(sorted(p.stem for p in (folder / "figures").glob("*.png")))
    gif = (folder / "figures" / "flight.gif").is_file()
    page = ctx.out_dir / "index.html"
    review = page.read_text(encoding="utf-8") if page.is_file() else ""
    return ReportDoc(
        md, tex, cfg.get("lang", "en"), names, gif, cfg.get("pdf", "auto"), (), review, cfg.get("docx", True)
    )
