"""The ``figures`` stage's artifacts."""

from __future__ import annotations

import json
from pathlib import Path

from ...errors import ArtifactError
from ...files import write_json
from ..base import StageContext
from ..drawing.style import Labels, paper_style
from . import FigureSet


def write_figures(result: FigureSet, folder: Path, ctx: StageContext | None = None) -> None:
    """``<name>.pdf`` and ``<name>.png`` per figure, and ``index.json`` (names, files, captions)."""
    index = []
    with paper_style(Labels(result.lang)):
        for name in result.names:
            fig = result.figures[name]
            files = []
            for fmt in result.formats:
                path = folder / f"{name}.{fmt}"
                meta = {"CreationDate": None} if fmt == "pdf" else {}
                fig.savefig(path, format=fmt, dpi=result.dpi, metadata=meta)
                files.append(path.name)
            index.append({"name": name, "files": files, "caption": result.captions[name]})
    write_json({"lang": result.lang, "figures": index}, folder / "index.json")


def read_figures(folder: Path, ctx: StageContext) -> FigureSet:
    try:
        data = json.loads((folder / "index.json").read_text())
        names = tuple(item["name"] for item in data["figures"])
        captions = {item["name"]: item["caption"] for item in data["figures"]}
        formats = tuple(Path(f).suffix[1:] for f in data["figures"][0]["files"]) if names else ()
    except (OSError, ValueError, KeyError, IndexError) as exc:
        raise ArtifactError(f"{folder / 'index.json'}: unreadable artifact ({exc})") from None
    return FigureSet(names, captions, data["lang"], formats=formats)
