"""The ``tables`` stage's artifacts."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ...errors import ArtifactError
from ...files import write_json
from ..base import StageContext
from . import Table, TableSet, to_csv, to_latex, to_markdown


def write_tables(result: TableSet, folder: Path, ctx: StageContext | None = None) -> None:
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


def read_tables(folder: Path, ctx: StageContext | None = None) -> TableSet:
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
