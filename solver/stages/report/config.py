"""The ``report`` stage's settings (:class:`ReportConfig`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from ...errors import ConfigError


@dataclass(frozen=True)
class ReportConfig:
    """Settings of the ``report`` stage."""

    lang: Literal["en", "zh"] = "en"
    """Language of the report (``--lang``, ``report.lang`` in the scenario)."""
    templates: str = ""
    """Folder with the user's templates (``--templates DIR``); files missing there come from the
    bundled set. "" uses the bundled templates."""
    pdf: Literal["auto", "on", "off"] = "auto"
    """``auto``: build report.pdf when latexmk and xelatex are found; ``on``: fail without them;
    ``off``: write only the Markdown and LaTeX."""
    docx: bool = True
    """Also write ``report.docx``, the paper for Word (pandoc, :mod:`.docx`)."""
    max_table_rows: int = 40
    """Longer tables are cut in the report (the full ones are in ``tables/``)."""
    sweep: str = ""
    """A ``solver sweep`` folder to show in a section of its own: "" takes ``<out>/sweep`` when
    there is one (the sweep command's default folder), ``off`` shows none."""

    def __post_init__(self) -> None:
        if self.max_table_rows < 1:
            raise ConfigError(f"report.max_table_rows must be at least 1, got {self.max_table_rows}")
        if self.templates:
            folder = Path(self.templates)
            if not folder.is_dir():
                raise ConfigError(f"report.templates {self.templates!r}: no such folder")
