"""The ``tables`` stage's settings (:class:`TablesConfig`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class TablesConfig:
    """Settings of the ``tables`` stage."""

    lang: Literal["en", "zh"] = "en"
    """Language of titles and headers (``--lang`` sets it with the report's)."""
