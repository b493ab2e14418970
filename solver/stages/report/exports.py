"""A run's flight-stack files (``solver export``), as the report links them: the report stage's
outside input ``exports``, read from ``<out>/export/<format>/export.json``."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

EXPORTS_FOLDER = "export"
"""The run's subfolder ``solver export`` writes into by default (one folder per format)."""
EXPORT_INDEX = "export.json"
"""The file that marks a folder as an export and says what it holds."""


@dataclass(frozen=True)
class ExportLink:
    """One export of the run's current plan."""

    format: str
    folder: str
    """Relative to the run folder (``export/crazyswarm``)."""
    files: int
    summary: str
    """What the export wrote, in one line (``solver export`` printed it after the format)."""


def report_exports(cfg, out_dir: Path, scenario) -> tuple[tuple[ExportLink, ...], str, str]:
    """The exports in ``out_dir/export/`` of the plan the run holds now (an export of an earlier
    plan is left out, with a line saying so), and a digest of their indexes."""
    try:
        current = json.loads((out_dir / "trajectory" / "manifest.json").read_text())["result_hash"]
    except (OSError, ValueError, KeyError, TypeError):
        return (), "none", ""
    links, h, stale = [], hashlib.sha256(), []
    for index in sorted((out_dir / EXPORTS_FOLDER).glob(f"*/{EXPORT_INDEX}")):
        try:
            data = json.loads(index.read_text(encoding="utf-8"))
            fmt, files, line = str(data["format"]), len(data["files"]), str(data["summary"])
            made = data["trajectory_hash"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if made != current:
            stale.append(index.parent.name)
            continue
        h.update(index.read_bytes())
        links.append(ExportLink(fmt, index.parent.relative_to(out_dir).as_posix(), files, line))
    note = ""
    if stale:
        note = f"the exports in {', '.join(stale)} are of an earlier plan: not linked (export again)"
    return tuple(links), h.hexdigest() if links else "none", note
