"""``solver compare DIR1 DIR2 [...]``: several runs side by side, for ablations.

Each run folder (written by ``solver run``) is read from its artifacts only: the result tables
(``tables/index.json`` and the CSVs), the figures' index and every stage's resolved settings
(``<stage>/config.json``). The comparison is

* the *headline numbers* of the review page (:data:`solver.stages.report.review.HEADLINE`: the
  flown makespan, its bound and their ratio, the least separation and clearance, the closed
  loop's tracking error and violation probability, solve times), one column per run;
* the *settings that differ* between the runs (``stage.key``, e.g. ``schedule.strategy``), and
  the scenario when the runs are of different ones;
* every figure that a run drew, side by side (the PNGs, linked where they are).

It is written as ``compare.md`` (Markdown tables; the figures as image links) and
``compare.html`` (one page; relative links only), into a folder of its own.
"""

from __future__ import annotations

import html
import json
import os
from dataclasses import dataclass
from pathlib import Path

import yaml

from .errors import ConfigError
from .stages.report.review import HEADLINE, table_html
from .stages.tables import Table, TableSet, to_markdown
from .stages.tables.artifacts import read_tables

DASH = "-"


@dataclass(frozen=True)
class Run:
    """What a comparison reads of one run folder."""

    folder: Path
    label: str
    tables: TableSet
    figures: tuple[dict, ...]
    """The figures' index entries (``name``, ``caption``, ``files``)."""
    settings: dict[str, str]
    """``stage.key`` -> the value (a text as it is, anything else as JSON), every stage's resolved
    settings."""
    scenario: str


def read_run(folder: Path, label: str) -> Run:
    """A run folder's tables, figures and settings.

    Raises
    ------
    ConfigError
        When ``folder`` is not a run folder with tables (naming the folder).
    """
    folder = Path(folder)
    if not (folder / "tables" / "index.json").is_file():
        raise ConfigError(
            f"compare {folder}: no result tables (tables/index.json); run `solver run` into it first"
        )
    tables = read_tables(folder / "tables")
    figures: tuple[dict, ...] = ()
    index = folder / "figures" / "index.json"
    if index.is_file():
        figures = tuple(json.loads(index.read_text(encoding="utf-8"))["figures"])
    settings: dict[str, str] = {}
    for cfg in sorted(folder.glob("*/config.json")):
        stage = cfg.parent.name
        for key, value in sorted(json.loads(cfg.read_text(encoding="utf-8")).items()):
            text = value if isinstance(value, str) else json.dumps(value, sort_keys=True)
            settings[f"{stage}.{key}"] = text
    scenario = folder.name
    yaml_file = folder / "scenario" / "scenario.yaml"
    if yaml_file.is_file():
        data = yaml.safe_load(yaml_file.read_text(encoding="utf-8"))
        if isinstance(data, dict) and data.get("name"):
            scenario = str(data["name"])
    return Run(folder, label, tables, figures, settings, scenario)


def headline_table(runs: list[Run]) -> Table:
    """The headline numbers, a row per quantity and a column per run (``-`` where a run has none)."""
    rows, keys = [], []
    for name, key in HEADLINE:
        cells, label, unit = [], None, ""
        for r in runs:
            t = next((t for t in r.tables.tables if t.name == name), None)
            if t is None or key not in t.keys:
                cells.append(DASH)
                continue
            row = t.rows[t.keys.index(key)]
            label = label or row[0]
            unit = unit or (row[2] if len(row) > 2 else "")
            cells.append(row[1])
        if label is not None:
            rows.append((label, unit, *cells))
            keys.append(f"{name}.{key}")
    header = ("quantity", "unit", *(r.label for r in runs))
    return Table("compare_headline", "Headline numbers", header, tuple(rows), "ll" + "r" * len(runs),
                 keys=tuple(keys))


def settings_table(runs: list[Run]) -> Table:
    """The settings (and the scenario) where the runs differ; a stage's ``lang`` counts too."""
    names = sorted({k for r in runs for k in r.settings})
    rows = []
    if len({r.scenario for r in runs}) > 1:
        rows.append(("scenario", *(r.scenario for r in runs)))
    for k in names:
        values = [r.settings.get(k, DASH) for r in runs]
        if len(set(values)) > 1:
            rows.append((k, *values))
    header = ("setting", *(r.label for r in runs))
    return Table("compare_settings", "Settings that differ", header, tuple(rows), "l" * (len(runs) + 1))


def figure_names(runs: list[Run]) -> list[str]:
    """Every figure with a PNG in some run, in the order the runs list them."""
    names: list[str] = []
    for r in runs:
        for f in r.figures:
            if any(x.endswith(".png") for x in f["files"]) and f["name"] not in names:
                names.append(f["name"])
    return names


def _png(run: Run, name: str) -> tuple[Path, str] | None:
    f = next((f for f in run.figures if f["name"] == name), None)
    if f is None:
        return None
    png = next((x for x in f["files"] if x.endswith(".png")), None)
    path = run.folder / "figures" / png if png else None
    return (path, f["caption"]) if path is not None and path.is_file() else None


def write_comparison(runs: list[Run], out: Path) -> tuple[Path, Path]:
    """``compare.md`` and ``compare.html`` in ``out`` (created); returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    head, diff = headline_table(runs), settings_table(runs)
    names = figure_names(runs)

    def rel(p: Path) -> str:
        return Path(os.path.relpath(p.resolve(), out.resolve())).as_posix()

    md = ["# Comparison of runs", ""]
    md += [f"- **{r.label}**: `{rel(r.folder)}`" for r in runs] + [""]
    md += ["## Headline numbers", "", to_markdown(head), "## Settings that differ", ""]
    md += [to_markdown(diff) if diff.rows else "The runs have the same settings.\n", "## Figures", ""]
    for name in names:
        cells = []
        for r in runs:
            found = _png(r, name)
            cells.append(f"![{r.label}: {name}]({rel(found[0])})" if found else DASH)
        md += [f"### {name}", "", "| " + " | ".join(r.label for r in runs) + " |",
               "|" + "|".join(":---:" for _ in runs) + "|", "| " + " | ".join(cells) + " |", ""]
    md_path = out / "compare.md"
    md_path.write_text("\n".join(md), encoding="utf-8")

    e = html.escape
    parts = [
        "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>Comparison of runs</title><style>"
        "body{font-family:sans-serif;margin:2em;max-width:100%}table{border-collapse:collapse;margin:1em 0}"
        "td,th{border:1px solid #ccc;padding:.3em .6em}caption{font-weight:bold;text-align:left}"
        ".row{display:flex;gap:1em}.row figure{flex:1;margin:0}.row img{width:100%}"
        "figcaption{font-size:.85em;color:#444}</style></head><body><h1>Comparison of runs</h1><ul>",
        *(f'<li><b>{e(r.label)}</b>: <a href="{e(rel(r.folder))}/index.html">{e(rel(r.folder))}</a></li>'
          for r in runs),
        "</ul>", table_html(head),
        table_html(diff) if diff.rows else "<p>The runs have the same settings.</p>", "<h2>Figures</h2>",
    ]
    for name in names:
        parts.append(f"<h3>{e(name)}</h3><div class=\"row\">")
        for r in runs:
            found = _png(r, name)
            if found:
                parts.append(f'<figure><img src="{e(rel(found[0]))}" alt="{e(r.label)}: {e(name)}">'
                             f"<figcaption><b>{e(r.label)}</b>: {e(found[1])}</figcaption></figure>")
            else:
                parts.append(f"<figure><figcaption><b>{e(r.label)}</b>: not drawn</figcaption></figure>")
        parts.append("</div>")
    parts.append("</body></html>")
    html_path = out / "compare.html"
    html_path.write_text("\n".join(parts), encoding="utf-8")
    return md_path, html_path
