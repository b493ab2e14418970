"""The ``animations`` stage's settings (:class:`AnimationsConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from ...errors import ConfigError


@dataclass(frozen=True)
class AnimationsConfig:
    """Settings of the ``animations`` stage."""

    lang: Literal["en", "zh"] = "en"
    """Label language."""
    max_frames: int = 600
    """Most frames (rendering time grows with them)."""
    fps: int = 20
    """Frames per second; a long flight is sped up to fit ``max_frames``."""
    trail: float = 10.0
    """Trail length [s of flight]."""
    gif_width: int = 480
    """GIF width [px] (the MP4 is 720 x 540)."""

    def __post_init__(self) -> None:
        if not 2 <= self.max_frames <= 5000:
            raise ConfigError(f"animations.max_frames must be in 2..5000, got {self.max_frames}")
        if not 1 <= self.fps <= 60:
            raise ConfigError(f"animations.fps must be in 1..60, got {self.fps}")
        if not (self.trail >= 0 and math.isfinite(self.trail)):
            raise ConfigError(f"animations.trail must be >= 0, got {self.trail}")
        if not 120 <= self.gif_width <= 1440 or self.gif_width % 2:
            raise ConfigError(f"animations.gif_width must be even and in 120..1440, got {self.gif_width}")
