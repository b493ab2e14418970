"""The ``figures`` stage's settings (:class:`FiguresConfig`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from ...errors import ConfigError


@dataclass(frozen=True)
class FiguresConfig:
    """Settings of the ``figures`` stage."""

    lang: Literal["en", "zh"] = "en"
    """Label language; ``zh`` needs a CJK font (else a warning and English)."""
    formats: Literal["pdf,png", "pdf", "png"] = "pdf,png"
    """Files per figure: vector PDF (LaTeX) and PNG (Markdown)."""
    dpi: int = 200
    """PNG resolution."""
    coordination_pairs: int = 4
    """Coordination diagrams drawn: the pairs whose paths come closest."""
    estimation_drone: str = ""
    """Drone of the estimation-error figure (empty: the first)."""

    def __post_init__(self) -> None:
        if not 50 <= self.dpi <= 600:
            raise ConfigError(f"figures.dpi must be in 50..600, got {self.dpi}")
        if not 0 <= self.coordination_pairs <= 50:
            raise ConfigError(f"figures.coordination_pairs must be in 0..50, got {self.coordination_pairs}")
